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
    /// Speeds, torques and gravity (dynamics only).
    pub operating: Option<OperatingConfig>,
    /// Mesh law, damping and backlash (dynamics only).
    pub mesh: Option<MeshConfig>,
    /// Support stiffness and damping (dynamics only).
    pub supports: Option<SupportsConfig>,
    /// Unbalance of each gear (dynamics only; default none).
    #[serde(default)]
    pub unbalance: UnbalanceConfig,
    /// Static transmission error (dynamics only; default none).
    #[serde(default)]
    pub ste: SteConfig,
    /// Time integration (dynamics only).
    pub integrator: Option<IntegratorConfig>,
}

/// `[operating]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingConfig {
    /// Pinion speed (rad/s), counter-clockwise positive.
    pub pinion_speed_rad_s: f64,
    /// Gear speed (rad/s); default -pinion speed r_bp / r_bg (clockwise).
    pub gear_speed_rad_s: Option<f64>,
    /// Driving torque on the pinion (N m).
    pub drive_torque_n_m: f64,
    /// Load torque on the gear (N m); default T_p r_bg / r_bp.
    pub load_torque_n_m: Option<f64>,
    /// Gravity vector (m/s^2); default (0, -9.81).
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: [f64; 2],
}

fn default_gravity() -> [f64; 2] {
    [0.0, -9.81]
}

/// Mesh law form in the config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LawConfig {
    /// The paper's form.
    Paper,
    /// The exact involute form.
    #[default]
    Exact,
}

/// `[mesh]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// `exact` (default) or `paper`.
    #[serde(default)]
    pub law: LawConfig,
    /// Mesh damping ratio xi_m (-).
    pub damping_ratio: f64,
    /// Half backlash b_0 along the line of action (um).
    pub half_backlash_um: f64,
}

/// One gear's support.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SupportConfig {
    /// Stiffness along x (N/m).
    pub kx_n_per_m: f64,
    /// Stiffness along y (N/m).
    pub ky_n_per_m: f64,
    /// Damping along x (N s/m).
    pub cx_n_s_per_m: f64,
    /// Damping along y (N s/m).
    pub cy_n_s_per_m: f64,
}

/// `[supports.pinion]` and `[supports.gear]`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SupportsConfig {
    /// Pinion support.
    pub pinion: SupportConfig,
    /// Gear support.
    pub gear: SupportConfig,
}

/// One gear's unbalance.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OneUnbalance {
    /// Unbalance moment m e (kg m).
    #[serde(default)]
    pub moment_kg_m: f64,
    /// Phase of the mass centre at t = 0 (deg).
    #[serde(default)]
    pub phase_deg: f64,
}

/// `[unbalance.pinion]`, `[unbalance.gear]`.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct UnbalanceConfig {
    /// Pinion.
    #[serde(default)]
    pub pinion: OneUnbalance,
    /// Gear.
    #[serde(default)]
    pub gear: OneUnbalance,
}

/// Which static transmission error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SteKind {
    /// None.
    #[default]
    None,
    /// Harmonics of the mesh frequency.
    Harmonic,
    /// Seeded band-limited random.
    Random,
    /// A CSV table `t_s,e_um`.
    Table,
}

/// `[ste]`.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SteConfig {
    /// The model.
    #[serde(default)]
    pub model: SteKind,
    /// Harmonic amplitudes (um) of mesh harmonics 1, 2, ...
    #[serde(default)]
    pub amplitudes_um: Vec<f64>,
    /// Harmonic phases (deg).
    #[serde(default)]
    pub phases_deg: Vec<f64>,
    /// Random: RMS (um).
    pub rms_um: Option<f64>,
    /// Random: frequency band (rad/s).
    pub band_rad_s: Option<[f64; 2]>,
    /// Random: number of sinusoids.
    pub components: Option<usize>,
    /// Random: seed.
    pub seed: Option<u64>,
    /// Table: CSV file with columns `t_s,e_um`, relative to the config file.
    pub file: Option<PathBuf>,
    /// Table: repeat period (s).
    pub period_s: Option<f64>,
}

/// Integration scheme in the config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodConfig {
    /// Newmark average acceleration.
    #[default]
    Newmark,
    /// Generalized-alpha with `rho_inf`.
    GeneralizedAlpha,
}

/// Initial condition in the config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialConfig {
    /// Static equilibrium under the mean load.
    #[default]
    Static,
    /// Everything zero.
    Zero,
    /// `initial_u` and `initial_v`.
    Given,
}

/// `[integrator]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorConfig {
    /// Scheme.
    #[serde(default)]
    pub method: MethodConfig,
    /// Spectral radius at infinity for generalized-alpha.
    pub rho_inf: Option<f64>,
    /// Time step (s).
    pub dt_s: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Output interval (s), a multiple of dt.
    pub output_interval_s: f64,
    /// Newton tolerance on the displacement correction (m; default
    /// `geardyn::integrate::DEFAULT_NEWTON_TOLERANCE`, 1e-13).
    pub newton_tolerance_m: Option<f64>,
    /// Adaptive steps with event location: local error tolerance (m). Then
    /// `dt_s` is only the largest step and the output interval stays as given.
    pub adaptive_tolerance_m: Option<f64>,
    /// Adaptive: smallest step, used across mesh-stiffness jumps and contact changes (s).
    pub dt_min_s: Option<f64>,
    /// Initial condition.
    #[serde(default)]
    pub initial: InitialConfig,
    /// Initial displacements (m, rad) for `given`.
    pub initial_u: Option<[f64; 6]>,
    /// Initial velocity perturbations (m/s, rad/s) for `given`.
    pub initial_v: Option<[f64; 6]>,
    /// Fixed steps: `specialised` (default, the fast kernel) or `reference`
    /// (the general residual and tangent, for cross-checks).
    #[serde(default)]
    pub kernel: KernelConfig,
}

/// `integrator.kernel`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelConfig {
    /// The specialised kernel where it applies.
    #[default]
    Specialised,
    /// Always the reference stepper.
    Reference,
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
    let config: Config =
        toml::from_str(&text).map_err(|e| input_error(path, explain_toml_error(&text, &e)))?;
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
                let tables = PemTables::build_shared(&direct, s.table_nodes);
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
                .map_err(|e| input_error(&self.path, map_field(e)))?,
            None => model,
        };
        Ok((model, direct))
    }
}

/// The config key (with its unit) of a library field, and the unit the library reports.
fn config_key(field: &str) -> (String, Option<&'static str>) {
    let fixed: &[(&str, &str, Option<&'static str>)] = &[
        ("module", "pair.module_mm", Some("m")),
        ("face_width", "pair.face_width_mm", Some("m")),
        ("centre_distance", "pair.centre_distance_mm", Some("m")),
        (
            "rack.pressure_angle",
            "pair.pressure_angle_deg",
            Some("rad"),
        ),
        ("rack.addendum_coeff", "pair.addendum_coeff", None),
        ("rack.dedendum_coeff", "pair.dedendum_coeff", None),
        ("rack.tip_radius_coeff", "pair.rack_tip_radius_coeff", None),
        ("load_torque", "operating.load_torque_n_m", None),
        ("drive_torque", "operating.drive_torque_n_m", None),
        ("gravity", "operating.gravity_m_s2", None),
        ("speeds.pinion", "operating.pinion_speed_rad_s", None),
        ("speeds.gear", "operating.gear_speed_rad_s", None),
        ("mesh.half_backlash", "mesh.half_backlash_um", Some("m")),
    ];
    for (lib, key, unit) in fixed {
        if field == *lib {
            return (key.to_string(), *unit);
        }
    }
    let suffixes: &[(&str, &str, Option<&'static str>)] = &[
        (".bore_radius", ".bore_radius_mm", Some("m")),
        (".mass", ".mass_kg", None),
        (".inertia", ".inertia_kg_m2", None),
        (
            ".material.youngs_modulus",
            ".material.youngs_modulus_gpa",
            Some("Pa"),
        ),
        (".material.density", ".material.density_kg_m3", None),
        (".kx", ".kx_n_per_m", None),
        (".ky", ".ky_n_per_m", None),
        (".cx", ".cx_n_s_per_m", None),
        (".cy", ".cy_n_s_per_m", None),
        (".moment", ".moment_kg_m", None),
    ];
    for (lib, key, unit) in suffixes {
        if let Some(stem) = field.strip_suffix(lib) {
            return (format!("{stem}{key}"), *unit);
        }
    }
    (field.to_string(), None)
}

/// Renames the library's SI field names to the config's keys with units.
pub fn map_field(e: geardyn::Error) -> String {
    match e {
        geardyn::Error::InvalidInput {
            field,
            value,
            reason,
            allowed,
        } => {
            let (key, unit) = config_key(&field);
            let shown = match unit {
                Some(u) => format!("{value} {u} (in SI units)"),
                None => value,
            };
            format!("invalid input `{key}` = {shown}: {reason} (allowed: {allowed})")
        }
        other => other.to_string(),
    }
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

/// Everything a simulation needs, converted to SI.
pub struct Simulation {
    /// The model.
    pub model: geardyn::model::GearPairModel,
    /// Integration settings.
    pub settings: geardyn::integrate::Settings,
    /// Initial condition.
    pub initial: geardyn::integrate::InitialCondition,
}

impl Loaded {
    fn need<'a, T>(&self, v: &'a Option<T>, section: &str) -> Result<&'a T> {
        v.as_ref().ok_or_else(|| {
            input_error(
                &self.path,
                format!("section `[{section}]` is missing: a simulation needs [operating], [mesh], [supports.pinion], [supports.gear] and [integrator]"),
            )
        })
    }

    /// The dynamic model and its integration settings.
    pub fn simulation(&self) -> Result<Simulation> {
        use geardyn::integrate::{InitialCondition, Method, Settings};
        use geardyn::model::*;
        let c = &self.config;
        let pair = self.pair()?;
        let (stiffness, _) = self.mesh_stiffness(&pair)?;
        let op = self.need(&c.operating, "operating")?;
        let mesh = self.need(&c.mesh, "mesh")?;
        let sup = self.need(&c.supports, "supports")?;
        let int = self.need(&c.integrator, "integrator")?;
        let bad = |field: &str, value: String, why: &str| {
            input_error(&self.path, format!("`{field}` = {value}: {why}"))
        };
        let ratio = pair.gear.base_radius / pair.pinion.base_radius;
        let wp = op.pinion_speed_rad_s;
        if !wp.is_finite() {
            return Err(bad(
                "operating.pinion_speed_rad_s",
                wp.to_string(),
                "must be finite",
            ));
        }
        let wg = op.gear_speed_rad_s.unwrap_or(-wp / ratio);
        let tp = op.drive_torque_n_m;
        let tg = op.load_torque_n_m.unwrap_or(tp * ratio);
        let support = |s: &SupportConfig| Support {
            kx: s.kx_n_per_m,
            ky: s.ky_n_per_m,
            cx: s.cx_n_s_per_m,
            cy: s.cy_n_s_per_m,
        };
        let unb = |u: &OneUnbalance| Unbalance {
            moment: u.moment_kg_m,
            phase: u.phase_deg.to_radians(),
        };
        let ste = match c.ste.model {
            SteKind::None => StaticTransmissionError::None,
            SteKind::Harmonic => {
                if c.ste.amplitudes_um.is_empty()
                    || c.ste.amplitudes_um.iter().any(|a| !a.is_finite())
                {
                    return Err(bad(
                        "ste.amplitudes_um",
                        format!("{:?}", c.ste.amplitudes_um),
                        "the harmonic model needs finite amplitudes, one per mesh harmonic",
                    ));
                }
                StaticTransmissionError::Harmonic {
                    mesh_frequency: wp.abs() * pair.pinion.teeth as f64,
                    amplitudes: c.ste.amplitudes_um.iter().map(|a| a * 1e-6).collect(),
                    phases: c.ste.phases_deg.iter().map(|p| p.to_radians()).collect(),
                }
            }
            SteKind::Random => {
                let (Some(rms), Some(band), Some(n), Some(seed)) =
                    (c.ste.rms_um, c.ste.band_rad_s, c.ste.components, c.ste.seed)
                else {
                    return Err(bad(
                        "ste",
                        "random".into(),
                        "the random model needs rms_um, band_rad_s = [lo, hi], components and seed",
                    ));
                };
                StaticTransmissionError::random(rms * 1e-6, band[0], band[1], n, seed)
                    .map_err(|e| input_error(&self.path, e))?
            }
            SteKind::Table => {
                let Some(file) = &c.ste.file else {
                    return Err(bad(
                        "ste.file",
                        "none".into(),
                        "the table model needs `file`, a CSV with columns t_s,e_um",
                    ));
                };
                let path = self.path.parent().unwrap_or(Path::new(".")).join(file);
                let (t, e) = read_two_column_csv(&path)?;
                StaticTransmissionError::table(
                    t,
                    e.iter().map(|x| x * 1e-6).collect(),
                    c.ste.period_s,
                )
                .map_err(|e| input_error(&self.path, e))?
            }
        };
        let params = SystemParams {
            pair,
            stiffness,
            mesh_law: match mesh.law {
                LawConfig::Paper => MeshLaw::Paper,
                LawConfig::Exact => MeshLaw::Exact,
            },
            mesh_damping_ratio: mesh.damping_ratio,
            tensile: geardyn::model::Tensile::default_for(match mesh.law {
                LawConfig::Paper => MeshLaw::Paper,
                LawConfig::Exact => MeshLaw::Exact,
            }),
            half_backlash: mesh.half_backlash_um * 1e-6,
            supports: [support(&sup.pinion), support(&sup.gear)],
            unbalance: [unb(&c.unbalance.pinion), unb(&c.unbalance.gear)],
            gravity: op.gravity_m_s2,
            drive_torque: tp,
            load_torque: tg,
            speeds: [wp, wg],
            ste,
            mesh_enabled: true,
        };
        let model =
            GearPairModel::new(params).map_err(|e| input_error(&self.path, map_field(e)))?;
        let method = match int.method {
            MethodConfig::Newmark => Method::default(),
            MethodConfig::GeneralizedAlpha => Method::GeneralizedAlpha {
                rho_inf: int.rho_inf.ok_or_else(|| {
                    bad(
                        "integrator.rho_inf",
                        "none".into(),
                        "generalized_alpha needs rho_inf in [0, 1]",
                    )
                })?,
            },
        };
        let dt = int.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(bad(
                "integrator.dt_s",
                dt.to_string(),
                "must be finite and > 0",
            ));
        }
        let k = int.output_interval_s / dt;
        if !(k.is_finite() && k >= 0.999_999) || (k - k.round()).abs() > 1e-6 * k.max(1.0) {
            return Err(bad(
                "integrator.output_interval_s",
                int.output_interval_s.to_string(),
                &format!("must be a whole multiple of dt_s = {dt:e} (at least dt)"),
            ));
        }
        let steps = (int.duration_s / dt).round();
        let adaptive = match int.adaptive_tolerance_m {
            None => None,
            Some(tol) => {
                let dt_min = int.dt_min_s.unwrap_or(1e-9);
                if !(tol.is_finite() && tol > 0.0) {
                    return Err(bad(
                        "integrator.adaptive_tolerance_m",
                        tol.to_string(),
                        "must be finite and > 0",
                    ));
                }
                if !(dt_min.is_finite() && dt_min > 0.0 && dt_min <= dt) {
                    return Err(bad(
                        "integrator.dt_min_s",
                        dt_min.to_string(),
                        &format!("must be > 0 and at most dt_s = {dt:e}"),
                    ));
                }
                Some(geardyn::integrate::Adaptive {
                    tolerance: tol,
                    dt_min,
                    dt_max: dt,
                })
            }
        };
        let settings = match adaptive {
            None => Settings {
                dt,
                duration: int.duration_s,
                method,
                record_every: k.round() as u64,
                newton_tolerance: int
                    .newton_tolerance_m
                    .unwrap_or(geardyn::integrate::DEFAULT_NEWTON_TOLERANCE),
                progress_every: ((steps / 1000.0) as u64).max(1000),
                kernel: match int.kernel {
                    KernelConfig::Specialised => geardyn::integrate::Kernel::Specialised,
                    KernelConfig::Reference => geardyn::integrate::Kernel::Reference,
                },
                ..Settings::default()
            },
            // Adaptive: dt becomes the output interval, records every step of it.
            Some(ad) => Settings {
                dt: int.output_interval_s,
                duration: int.duration_s,
                method,
                record_every: 1,
                newton_tolerance: int
                    .newton_tolerance_m
                    .unwrap_or(geardyn::integrate::DEFAULT_NEWTON_TOLERANCE),
                progress_every: 1000,
                adaptive: Some(ad),
                ..Settings::default()
            },
        };
        let initial = match int.initial {
            InitialConfig::Static => InitialCondition::StaticEquilibrium,
            InitialConfig::Zero => InitialCondition::Zero,
            InitialConfig::Given => InitialCondition::Given {
                u: int.initial_u.ok_or_else(|| {
                    bad(
                        "integrator.initial_u",
                        "none".into(),
                        "`given` needs initial_u (6 values, m and rad)",
                    )
                })?,
                v: int.initial_v.unwrap_or([0.0; 6]),
            },
        };
        settings
            .validate()
            .map_err(|e| input_error(&self.path, map_field(e)))?;
        Ok(Simulation {
            model,
            settings,
            initial,
        })
    }
}

/// Edit distance between two keys (Levenshtein).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The allowed key closest to `key`, if it is close enough to be a typo.
pub fn closest<'a>(key: &str, allowed: &[&'a str]) -> Option<&'a str> {
    allowed
        .iter()
        .map(|a| (edit_distance(key, a), *a))
        .min()
        .filter(|(d, a)| *d <= (a.len() / 3).max(2))
        .map(|(_, a)| a)
}

/// A TOML error with the dotted path of the field, its line, and for an unknown
/// key the closest allowed one.
pub fn explain_toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().to_string();
    let mut key_on_line = None;
    let (line_no, table) = match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line_no = before.matches('\n').count() + 1;
            key_on_line = text
                .lines()
                .nth(line_no - 1)
                .and_then(|l| l.split_once('='))
                .map(|(k, _)| k.trim().trim_matches('"').to_string())
                .filter(|k| !k.is_empty() && !k.starts_with('['));
            let table = before
                .lines()
                .rev()
                .map(str::trim)
                .find(|l| l.starts_with('['))
                .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
            (Some(line_no), table)
        }
        None => (None, None),
    };
    let prefix = table.map(|t| format!("{t}.")).unwrap_or_default();
    let at = line_no.map(|l| format!("line {l}: ")).unwrap_or_default();
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        if let Some((key, tail)) = rest.split_once('`') {
            let allowed: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            let hint = closest(key, &allowed)
                .map(|c| format!("; did you mean `{prefix}{c}`?"))
                .unwrap_or_default();
            return format!(
                "{at}unknown key `{prefix}{key}`{hint} (allowed in this table: {})",
                allowed
                    .iter()
                    .map(|a| format!("`{a}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown variant `") {
        if let Some((v, tail)) = rest.split_once('`') {
            let allowed: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            let hint = closest(v, &allowed)
                .map(|c| format!("; did you mean `{c}`?"))
                .unwrap_or_default();
            return format!(
                "{at}unknown value `{v}` for a key of `[{}]`{hint} ({})",
                prefix.trim_end_matches('.'),
                tail.trim_start_matches(", ")
            );
        }
    }
    match key_on_line {
        Some(k) => format!("{at}`{prefix}{k}`: {msg}\n{e}"),
        None => format!("{at}{} (in `[{}]`)\n{e}", msg, prefix.trim_end_matches('.')),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_the_closest_key() {
        assert_eq!(edit_distance("modxe_mm", "module_mm"), 2);
        assert_eq!(
            closest("modxe_mm", &["module_mm", "face_width_mm"]),
            Some("module_mm")
        );
        assert_eq!(closest("zzz", &["module_mm", "face_width_mm"]), None);
        let text = "[pair]\nmodxe_mm = 5.0\n";
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct P {
            module_mm: f64,
        }
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct C {
            pair: P,
        }
        let e = toml::from_str::<C>(text).unwrap_err();
        let m = explain_toml_error(text, &e);
        assert!(
            m.contains("line 2")
                && m.contains("`pair.modxe_mm`")
                && m.contains("did you mean `pair.module_mm`"),
            "{m}"
        );
    }
}
