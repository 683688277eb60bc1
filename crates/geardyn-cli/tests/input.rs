//! Bad input, bad flags and faults of the output folder: each is refused
//! before any work with exit 2, naming the key, flag or path.

mod common;

use common::{command, geardyn, root, s, tmp};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The paper's simulation 1 with the rectangular stiffness, coarse and short
/// (a run of well under a second), edited by `edit`, in `dir/sim.toml`.
fn quick_sim(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let base = std::fs::read_to_string(root().join("examples/paper/sim1.toml")).unwrap();
    let text = base
        .replace(
            "model = \"potential_energy\"",
            "model = \"rectangular\"\nk_max_n_per_m = 5.093e8\nk_min_n_per_m = 3.024e8",
        )
        .replace("terms = [\"hertz\", \"bending\", \"shear\", \"axial\"]", "")
        .replace("table_nodes = 1025", "")
        .replace(
            "[stiffness.scale]\nk_max_n_per_m = 5.093e8\nk_min_n_per_m = 3.024e8",
            "",
        )
        .replace("dt_s = 1.0e-9", "dt_s = 1.0e-6")
        .replace("duration_s = 0.125", "duration_s = 0.001");
    let p = dir.join("sim.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `simulate` of the quick simulation edited by `edit` into `dir/out`.
fn simulate(name: &str, edit: impl Fn(String) -> String) -> (Output, PathBuf) {
    let dir = tmp(name);
    let cfg = quick_sim(&dir, edit);
    let out = dir.join("out");
    let o = geardyn(&["simulate", s(&cfg), "--out", s(&out), "--quiet"]);
    (o, out)
}

/// Exit 2, the message on stderr names every one of `words`, and no output folder.
fn refused(o: &Output, out: &Path, words: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for w in words {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.join("response.csv").exists(), "{err}");
}

#[test]
fn the_quick_simulation_runs() {
    let (o, out) = simulate("quick_ok", |t| t);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("run.json").exists());
}

#[test]
fn arrays_of_the_wrong_length_are_refused() {
    let cases: [(&str, &str, &str, &str); 5] = [
        (
            "gravity3",
            "gravity_m_s2 = [0.0, -9.81]",
            "gravity_m_s2 = [0.0, 0.0, -9.81]",
            "operating.gravity_m_s2",
        ),
        (
            "gravity1",
            "gravity_m_s2 = [0.0, -9.81]",
            "gravity_m_s2 = [-9.81]",
            "operating.gravity_m_s2",
        ),
        (
            "initial_u7",
            "initial = \"static\"",
            "initial = \"given\"\ninitial_u = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            "integrator.initial_u",
        ),
        (
            "band3",
            "model = \"none\"                    #",
            "model = \"random\"\nrms_um = 1.0\nband_rad_s = [1.0, 2.0, 3.0]\ncomponents = 4\nseed = 1\n#",
            "ste.band_rad_s",
        ),
        (
            "phases2",
            "model = \"none\"                    #",
            "model = \"harmonic\"\namplitudes_um = [1.0]\nphases_deg = [0.0, 90.0]\n#",
            "ste.phases_deg",
        ),
    ];
    for (name, from, to, key) in cases {
        let (o, out) = simulate(&format!("length_{name}"), |t| {
            assert!(t.contains(from), "{from}");
            t.replace(from, to)
        });
        refused(&o, &out, &[key]);
    }
}
