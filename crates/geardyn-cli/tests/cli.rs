//! End-to-end tests of the `geardyn` command.

mod common;

use common::{geardyn, json, root as repo_root, tmp};
use std::path::{Path, PathBuf};
use std::process::Output;

#[test]
fn stiffness_json_of_the_paper_pair() {
    let v = json(&geardyn(&[
        "stiffness",
        "examples/paper/gear_pair.toml",
        "--json",
    ]));
    let eps = v["contact_ratio"].as_f64().unwrap();
    assert!((eps - 1.670).abs() < 1e-3);
    let (kmax, kmin, kmean) = (
        v["k_max"].as_f64().unwrap(),
        v["k_min"].as_f64().unwrap(),
        v["k_mean"].as_f64().unwrap(),
    );
    assert!(kmin > 0.0 && kmin < kmean && kmean < kmax);
    // The mean lies between the extremes weighted by the double-contact share.
    assert!(
        v["pitch_point"]["pinion"]["bending_m_per_n"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(v["pitch_point"]["gear"]["fillet_m_per_n"].as_f64().unwrap() > 0.0);
    // The pinion's root half angle is outside Sainsot's fitted range: warned.
    assert!(v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("pinion")));
}

#[test]
fn scaled_variant_reproduces_table_1() {
    let v = json(&geardyn(&[
        "stiffness",
        "examples/paper/gear_pair_scaled.toml",
        "--json",
    ]));
    let rel = |k: &str, x: f64| (v[k].as_f64().unwrap() - x).abs() / x;
    assert!(rel("k_max", 5.093e8) < 1e-6);
    assert!(rel("k_min", 3.024e8) < 1e-6);
    // The unscaled shape without the fillet term has the paper's ratio 1.68.
    let u = &v["unscaled"];
    let ratio = u["k_max"].as_f64().unwrap() / u["k_min"].as_f64().unwrap();
    assert!((ratio - 5.093 / 3.024).abs() < 0.01, "{ratio}");
}

#[test]
fn out_writes_csv_and_plots() {
    let dir = tmp("stiffness_out");
    let out = geardyn(&[
        "stiffness",
        "examples/paper/gear_pair.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("mesh_stiffness.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "pinion_angle_rad,mesh_phase,k_mesh_n_per_m,pairs_in_contact,k_pair_unscaled_n_per_m"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 1001);
    // Two mesh periods: the last angle is 2 * 2 pi / 21.
    let last: f64 = rows.last().unwrap()[0].parse().unwrap();
    assert!((last - 4.0 * std::f64::consts::PI / 21.0).abs() < 1e-8);
    // Periodic: samples one mesh period (500 rows) apart agree.
    for i in [10, 100, 250, 400, 490] {
        let (a, b): (f64, f64) = (
            rows[i][2].parse().unwrap(),
            rows[i + 500][2].parse().unwrap(),
        );
        assert!((a - b).abs() < 1e-9 * a, "row {i}: {a} vs {b}");
    }
    for f in ["mesh_stiffness.png", "mesh_stiffness.svg", "stiffness.json"] {
        let len = std::fs::metadata(dir.join(f)).unwrap().len();
        assert!(len > 1000, "{f} has {len} bytes");
    }
    let png = std::fs::read(dir.join("mesh_stiffness.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(dir.join("mesh_stiffness.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("mesh stiffness"));
}

#[test]
fn rectangular_and_table_models() {
    let dir = tmp("models");
    let base = std::fs::read_to_string(repo_root().join("examples/paper/gear_pair.toml")).unwrap();
    let cut = base.find("[stiffness]").unwrap();
    let rect = format!("{}[stiffness]\nmodel = \"rectangular\"\nk_max_n_per_m = 5.093e8\nk_min_n_per_m = 3.024e8\n", &base[..cut]);
    std::fs::write(dir.join("rect.toml"), rect).unwrap();
    let v = json(&geardyn(&[
        "stiffness",
        dir.join("rect.toml").to_str().unwrap(),
        "--json",
    ]));
    let eps = v["contact_ratio"].as_f64().unwrap();
    let mean = v["k_mean"].as_f64().unwrap();
    let expect = 3.024e8 + (eps - 1.0) * (5.093e8 - 3.024e8);
    assert!((mean - expect).abs() / expect < 1e-3, "{mean} vs {expect}");
    std::fs::write(
        dir.join("k.csv"),
        "mesh_phase,k_n_per_m\n0.0,4e8\n0.5,6e8\n",
    )
    .unwrap();
    let tab = format!(
        "{}[stiffness]\nmodel = \"table\"\nfile = \"k.csv\"\n",
        &base[..cut]
    );
    std::fs::write(dir.join("tab.toml"), tab).unwrap();
    let v = json(&geardyn(&[
        "stiffness",
        dir.join("tab.toml").to_str().unwrap(),
        "--json",
    ]));
    assert!((v["k_mean"].as_f64().unwrap() - 5e8).abs() < 1e3);
    assert!((v["k_max"].as_f64().unwrap() - 6e8).abs() < 1e5);
}

fn bad(name: &str, edit: impl Fn(String) -> String, field: &str) {
    let dir = tmp(&format!("bad_{name}"));
    let base = std::fs::read_to_string(repo_root().join("examples/paper/gear_pair.toml")).unwrap();
    let p = dir.join("c.toml");
    std::fs::write(&p, edit(base)).unwrap();
    let out = geardyn(&["stiffness", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert!(err.contains(field), "{name}: `{field}` not in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_input_names_the_field_and_exits_2() {
    bad(
        "unknown_key",
        |s| s.replace("module_mm", "modul_mm"),
        "modul_mm",
    );
    bad(
        "negative_module",
        |s| s.replace("module_mm = 5.0", "module_mm = -5.0"),
        "pair.module_mm",
    );
    bad(
        "undercut",
        |s| {
            s.replace("teeth = 21", "teeth = 12")
                .replace("centre_distance_mm = 190.0", "")
        },
        "pinion.teeth",
    );
    bad(
        "far_apart",
        |s| s.replace("centre_distance_mm = 190.0", "centre_distance_mm = 196.0"),
        "pair.centre_distance_mm",
    );
    bad(
        "too_close",
        |s| s.replace("centre_distance_mm = 190.0", "centre_distance_mm = 189.0"),
        "pair.centre_distance_mm",
    );
    bad(
        "poisson",
        |s| s.replace("poisson_ratio = 0.3", "poisson_ratio = 0.6"),
        "poisson_ratio",
    );
    bad(
        "pointed",
        |s| {
            s.replacen("profile_shift = 0.0", "profile_shift = 1.3", 1)
                .replace("centre_distance_mm = 190.0", "")
        },
        "pinion.profile_shift",
    );
    bad(
        "no_terms",
        |s| {
            s.replace(
                "terms = [\"hertz\", \"bending\", \"shear\", \"axial\", \"fillet\"]",
                "terms = []",
            )
        },
        "stiffness.terms",
    );
    bad(
        "bore",
        |s| s.replace("bore_radius_mm = 30.0", "bore_radius_mm = 200.0"),
        "gear.bore_radius_mm",
    );
    bad(
        "rect_missing",
        |s| s.replace("model = \"potential_energy\"", "model = \"rectangular\""),
        "stiffness.k_max_n_per_m",
    );
    bad(
        "wrong_type",
        |s| s.replace("teeth = 21", "teeth = \"21\""),
        "teeth",
    );
}

#[test]
fn missing_file_is_bad_input() {
    let out = geardyn(&["stiffness", "no/such/file.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml"));
}

/// The paper's simulation 1, coarse and short, for end-to-end runs.
fn fast_sim1(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let base = std::fs::read_to_string(repo_root().join("examples/paper/sim1.toml")).unwrap();
    let text = base
        .replace("dt_s = 1.0e-9", "dt_s = 1.0e-7")
        .replace("duration_s = 0.125", "duration_s = 0.002");
    let p = dir.join("sim.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn read_npy_f64(bytes: &[u8]) -> Vec<f64> {
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let hl = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + hl]).unwrap();
    assert!(header.contains("'descr': '<f8'"), "{header}");
    bytes[10 + hl..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Runs `geardyn simulate` on the fast simulation 1 (edited) into `dir/out`.
fn simulate_fast(dir: &Path, edit: impl Fn(String) -> String) -> (Output, PathBuf) {
    let cfg = fast_sim1(dir, edit);
    let out = dir.join("out");
    let o = geardyn(&[
        "simulate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    (o, out)
}

/// One channel of `response.npz`.
fn npz_channel(out: &Path, name: &str) -> Vec<f64> {
    let f = std::fs::File::open(out.join("response.npz")).unwrap();
    let mut zip = zip::ZipArchive::new(f).unwrap();
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut zip.by_name(name).unwrap(), &mut bytes).unwrap();
    read_npy_f64(&bytes)
}

#[test]
fn simulate_writes_csv_npz_and_json() {
    let dir = tmp("simulate");
    let (o, out) = simulate_fast(&dir, |s| s);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("response.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("t_s,x_p_m,y_p_m,phi_p_rad"));
    // 0.002 s every 1e-5 s plus the initial row.
    assert_eq!(lines.len(), 1 + 201);
    let y_csv: Vec<f64> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    // The NPZ holds the same channel, at full precision.
    let y = npz_channel(&out, "y_p_m.npy");
    assert_eq!(y.len(), 201);
    for (a, b) in y.iter().zip(&y_csv) {
        assert!((a - b).abs() <= 1e-11 * a.abs());
    }
    // Static start under the mean load: the pinion sags about 57 um.
    assert!((y[0] + 57.4e-6).abs() < 0.1e-6, "{}", y[0]);
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "ok");
    assert_eq!(run["stats"]["steps"], 20000);
    assert!(run["stats"]["newton_iterations"].as_u64().unwrap() >= 20000);
    assert_eq!(run["config"]["mesh"]["law"], "paper");
    let freqs = run["derived"]["linear_natural_frequencies_rad_s"]
        .as_array()
        .unwrap();
    assert_eq!(freqs.len(), 6);
    assert!(!out.join(".partial").exists());
}

#[test]
fn a_failed_run_keeps_its_rows_and_exits_1() {
    let dir = tmp("simulate_fail");
    let cfg = fast_sim1(&dir, |s| {
        s.replace(
            "model = \"none\"                    #",
            "model = \"harmonic\"\namplitudes_um = [5000.0]\n#",
        )
        .replace("duration_s = 0.002", "duration_s = 0.05")
    });
    let out = dir.join("out");
    let o = geardyn(&[
        "simulate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("runaway") && err.contains("step"), "{err}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "failed");
    let rows = run["rows"].as_u64().unwrap();
    let csv = std::fs::read_to_string(out.join("response.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, rows + 1);
}

#[test]
fn bad_dynamic_input_exits_2() {
    let dir = tmp("simulate_bad");
    for (name, edit, field) in [
        (
            "interval",
            Box::new(|s: String| {
                s.replace("output_interval_s = 1.0e-5", "output_interval_s = 1.5e-7")
            }) as Box<dyn Fn(String) -> String>,
            "integrator.output_interval_s",
        ),
        (
            "no_mesh",
            Box::new(|s: String| s.replace("[mesh]", "[meshx]")),
            "meshx",
        ),
        (
            "damping",
            Box::new(|s: String| s.replace("damping_ratio = 0.07", "damping_ratio = -0.07")),
            "mesh.damping_ratio",
        ),
        (
            "torques",
            Box::new(|s: String| {
                s.replace(
                    "drive_torque_n_m = 300.0",
                    "drive_torque_n_m = 300.0\nload_torque_n_m = 700.0",
                )
            }),
            "operating.load_torque_n_m",
        ),
        (
            "dt",
            Box::new(|s: String| s.replace("dt_s = 1.0e-7", "dt_s = 0.0")),
            "integrator.dt_s",
        ),
        (
            "rho",
            Box::new(|s: String| {
                s.replace("method = \"newmark\"", "method = \"generalized_alpha\"")
            }),
            "integrator.rho_inf",
        ),
    ] {
        let cfg = fast_sim1(&dir, edit);
        let o = geardyn(&[
            "simulate",
            cfg.to_str().unwrap(),
            "--out",
            dir.join(name).to_str().unwrap(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(field), "{name}: `{field}` not in {err}");
    }
}

#[test]
fn reproduce_paper_fast_writes_the_tables_and_figure() {
    let dir = tmp("reproduce");
    let o = geardyn(&[
        "reproduce",
        "paper",
        "--fast",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| 8 |") && stdout.contains("(0.525)"),
        "{stdout}"
    );
    let header = "sim,amp_yp_um,amp_xp_um,amp_yg_um,amp_xg_um,freq_yp_rad_s,freq_xp_rad_s,freq_yg_rad_s,freq_xg_rad_s";
    for f in ["table3.csv", "table3_paper_bins.csv"] {
        let t = std::fs::read_to_string(dir.join(f)).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], header);
        assert_eq!(lines.len(), 9);
        for (i, l) in lines[1..].iter().enumerate() {
            assert!(l.starts_with(&format!("{},", i + 1)));
            assert_eq!(l.split(',').count(), 9);
        }
    }
    for f in [
        "table3.md",
        "effects.csv",
        "figure2.png",
        "figure2.svg",
        "reproduce.json",
        "cases/sim4.json",
    ] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 100, "{f}");
    }
}

#[test]
fn doe_runs_a_factorial_design() {
    let dir = tmp("doe");
    std::fs::copy(
        repo_root().join("examples/paper/sim1.toml"),
        dir.join("sim1.toml"),
    )
    .unwrap();
    let design = r#"
base = "sim1.toml"
[overrides]
"integrator.dt_s" = 1.0e-7
[[factors]]
name = "me_p"
keys = ["unbalance.pinion.moment_kg_m"]
levels = [0.0, 1.0e-4]
[[factors]]
name = "k"
keys = ["supports.pinion.kx_n_per_m", "supports.pinion.ky_n_per_m"]
levels = [1.0e8, 5.0e7, 2.5e7]
[analysis]
window_s = 0.02
"#;
    std::fs::write(dir.join("doe.toml"), design).unwrap();
    let out = dir.join("out");
    let o = geardyn(&[
        "doe",
        dir.join("doe.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cases = std::fs::read_to_string(out.join("cases.csv")).unwrap();
    assert_eq!(cases.lines().count(), 7);
    assert_eq!(cases.lines().nth(2).unwrap(), "1,0.0001,100000000");
    let resp = std::fs::read_to_string(out.join("responses.csv")).unwrap();
    assert_eq!(resp.lines().count(), 7);
    assert!(resp.starts_with("case,me_p,k,amp_y_p_um"));
    assert_eq!(std::fs::read_dir(out.join("cases")).unwrap().count(), 6);
    // Same results on one thread.
    let out1 = dir.join("out1");
    let o = geardyn(&[
        "doe",
        dir.join("doe.toml").to_str().unwrap(),
        "--out",
        out1.to_str().unwrap(),
        "--quiet",
        "--threads",
        "1",
    ]);
    assert!(o.status.success());
    assert_eq!(
        resp,
        std::fs::read_to_string(out1.join("responses.csv")).unwrap()
    );
    // A key that the base config does not have is bad input.
    std::fs::write(
        dir.join("bad.toml"),
        design.replace(
            "unbalance.pinion.moment_kg_m",
            "unbalance.pinion.momnt_kg_m",
        ),
    )
    .unwrap();
    let o = geardyn(&[
        "doe",
        dir.join("bad.toml").to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("momnt_kg_m"));
}

#[test]
fn more_bad_dynamic_inputs_name_their_field() {
    let dir = tmp("simulate_bad_more");
    type Edit = Box<dyn Fn(String) -> String>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "nan_module",
            Box::new(|s| s.replace("module_mm = 5.0", "module_mm = nan")),
            "pair.module_mm",
        ),
        (
            "inf_width",
            Box::new(|s| s.replace("face_width_mm = 40.0", "face_width_mm = inf")),
            "pair.face_width_mm",
        ),
        (
            "neg_support",
            Box::new(|s| s.replacen("kx_n_per_m = 1.0e8", "kx_n_per_m = -1.0e8", 1)),
            "supports.pinion.kx_n_per_m",
        ),
        (
            "neg_unbalance",
            Box::new(|s| s.replacen("moment_kg_m = 0.0", "moment_kg_m = -1e-4", 1)),
            "unbalance.pinion.moment_kg_m",
        ),
        (
            "random_ste",
            Box::new(|s| {
                s.replace(
                    "model = \"none\"                    #",
                    "model = \"random\"\nrms_um = 1.0\n#",
                )
            }),
            "ste",
        ),
        (
            "short_run",
            Box::new(|s| s.replace("duration_s = 0.002", "duration_s = 1.0e-8")),
            "integrator.duration_s",
        ),
        (
            "rho_range",
            Box::new(|s| {
                s.replace(
                    "method = \"newmark\"",
                    "method = \"generalized_alpha\"\nrho_inf = 1.5",
                )
            }),
            "integrator.rho_inf",
        ),
        (
            "typo_suggestion",
            Box::new(|s| s.replace("drive_torque_n_m", "drive_torqe_n_m")),
            "did you mean `operating.drive_torque_n_m`",
        ),
        (
            "given_without_u",
            Box::new(|s| s.replace("initial = \"static\"", "initial = \"given\"")),
            "integrator.initial_u",
        ),
        (
            "gravity_nan",
            Box::new(|s| s.replace("gravity_m_s2 = [0.0, -9.81]", "gravity_m_s2 = [0.0, nan]")),
            "operating.gravity_m_s2",
        ),
        (
            "newton_tol",
            Box::new(|s| {
                s.replace(
                    "initial = \"static\"",
                    "initial = \"static\"\nnewton_tolerance_m = -1.0",
                )
            }),
            "integrator.newton_tolerance_m",
        ),
        (
            "scale_order",
            Box::new(|s| s.replace("k_min_n_per_m = 3.024e8", "k_min_n_per_m = 6.0e8")),
            "stiffness.scale.k_max_n_per_m",
        ),
        (
            "ste_table_missing",
            Box::new(|s| {
                s.replace(
                    "model = \"none\"                    #",
                    "model = \"table\"\nfile = \"nothere.csv\"\n#",
                )
            }),
            "nothere.csv",
        ),
        (
            "bad_law",
            Box::new(|s| s.replace("law = \"paper\"", "law = \"papr\"")),
            "did you mean `paper`",
        ),
    ];
    for (name, edit, field) in cases {
        let cfg = fast_sim1(&dir, edit);
        let o = geardyn(&[
            "simulate",
            cfg.to_str().unwrap(),
            "--out",
            dir.join(name).to_str().unwrap(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(field), "{name}: `{field}` not in {err}");
        assert!(
            !err.contains("panicked") && !err.contains("internal error"),
            "{name}: {err}"
        );
        assert!(
            !dir.join(name).join("response.csv").exists(),
            "{name}: a run started on bad input"
        );
    }
}

#[test]
fn the_reference_kernel_can_be_chosen_and_agrees() {
    let dir = tmp("kernel_choice");
    let run = |name: &str, edit: &dyn Fn(String) -> String| {
        let sub = dir.join(name);
        std::fs::create_dir_all(&sub).unwrap();
        simulate_fast(&sub, edit)
    };
    let (o, fast) = run("specialised", &|s| s);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (o, reference) = run("reference", &|s| {
        s.replace(
            "initial = \"static\"",
            "initial = \"static\"\nkernel = \"reference\"",
        )
    });
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stats = |out: &PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap()
    };
    assert_eq!(stats(&fast)["stats"]["kernel_steps"], 20000);
    assert_eq!(stats(&reference)["stats"]["kernel_steps"], 0);
    let (a, b) = (
        npz_channel(&fast, "y_p_m.npy"),
        npz_channel(&reference, "y_p_m.npy"),
    );
    assert_eq!(a.len(), b.len());
    for (x, z) in a.iter().zip(&b) {
        assert!((x - z).abs() <= 1e-12 * z.abs().max(1e-6), "{x} vs {z}");
    }
    // A kernel that does not exist is bad input naming the field.
    let (o, _) = run("bad", &|s| {
        s.replace(
            "initial = \"static\"",
            "initial = \"static\"\nkernel = \"fastest\"",
        )
    });
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("kernel"), "{err}");
}

#[test]
fn bench_json_has_the_step_costs() {
    // A short measurement: the keys the speed issue names, and every per-step
    // cost a finite positive number of nanoseconds.
    let v = json(&geardyn(&[
        "bench",
        "--json",
        "--steps",
        "2000",
        "--repeats",
        "1",
    ]));
    for key in [
        "ns_per_step_paper_form",
        "ns_per_step_exact_form",
        "ns_per_step_paper_form_unbalance",
        "ns_per_step_exact_form_unbalance",
        "ns_per_step_paper_form_reference_stepper",
        "ns_per_step_exact_form_batch_of_4_sims_2_3_4_6",
        "ns_per_step_paper_form_batch_of_4_sims_1_2_3_4",
        "ns_per_step_exact_form_batch_of_4_sims_5_6_7_8",
    ] {
        let ns = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {v}"));
        assert!(ns.is_finite() && ns > 0.0, "{key} = {ns}");
    }
    // The reproduction's time at dt = 1e-9 implied by its slower batch: its
    // steps (0.125 s less one sample interval of 1e-5 s: 1.2499e8) of four
    // simulations.
    let slower = v["ns_per_step_paper_form_batch_of_4_sims_1_2_3_4"]
        .as_f64()
        .unwrap()
        .max(
            v["ns_per_step_paper_form_batch_of_4_sims_5_6_7_8"]
                .as_f64()
                .unwrap(),
        );
    let implied = v["reproduce_paper_dt_1e-9_2_threads_implied_wall_s_paper_form"]
        .as_f64()
        .unwrap();
    assert!(
        (implied - 1.2499e8 * 4.0 * slower * 1e-9).abs() <= 1e-9 * implied,
        "{v}"
    );
    let runs = v["reproduce_paper_adaptive"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for r in runs {
        assert!(r["steps"].as_u64().unwrap() > 100_000, "{r}");
    }
    // Without --paper-dt the fixed-step reproduction is not run.
    assert!(v.get("reproduce_paper_dt_1e-9").is_none());
}

/// `simulate --format hdf5` adds `response.h5` beside the CSV and NPZ files: an
/// HDF5 file (its signature) holding every channel's name, with its units.
#[test]
fn simulate_writes_hdf5_on_request() {
    let dir = tmp("simulate_hdf5");
    let text = std::fs::read_to_string(repo_root().join("examples/paper/sim1.toml"))
        .unwrap()
        .replace("dt_s = 1.0e-9", "dt_s = 1.0e-7")
        .replace("duration_s = 0.125", "duration_s = 0.001");
    let cfg = dir.join("short.toml");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let (c, o_) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let o = geardyn(&["simulate", c, "--out", o_, "--quiet", "--format", "hdf5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h5 = std::fs::read(out.join("response.h5")).unwrap();
    assert_eq!(&h5[..8], b"\x89HDF\r\n\x1a\n");
    for name in geardyn::integrate::Record::CHANNELS {
        let found = h5.windows(name.len()).any(|w| w == name.as_bytes());
        assert!(found, "{name} is not in response.h5");
    }
    assert!(out.join("response.npz").exists() && out.join("response.csv").exists());
    // Without the flag there is none, and an earlier one is removed.
    let o = geardyn(&["simulate", c, "--out", o_, "--quiet"]);
    assert!(o.status.success());
    assert!(!out.join("response.h5").exists());
}
