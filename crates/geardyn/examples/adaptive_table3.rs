//! Adaptive stepping on the paper's eight cases: steps taken and Table 3.
//! `cargo run --release -p geardyn --example adaptive_table3 -- [tolerance_m] [dt_min_s] [dt_max_s]`
use geardyn::analysis::paper::*;
use geardyn::integrate::Adaptive;
fn main() {
    let mut a = std::env::args().skip(1).map(|s| s.parse::<f64>().unwrap());
    let ad = Adaptive {
        tolerance: a.next().unwrap_or(1e-12),
        dt_min: a.next().unwrap_or(1e-9),
        dt_max: a.next().unwrap_or(1e-5),
    };
    let opts = PaperOptions {
        run: SpectralRun {
            adaptive: Some(ad),
            ..Default::default()
        },
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let res = reproduce(&opts, 0, &[], |_, _| {});
    println!("sim,amp_yp_um,amp_xp_um,amp_yg_um,amp_xg_um,freq_yp_rad_s,freq_xp_rad_s,freq_yg_rad_s,freq_xg_rad_s,steps,rejected");
    for r in res {
        let r = r.unwrap();
        let p = r.peaks;
        println!(
            "{},{:.6},{:.6},{:.6},{:.6},{:.2},{:.2},{:.2},{:.2},{},{}",
            r.sim,
            p[0].amplitude * 1e6,
            p[1].amplitude * 1e6,
            p[2].amplitude * 1e6,
            p[3].amplitude * 1e6,
            p[0].frequency,
            p[1].frequency,
            p[2].frequency,
            p[3].frequency,
            r.stats.steps,
            r.stats.rejected_steps
        );
    }
    eprintln!("wall {:.2} s", t.elapsed().as_secs_f64());
}
