//! What a run is asked to do and what it reports: the scheme ([`Method`]),
//! the settings ([`Settings`], [`Adaptive`], [`Kernel`]), the records and
//! their sink, and the run statistics.

use crate::error::{num, positive, Error, Result};
use crate::model::{GearPairModel, MeshState, Vec6};

/// The time-stepping scheme.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Newmark's method with parameters gamma and beta (1/2 and 1/4: average
    /// acceleration, the paper's "middle point rule").
    Newmark {
        /// gamma.
        gamma: f64,
        /// beta.
        beta: f64,
    },
    /// Generalized-alpha (Chung & Hulbert 1993, eqs. 25 and 27) with spectral radius at infinity rho_inf in [0, 1].
    GeneralizedAlpha {
        /// rho_inf: 1 no numerical damping, 0 the most.
        rho_inf: f64,
    },
}

impl Default for Method {
    fn default() -> Self {
        Method::Newmark {
            gamma: 0.5,
            beta: 0.25,
        }
    }
}

impl Method {
    /// (alpha_m, alpha_f, gamma, beta) of the generalized-alpha family.
    pub fn coefficients(&self) -> (f64, f64, f64, f64) {
        match *self {
            Method::Newmark { gamma, beta } => (0.0, 0.0, gamma, beta),
            Method::GeneralizedAlpha { rho_inf } => {
                let am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
                let af = rho_inf / (rho_inf + 1.0);
                let gamma = 0.5 - am + af;
                let beta = 0.25 * (1.0 - am + af).powi(2);
                (am, af, gamma, beta)
            }
        }
    }

    pub(super) fn validate(&self) -> Result<()> {
        match *self {
            Method::Newmark { gamma, beta } => {
                if !(gamma.is_finite()
                    && beta.is_finite()
                    && gamma >= 0.5
                    && beta >= 0.25 * (gamma + 0.5).powi(2) * 0.999_999_999)
                {
                    return Err(Error::invalid(
                        "integrator.newmark",
                        format!("gamma {gamma}, beta {beta}"),
                        "not unconditionally stable",
                        "gamma >= 1/2 and beta >= (gamma + 1/2)^2 / 4",
                    ));
                }
            }
            Method::GeneralizedAlpha { rho_inf } => {
                if !(0.0..=1.0).contains(&rho_inf) {
                    return Err(Error::invalid(
                        "integrator.rho_inf",
                        rho_inf,
                        "out of range",
                        "0 to 1",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Time step (s).
    pub dt: f64,
    /// Simulated duration (s).
    pub duration: f64,
    /// The scheme.
    pub method: Method,
    /// Record every k-th step (0: record nothing but the statistics).
    pub record_every: u64,
    /// Newton stops when the displacement correction is below this (m; rotations times r_b).
    pub newton_tolerance: f64,
    /// Newton iterations allowed per step.
    pub max_newton_iterations: u32,
    /// A translation or mesh deflection beyond this (m) stops the run as a runaway.
    pub runaway_limit: f64,
    /// Call the sink's progress hook every this many steps.
    pub progress_every: u64,
    /// Error-controlled steps with event location instead of fixed steps; `dt`
    /// then only sets the output interval (dt * record_every).
    pub adaptive: Option<Adaptive>,
    /// Which implementation takes the fixed steps (the specialised kernel by default).
    pub kernel: Kernel,
}

/// The default of [`Settings::newton_tolerance`] (m): ten times below the
/// 1e-12 m to which geardyn prints amplitudes (six decimals of a micrometre)
/// and far below the error of the steps themselves (4e-11 m between the paper's
/// Table 3 at dt = 1e-7 and at 1e-9). Newton converges quadratically, so what
/// remains after a correction of this size is smaller still.
pub const DEFAULT_NEWTON_TOLERANCE: f64 = 1e-13;

impl Default for Settings {
    fn default() -> Self {
        Settings {
            dt: 1e-9,
            duration: 0.125,
            method: Method::default(),
            record_every: 1000,
            newton_tolerance: DEFAULT_NEWTON_TOLERANCE,
            max_newton_iterations: 30,
            runaway_limit: 1e-3,
            progress_every: 1_000_000,
            adaptive: None,
            kernel: Kernel::default(),
        }
    }
}

impl Settings {
    /// Number of steps: duration / dt, rounded.
    pub fn steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }

    /// Checks every setting (also done by [`simulate`](super::simulate)).
    pub fn validate(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::invalid(
                "integrator.dt_s",
                self.dt,
                "must be finite and > 0",
                "finite values > 0",
            ));
        }
        if !(self.duration.is_finite() && self.duration >= self.dt) {
            return Err(Error::invalid(
                "integrator.duration_s",
                self.duration,
                "must be finite and at least one step long",
                format!(">= dt = {}", self.dt),
            ));
        }
        if self.steps() > 1_000_000_000_000 {
            return Err(Error::invalid(
                "integrator.dt_s",
                self.dt,
                "more than 1e12 steps",
                "duration/dt <= 1e12",
            ));
        }
        positive("integrator.newton_tolerance_m", self.newton_tolerance)?;
        if self.max_newton_iterations == 0 {
            return Err(Error::invalid(
                "integrator.max_newton_iterations",
                0,
                "must be at least 1",
                ">= 1",
            ));
        }
        positive("integrator.runaway_limit_m", self.runaway_limit)?;
        self.method.validate()
    }

    /// Checks that the steps resolve `model`'s mesh: a fixed step (or the
    /// adaptive steps' largest) of at most 1/[`MIN_STEPS_PER_MESH_PERIOD`] of
    /// the mesh period 2 pi / (z_p Omega_p) at the highest pinion speed (of
    /// the speed profile, where there is one). Coarser steps jump over the
    /// changes between single and double tooth contact and the mesh
    /// frequency's harmonics: their results would be aliased, not merely
    /// inaccurate. A model without a mesh passes.
    pub fn check_mesh_steps(&self, model: &GearPairModel) -> Result<()> {
        let p = &model.params;
        if !p.mesh_enabled {
            return Ok(());
        }
        let top = match &p.speed_profile {
            Some(profile) => profile.speed_range().1.abs().max(p.speeds[0].abs()),
            None => p.speeds[0].abs(),
        };
        let period = 2.0 * std::f64::consts::PI / (p.pair.pinion.teeth as f64 * top);
        let step = self.adaptive.map_or(self.dt, |a| a.dt_max);
        if step * MIN_STEPS_PER_MESH_PERIOD <= period {
            return Ok(());
        }
        let n = MIN_STEPS_PER_MESH_PERIOD;
        let per = period / step;
        let per = if per >= 0.01 {
            format!("{per:.2}")
        } else {
            format!("{per:.1e}")
        };
        Err(Error::invalid(
            "integrator.dt_s",
            step,
            format!(
                "{per} steps per mesh period at the highest pinion speed, {} rad/s (mesh \
                 period 2 pi / (z_p Omega_p) = {period:.4e} s): the contact changes and the \
                 mesh harmonics need at least {n}",
                num(top)
            ),
            format!("dt_s <= {:.4e} s (or a lower speed)", period / n),
        ))
    }
}

/// The fewest steps per mesh period [`Settings::check_mesh_steps`] allows.
pub const MIN_STEPS_PER_MESH_PERIOD: f64 = 8.0;

/// One recorded instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// Time (s).
    pub t: f64,
    /// Displacements (m, rad).
    pub u: Vec6,
    /// Velocity perturbations (m/s, rad/s).
    pub v: Vec6,
    /// Mesh state.
    pub mesh: MeshState,
}

impl Record {
    /// The names of the recorded channels, with their units, in the order of
    /// [`Record::values`]: the names of the columns of `response.csv` and of
    /// the arrays of `response.npz`.
    pub const CHANNELS: [&'static str; 20] = [
        "t_s",
        "x_p_m",
        "y_p_m",
        "phi_p_rad",
        "x_g_m",
        "y_g_m",
        "phi_g_rad",
        "vx_p_m_s",
        "vy_p_m_s",
        "wphi_p_rad_s",
        "vx_g_m_s",
        "vy_g_m_s",
        "wphi_g_rad_s",
        "dte_m",
        "mesh_force_n",
        "k_mesh_n_per_m",
        "contact",
        "centre_distance_m",
        "pressure_angle_rad",
        "half_backlash_m",
    ];

    /// The channels' values ([`Record::CHANNELS`]); `contact` as its code
    /// (1 drive flanks, 0 separated, -1 coast flanks).
    pub fn values(&self) -> [f64; 20] {
        let (u, v, m) = (&self.u, &self.v, &self.mesh);
        [
            self.t,
            u[0],
            u[1],
            u[2],
            u[3],
            u[4],
            u[5],
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
            v[5],
            m.dte,
            m.force,
            m.stiffness,
            m.contact.code() as f64,
            m.centre_distance,
            m.pressure_angle,
            m.backlash,
        ]
    }

    /// The first channel whose value is not finite, if any.
    pub fn non_finite_channel(&self) -> Option<&'static str> {
        let v = self.values();
        (0..v.len())
            .find(|&i| !v[i].is_finite())
            .map(|i| Self::CHANNELS[i])
    }
}

/// Where records go while a run proceeds.
pub trait RecordSink {
    /// Takes one record; an error stops the run (for example a full disk).
    fn record(&mut self, r: &Record) -> Result<()>;
    /// Progress hook: `done` of `total` steps.
    fn progress(&mut self, _done: u64, _total: u64) {}
}

impl RecordSink for Vec<Record> {
    fn record(&mut self, r: &Record) -> Result<()> {
        self.push(*r);
        Ok(())
    }
}

/// Statistics of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Steps taken.
    pub steps: u64,
    /// Newton iterations over all steps.
    pub newton_iterations: u64,
    /// Most Newton iterations in one step.
    pub max_newton_iterations: u32,
    /// Transitions from contact to separation.
    pub contact_losses: u64,
    /// Transitions into coast-side contact.
    pub back_contacts: u64,
    /// Records written.
    pub records: u64,
    /// Steps rejected by the error control (adaptive stepping).
    pub rejected_steps: u64,
    /// Steps taken by the specialised kernel ([`Kernel::Specialised`]); the
    /// others went through the reference stepper.
    pub kernel_steps: u64,
    /// Wall time of the integration (s).
    pub wall_time_s: f64,
}

/// Error-controlled stepping with event location (see [`Settings::adaptive`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    /// Local error tolerance on displacements (m; rotations times r_b), per step,
    /// estimated as dt^2 |beta - 1/6| |a_{n+1} - a_n| (Zienkiewicz & Xie 1991).
    pub tolerance: f64,
    /// Smallest step (s): steps that cross a mesh-stiffness jump or a contact
    /// change are shrunk to this (event location).
    pub dt_min: f64,
    /// Largest step (s).
    pub dt_max: f64,
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive {
            tolerance: 1e-12,
            dt_min: 1e-9,
            dt_max: 1e-5,
        }
    }
}

/// Which implementation of the fixed-step integration to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "config",
    derive(serde::Deserialize, serde::Serialize),
    serde(rename_all = "snake_case")
)]
pub enum Kernel {
    /// The specialised kernel where it applies (Newmark, fixed steps, meshing
    /// gears), the reference stepper otherwise.
    #[default]
    Specialised,
    /// Always the reference stepper (the general residual and tangent).
    Reference,
}
