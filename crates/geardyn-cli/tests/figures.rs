//! The figures: their text is drawn (PNG) and written (SVG) with the embedded font,
//! nothing is cut at the canvas edges, tick labels carry no spurious decimals, and
//! the binary links no system font library.

use geardyn_cli::plot::tick_label;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn geardyn(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_geardyn"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the geardyn binary runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// An RGB image read from a PNG file.
struct Image {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Self {
        let mut decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
        buf.truncate(info.buffer_size());
        Self {
            w: info.width as usize,
            h: info.height as usize,
            rgb: buf,
        }
    }

    /// Pixels in columns `x` and rows `y` (fractions of the width and height) dark
    /// enough to be text (black on white; the curves and shading are lighter).
    fn dark(&self, x: (f64, f64), y: (f64, f64)) -> usize {
        let cols = (x.0 * self.w as f64) as usize..(x.1 * self.w as f64) as usize;
        let rows = (y.0 * self.h as f64) as usize..(y.1 * self.h as f64) as usize;
        rows.flat_map(|r| cols.clone().map(move |c| (r, c)))
            .filter(|&(r, c)| {
                let p = &self.rgb[3 * (r * self.w + c)..3 * (r * self.w + c) + 3];
                p.iter().all(|&v| v < 110)
            })
            .count()
    }

    /// Dark pixels within `n` pixels of the canvas edges: something cut off.
    fn dark_at_edges(&self, n: usize) -> usize {
        let (fw, fh) = (n as f64 / self.w as f64, n as f64 / self.h as f64);
        self.dark((0.0, fw), (0.0, 1.0))
            + self.dark((1.0 - fw, 1.0), (0.0, 1.0))
            + self.dark((0.0, 1.0), (0.0, fh))
            + self.dark((0.0, 1.0), (1.0 - fh, 1.0))
    }
}

/// The text elements of an SVG file and their `font-family`.
fn svg_texts(path: &Path) -> Vec<(String, String)> {
    let svg = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    for part in svg.split("<text ").skip(1) {
        let (attrs, rest) = part.split_once('>').unwrap();
        let content = rest.split("</text>").next().unwrap().trim().to_string();
        let family = attrs
            .split("font-family=\"")
            .nth(1)
            .and_then(|f| f.split('"').next())
            .unwrap_or("")
            .to_string();
        out.push((content, family));
    }
    out
}

/// Checks shared by every figure: the SVG's text is in the embedded font and holds
/// `labels`, its numbers are tick labels in their shortest form, and the PNG has
/// nothing dark at its edges.
fn common(png: &Path, svg: &Path, labels: &[&str]) -> Image {
    let texts = svg_texts(svg);
    assert!(!texts.is_empty(), "{}", svg.display());
    for (t, family) in &texts {
        assert_eq!(family, "DejaVu Sans, sans-serif", "{t}");
        if let Ok(v) = t.parse::<f64>() {
            assert_eq!(t, &tick_label(v), "tick label {t} in {}", svg.display());
            assert!(!t.ends_with(".0"), "{t}");
        }
    }
    for l in labels {
        assert!(
            texts.iter().any(|(t, _)| t == l),
            "{l:?} in {}",
            svg.display()
        );
    }
    let img = Image::read(png);
    assert_eq!(
        img.dark_at_edges(3),
        0,
        "text cut at the edges of {}",
        png.display()
    );
    img
}

#[test]
fn tick_labels_are_shortest_decimals() {
    assert_eq!(tick_label(30000.0), "30000");
    assert_eq!(tick_label(0.0), "0");
    assert_eq!(tick_label(-0.0), "0");
    assert_eq!(tick_label(2.5), "2.5");
    assert_eq!(tick_label(0.1 + 0.2), "0.3");
    assert_eq!(tick_label(7.000000000000001), "7");
    assert_eq!(tick_label(-1.5e-3), "-0.0015");
}

#[test]
fn stiffness_figure_has_its_text() {
    let dir = tmp("fig_stiffness");
    geardyn(&[
        "stiffness",
        "examples/paper/gear_pair.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let img = common(
        &dir.join("mesh_stiffness.png"),
        &dir.join("mesh_stiffness.svg"),
        &[
            "Mesh stiffness over two mesh periods",
            "pinion angle [°]",
            "mesh stiffness [10⁸ N/m]",
            "mesh stiffness kₘ",
            "30",
        ],
    );
    // The title, centred at the top; nothing beside it.
    assert!(img.dark((0.3, 0.7), (0.0, 0.07)) > 300);
    assert_eq!(img.dark((0.0, 0.2), (0.0, 0.07)), 0);
    // The x-axis label, centred under the tick labels; nothing to its left.
    assert!(img.dark((0.4, 0.65), (0.94, 0.99)) > 150);
    assert_eq!(img.dark((0.0, 0.3), (0.94, 0.99)), 0);
    // The rotated y-axis label at the left edge.
    assert!(img.dark((0.0, 0.03), (0.3, 0.7)) > 150);
    // The tick labels of the x axis, in the band under the plot.
    assert!(img.dark((0.05, 1.0), (0.895, 0.93)) > 150);
}

#[test]
fn figure2_has_its_text_and_marker_keys() {
    let dir = tmp("fig_figure2");
    geardyn(&["reproduce", "paper", "--out", dir.to_str().unwrap()]);
    let img = common(
        &dir.join("figure2.png"),
        &dir.join("figure2.svg"),
        &[
            "Simulation 4: displacement DFTs",
            "rotation speed of the body",
            "mesh frequency and its second harmonic",
            "linear natural frequencies",
            "frequency [rad/s]",
            "amplitude [µm]",
            "30000",
        ],
    );
    // The title and the row of marker keys under it.
    assert!(img.dark((0.35, 0.65), (0.0, 0.03)) > 300);
    assert!(img.dark((0.2, 0.8), (0.03, 0.06)) > 500);
    // The x-axis labels of the lower panels.
    assert!(img.dark((0.15, 0.35), (0.95, 1.0)) > 150);
    assert!(img.dark((0.65, 0.85), (0.95, 1.0)) > 150);
}

#[test]
fn sweep_figure_has_its_text_and_marker_key() {
    let dir = tmp("fig_sweep");
    std::fs::copy(
        root().join("examples/paper/sim1.toml"),
        dir.join("sim1.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.join("sweep.toml"),
        r#"
base = "sim1.toml"
[overrides]
"integrator.dt_s" = 1.0e-7
[[parameters]]
name = "pinion speed [rad/s]"
keys = ["operating.pinion_speed_rad_s"]
linear = { from = 200.0, to = 1200.0, count = 3 }
[analysis]
window_s = 0.01
"#,
    )
    .unwrap();
    let out = dir.join("out");
    geardyn(&[
        "sweep",
        dir.join("sweep.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let img = common(
        &out.join("results.png"),
        &out.join("results.svg"),
        &[
            "DTE amplitude and dynamic factor against pinion speed",
            "mesh frequency equal to a linear natural frequency",
            "pinion speed [rad/s]",
            "DTE amplitude [µm]",
            "dynamic factor",
        ],
    );
    assert!(img.dark((0.3, 0.7), (0.0, 0.04)) > 300);
    assert!(img.dark((0.3, 0.7), (0.04, 0.07)) > 200);
    assert!(img.dark((0.4, 0.6), (0.95, 1.0)) > 150);
}

/// `ldd` of the binary lists no fontconfig or freetype (Linux; skipped without `ldd`).
#[test]
#[cfg(target_os = "linux")]
fn binary_links_no_font_library() {
    let bin = env!("CARGO_BIN_EXE_geardyn");
    let Ok(o) = Command::new("ldd").arg(bin).output() else {
        eprintln!("ldd not available: skipped");
        return;
    };
    let libs = String::from_utf8_lossy(&o.stdout).to_lowercase();
    assert!(
        o.status.success() || libs.contains("statically linked"),
        "ldd {bin}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for lib in ["fontconfig", "freetype"] {
        assert!(!libs.contains(lib), "{bin} links {lib}:\n{libs}");
    }
}
