//! A design of experiments killed part-way and resumed gives the same table,
//! recomputes no finished case, and a diverging case fails alone.

mod common;

use common::{command, s, with_sim1};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn setup(name: &str, levels: &str) -> (PathBuf, PathBuf) {
    let design = format!(
        r#"
base = "sim1.toml"
[overrides]
"integrator.dt_s" = 1.0e-7
[[factors]]
name = "me_p"
keys = ["unbalance.pinion.moment_kg_m"]
levels = {levels}
[analysis]
window_s = 0.1
"#
    );
    with_sim1(name, "doe.toml", &design)
}

fn doe(design: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = command(&[
        "doe",
        s(design),
        "--out",
        s(out),
        "--quiet",
        "--threads",
        "1",
    ]);
    c.args(extra);
    c
}

fn finished_cases(out: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(out.join("cases"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .map(|p| {
                    (
                        p.file_name().unwrap().to_string_lossy().into_owned(),
                        std::fs::read_to_string(&p).unwrap(),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn killed_design_resumes_to_the_same_table() {
    let levels = "[0.0, 2.0e-5, 4.0e-5, 6.0e-5, 8.0e-5, 1.0e-4, 1.2e-4, 1.4e-4]";
    let (dir, design) = setup("resume", levels);
    let full = dir.join("full");
    let o = doe(&design, &full, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let expected = std::fs::read_to_string(full.join("responses.csv")).unwrap();

    let part = dir.join("part");
    let mut child = doe(&design, &part, &[]).spawn().unwrap();
    let start = Instant::now();
    loop {
        if finished_cases(&part).len() >= 2 {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no case finished"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no chance to clean up
    child.wait().unwrap();
    let before = finished_cases(&part);
    assert!(
        before.len() < 8,
        "the run finished before it could be killed; make the cases longer"
    );
    // Every file that looks finished is whole.
    for (name, text) in &before {
        let v: serde_json::Value =
            serde_json::from_str(text).unwrap_or_else(|e| panic!("{name} is half-written: {e}"));
        assert_eq!(v["status"], "ok");
    }
    assert!(!part.join("responses.csv").exists());

    let o = doe(&design, &part, &["--resume"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!(
            "({} reused from an earlier run, {} computed)",
            before.len(),
            8 - before.len()
        )),
        "{stdout}"
    );
    // The finished cases were not recomputed: their files are untouched.
    let after = finished_cases(&part);
    for (name, text) in &before {
        let now = &after.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(now, text, "{name} was rewritten");
    }
    assert_eq!(after.len(), 8);
    assert_eq!(
        std::fs::read_to_string(part.join("responses.csv")).unwrap(),
        expected
    );
}

#[test]
fn a_diverging_case_fails_alone() {
    let (dir, design) = setup("diverge", "[0.0, 10.0, 1.0e-4]");
    let out = dir.join("out");
    let o = doe(&design, &out, &[]).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("case 1") && err.contains("runaway"), "{err}");
    let failed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cases/case_00001.json")).unwrap())
            .unwrap();
    assert_eq!(failed["status"], "failed");
    assert!(failed["error"].as_str().unwrap().contains("step"));
    let table = std::fs::read_to_string(out.join("responses.csv")).unwrap();
    let rows: Vec<&str> = table.lines().skip(1).collect();
    assert_eq!(rows.len(), 2);
    assert!(rows[0].starts_with("0,") && rows[1].starts_with("2,"));
    // Resuming recomputes only the failed case (which fails again).
    let o = doe(&design, &out, &["--resume"]).output().unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("(2 reused from an earlier run, 1 computed)")
    );
}
