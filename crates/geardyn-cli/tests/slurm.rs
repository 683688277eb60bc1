//! A real Slurm job array: `.ci/run` starts a single-node cluster
//! (`.ci/slurm.sh start`) and runs this test with `--ignored`; it needs
//! `sbatch` and `SLURM_CONF` (docs/cluster.md).

mod common;

use common::{geardyn, with_sim1};
use std::process::Command;

#[test]
#[ignore = "needs a running Slurm cluster: .ci/slurm.sh start"]
fn sweep_as_a_slurm_job_array_matches_the_local_run() {
    let (dir, cfg) = with_sim1(
        "slurm_sweep",
        "sweep.toml",
        r#"
base = "sim1.toml"
[overrides]
"integrator.dt_s" = 1.0e-7
[[parameters]]
name = "speed"
keys = ["operating.pinion_speed_rad_s"]
linear = { from = 300.0, to = 900.0, count = 5 }
[[parameters]]
name = "me_g"
keys = ["unbalance.gear.moment_kg_m"]
values = [0.0, 1.0e-4]
[analysis]
window_s = 0.01
"#,
    );
    let (local, array) = (dir.join("local"), dir.join("array"));
    let o = geardyn(&[
        "sweep",
        cfg.to_str().unwrap(),
        "--out",
        local.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = geardyn(&[
        "sweep",
        "plan",
        cfg.to_str().unwrap(),
        "--out",
        array.to_str().unwrap(),
        "--chunk",
        "3",
        "--max-parallel",
        "2",
        "--time",
        "00:05:00",
        "--mem-mb",
        "200",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let job = array.join("job.sbatch");
    assert!(std::fs::read_to_string(&job)
        .unwrap()
        .contains("#SBATCH --array=0-3%2"));
    let o = Command::new("sbatch")
        .arg("--wait")
        .arg(&job)
        .output()
        .expect("sbatch runs");
    assert!(
        o.status.success(),
        "sbatch: {} {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let o = geardyn(&["sweep", "collect", array.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let a = std::fs::read_to_string(local.join("results.csv")).unwrap();
    let b = std::fs::read_to_string(array.join("results.csv")).unwrap();
    assert_eq!(a.lines().count(), 11);
    assert_eq!(a, b, "the Slurm table differs from the local one");
    // Every task wrote its log.
    assert_eq!(std::fs::read_dir(array.join("logs")).unwrap().count(), 4);
}
