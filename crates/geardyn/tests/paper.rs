//! The paper's Table 3, reproduced in the fast mode: literature checks
//! (source: the founding paper's Table 3; tolerance 5 % as the issue sets) and
//! a golden-data check of the whole table (`tests/golden/README.md`).

use geardyn::analysis::paper::{reproduce, CaseResult, PaperOptions, SpectralRun, PAPER_TABLE_3};

fn fast() -> Vec<CaseResult> {
    let opts = PaperOptions {
        run: SpectralRun {
            dt: 1e-7,
            ..Default::default()
        },
        ..Default::default()
    };
    reproduce(&opts, 0, &[], |_, _| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect()
}

fn golden(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(format!(
        "{}/tests/golden/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn reproduced_table_3() {
    let res = fast();
    assert_eq!(res.len(), 8);
    // Unbalance peaks in x: pinion x at the pinion's rotation bin (653.5 rad/s)
    // in simulations 2, 4, 6, 8; gear x at the gear's (251.3 rad/s) in 3, 4, 7, 8.
    for r in &res {
        let t = PAPER_TABLE_3[r.sim - 1];
        if [2, 4, 6, 8].contains(&r.sim) {
            let p = r.peaks[1];
            assert!((p.paper_bin_frequency - 653.5).abs() < 0.1);
            let rel = (p.paper_bin_amplitude * 1e6 - t[1]).abs() / t[1];
            assert!(
                rel < 0.05,
                "sim {} pinion x: {} um vs {} um",
                r.sim,
                p.paper_bin_amplitude * 1e6,
                t[1]
            );
        }
        if [3, 4, 7, 8].contains(&r.sim) {
            let p = r.peaks[3];
            assert!((p.paper_bin_frequency - 251.3).abs() < 0.1);
            let rel = (p.paper_bin_amplitude * 1e6 - t[3]).abs() / t[3];
            assert!(
                rel < 0.05,
                "sim {} gear x: {} um vs {} um",
                r.sim,
                p.paper_bin_amplitude * 1e6,
                t[3]
            );
        }
    }
    // The whole table against the golden copy (written with 6 decimals in um, 2 in rad/s).
    for (file, bins) in [
        ("table3_fast.csv", false),
        ("table3_paper_bins_fast.csv", true),
    ] {
        let g = golden(file);
        for (r, row) in res.iter().zip(&g) {
            assert_eq!(row[0] as usize, r.sim);
            for c in 0..4 {
                let (a, f) = if bins {
                    (
                        r.peaks[c].paper_bin_amplitude,
                        r.peaks[c].paper_bin_frequency,
                    )
                } else {
                    (r.peaks[c].amplitude, r.peaks[c].frequency)
                };
                assert!(
                    (a * 1e6 - row[1 + c]).abs() < 2e-6 + 1e-6 * row[1 + c],
                    "{file} sim {} col {c}: {} vs {}",
                    r.sim,
                    a * 1e6,
                    row[1 + c]
                );
                assert!(
                    (f - row[5 + c]).abs() < 0.01,
                    "{file} sim {} col {c}: {f} vs {}",
                    r.sim,
                    row[5 + c]
                );
            }
        }
    }
}

#[test]
fn adaptive_stepping_reproduces_the_table_with_1000_times_fewer_steps() {
    use geardyn::integrate::Adaptive;
    let opts = PaperOptions {
        run: SpectralRun {
            adaptive: Some(Adaptive {
                tolerance: 6e-12,
                ..Default::default()
            }),
            ..Default::default()
        },
        ..Default::default()
    };
    let res: Vec<CaseResult> = reproduce(&opts, 0, &[], |_, _| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    // The golden fast table is within 4e-5 um of the dt = 1e-9 table (docs/validation/paper.md);
    // the target is 1e-3 um from the dt = 1e-9 table, so 9.5e-4 um from the golden one.
    let g = golden("table3_fast.csv");
    for (r, row) in res.iter().zip(&g) {
        assert!(
            r.stats.steps * 1000 <= 125_000_000,
            "sim {}: {} steps",
            r.sim,
            r.stats.steps
        );
        for c in 0..4 {
            let d = (r.peaks[c].amplitude * 1e6 - row[1 + c]).abs();
            assert!(
                d < 9.5e-4,
                "sim {} col {c}: {} vs {} um",
                r.sim,
                r.peaks[c].amplitude * 1e6,
                row[1 + c]
            );
            assert!(
                (r.peaks[c].frequency - row[5 + c]).abs() < 0.01,
                "sim {} col {c}: another bin",
                r.sim
            );
        }
    }
}
