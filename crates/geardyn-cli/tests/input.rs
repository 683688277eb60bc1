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
fn steps_too_long_for_the_mesh_period_are_refused() {
    // dt = 1e-6 s against the mesh period 2 pi / (21 x 5e4 rad/s) = 6.0e-6 s:
    // six steps a period, the contact changes jumped over.
    let (o, out) = simulate("mesh_steps", |t| {
        let from = "pinion_speed_rad_s = 628.32";
        assert!(t.contains(from), "{from}");
        t.replace(from, "pinion_speed_rad_s = 5.0e4")
    });
    refused(
        &o,
        &out,
        &["integrator.dt_s", "steps per mesh period", "50000 rad/s"],
    );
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

/// A design or sweep file `text` (its base is `sim.toml`, the quick
/// simulation) in a fresh folder: (the folder, the file).
fn design(name: &str, text: &str) -> (PathBuf, PathBuf) {
    let dir = tmp(name);
    quick_sim(&dir, |t| t);
    let p = dir.join("design.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

const FACTOR: &str =
    "[[factors]]\nname = \"u\"\nkeys = [\"unbalance.pinion.moment_kg_m\"]\nlevels = [0.0]\n";
const PARAMETER: &str =
    "[[parameters]]\nname = \"u\"\nkeys = [\"unbalance.pinion.moment_kg_m\"]\nvalues = [0.0]\n";

#[test]
fn reproduce_flags_are_checked_before_any_work() {
    for (flag, value) in [
        ("--tolerance-m", "nan"),
        ("--tolerance-m", "0"),
        ("--tolerance-m", "-1"),
        ("--dt", "0"),
        ("--dt", "-1"),
        ("--dt", "inf"),
        ("--window-s", "1e9"),
        ("--window-s", "-0.1"),
        ("--skip-s", "nan"),
        ("--threads", "5000"),
    ] {
        let o = geardyn(&["reproduce", "paper", flag, value, "--quiet"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag), "{flag} {value}: {err}");
        assert!(!err.contains("tip: to pass"), "{flag} {value}: {err}");
    }
    // A step that is no whole fraction of the sample interval: the flag, before any run.
    let o = geardyn(&["reproduce", "paper", "--dt", "3e-7", "--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--dt"), "{err}");
}

#[test]
fn doe_and_sweep_analysis_settings_are_checked_before_any_case() {
    for (what, analysis, key) in [
        ("window", "window_s = -0.1", "analysis.window_s"),
        ("skip", "skip_s = nan", "analysis.skip_s"),
        (
            "interval",
            "sample_interval_s = 2.5e-6",
            "analysis.sample_interval_s",
        ),
    ] {
        let text = format!("base = \"sim.toml\"\n{FACTOR}[analysis]\n{analysis}\n");
        let (dir, p) = design(&format!("doe_analysis_{what}"), &text);
        let out = dir.join("out");
        let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet"]);
        refused(&o, &out, &[key, "design.toml"]);
        assert!(!out.join("cases.csv").exists());
        let text = format!("base = \"sim.toml\"\n{PARAMETER}[analysis]\n{analysis}\n");
        let (dir, p) = design(&format!("sweep_analysis_{what}"), &text);
        let out = dir.join("out");
        let o = geardyn(&["sweep", s(&p), "--out", s(&out), "--quiet"]);
        refused(&o, &out, &[key, "design.toml"]);
        assert!(!out.join("plan.json").exists());
    }
}

#[test]
fn an_override_the_runs_would_ignore_is_refused() {
    let text =
        format!("base = \"sim.toml\"\n[overrides]\n\"integrator.duration_s\" = 0.5\n{FACTOR}");
    let (dir, p) = design("doe_override_ignored", &text);
    let out = dir.join("out");
    let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &["integrator.duration_s", "analysis.window_s"]);
    let text = FACTOR.replace(
        "unbalance.pinion.moment_kg_m",
        "integrator.newton_tolerance_m",
    );
    let (dir, p) = design(
        "doe_factor_ignored",
        &format!("base = \"sim.toml\"\n{text}"),
    );
    let out = dir.join("out");
    let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &["integrator.newton_tolerance_m"]);
    let text = format!(
        "base = \"sim.toml\"\n[overrides]\n\"integrator.output_interval_s\" = 1e-5\n{PARAMETER}"
    );
    let (dir, p) = design("sweep_override_ignored", &text);
    let out = dir.join("out");
    let o = geardyn(&["sweep", s(&p), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &["integrator.output_interval_s"]);
}

#[test]
fn a_folder_another_run_writes_into_is_refused_at_once() {
    let dir = tmp("locked_out");
    let cfg = quick_sim(&dir, |t| t);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A living process holds the folder: this test's own.
    let me = std::process::id().to_string();
    std::fs::write(out.join(".geardyn.lock"), format!("{me}\n")).unwrap();
    let o = geardyn(&["simulate", s(&cfg), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &[s(&out), &format!("PID {me}")]);
    assert!(!out.join("run.json").exists());
    let doe = dir.join("design.toml");
    std::fs::write(&doe, format!("base = \"sim.toml\"\n{FACTOR}")).unwrap();
    let o = geardyn(&["doe", s(&doe), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &[s(&out), &format!("PID {me}")]);
    assert!(!out.join("cases.csv").exists());
    // A lock whose holder is gone is stale: the run takes the folder and frees it.
    std::fs::write(out.join(".geardyn.lock"), "4194304000\n").unwrap();
    let o = geardyn(&["simulate", s(&cfg), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join(".geardyn.lock").exists());
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");
}

#[test]
fn a_signal_ends_a_run_with_valid_files_and_status_interrupted() {
    let dir = tmp("interrupted");
    let long = quick_sim(&dir, |t| {
        t.replace("duration_s = 0.001", "duration_s = 20.0")
    });
    let short = dir.join("short.toml");
    std::fs::write(
        &short,
        std::fs::read_to_string(quick_sim(&tmp("interrupted_short"), |t| t)).unwrap(),
    )
    .unwrap();
    let out = dir.join("out");
    // An earlier, finished run in the folder.
    let o = geardyn(&["simulate", s(&short), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let child = command(&["simulate", s(&long), "--out", s(&out), "--quiet"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let partial = out.join(format!(".partial-{}", child.id()));
    let clock = std::time::Instant::now();
    while !partial.exists() {
        assert!(clock.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // The earlier run's files no longer look current.
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "running");
    assert!(!out.join("response.csv").exists());
    std::thread::sleep(std::time::Duration::from_millis(300));
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "interrupted");
    let rows = run["rows"].as_u64().unwrap();
    assert!(rows > 0);
    let csv = std::fs::read_to_string(out.join("response.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, rows + 1);
    let mut zip =
        zip::ZipArchive::new(std::fs::File::open(out.join("response.npz")).unwrap()).unwrap();
    let mut npy = Vec::new();
    std::io::Read::read_to_end(&mut zip.by_name("t_s.npy").unwrap(), &mut npy).unwrap();
    let header = String::from_utf8_lossy(&npy[10..128]).into_owned();
    assert!(header.contains(&format!("'shape': ({rows},)")), "{header}");
    assert_eq!(npy.len() as u64, 128 + 8 * rows);
    assert!(!partial.exists() && !out.join(".geardyn.lock").exists());
}

#[test]
fn messages_name_the_path_field_or_file() {
    // --out that is a file.
    let dir = tmp("out_is_a_file");
    let cfg = quick_sim(&dir, |t| t);
    let file = dir.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = geardyn(&["simulate", s(&cfg), "--out", s(&file), "--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(s(&file)) && err.contains("--out") && !err.contains("os error 17"),
        "{err}"
    );
    // A corrupt plan.json names the file.
    let plan_dir = tmp("corrupt_plan");
    std::fs::write(plan_dir.join("plan.json"), "not json").unwrap();
    let o = geardyn(&["sweep", "run-case", s(&plan_dir), "--case", "0"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("plan.json"), "{err}");
    // A gear speed in the pinion's sense names the key.
    let (o, out) = simulate("gear_speed_sign", |t| {
        t.replace(
            "pinion_speed_rad_s = 628.32",
            "pinion_speed_rad_s = 628.32\ngear_speed_rad_s = 239.9",
        )
    });
    refused(&o, &out, &["operating.gear_speed_rad_s"]);
    // A NaN in the initial state: the key, and no word of recorded rows.
    let (o, out) = simulate("initial_u_nan", |t| {
        t.replace(
            "initial = \"static\"",
            "initial = \"given\"\ninitial_u = [0.0, nan, 0.0, 0.0, 0.0, 0.0]",
        )
    });
    refused(&o, &out, &["integrator.initial_u"]);
    assert!(!stderr(&o).contains("rows recorded"), "{}", stderr(&o));
    // A NaN phase of the static transmission error: its TOML key.
    let (o, out) = simulate("ste_phase_nan", |t| {
        t.replace(
            "model = \"none\"                    #",
            "model = \"harmonic\"\namplitudes_um = [1.0]\nphases_deg = [nan]\n#",
        )
    });
    refused(&o, &out, &["ste.phases_deg[0]"]);
    // Misspelt keys: the suggestion's dotted path.
    for (from, to, suggestion) in [
        ("[integrator]", "[integrater]", "did you mean `integrator`"),
        (
            "[supports.pinion]",
            "[supports.pinon]",
            "did you mean `supports.pinion`",
        ),
    ] {
        let (o, out) = simulate("misspelt", |t| t.replace(from, to));
        refused(&o, &out, &[suggestion]);
        assert!(
            !stderr(&o).contains("`.") && !stderr(&o).contains(".."),
            "{}",
            stderr(&o)
        );
    }
    for (text, suggestion) in [
        (
            FACTOR.replace("[[factors]]", "[[factor]]"),
            "did you mean `factors`",
        ),
        (
            FACTOR.replace("keys =", "key ="),
            "did you mean `factors.keys`",
        ),
    ] {
        let (dir, p) = design("misspelt_factor", &format!("base = \"sim.toml\"\n{text}"));
        let out = dir.join("out");
        let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet"]);
        refused(&o, &out, &[suggestion]);
    }
}

#[test]
fn resume_reruns_the_cases_whose_referenced_files_changed() {
    let table = |k_low: f64| {
        let mut t = String::from("mesh_phase,k_n_per_m\n");
        for i in 0..20 {
            let phase = i as f64 / 20.0;
            let k = if phase < 0.6 { 5.0e8 } else { k_low };
            t.push_str(&format!("{phase},{k}\n"));
        }
        t
    };
    let dir = tmp("resume_table");
    quick_sim(&dir, |t| {
        t.replace(
            "model = \"rectangular\"\nk_max_n_per_m = 5.093e8\nk_min_n_per_m = 3.024e8",
            "model = \"table\"\nfile = \"k.csv\"",
        )
    });
    std::fs::write(dir.join("k.csv"), table(3.0e8)).unwrap();
    let p = dir.join("design.toml");
    std::fs::write(
        &p,
        format!("base = \"sim.toml\"\n{FACTOR}[analysis]\nwindow_s = 0.002\n"),
    )
    .unwrap();
    let out = dir.join("out");
    let run = || {
        let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet", "--resume"]);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    assert!(run().contains("0 reused"));
    assert!(run().contains("1 reused"));
    std::fs::write(dir.join("k.csv"), table(2.0e8)).unwrap();
    let text = run();
    assert!(text.contains("0 reused"), "{text}");
}

#[test]
fn sizes_beyond_the_limits_are_refused_with_the_estimate() {
    let levels: Vec<String> = (0..1000).map(|i| format!("{}.0", i)).collect();
    let factor = |name: &str, key: &str| {
        format!(
            "[[factors]]\nname = \"{name}\"\nkeys = [\"{key}\"]\nlevels = [{}]\n",
            levels.join(", ")
        )
    };
    let text = format!(
        "base = \"sim.toml\"\n{}{}{}",
        factor("a", "unbalance.pinion.moment_kg_m"),
        factor("b", "unbalance.gear.moment_kg_m"),
        factor("c", "unbalance.pinion.phase_deg")
    );
    let (dir, p) = design("doe_too_big", &text);
    let out = dir.join("out");
    let o = geardyn(&["doe", s(&p), "--out", s(&out), "--quiet"]);
    refused(&o, &out, &["--max-cases", "1000000000 cases", "100000"]);
    assert!(!out.exists());
    let parameter = |name: &str, key: &str| {
        factor(name, key)
            .replace("factors", "parameters")
            .replace("levels", "values")
    };
    let text = format!(
        "base = \"sim.toml\"\n{}{}",
        parameter("a", "unbalance.pinion.moment_kg_m"),
        parameter("b", "unbalance.gear.moment_kg_m")
    );
    let (dir, p) = design("sweep_too_big", &text);
    let out = dir.join("out");
    let o = geardyn(&[
        "sweep",
        s(&p),
        "--out",
        s(&out),
        "--quiet",
        "--max-cases",
        "1000",
    ]);
    refused(&o, &out, &["--max-cases", "1000000 cases"]);
    // A run that would write about 1e11 rows.
    let (o, out) = simulate("output_too_big", |t| {
        t.replace("duration_s = 0.001", "duration_s = 1.0e5")
            .replace("output_interval_s = 1.0e-5", "output_interval_s = 1.0e-6")
    });
    refused(&o, &out, &["--max-output-gb", "GB"]);
    assert!(!out.exists());
}
