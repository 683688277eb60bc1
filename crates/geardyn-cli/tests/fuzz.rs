//! Property-based fuzzing of the config loader, the geometry and stiffness
//! builders and the command's flags: no input may panic, hang, or give a
//! non-finite result that is reported as a success; NaN in every numeric
//! field and arrays of the wrong length are refused naming the key; a flag
//! out of its range exits 2 naming the flag.
//!
//! CI runs the default 256 cases per property; the long run is
//! `PROPTEST_CASES=50000 cargo test --release -p geardyn-cli --test fuzz`
//! (three properties: 150,000 inputs).

use geardyn::config::Config;
use geardyn::geometry::{BasicRack, GearPair, GearSpec, Material, PairSpec};
use geardyn::stiffness::{MeshStiffness, PairStiffness, PemTables, StiffnessShape, StiffnessTerms};
use proptest::prelude::*;
use std::path::PathBuf;

fn base_config() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/paper/sim1.toml");
    std::fs::read_to_string(p)
        .unwrap()
        .replace("table_nodes = 1025", "table_nodes = 33")
}

/// The base config with every array key of the schema set: a harmonic STE
/// with phases and a given initial state.
fn config_with_arrays() -> String {
    base_config()
        .replace(
            "model = \"none\"                    #",
            "model = \"harmonic\"\namplitudes_um = [1.0, 0.5]\nphases_deg = [0.0, 30.0]\n#",
        )
        .replace(
            "initial = \"static\"",
            "initial = \"given\"\ninitial_u = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\
             initial_v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        )
}

/// The key of a `key = value` line.
fn key_of(line: &str) -> String {
    line.split('=').next().unwrap().trim().to_string()
}

/// Whether a simulation can be built from `text`, or the error's message.
fn simulation_of(text: &str) -> Result<(), String> {
    Config::from_toml_str_at(text, "fuzz.toml")
        .and_then(|c| c.simulation().map(|_| ()))
        .map_err(|e| e.to_string())
}

#[test]
fn nan_in_every_numeric_field_is_refused_naming_it() {
    let text = config_with_arrays();
    assert_eq!(simulation_of(&text), Ok(()));
    let lines: Vec<&str> = text.lines().collect();
    let mut checked = 0;
    for (i, line) in lines.iter().enumerate() {
        let Some((_, value)) = line.split_once('=') else {
            continue;
        };
        let value = value.split('#').next().unwrap().trim();
        if line.trim_start().starts_with('#') || value.starts_with('"') {
            continue;
        }
        let numbers = value
            .trim_matches(|c| c == '[' || c == ']')
            .split(',')
            .count();
        // NaN in each place of the value.
        for j in 0..numbers {
            let new = if value.starts_with('[') {
                let mut v: Vec<String> = value
                    .trim_matches(|c| c == '[' || c == ']')
                    .split(',')
                    .map(|x| x.trim().to_string())
                    .collect();
                v[j] = "nan".into();
                format!("[{}]", v.join(", "))
            } else if value.parse::<i64>().is_ok() && !value.contains('.') {
                continue; // an integer key: NaN is not of its type (a schema error)
            } else {
                "nan".to_string()
            };
            let mut edited = lines.clone();
            let replaced = format!("{} = {new}", key_of(line));
            edited[i] = &replaced;
            let err =
                simulation_of(&edited.join("\n")).expect_err(&format!("NaN accepted: {replaced}"));
            let key = key_of(line);
            assert!(err.contains(&key), "`{key}` not named: {err}");
            checked += 1;
        }
    }
    assert!(checked > 40, "{checked}");
}

#[test]
fn arrays_of_the_wrong_length_are_refused_naming_them() {
    let text = config_with_arrays();
    let lines: Vec<&str> = text.lines().collect();
    let mut checked = 0;
    for (i, line) in lines.iter().enumerate() {
        let Some((key, value)) = line.split_once('=') else {
            continue;
        };
        let value = value.split('#').next().unwrap().trim();
        if line.trim_start().starts_with('#') || !value.starts_with('[') || value.contains('"') {
            continue;
        }
        let inner = value.trim_matches(|c| c == '[' || c == ']');
        let (longer, shorter) = (
            format!("[{inner}, 1.0]"),
            format!("[{}]", inner.rsplit_once(',').map_or("", |(a, _)| a)),
        );
        for new in [longer, shorter] {
            let mut edited = lines.clone();
            let replaced = format!("{key}= {new}");
            edited[i] = &replaced;
            let err = simulation_of(&edited.join("\n"))
                .expect_err(&format!("length accepted: {replaced}"));
            let key = key.trim();
            assert!(err.contains(key), "`{key}` not named: {err}");
            checked += 1;
        }
    }
    assert_eq!(
        checked,
        2 * 5,
        "gravity, amplitudes, phases, initial_u, initial_v"
    );
}

/// Flags with values outside their ranges, for commands whose other
/// arguments do not matter (the flags are checked first).
fn bad_flag() -> impl Strategy<Value = (Vec<&'static str>, &'static str, &'static str)> {
    let reals = ["nan", "inf", "-inf", "1e300", "-1e300", "x", "", "-1"];
    let counts = ["-1", "x", "1.5", "nan", "99999999999999999999999"];
    let reproduce = vec!["reproduce", "paper", "--quiet"];
    let simulate = vec!["simulate", "c.toml", "--out", "o", "--quiet"];
    let doe = vec!["doe", "d.toml", "--out", "o", "--quiet"];
    prop_oneof![
        (
            prop::sample::select(vec!["--dt", "--tolerance-m", "--window-s", "--skip-s"]),
            prop::sample::select(reals.to_vec())
        )
            .prop_map(move |(f, v)| (reproduce.clone(), f, v)),
        (
            Just("--threads"),
            prop::sample::select([counts.to_vec(), vec!["5000", "1025"]].concat())
        )
            .prop_map(|(f, v)| (vec!["reproduce", "paper", "--quiet"], f, v)),
        prop::sample::select([reals.to_vec(), vec!["0"]].concat()).prop_map(move |v| (
            simulate.clone(),
            "--max-output-gb",
            v
        )),
        (
            prop::sample::select(vec!["--max-cases", "--threads"]),
            prop::sample::select(counts.to_vec())
        )
            .prop_map(move |(f, v)| (doe.clone(), f, v)),
    ]
}

/// Values a careless or hostile user might type.
fn wild_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("0.0".to_string()),
        Just("-1.0".to_string()),
        Just("1e300".to_string()),
        Just("-1e-300".to_string()),
        Just("\"x\"".to_string()),
        Just("[]".to_string()),
        Just("[1.0, 2.0]".to_string()),
        // Arrays of the wrong length, and with NaN in them.
        Just("[0.0, 0.0, -9.81]".to_string()),
        Just("[-9.81]".to_string()),
        Just("[nan, 0.0]".to_string()),
        Just("[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]".to_string()),
        Just("[0.0, nan, 0.0, 0.0, 0.0]".to_string()),
        Just("true".to_string()),
        Just("{}".to_string()),
        (-1e3f64..1e3).prop_map(|x| format!("{x:?}")),
        (-3f64..3.0).prop_map(|x| format!("{x:?}")),
        (0u32..400).prop_map(|x| x.to_string()),
        (1e-9f64..1e12).prop_map(|x| format!("{x:e}")),
    ]
}

#[derive(Debug, Clone)]
enum Edit {
    Value(usize, String),
    Delete(usize),
    Rename(usize, usize, char),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            6 => (0usize..200, wild_value()).prop_map(|(l, v)| Edit::Value(l, v)),
            1 => (0usize..200).prop_map(Edit::Delete),
            1 => (0usize..200, 0usize..30, proptest::char::range('a', 'z')).prop_map(|(l, i, c)| Edit::Rename(l, i, c)),
        ],
        1..4,
    )
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let value_lines: Vec<usize> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.contains('=') && !l.trim_start().starts_with('#'))
        .map(|(i, _)| i)
        .collect();
    for e in edits {
        match e {
            Edit::Value(k, v) => {
                let i = value_lines[k % value_lines.len()];
                let key = lines[i].split('=').next().unwrap().to_string();
                lines[i] = format!("{key}= {v}");
            }
            Edit::Delete(k) => {
                let i = value_lines[k % value_lines.len()];
                lines[i] = String::new();
            }
            Edit::Rename(k, pos, c) => {
                let i = value_lines[k % value_lines.len()];
                let mut chars: Vec<char> = lines[i].chars().collect();
                let p = pos % chars.len().max(1);
                if p < chars.len() && chars[p] != '=' {
                    chars[p] = *c;
                }
                lines[i] = chars.into_iter().collect();
            }
        }
    }
    lines.join("\n")
}

fn check_config(text: &str) -> Result<(), TestCaseError> {
    let loaded = match Config::from_toml_str_at(text, "fuzz.toml") {
        Ok(c) => c,
        Err(geardyn::Error::Config { error, .. }) => {
            let msg = error.to_string();
            prop_assert!(!msg.is_empty());
            return Ok(());
        }
        Err(e) => {
            return Err(TestCaseError::fail(format!(
                "not an error of the file: {e}"
            )))
        }
    };
    let Ok(pair) = loaded.pair() else {
        return Ok(());
    };
    prop_assert!(pair.contact_ratio().is_finite() && pair.contact_ratio() >= 1.0);
    if let Ok((model, _)) = loaded.mesh_stiffness(&pair) {
        let (lo, hi, mean) = model.extremes(pair.centre_distance, 64);
        prop_assert!(
            lo.is_finite() && hi.is_finite() && mean.is_finite() && lo > 0.0,
            "{lo} {hi} {mean}"
        );
    }
    if let Ok(sim) = loaded.simulation() {
        // Building a simulation checks everything; run a few steps.
        let mut s = sim.settings;
        s.duration = 20.0 * s.dt;
        s.record_every = 5;
        let mut sink: Vec<geardyn::integrate::Record> = Vec::new();
        if geardyn::integrate::simulate(&sim.model, &s, &sim.initial, &mut sink).is_ok() {
            for r in &sink {
                prop_assert!(r.u.iter().chain(r.v.iter()).all(|x| x.is_finite()));
                prop_assert!(r.mesh.force.is_finite());
            }
        }
    }
    Ok(())
}

fn spec_strategy() -> impl Strategy<Value = PairSpec> {
    let num = prop_oneof![
        8 => -0.5f64..2.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(0.0),
        1 => Just(-1.0),
    ];
    (
        (5u32..150, 5u32..300, -1.0f64..1.5, -1.0f64..1.5),
        (1e-4f64..0.05, 0.05f64..0.8, 0.5f64..1.6, 0.1f64..0.8),
        (
            num.clone(),
            0.001f64..0.5,
            0.001f64..0.2,
            prop::option::of(0.0f64..2e-4),
        ),
        (
            100e9f64..300e9,
            0.0f64..0.49,
            prop::option::of(0.0f64..0.6),
            num,
        ),
    )
        .prop_map(
            |((zp, zg, xp, xg), (m, a0, ha, c), (hscale, b, bore, dd), (e, nu, rho, junk))| {
                let gear = |teeth, x| GearSpec {
                    teeth,
                    profile_shift: x,
                    addendum_coeff: None,
                    bore_radius: bore * m * teeth as f64,
                    material: Material {
                        youngs_modulus: e,
                        poisson_ratio: nu,
                        density: 7850.0,
                    },
                    mass: None,
                    inertia: None,
                };
                let rack = BasicRack {
                    pressure_angle: a0,
                    addendum_coeff: ha,
                    dedendum_coeff: ha + c * hscale.abs().min(1.0),
                    tip_radius_coeff: rho,
                };
                let mut spec = PairSpec {
                    module: m,
                    rack,
                    face_width: b,
                    pinion: gear(zp, xp),
                    gear: gear(zg, xg),
                    centre_distance: None,
                };
                if let Some(dd) = dd {
                    spec.centre_distance =
                        Some(m * (zp + zg) as f64 / 2.0 + dd * junk.abs().min(1.0));
                }
                if junk.is_nan() {
                    spec.face_width = junk;
                }
                spec
            },
        )
}

proptest! {
    #[test]
    fn config_loader_never_panics(edits in edits()) {
        let text = apply(&base_config(), &edits);
        check_config(&text)?;
    }

    #[test]
    fn bad_flags_exit_2_naming_the_flag((mut args, flag, value) in bad_flag()) {
        let arg = format!("{flag}={value}");
        args.push(&arg);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_geardyn"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        prop_assert_eq!(out.status.code(), Some(2), "{:?}: {}", args, err);
        prop_assert!(err.contains(flag), "{:?}: {}", args, err);
    }

    #[test]
    fn geometry_and_stiffness_builders_never_panic(spec in spec_strategy()) {
        if let Ok(pair) = GearPair::new(&spec) {
            let eps = pair.contact_ratio();
            prop_assert!(eps.is_finite() && eps >= 1.0);
            let direct = PairStiffness::new(&pair, StiffnessTerms::ALL);
            let w = pair.window(pair.centre_distance);
            for f in [0.0, 0.37, 0.99] {
                let k = direct.pair_stiffness(w.start + f * (w.end - w.start), pair.centre_distance);
                prop_assert!(k.is_finite() && k > 0.0, "pair stiffness {k}");
            }
            let tables = PemTables::build(&direct, 33);
            let m = MeshStiffness::new(direct.mesh, StiffnessShape::PotentialEnergy(Box::new(tables)));
            let (lo, hi, _) = m.extremes(pair.centre_distance, 64);
            prop_assert!(lo.is_finite() && hi.is_finite() && lo > 0.0, "{lo} {hi}");
        }
    }
}
