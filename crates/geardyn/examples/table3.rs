//! Prints the reproduced Table 3 (quick look).
//! `cargo run --release -p geardyn --example table3 -- [dt_s] [skip_s] [paper|exact]`
use geardyn::analysis::paper::*;
use geardyn::model::MeshLaw;
fn main() {
    let mut a = std::env::args().skip(1);
    let dt: f64 = a.next().map(|s| s.parse().unwrap()).unwrap_or(1e-7);
    let skip: f64 = a.next().map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let law = match a.next().as_deref() {
        Some("exact") => MeshLaw::Exact,
        _ => MeshLaw::Paper,
    };
    let opts = PaperOptions {
        dt,
        skip,
        mesh_law: law,
        ..Default::default()
    };
    let res = reproduce(&opts, 0, &[], |_, _| {});
    for r in res {
        let r = r.unwrap();
        let p = &r.peaks;
        let t = PAPER_TABLE_3[r.sim - 1];
        print!("{} |", r.sim);
        for c in 0..4 {
            print!(
                " {:.3} ({:.3}) @{:.0} [{:.3}@{:.0}] |",
                p[c].amplitude * 1e6,
                t[c],
                p[c].frequency,
                p[c].paper_bin_amplitude * 1e6,
                t[4 + c]
            );
        }
        println!();
        if r.sim == 1 {
            println!("natural {:?}", r.natural_frequencies);
        }
    }
}
