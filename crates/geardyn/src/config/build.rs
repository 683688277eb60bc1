//! From a configuration to the library's inputs in SI units: the gear pair,
//! the mesh stiffness, the dynamic model, the integration settings and the
//! initial condition. Each value is checked once, by the library type it
//! builds; the checks here are those of the file's own structure (a model
//! that needs a key the file lacks, a count out of range).

use super::profile::Planned;
use super::schema::*;
use super::{Config, Simulation};
use crate::error::{Error, Result};
use crate::geometry::{BasicRack, GearPair, GearSpec, Material, PairSpec};
use crate::integrate::{Adaptive, InitialCondition, Method, Settings, DEFAULT_NEWTON_TOLERANCE};
use crate::model::{GearPairModel, StaticTransmissionError, Support, SystemParams, Unbalance};
use crate::stiffness::{MeshGeometry, MeshStiffness, PairStiffness, PemTables, StiffnessShape};
use std::path::Path;

impl MaterialConfig {
    /// The library's material (SI).
    pub fn to_material(self) -> Material {
        Material {
            youngs_modulus: self.youngs_modulus_gpa * 1e9,
            poisson_ratio: self.poisson_ratio,
            density: self.density_kg_m3,
        }
    }
}

impl SupportConfig {
    /// The library's support (SI).
    pub fn to_support(self) -> Support {
        Support {
            kx: self.kx_n_per_m,
            ky: self.ky_n_per_m,
            cx: self.cx_n_s_per_m,
            cy: self.cy_n_s_per_m,
        }
    }
}

impl OneUnbalance {
    /// The library's unbalance (SI).
    pub fn to_unbalance(self) -> Unbalance {
        Unbalance {
            moment: self.moment_kg_m,
            phase: self.phase_deg.to_radians(),
        }
    }
}

/// Reads a CSV of two numeric columns with one header line; blank lines and
/// lines starting with `#` are skipped.
fn read_two_column_csv(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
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
                return Err(Error::InvalidTable {
                    what: path.display().to_string(),
                    reason: format!(
                        "line {}: expected two numbers separated by a comma, got `{line}`",
                        i + 1
                    ),
                })
            }
        }
    }
    Ok((a, b))
}

/// A section a simulation needs and the file lacks.
fn missing(section: &str) -> Error {
    Error::Schema {
        line: None,
        key: Some(section.to_string()),
        suggestion: None,
        message: format!(
            "section `[{section}]` is missing: a simulation needs [operating], [mesh], \
             [supports.pinion], [supports.gear] and [integrator]"
        ),
    }
}

fn need<'a, T>(v: &'a Option<T>, section: &str) -> Result<&'a T> {
    v.as_ref().ok_or_else(|| missing(section))
}

impl Config {
    /// The library's pair specification in SI units (unchecked).
    pub fn pair_spec(&self) -> PairSpec {
        let gear = |g: &GearConfig| GearSpec {
            teeth: g.teeth,
            profile_shift: g.profile_shift,
            addendum_coeff: g.addendum_coeff,
            bore_radius: g.bore_radius_mm * 1e-3,
            material: g.material.unwrap_or(self.material).to_material(),
            mass: g.mass_kg,
            inertia: g.inertia_kg_m2,
        };
        PairSpec {
            module: self.pair.module_mm * 1e-3,
            rack: BasicRack {
                pressure_angle: self.pair.pressure_angle_deg.to_radians(),
                addendum_coeff: self.pair.addendum_coeff,
                dedendum_coeff: self.pair.dedendum_coeff,
                tip_radius_coeff: self.pair.rack_tip_radius_coeff,
            },
            face_width: self.pair.face_width_mm * 1e-3,
            pinion: gear(&self.pinion),
            gear: gear(&self.gear),
            centre_distance: self.pair.centre_distance_mm.map(|d| d * 1e-3),
        }
    }

    /// The checked gear pair.
    pub fn pair(&self) -> Result<GearPair> {
        GearPair::new(&self.pair_spec()).map_err(|e| self.in_file(e))
    }

    /// The mesh stiffness model of `[stiffness]` and, for the potential energy
    /// method, the direct model behind its tables. A `table` model reads its
    /// file (relative to the config's folder).
    pub fn mesh_stiffness(
        &self,
        pair: &GearPair,
    ) -> Result<(MeshStiffness, Option<PairStiffness>)> {
        self.build_stiffness(pair).map_err(|e| self.in_file(e))
    }

    fn build_stiffness(&self, pair: &GearPair) -> Result<(MeshStiffness, Option<PairStiffness>)> {
        let s = &self.stiffness;
        let mesh = MeshGeometry::of_pair(pair);
        let (model, direct) = match s.model {
            StiffnessModelKind::PotentialEnergy => {
                if !(16..=1_000_000).contains(&s.table_nodes) {
                    return Err(Error::invalid(
                        "stiffness.table_nodes",
                        s.table_nodes,
                        "out of range",
                        "16 to 1000000",
                    ));
                }
                let terms = s.terms();
                if !(terms.hertz || terms.bending || terms.shear || terms.axial || terms.fillet) {
                    return Err(Error::invalid(
                        "stiffness.terms",
                        "[]",
                        "no term selected: the stiffness would be infinite",
                        "any of hertz, bending, shear, axial, fillet",
                    ));
                }
                let direct = PairStiffness::new(pair, terms);
                let tables = PemTables::build_shared(&direct, s.table_nodes);
                (
                    MeshStiffness::new(mesh, StiffnessShape::PotentialEnergy(Box::new(tables))),
                    Some(direct),
                )
            }
            StiffnessModelKind::Rectangular => {
                let (Some(hi), Some(lo)) = (s.k_max_n_per_m, s.k_min_n_per_m) else {
                    return Err(Error::invalid(
                        "stiffness.k_max_n_per_m",
                        "none",
                        "the rectangular model needs both k_max_n_per_m and k_min_n_per_m",
                        "finite values with 0 < k_min_n_per_m <= k_max_n_per_m",
                    ));
                };
                if !(lo.is_finite() && lo > 0.0 && hi.is_finite() && hi >= lo) {
                    return Err(Error::invalid(
                        "stiffness.k_max_n_per_m",
                        format!("{hi} (k_min_n_per_m = {lo})"),
                        "the extremes of the rectangular wave are out of order or not finite",
                        "finite values with 0 < k_min_n_per_m <= k_max_n_per_m",
                    ));
                }
                let shape = StiffnessShape::Rectangular {
                    high: hi,
                    low: lo,
                    contact_ratio: pair.contact_ratio(),
                };
                (MeshStiffness::new(mesh, shape), None)
            }
            StiffnessModelKind::Table => {
                let Some(file) = &s.file else {
                    return Err(Error::invalid(
                        "stiffness.file",
                        "none",
                        "the table model needs `file`",
                        "a CSV file with columns mesh_phase,k_n_per_m",
                    ));
                };
                let path = self.resolve(file);
                let (phase, k) = read_two_column_csv(&path)?;
                let m = MeshStiffness::tabulated(mesh, phase, k, &path.display().to_string())?;
                (m, None)
            }
        };
        let model = match s.scale {
            Some(sc) => {
                model.scaled_to(pair.centre_distance, sc.k_min_n_per_m, sc.k_max_n_per_m)?
            }
            None => model,
        };
        let model = self.with_faults(model, direct.as_ref(), pair)?;
        Ok((model, direct))
    }

    /// The model with the `[[faults]]` on its teeth: the tooth-resolved
    /// stiffness with the healthy model's scaling, or the model unchanged when
    /// there are none (or all have size zero).
    fn with_faults(
        &self,
        model: MeshStiffness,
        direct: Option<&PairStiffness>,
        pair: &GearPair,
    ) -> Result<MeshStiffness> {
        if self.faults.is_empty() {
            return Ok(model);
        }
        let (Some(direct), StiffnessShape::PotentialEnergy(tables)) = (direct, &model.shape) else {
            return Err(Error::invalid(
                "stiffness.model",
                format!("{:?}", self.stiffness.model),
                "tooth faults need the tooth-resolved potential energy method",
                "potential_energy",
            ));
        };
        let faults = self.fault_list(pair)?;
        let resolved = crate::stiffness::faults::ToothResolved::build(
            direct,
            (**tables).clone(),
            &faults,
            self.stiffness.table_nodes,
        )?;
        Ok(match resolved {
            Some(r) => MeshStiffness {
                shape: StiffnessShape::ToothResolved(Box::new(r)),
                ..model
            },
            None => model,
        })
    }

    /// The `[[faults]]` as the stiffness model's faults (SI), each checked
    /// against the face width.
    fn fault_list(&self, pair: &GearPair) -> Result<Vec<crate::stiffness::faults::ToothFault>> {
        self.faults
            .iter()
            .enumerate()
            .map(|(i, f)| f.to_fault(i, pair.face_width))
            .collect()
    }

    /// `ste` with the per-tooth profile errors of `[[faults]]` added
    /// ([`crate::stiffness::faults::profile_error_ste`]), or `ste` itself when there are none.
    fn with_profile_errors(
        &self,
        ste: StaticTransmissionError,
        stiffness: &MeshStiffness,
        pair: &GearPair,
        speed: f64,
    ) -> Result<StaticTransmissionError> {
        use crate::stiffness::faults::{profile_error_ste, FaultKind};
        let faults = self.fault_list(pair)?;
        let Some(index) = faults
            .iter()
            .position(|f| matches!(f.kind, FaultKind::ProfileError { .. }) && !f.is_null())
        else {
            return Ok(ste);
        };
        for (i, f) in faults.iter().enumerate() {
            f.validate(
                &pair.pinion,
                &pair.gear,
                pair.face_width,
                &format!("faults[{i}]"),
            )?;
        }
        let (tables, resolved) = match &stiffness.shape {
            StiffnessShape::PotentialEnergy(t) => (&**t, None),
            StiffnessShape::ToothResolved(r) => (r.healthy(), Some(&**r)),
            _ => return Err(Error::invalid(
                format!("faults[{index}].kind"),
                "profile_error",
                "per-tooth profile errors are weighted by the pairs' potential-energy stiffness",
                "stiffness.model = \"potential_energy\"",
            )),
        };
        Ok(profile_error_ste(
            tables,
            resolved,
            [&pair.pinion, &pair.gear],
            &faults,
            speed,
            &ste,
            64,
        )?
        .unwrap_or(ste))
    }

    /// The static transmission error of `[ste]`; `mesh_frequency` (rad/s)
    /// is that of the harmonic model's harmonics.
    fn ste(&self, mesh_frequency: f64) -> Result<StaticTransmissionError> {
        let c = &self.ste;
        Ok(match c.model {
            SteKind::None => StaticTransmissionError::None,
            SteKind::Harmonic => {
                if c.amplitudes_um.is_empty() || c.amplitudes_um.iter().any(|a| !a.is_finite()) {
                    return Err(Error::invalid(
                        "ste.amplitudes_um",
                        format!("{:?}", c.amplitudes_um),
                        "the harmonic model needs finite amplitudes, one per mesh harmonic",
                        "a list of finite amplitudes (um)",
                    ));
                }
                if !c.phases_deg.is_empty() && c.phases_deg.len() != c.amplitudes_um.len() {
                    return Err(Error::invalid(
                        "ste.phases_deg",
                        format!("{:?}", c.phases_deg),
                        format!(
                            "{} phases for {} amplitudes in ste.amplitudes_um",
                            c.phases_deg.len(),
                            c.amplitudes_um.len()
                        ),
                        "one phase per amplitude, or none (all zero)",
                    ));
                }
                StaticTransmissionError::Harmonic {
                    mesh_frequency,
                    amplitudes: c.amplitudes_um.iter().map(|a| a * 1e-6).collect(),
                    phases: c.phases_deg.iter().map(|p| p.to_radians()).collect(),
                }
            }
            SteKind::Random => {
                let (Some(rms), Some(band), Some(n), Some(seed)) =
                    (c.rms_um, c.band_rad_s, c.components, c.seed)
                else {
                    return Err(Error::invalid(
                        "ste",
                        "random",
                        "the random model needs rms_um, band_rad_s = [lo, hi], components and seed",
                        "all four keys",
                    ));
                };
                StaticTransmissionError::random(rms * 1e-6, band[0], band[1], n, seed)?
            }
            SteKind::Table => {
                let Some(file) = &c.file else {
                    return Err(Error::invalid(
                        "ste.file",
                        "none",
                        "the table model needs `file`",
                        "a CSV file with columns t_s,e_um",
                    ));
                };
                let (t, e) = read_two_column_csv(&self.resolve(file))?;
                StaticTransmissionError::table(t, e.iter().map(|x| x * 1e-6).collect(), c.period_s)?
            }
        })
    }

    /// The dynamic model: the pair, its mesh stiffness, `[operating]`,
    /// `[mesh]`, `[supports]`, `[unbalance]` and `[ste]`, checked.
    pub fn model(&self) -> Result<GearPairModel> {
        self.build_model().map_err(|e| self.in_file(e))
    }

    fn build_model(&self) -> Result<GearPairModel> {
        let op = need(&self.operating, "operating")?;
        let mesh = need(&self.mesh, "mesh")?;
        let sup = need(&self.supports, "supports")?;
        let pair = GearPair::new(&self.pair_spec())?;
        let (stiffness, _) = self.build_stiffness(&pair)?;
        let ratio = pair.gear.base_radius / pair.pinion.base_radius;
        let wp = op.pinion_speed_rad_s;
        let tp = op.drive_torque_n_m;
        if !wp.is_finite() {
            return Err(Error::invalid(
                "operating.pinion_speed_rad_s",
                wp,
                "is not a finite number",
                "finite values (rad/s)",
            ));
        }
        for (gear, u) in [
            ("pinion", &self.unbalance.pinion),
            ("gear", &self.unbalance.gear),
        ] {
            if !u.phase_deg.is_finite() {
                return Err(Error::invalid(
                    format!("unbalance.{gear}.phase_deg"),
                    u.phase_deg,
                    "is not a finite number",
                    "finite values (deg)",
                ));
            }
        }
        if let Some(wg) = op.gear_speed_rad_s {
            // The gears of an external pair turn in opposite senses.
            if wp != 0.0 && wg.is_finite() && wg * wp >= 0.0 {
                return Err(Error::invalid(
                    "operating.gear_speed_rad_s",
                    wg,
                    format!(
                        "turns in the sense of the pinion (pinion_speed_rad_s = {wp}): \
                         the gears of an external pair turn in opposite senses"
                    ),
                    format!(
                        "a speed of the sign opposite to {wp}, nominally {}",
                        -wp / ratio
                    ),
                ));
            }
        }
        let ste = self.ste(wp.abs() * pair.pinion.teeth as f64)?;
        let planned = match &op.speed_profile {
            Some(sp) => super::profile::speed_profile(sp, wp)?,
            None => None,
        };
        let speed_profile = planned.is_some();
        let with_errors = self.with_profile_errors(ste.clone(), &stiffness, &pair, wp)?;
        if speed_profile && with_errors != ste {
            // The tooth-to-tooth error is tabulated in time at the nominal speed.
            return Err(Error::invalid(
                "operating.speed_profile",
                "a speed profile",
                "per-tooth profile errors are tabulated against time at a constant speed",
                "a constant speed with `profile_error` faults",
            ));
        }
        let ste = with_errors;
        let mut params = SystemParams {
            pair,
            stiffness,
            mesh_law: mesh.law,
            mesh_damping_ratio: mesh.damping_ratio,
            tensile: mesh
                .tensile
                .unwrap_or(crate::model::Tensile::default_for(mesh.law)),
            half_backlash: mesh.half_backlash_um * 1e-6,
            supports: [sup.pinion.to_support(), sup.gear.to_support()],
            unbalance: [
                self.unbalance.pinion.to_unbalance(),
                self.unbalance.gear.to_unbalance(),
            ],
            gravity: op.gravity_m_s2,
            drive_torque: tp,
            load_torque: op.load_torque_n_m.unwrap_or(tp * ratio),
            speeds: [wp, op.gear_speed_rad_s.unwrap_or(-wp / ratio)],
            speed_profile: None,
            ste,
            mesh_enabled: true,
        };
        params.speed_profile = match planned {
            None => None,
            Some(Planned::Speed(profile)) => Some(profile),
            Some(Planned::Torque(times, torques)) => {
                // The pair's inertia (J_eq) from the model at constant speed.
                let inertia = GearPairModel::new(params.clone())?.drive_inertia();
                Some(super::profile::torque_speeds(
                    (&times, &torques),
                    wp,
                    tp,
                    inertia,
                )?)
            }
        };
        GearPairModel::new(params)
    }

    /// The integration settings of `[integrator]`, checked by
    /// [`Settings::validate`]. With `adaptive_tolerance_m`, `dt_s` is the
    /// largest step and the settings' `dt` the output interval.
    pub fn settings(&self) -> Result<Settings> {
        self.build_settings().map_err(|e| self.in_file(e))
    }

    fn build_settings(&self) -> Result<Settings> {
        let int = need(&self.integrator, "integrator")?;
        let method = match int.method {
            MethodKind::Newmark => Method::default(),
            MethodKind::GeneralizedAlpha => Method::GeneralizedAlpha {
                rho_inf: int.rho_inf.ok_or_else(|| {
                    Error::invalid(
                        "integrator.rho_inf",
                        "none",
                        "generalized_alpha needs rho_inf",
                        "0 to 1",
                    )
                })?,
            },
        };
        let fixed = Settings {
            dt: int.dt_s,
            duration: int.duration_s,
            method,
            newton_tolerance: int.newton_tolerance_m.unwrap_or(DEFAULT_NEWTON_TOLERANCE),
            kernel: int.kernel,
            ..Settings::default()
        };
        fixed.validate()?;
        let dt = int.dt_s;
        let k = int.output_interval_s / dt;
        if !(k.is_finite() && k >= 0.999_999) || (k - k.round()).abs() > 1e-6 * k.max(1.0) {
            return Err(Error::invalid(
                "integrator.output_interval_s",
                int.output_interval_s,
                "not a whole multiple of the step",
                format!("a whole multiple of dt_s = {dt:e} (at least dt_s)"),
            ));
        }
        let Some(tolerance) = int.adaptive_tolerance_m else {
            return Ok(Settings {
                record_every: k.round() as u64,
                progress_every: (fixed.steps() / 1000).max(1000),
                ..fixed
            });
        };
        // The adaptive steps' own keys, which `Settings::validate` does not see.
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(Error::invalid(
                "integrator.adaptive_tolerance_m",
                tolerance,
                "must be finite and > 0",
                "finite values > 0",
            ));
        }
        let dt_min = int.dt_min_s.unwrap_or(1e-9);
        if !(dt_min.is_finite() && dt_min > 0.0 && dt_min <= dt) {
            return Err(Error::invalid(
                "integrator.dt_min_s",
                dt_min,
                "must be > 0 and at most dt_s",
                format!("values in (0, {dt:e}]"),
            ));
        }
        // Adaptive: dt becomes the output interval, recorded at every step of it.
        let adaptive = Settings {
            dt: int.output_interval_s,
            record_every: 1,
            progress_every: 1000,
            adaptive: Some(Adaptive {
                tolerance,
                dt_min,
                dt_max: dt,
            }),
            ..fixed
        };
        adaptive.validate()?;
        Ok(adaptive)
    }

    /// The initial condition of `integrator.initial`.
    pub fn initial_condition(&self) -> Result<InitialCondition> {
        self.build_initial().map_err(|e| self.in_file(e))
    }

    fn build_initial(&self) -> Result<InitialCondition> {
        let int = need(&self.integrator, "integrator")?;
        Ok(match int.initial {
            InitialKind::Static => InitialCondition::StaticEquilibrium,
            InitialKind::Zero => InitialCondition::Zero,
            InitialKind::Given => InitialCondition::Given {
                u: int.initial_u.ok_or_else(|| {
                    Error::invalid(
                        "integrator.initial_u",
                        "none",
                        "`given` needs initial_u",
                        "6 values (m and rad)",
                    )
                })?,
                v: int.initial_v.unwrap_or([0.0; 6]),
            },
        })
        .and_then(|initial| {
            // A non-finite start is refused here, before a run opens any file.
            if let InitialCondition::Given { u, v } = &initial {
                for (key, x) in [("integrator.initial_u", u), ("integrator.initial_v", v)] {
                    if let Some(i) = x.iter().position(|x| !x.is_finite()) {
                        return Err(Error::invalid(
                            format!("{key}[{i}]"),
                            format!("{x:?}"),
                            "is not a finite number",
                            "6 finite values (m and rad, or m/s and rad/s)",
                        ));
                    }
                }
            }
            Ok(initial)
        })
    }

    /// Everything a simulation needs: the settings and the initial condition
    /// (checked first, as they are cheap), then the model, and that the
    /// steps resolve its mesh ([`Settings::check_mesh_steps`]).
    pub fn simulation(&self) -> Result<Simulation> {
        let build = || -> Result<Simulation> {
            need(&self.operating, "operating")?;
            need(&self.mesh, "mesh")?;
            need(&self.supports, "supports")?;
            let settings = self.build_settings()?;
            let initial = self.build_initial()?;
            let model = self.build_model()?;
            settings.check_mesh_steps(&model)?;
            Ok(Simulation {
                model,
                settings,
                initial,
            })
        };
        build().map_err(|e| self.in_file(e))
    }
}
