//! PNG and SVG plots.

use crate::output::{write_atomic, Sample};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn draw_stiffness<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &[Sample],
    factor: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting failed: {x}");
    root.fill(&WHITE).map_err(e)?;
    let deg = |a: f64| a.to_degrees();
    let x_max = deg(data.last().map(|s| s.angle).unwrap_or(1.0));
    let y_max = data
        .iter()
        .map(|s| s.k_mesh.max(s.k_pair.map(|k| k * factor).unwrap_or(0.0)))
        .fold(0.0, f64::max)
        * 1.15
        / 1e8;
    let mut chart = ChartBuilder::on(root)
        .caption("Mesh stiffness over two mesh periods", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("pinion angle [deg]")
        .y_desc("stiffness [1e8 N/m]")
        .draw()
        .map_err(e)?;
    // Shade double-contact zones.
    let shade = RGBColor(255, 225, 180).mix(0.6);
    let mut i = 0;
    while i < data.len() {
        if data[i].pairs >= 2 {
            let j0 = i;
            while i < data.len() && data[i].pairs >= 2 {
                i += 1;
            }
            let x0 = deg(data[j0].angle);
            let x1 = deg(data[(i).min(data.len() - 1)].angle);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, 0.0), (x1, y_max)],
                    shade.filled(),
                )))
                .map_err(e)?;
        } else {
            i += 1;
        }
    }
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(0.0, 0.0), (0.0, 0.0)],
            shade.filled(),
        )))
        .map_err(e)?
        .label("double contact (unshaded: single)")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], shade.filled()));
    chart
        .draw_series(LineSeries::new(
            data.iter().map(|s| (deg(s.angle), s.k_mesh / 1e8)),
            BLUE.stroke_width(2),
        ))
        .map_err(e)?
        .label("mesh stiffness k_m")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    // Single pair: one segment per contiguous run of samples in contact.
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for s in data {
        match s.k_pair {
            Some(k) => cur.push((deg(s.angle), k * factor / 1e8)),
            None => {
                if !cur.is_empty() {
                    runs.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    for (n, r) in runs.into_iter().enumerate() {
        let series = chart
            .draw_series(LineSeries::new(r, RED.stroke_width(2)))
            .map_err(e)?;
        if n == 0 {
            series
                .label(if factor == 1.0 {
                    "single tooth pair"
                } else {
                    "single tooth pair (times scale factor)"
                })
                .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED.stroke_width(2)));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `mesh_stiffness.png` and `mesh_stiffness.svg` into `dir`.
pub fn stiffness_plots(dir: &Path, data: &[Sample], factor: f64) -> Result<()> {
    let (w, h) = (960u32, 540u32);
    let png = dir.join("mesh_stiffness.partial.png");
    {
        let root = BitMapBackend::new(&png, (w, h)).into_drawing_area();
        draw_stiffness(&root, data, factor)?;
    }
    std::fs::rename(&png, dir.join("mesh_stiffness.png"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_stiffness(&root, data, factor)?;
    }
    write_atomic(&dir.join("mesh_stiffness.svg"), svg.as_bytes())?;
    Ok(())
}

fn draw_figure2<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    r: &geardyn::analysis::paper::CaseResult,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting failed: {x}");
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(&format!("Simulation {}: displacement DFTs (markers: o rotation speed, triangle mesh frequency, x natural frequencies)", r.sim), ("sans-serif", 18)).map_err(e)?;
    let spectra = r
        .spectra
        .as_ref()
        .ok_or_else(|| anyhow!("no spectra kept for simulation {}", r.sim))?;
    let panels = root.split_evenly((2, 2));
    // (a) pinion x, (b) pinion y, (c) gear x, (d) gear y; spectra are stored y_p, x_p, y_g, x_g.
    let order = [
        (1usize, "(a) pinion, x", 0usize),
        (0, "(b) pinion, y", 0),
        (3, "(c) gear, x", 1),
        (2, "(d) gear, y", 1),
    ];
    let f_max = 30_000.0;
    for (panel, (idx, title, body)) in panels.iter().zip(order) {
        let s = &spectra[idx];
        let pts: Vec<(f64, f64)> = s
            .frequencies
            .iter()
            .zip(&s.amplitudes)
            .filter(|(f, _)| **f > 0.0 && **f <= f_max)
            .map(|(f, a)| (*f, a * 1e6))
            .collect();
        let y_max = pts.iter().map(|p| p.1).fold(0.0, f64::max) * 1.15 + 1e-12;
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..f_max, 0.0..y_max)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("frequency [rad/s]")
            .y_desc("amplitude [um]")
            .x_labels(7)
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), BLUE.stroke_width(1)))
            .map_err(e)?;
        let at = |f: f64| s.amplitude_at(f);
        let (fr, ar) = at(r.rotation_frequencies[body]);
        chart
            .draw_series(std::iter::once(Circle::new(
                (fr, ar * 1e6),
                5,
                RED.stroke_width(2),
            )))
            .map_err(e)?;
        for h in 1..=2 {
            let (fm, am) = at(r.mesh_frequency * h as f64);
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (fm, am * 1e6),
                    6,
                    GREEN.filled(),
                )))
                .map_err(e)?;
        }
        for &w in r.natural_frequencies.iter().skip(1) {
            if w <= f_max {
                let (fnat, an) = at(w);
                chart
                    .draw_series(std::iter::once(Cross::new(
                        (fnat, an * 1e6),
                        5,
                        BLACK.stroke_width(2),
                    )))
                    .map_err(e)?;
            }
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `figure2.png` and `figure2.svg`: the four DFT panels of one simulation with markers.
pub fn figure2(dir: &Path, r: &geardyn::analysis::paper::CaseResult) -> Result<()> {
    let (w, h) = (1200u32, 860u32);
    let png = dir.join("figure2.partial.png");
    {
        let root = BitMapBackend::new(&png, (w, h)).into_drawing_area();
        draw_figure2(&root, r)?;
    }
    std::fs::rename(&png, dir.join("figure2.png"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_figure2(&root, r)?;
    }
    write_atomic(&dir.join("figure2.svg"), svg.as_bytes())?;
    Ok(())
}

fn draw_sweep<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    name: &str,
    rows: &[(Vec<f64>, f64, f64)],
    marks: &[f64],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting failed: {x}");
    root.fill(&WHITE).map_err(e)?;
    let mut pts: Vec<(f64, f64, f64)> = rows.iter().map(|(v, a, f)| (v[0], a * 1e6, *f)).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (x0, x1) = (
        pts.first().map(|p| p.0).unwrap_or(0.0),
        pts.last().map(|p| p.0).unwrap_or(1.0),
    );
    let (x0, x1) = if x1 > x0 {
        (x0, x1)
    } else {
        (x0 - 1.0, x0 + 1.0)
    };
    let panels = root.split_evenly((2, 1));
    for (k, panel) in panels.iter().enumerate() {
        let (label, idx) = if k == 0 {
            ("DTE amplitude [um]", 1)
        } else {
            ("dynamic factor [-]", 2)
        };
        let val = |p: &(f64, f64, f64)| if idx == 1 { p.1 } else { p.2 };
        let y_max = pts.iter().map(val).fold(0.0, f64::max) * 1.15 + 1e-12;
        let mut chart = ChartBuilder::on(panel)
            .caption(
                if k == 0 {
                    format!("Sweep over {name}")
                } else {
                    String::new()
                },
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y_max)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(name)
            .y_desc(label)
            .draw()
            .map_err(e)?;
        for &m in marks.iter().filter(|m| **m >= x0 && **m <= x1) {
            chart
                .draw_series(LineSeries::new(
                    [(m, 0.0), (m, y_max)],
                    RED.mix(0.6).stroke_width(1),
                ))
                .map_err(e)?;
        }
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, val(p))),
                BLUE.stroke_width(2),
            ))
            .map_err(e)?;
        chart
            .draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.0, val(p)), 3, BLUE.filled())),
            )
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `results.png` and `results.svg` of a one-parameter sweep: DTE amplitude
/// and dynamic factor against the parameter, with vertical lines at `marks`
/// (for a speed sweep: where the mesh frequency meets a linear natural frequency).
pub fn sweep_plot(
    dir: &Path,
    name: &str,
    rows: &[(Vec<f64>, f64, f64)],
    marks: &[f64],
) -> Result<()> {
    let (w, h) = (960u32, 720u32);
    let png = dir.join("results.partial.png");
    {
        let root = BitMapBackend::new(&png, (w, h)).into_drawing_area();
        draw_sweep(&root, name, rows, marks)?;
    }
    std::fs::rename(&png, dir.join("results.png"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_sweep(&root, name, rows, marks)?;
    }
    write_atomic(&dir.join("results.svg"), svg.as_bytes())?;
    Ok(())
}
