//! End-to-end tests of the `geardyn` command.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn geardyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_geardyn"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("the geardyn binary runs")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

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
