//! TOML configuration: the file format users write, with units in the key names,
//! and its conversion into the library's SI inputs.

use anyhow::{Context, Result};
use geardyn::geometry::{BasicRack, GearPair, GearSpec, Material, PairSpec};
use geardyn::stiffness::{
    MeshGeometry, MeshStiffness, PairStiffness, PemTables, StiffnessShape, StiffnessTerms,
    DEFAULT_TABLE_NODES,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A whole geardyn configuration file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Pair data shared by both gears.
    pub pair: PairConfig,
    /// Default material of both gears.
    pub material: MaterialConfig,
    /// The driving gear.
    pub pinion: GearConfig,
    /// The driven gear.
    pub gear: GearConfig,
    /// Mesh stiffness model.
    #[serde(default)]
    pub stiffness: StiffnessConfig,
}

/// `[pair]`: module, rack and mounting.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PairConfig {
    /// Module (mm).
    pub module_mm: f64,
    /// Reference pressure angle of the rack (deg).
    pub pressure_angle_deg: f64,
    /// Addendum coefficient h_a* (-) (default 1.0).
    #[serde(default = "one")]
    pub addendum_coeff: f64,
    /// Dedendum coefficient h_f* = h_a* + c* (-) (default 1.25).
    #[serde(default = "one_quarter")]
    pub dedendum_coeff: f64,
    /// Rack tip radius coefficient rho* (-) (default: the largest that fits).
    pub rack_tip_radius_coeff: Option<f64>,
    /// Face width (mm).
    pub face_width_mm: f64,
    /// Operating centre distance (mm) (default: tight mesh of the profile shifts).
    pub centre_distance_mm: Option<f64>,
}

fn one() -> f64 {
    1.0
}
fn one_quarter() -> f64 {
    1.25
}

/// `[material]` or `[pinion.material]`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus (GPa).
    pub youngs_modulus_gpa: f64,
    /// Poisson's ratio (-).
    pub poisson_ratio: f64,
    /// Density (kg/m^3).
    pub density_kg_m3: f64,
}

impl MaterialConfig {
    fn to_material(self) -> Material {
        Material {
            youngs_modulus: self.youngs_modulus_gpa * 1e9,
            poisson_ratio: self.poisson_ratio,
            density: self.density_kg_m3,
        }
    }
}

/// `[pinion]` and `[gear]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GearConfig {
    /// Number of teeth.
    pub teeth: u32,
    /// Profile shift coefficient (-).
    #[serde(default)]
    pub profile_shift: f64,
    /// Addendum coefficient of this gear (-) (default: the pair's).
    pub addendum_coeff: Option<f64>,
    /// Bore radius (mm).
    pub bore_radius_mm: f64,
    /// Mass (kg) (default: solid disc of the pitch radius).
    pub mass_kg: Option<f64>,
    /// Polar moment of inertia (kg m^2) (default: m r^2 / 2).
    pub inertia_kg_m2: Option<f64>,
    /// Material of this gear (default: `[material]`).
    pub material: Option<MaterialConfig>,
}

/// Which mesh stiffness model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessModelKind {
    /// Potential energy method on the real tooth profile.
    #[default]
    PotentialEnergy,
    /// Rectangular wave from k_max, k_min and the contact ratio.
    Rectangular,
    /// A curve over the mesh phase from a CSV file.
    Table,
}

/// A term of the potential energy method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    /// Hertzian contact.
    Hertz,
    /// Bending.
    Bending,
    /// Shear.
    Shear,
    /// Axial compression.
    Axial,
    /// Fillet foundation (Sainsot 2004).
    Fillet,
}

/// `[stiffness.scale]`: extremes to scale the shape to.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleConfig {
    /// Target maximum (N/m).
    pub k_max_n_per_m: f64,
    /// Target minimum (N/m).
    pub k_min_n_per_m: f64,
}

/// `[stiffness]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessConfig {
    /// The model.
    #[serde(default)]
    pub model: StiffnessModelKind,
    /// Terms of the potential energy method (default: all five).
    #[serde(default = "all_terms")]
    pub terms: Vec<Term>,
    /// Nodes of each tooth's compliance table.
    #[serde(default = "default_nodes")]
    pub table_nodes: usize,
    /// Double-contact stiffness of the rectangular wave (N/m).
    pub k_max_n_per_m: Option<f64>,
    /// Single-contact stiffness of the rectangular wave (N/m).
    pub k_min_n_per_m: Option<f64>,
    /// CSV file of the `table` model (columns `mesh_phase,k_n_per_m`), relative to the config file.
    pub file: Option<PathBuf>,
    /// Scale the shape to these extremes.
    pub scale: Option<ScaleConfig>,
}

fn all_terms() -> Vec<Term> {
    vec![
        Term::Hertz,
        Term::Bending,
        Term::Shear,
        Term::Axial,
        Term::Fillet,
    ]
}
fn default_nodes() -> usize {
    DEFAULT_TABLE_NODES
}

impl Default for StiffnessConfig {
    fn default() -> Self {
        StiffnessConfig {
            model: StiffnessModelKind::PotentialEnergy,
            terms: all_terms(),
            table_nodes: DEFAULT_TABLE_NODES,
            k_max_n_per_m: None,
            k_min_n_per_m: None,
            file: None,
            scale: None,
        }
    }
}

impl StiffnessConfig {
    /// The selected terms as library flags.
    pub fn terms(&self) -> StiffnessTerms {
        let has = |t| self.terms.contains(&t);
        StiffnessTerms {
            hertz: has(Term::Hertz),
            bending: has(Term::Bending),
            shear: has(Term::Shear),
            axial: has(Term::Axial),
            fillet: has(Term::Fillet),
        }
    }
}

/// A bad-input error: the CLI exits with code 2 on it.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Wraps a library error as bad input of the file `path`.
pub fn input_error(path: &Path, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(InputError(format!("{}: {e}", path.display())))
}

/// A loaded configuration with the file it came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The parsed file.
    pub config: Config,
    /// Where it was read.
    pub path: PathBuf,
}

/// Reads and parses a configuration file.
pub fn load(path: &Path) -> Result<Loaded> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the configuration file {}", path.display()))
        .map_err(|e| anyhow::Error::new(InputError(format!("{e:#}"))))?;
    let config: Config = toml::from_str(&text).map_err(|e| input_error(path, e))?;
    Ok(Loaded {
        config,
        path: path.to_path_buf(),
    })
}

impl Loaded {
    /// The library's pair specification in SI units.
    pub fn pair_spec(&self) -> PairSpec {
        let c = &self.config;
        let gear = |g: &GearConfig| GearSpec {
            teeth: g.teeth,
            profile_shift: g.profile_shift,
            addendum_coeff: g.addendum_coeff,
            bore_radius: g.bore_radius_mm * 1e-3,
            material: g.material.unwrap_or(c.material).to_material(),
            mass: g.mass_kg,
            inertia: g.inertia_kg_m2,
        };
        PairSpec {
            module: c.pair.module_mm * 1e-3,
            rack: BasicRack {
                pressure_angle: c.pair.pressure_angle_deg.to_radians(),
                addendum_coeff: c.pair.addendum_coeff,
                dedendum_coeff: c.pair.dedendum_coeff,
                tip_radius_coeff: c.pair.rack_tip_radius_coeff,
            },
            face_width: c.pair.face_width_mm * 1e-3,
            pinion: gear(&c.pinion),
            gear: gear(&c.gear),
            centre_distance: c.pair.centre_distance_mm.map(|d| d * 1e-3),
        }
    }

    /// The checked gear pair.
    pub fn pair(&self) -> Result<GearPair> {
        GearPair::new(&self.pair_spec()).map_err(|e| input_error(&self.path, map_field(e)))
    }

    /// The mesh stiffness model of `[stiffness]` and, for the potential energy
    /// method, the direct model behind its tables.
    pub fn mesh_stiffness(
        &self,
        pair: &GearPair,
    ) -> Result<(MeshStiffness, Option<PairStiffness>)> {
        let s = &self.config.stiffness;
        let mesh = MeshGeometry::of_pair(pair);
        let bad =
            |field: &str, why: &str| input_error(&self.path, format!("`stiffness.{field}`: {why}"));
        let (model, direct) = match s.model {
            StiffnessModelKind::PotentialEnergy => {
                if s.table_nodes < 16 || s.table_nodes > 1_000_000 {
                    return Err(bad(
                        "table_nodes",
                        &format!("{} is outside 16..=1000000", s.table_nodes),
                    ));
                }
                let terms = s.terms();
                if !(terms.hertz || terms.bending || terms.shear || terms.axial || terms.fillet) {
                    return Err(bad("terms", "no term selected: the stiffness would be infinite (allowed: any of hertz, bending, shear, axial, fillet)"));
                }
                let direct = PairStiffness::new(pair, terms);
                let tables = PemTables::build(&direct, s.table_nodes);
                (
                    MeshStiffness::new(mesh, StiffnessShape::PotentialEnergy(Box::new(tables))),
                    Some(direct),
                )
            }
            StiffnessModelKind::Rectangular => {
                let (hi, lo) = match (s.k_max_n_per_m, s.k_min_n_per_m) {
                    (Some(h), Some(l)) => (h, l),
                    _ => {
                        return Err(bad(
                            "k_max_n_per_m",
                            "the rectangular model needs both k_max_n_per_m and k_min_n_per_m",
                        ))
                    }
                };
                if !(lo.is_finite() && lo > 0.0 && hi.is_finite() && hi >= lo) {
                    return Err(bad(
                        "k_max_n_per_m",
                        &format!("k_max = {hi}, k_min = {lo}: need 0 < k_min <= k_max, finite"),
                    ));
                }
                (
                    MeshStiffness::new(
                        mesh,
                        StiffnessShape::Rectangular {
                            high: hi,
                            low: lo,
                            contact_ratio: pair.contact_ratio(),
                        },
                    ),
                    None,
                )
            }
            StiffnessModelKind::Table => {
                let Some(file) = &s.file else {
                    return Err(bad(
                        "file",
                        "the table model needs `file`, a CSV with columns mesh_phase,k_n_per_m",
                    ));
                };
                let path = self.path.parent().unwrap_or(Path::new(".")).join(file);
                let (phase, k) = read_two_column_csv(&path)?;
                let m = MeshStiffness::tabulated(mesh, phase, k, &path.display().to_string())
                    .map_err(|e| input_error(&self.path, e))?;
                (m, None)
            }
        };
        let model = match s.scale {
            Some(sc) => model
                .scaled_to(pair.centre_distance, sc.k_min_n_per_m, sc.k_max_n_per_m)
                .map_err(|e| input_error(&self.path, e))?,
            None => model,
        };
        Ok((model, direct))
    }
}

/// Renames the library's SI field names to the config's keys with units.
fn map_field(e: geardyn::Error) -> String {
    let text = e.to_string();
    let renames = [
        ("`module`", "`pair.module_mm` (shown in m)"),
        ("`face_width`", "`pair.face_width_mm` (shown in m)"),
        (
            "`centre_distance`",
            "`pair.centre_distance_mm` (shown in m)",
        ),
        (
            "`rack.pressure_angle`",
            "`pair.pressure_angle_deg` (shown in rad)",
        ),
        ("`rack.addendum_coeff`", "`pair.addendum_coeff`"),
        ("`rack.dedendum_coeff`", "`pair.dedendum_coeff`"),
        ("`rack.tip_radius_coeff`", "`pair.rack_tip_radius_coeff`"),
        (".bore_radius`", ".bore_radius_mm` (shown in m)"),
        (".mass`", ".mass_kg`"),
        (".inertia`", ".inertia_kg_m2`"),
        (
            ".material.youngs_modulus`",
            ".material.youngs_modulus_gpa` (shown in Pa)",
        ),
        (".material.density`", ".material.density_kg_m3`"),
    ];
    let mut out = text;
    for (a, b) in renames {
        out = out.replace(a, b);
    }
    out
}

/// Reads a CSV of two numeric columns with one header line.
pub fn read_two_column_csv(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        anyhow::Error::new(InputError(format!("cannot read {}: {e}", path.display())))
    })?;
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        let parse = |s: &str| s.parse::<f64>().ok();
        match (
            cols.len(),
            cols.first().and_then(|s| parse(s)),
            cols.get(1).and_then(|s| parse(s)),
        ) {
            (2, Some(x), Some(y)) => {
                a.push(x);
                b.push(y);
            }
            _ => {
                return Err(anyhow::Error::new(InputError(format!(
                    "{} line {}: expected two numbers separated by a comma, got `{line}`",
                    path.display(),
                    i + 1
                ))))
            }
        }
    }
    Ok((a, b))
}
