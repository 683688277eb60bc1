//! `geardyn stiffness`: the mesh stiffness report, its CSV and its plots.

use crate::output::{write_atomic, Sample};
use crate::plot;
use anyhow::{Context, Result};
use geardyn::config::Config;
use geardyn::geometry::GearPair;
use geardyn::stiffness::pem::SAINSOT_RANGE;
use geardyn::stiffness::{
    MeshStiffness, PairStiffness, PemTables, StiffnessShape, StiffnessTerms, ToothCompliance,
    EXTREME_SAMPLES,
};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// Samples per mesh period of the CSV and the plots.
const CSV_SAMPLES_PER_PERIOD: usize = 500;

fn tooth_json(c: &ToothCompliance) -> Value {
    json!({
        "bending_m_per_n": c.bending,
        "shear_m_per_n": c.shear,
        "axial_m_per_n": c.axial,
        "fillet_m_per_n": c.fillet,
    })
}

/// The report as JSON (the text output prints the same values).
fn report(
    path: &Path,
    config: &Config,
    pair: &GearPair,
    model: &MeshStiffness,
    direct: Option<&PairStiffness>,
    warnings: &[String],
) -> Value {
    let d = pair.centre_distance;
    let (lo, hi, mean) = model.extremes(d, EXTREME_SAMPLES);
    let w = pair.window(d);
    let mut v = json!({
        "config": path.display().to_string(),
        "contact_ratio": pair.contact_ratio(),
        "k_max": hi,
        "k_min": lo,
        "k_mean": mean,
        "units": "stiffness in N/m, compliance in m/N, lengths in m",
        "model": format!("{:?}", config.stiffness.model),
        "centre_distance_m": d,
        "operating_pressure_angle_deg": w.pressure_angle.to_degrees(),
        "base_pitch_m": pair.base_pitch,
        "contact_start_m": w.start,
        "contact_end_m": w.end,
        "scaled": config.stiffness.scale.is_some(),
        "scale_offset_n_per_m": model.offset,
        "scale_factor": model.factor,
        "gears": {
            "pinion": gear_json(&pair.pinion),
            "gear": gear_json(&pair.gear),
        },
        "warnings": warnings,
    });
    if let Some(direct) = direct {
        // Pitch point: where the line of centres crosses the line of action.
        let s_pitch = w.line_length * pair.pinion.base_radius / pair.base_radius_sum();
        let c = direct.pair_compliance(s_pitch, w.line_length);
        let unscaled = MeshStiffness::new(model.mesh, model.shape.clone());
        let (ulo, uhi, umean) = unscaled.extremes(d, EXTREME_SAMPLES);
        v["pitch_point"] = json!({
            "position_m": s_pitch,
            "hertz_m_per_n": c.hertz,
            "pinion": tooth_json(&c.pinion),
            "gear": tooth_json(&c.gear),
            "pair_stiffness_n_per_m": 1.0 / c.total(&direct.terms),
        });
        v["unscaled"] = json!({ "k_max": uhi, "k_min": ulo, "k_mean": umean });
        v["hertz_stiffness_n_per_m"] = json!(direct.hertz);
    }
    v
}

fn gear_json(g: &geardyn::geometry::Gear) -> Value {
    json!({
        "teeth": g.teeth,
        "pitch_radius_m": g.pitch_radius,
        "base_radius_m": g.base_radius,
        "tip_radius_m": g.tip_radius,
        "root_radius_m": g.root_radius,
        "form_radius_m": g.form_radius,
        "tip_thickness_m": g.tip_thickness,
        "root_half_angle_rad": g.root_half_angle,
        "mass_kg": g.mass,
        "inertia_kg_m2": g.inertia,
    })
}

fn warnings_of(direct: Option<&PairStiffness>) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(d) = direct {
        if !d.terms.fillet {
            return out;
        }
        for (name, t) in [("pinion", &d.pinion), ("gear", &d.gear)] {
            if let Some((hf, thf, inside)) = t.beam().foundation_parameters() {
                if !inside {
                    let ((h0, h1), (t0, t1)) = SAINSOT_RANGE;
                    out.push(format!(
                        "{name}: fillet-foundation term outside the range Sainsot et al. (2004) fitted: h_f = r_f/r_bore = {hf:.3} (fitted {h0}..{h1}), theta_f = {thf:.4} rad (fitted {t0}..{t1})"
                    ));
                }
            }
        }
    }
    out
}

fn text(v: &Value) -> String {
    let mut s = String::new();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let _ = writeln!(
        s,
        "geardyn stiffness: {}",
        v["config"].as_str().unwrap_or("")
    );
    let _ = writeln!(
        s,
        "  model                 {}{}",
        v["model"].as_str().unwrap_or(""),
        if v["scaled"].as_bool() == Some(true) {
            " (scaled)"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "  centre distance       {:.6} mm, operating pressure angle {:.4} deg",
        f("centre_distance_m") * 1e3,
        f("operating_pressure_angle_deg")
    );
    let _ = writeln!(s, "  contact ratio         {:.5}", f("contact_ratio"));
    let _ = writeln!(s, "  k_max                 {:.4e} N/m", f("k_max"));
    let _ = writeln!(s, "  k_min                 {:.4e} N/m", f("k_min"));
    let _ = writeln!(s, "  k_mean                {:.4e} N/m", f("k_mean"));
    if let Some(u) = v.get("unscaled") {
        if v["scaled"].as_bool() == Some(true) {
            let _ = writeln!(
                s,
                "  unscaled shape        k_max {:.4e}, k_min {:.4e}, k_mean {:.4e} N/m",
                u["k_max"].as_f64().unwrap_or(f64::NAN),
                u["k_min"].as_f64().unwrap_or(f64::NAN),
                u["k_mean"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    if let Some(p) = v.get("pitch_point") {
        let g = |a: &Value, k: &str| a[k].as_f64().unwrap_or(f64::NAN);
        let _ = writeln!(s, "  compliance at the pitch point (m/N), unscaled:");
        let _ = writeln!(
            s,
            "    {:<8} {:>11} {:>11} {:>11} {:>11}",
            "", "bending", "shear", "axial", "fillet"
        );
        for name in ["pinion", "gear"] {
            let t = &p[name];
            let _ = writeln!(
                s,
                "    {:<8} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e}",
                name,
                g(t, "bending_m_per_n"),
                g(t, "shear_m_per_n"),
                g(t, "axial_m_per_n"),
                g(t, "fillet_m_per_n")
            );
        }
        let _ = writeln!(s, "    hertz    {:>11.4e}", g(p, "hertz_m_per_n"));
        let _ = writeln!(
            s,
            "    pair stiffness at the pitch point {:.4e} N/m (selected terms)",
            g(p, "pair_stiffness_n_per_m")
        );
    }
    s
}

/// Extremes of the unscaled potential-energy mesh stiffness for every combination of terms
/// (bending always on), as a Markdown table.
fn term_study(pair: &GearPair) -> String {
    let mut s = String::from("| hertz | bending | shear | axial | fillet | k_max [N/m] | k_min [N/m] | k_max/k_min |\n|---|---|---|---|---|---|---|---|\n");
    let yn = |b: bool| if b { "x" } else { "" };
    for mask in 0..16u32 {
        let terms = StiffnessTerms {
            bending: true,
            hertz: mask & 1 != 0,
            shear: mask & 2 != 0,
            axial: mask & 4 != 0,
            fillet: mask & 8 != 0,
        };
        let direct = PairStiffness::new(pair, terms);
        let m = MeshStiffness::new(
            direct.mesh,
            StiffnessShape::PotentialEnergy(Box::new(PemTables::build(&direct, 513))),
        );
        let (lo, hi, _) = m.extremes(pair.centre_distance, 4000);
        let _ = writeln!(
            s,
            "| {} | x | {} | {} | {} | {:.4e} | {:.4e} | {:.4} |",
            yn(terms.hertz),
            yn(terms.shear),
            yn(terms.axial),
            yn(terms.fillet),
            hi,
            lo,
            hi / lo
        );
    }
    s
}

/// Runs `geardyn stiffness`.
pub fn run(path: &Path, json_out: bool, out: Option<&Path>, study: bool) -> Result<()> {
    let config = Config::load(path)?;
    let pair = config.pair()?;
    let (model, direct) = config.mesh_stiffness(&pair)?;
    let warnings = warnings_of(direct.as_ref());
    let v = report(path, &config, &pair, &model, direct.as_ref(), &warnings);
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", text(&v));
    }
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if study {
        let t = term_study(&pair);
        if json_out {
            eprintln!("{t}");
        } else {
            print!("\nk_max and k_min by terms (unscaled, potential energy method):\n{t}");
        }
    }
    if let Some(dir) = out {
        write_outputs(dir, &pair, &model, direct.as_ref())?;
        if !json_out {
            println!("  wrote {}/mesh_stiffness.csv, mesh_stiffness.png, mesh_stiffness.svg, stiffness.json", dir.display());
        }
        write_atomic(
            &dir.join("stiffness.json"),
            serde_json::to_string_pretty(&v)?.as_bytes(),
        )?;
    }
    Ok(())
}

/// The curve over two mesh periods.
pub fn samples(
    pair: &GearPair,
    model: &MeshStiffness,
    direct: Option<&PairStiffness>,
) -> Vec<Sample> {
    let d = pair.centre_distance;
    let period = pair.mesh_angle();
    let n = 2 * CSV_SAMPLES_PER_PERIOD;
    let (line, start, end) = model.mesh.window(d);
    (0..=n)
        .map(|i| {
            let angle = 2.0 * period * i as f64 / n as f64;
            let s = model.mesh.nominal_start + model.mesh.pinion_base_radius * angle;
            let k_pair = direct
                .filter(|_| s >= start && s <= end)
                .map(|dk| 1.0 / dk.pair_compliance(s, line).total(&dk.terms));
            Sample {
                angle,
                phase: model.mesh.phase(angle),
                k_mesh: model.value(angle, d),
                pairs: model.mesh.pairs(angle, d).count,
                k_pair,
            }
        })
        .collect()
}

fn write_outputs(
    dir: &Path,
    pair: &GearPair,
    model: &MeshStiffness,
    direct: Option<&PairStiffness>,
) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let data = samples(pair, model, direct);
    let mut csv = String::from(
        "pinion_angle_rad,mesh_phase,k_mesh_n_per_m,pairs_in_contact,k_pair_unscaled_n_per_m\n",
    );
    for s in &data {
        let _ = writeln!(
            csv,
            "{:.9e},{:.9},{:.9e},{},{}",
            s.angle,
            s.phase,
            s.k_mesh,
            s.pairs,
            s.k_pair.map(|k| format!("{k:.9e}")).unwrap_or_default()
        );
    }
    write_atomic(&dir.join("mesh_stiffness.csv"), csv.as_bytes())?;
    plot::stiffness_plots(dir, &data, model.factor)?;
    Ok(())
}
