//! Time integration of the gear-pair model: Newmark (average acceleration by
//! default) and generalized-alpha (Chung & Hulbert 1993), with Newton
//! iterations on the tangent at every step, streamed output and static
//! equilibrium initial conditions.

use crate::error::{positive, Error, Result};
use crate::linalg::solve_in_place;
use crate::model::{Contact, GearPairModel, MeshState, Vec6, NDOF};
use std::time::Instant;

mod fast;
pub use fast::{Kernel, LocalGeometry, GEO_DEGREE, GEO_HALF_WIDTH};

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

    fn validate(&self) -> Result<()> {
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

/// How to start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum InitialCondition {
    /// Static equilibrium under the mean load (mean mesh stiffness, torques,
    /// gravity; no unbalance or transmission error), solved by Newton; zero
    /// velocities relative to the nominal speeds.
    #[default]
    StaticEquilibrium,
    /// All displacements and velocity perturbations zero.
    Zero,
    /// Given displacements and velocity perturbations.
    Given {
        /// Displacements.
        u: Vec6,
        /// Velocity perturbations.
        v: Vec6,
    },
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
/// remains after a correction of this size is smaller still. (It was 1e-15 m:
/// at dt = 1e-7 that took a second iteration in about nine steps of ten, which
/// changed no printed figure of the paper's reproduction, designs of
/// experiments or sweeps; see docs/benchmarks.md.)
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

    /// Checks every setting (also done by [`simulate`]).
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
}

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

fn rotation_weights(model: &GearPairModel) -> Vec6 {
    let rb = model.base_radii();
    [1.0, 1.0, rb[0], 1.0, 1.0, rb[1]]
}

/// Static equilibrium under the mean load: supports, gravity, torques and the
/// drive-flank mesh force with the mean mesh stiffness; the pinion angle is the
/// reference (phi_p = 0). Errors if the torques do not balance through the ratio.
pub fn static_equilibrium(model: &GearPairModel) -> Result<Vec6> {
    let p = &model.params;
    let rb = model.base_radii();
    let quiet = model.without_excitation();
    let zero = [0.0; NDOF];
    let (ks, _) = model.support_matrices();
    let (k_mean, balance_torque) = if p.mesh_enabled {
        let (_, _, k_mean) = p.stiffness.extremes(p.pair.centre_distance, 4096);
        (k_mean, p.drive_torque * rb[1] / rb[0])
    } else {
        (0.0, 0.0)
    };
    let tol_t = 1e-9 * (p.load_torque.abs() + balance_torque.abs()).max(1e-12);
    if (p.load_torque - balance_torque).abs() > tol_t || (!p.mesh_enabled && p.drive_torque != 0.0)
    {
        return Err(Error::invalid(
            "load_torque",
            p.load_torque,
            "the torques do not balance through the gear ratio, so there is no static equilibrium",
            format!("T_g = T_p r_bg / r_bp = {balance_torque:.6} N m"),
        ));
    }
    let mut u = [0.0; NDOF];
    for i in [0usize, 1, 3, 4] {
        let m = model.masses()[i / 3];
        let g = p.gravity[i % 3];
        if ks[i] > 0.0 {
            u[i] = m * g / ks[i];
        } else if g != 0.0 {
            return Err(Error::invalid(
                "supports",
                0.0,
                format!(
                    "{} has no support stiffness against gravity",
                    crate::model::DOF_NAMES[i]
                ),
                "a support stiffness > 0 in every direction gravity acts",
            ));
        }
    }
    if !p.mesh_enabled {
        return Ok(u);
    }
    // Start in drive contact: the rotation takes up the backlash and the mean deflection.
    u[5] = (p.half_backlash + p.drive_torque.abs() / rb[0] / k_mean) / rb[1];
    let weights = rotation_weights(model);
    let unknowns = [0usize, 1, 3, 4, 5];
    let f_mean = p.drive_torque / rb[0];
    for _iter in 0..100 {
        let mut r = [0.0; NDOF];
        let mut ms = quiet.residual(0.0, &u, &zero, &zero, Some(k_mean), &mut r);
        if ms.contact != Contact::Drive {
            // A step left drive contact: turn the gear back into it.
            u[5] += (ms.backlash + f_mean / k_mean - ms.dte) / rb[1];
            ms = quiet.residual(0.0, &u, &zero, &zero, Some(k_mean), &mut r);
        }
        let mut jac = [[0.0; 5]; 5];
        let mut rhs = [0.0; 5];
        for (a, &i) in unknowns.iter().enumerate() {
            rhs[a] = -r[i];
            for (b, &j) in unknowns.iter().enumerate() {
                let mut kij = if i == j { ks[i] } else { 0.0 };
                if ms.contact != Contact::Separated {
                    kij += k_mean * ms.grad[i] * ms.grad_h[j];
                }
                jac[a][b] = kij;
            }
        }
        if !solve_in_place(&mut jac, &mut rhs) {
            return Err(Error::invalid(
                "supports",
                0.0,
                "the static stiffness is singular (a translation without support, or no mesh contact)",
                "support stiffness > 0",
            ));
        }
        let mut corr: f64 = 0.0;
        for (a, &i) in unknowns.iter().enumerate() {
            u[i] += rhs[a];
            corr = corr.max((rhs[a] * weights[i]).abs());
        }
        if corr < 1e-16 {
            return Ok(u);
        }
    }
    Err(Error::StaticEquilibrium {
        reason: "no convergence in 100 Newton iterations".into(),
        state: u,
    })
}

/// The initial displacements and velocity perturbations.
pub fn initial_state(model: &GearPairModel, ic: &InitialCondition) -> Result<(Vec6, Vec6)> {
    match ic {
        InitialCondition::StaticEquilibrium => Ok((static_equilibrium(model)?, [0.0; NDOF])),
        InitialCondition::Zero => Ok(([0.0; NDOF], [0.0; NDOF])),
        InitialCondition::Given { u, v } => {
            if u.iter().chain(v.iter()).any(|x| !x.is_finite()) {
                return Err(Error::invalid(
                    "initial",
                    format!("{u:?} {v:?}"),
                    "non-finite initial state",
                    "finite values",
                ));
            }
            Ok((*u, *v))
        }
    }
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

/// One accepted or tried step.
struct StepOut {
    u: Vec6,
    v: Vec6,
    a: Vec6,
    ms: MeshState,
    iters: u32,
}

/// The per-run constants of the scheme.
struct Stepper<'a> {
    model: &'a GearPairModel,
    am: f64,
    af: f64,
    gamma: f64,
    beta: f64,
    ks: Vec6,
    cs: Vec6,
    mass_diag: Vec6,
    weights: Vec6,
    tol: f64,
    max_iter: u32,
}

impl<'a> Stepper<'a> {
    fn new(model: &'a GearPairModel, settings: &Settings) -> Self {
        let (am, af, gamma, beta) = settings.method.coefficients();
        let (ks, cs) = model.support_matrices();
        let m = model.masses();
        let j = model.inertias();
        let me2 = model.unbalance_inertias();
        Stepper {
            mass_diag: [m[0], m[0], j[0] + me2[0], m[1], m[1], j[1] + me2[1]],
            model,
            am,
            af,
            gamma,
            beta,
            ks,
            cs,
            weights: rotation_weights(model),
            tol: settings.newton_tolerance,
            max_iter: settings.max_newton_iterations,
        }
    }

    /// Acceleration from M a = -f(u, v, t).
    fn acceleration(&self, t: f64, u: &Vec6, v: &Vec6, step: u64) -> Result<Vec6> {
        let zero = [0.0; NDOF];
        let mut r = [0.0; NDOF];
        self.model.residual(t, u, v, &zero, None, &mut r);
        let mut a = r.map(|x| -x);
        let mut m = self.model.mass_matrix(t, u);
        if !solve_in_place(&mut m, &mut a) {
            return Err(Error::Singular {
                matrix: "mass matrix",
                time: t,
                step,
                state: *u,
            });
        }
        Ok(a)
    }

    /// One step of size dt from (t0, u, v, a), Newton on a_{n+1}.
    fn step(&self, t0: f64, dt: f64, u: &Vec6, v: &Vec6, a: &Vec6, step: u64) -> Result<StepOut> {
        let (am, af, gamma, beta) = (self.am, self.af, self.gamma, self.beta);
        let (cm, cf) = (1.0 - am, 1.0 - af);
        let ck = beta * dt * dt;
        let cg = gamma * dt;
        let tf = t0 + cf * dt;
        let t1 = t0 + dt;
        let mut a1 = *a;
        let mut u1 = [0.0; NDOF];
        let mut v1 = [0.0; NDOF];
        let mut r = [0.0; NDOF];
        let mut iters = 0u32;
        let mut ms;
        loop {
            iters += 1;
            let mut uf = [0.0; NDOF];
            let mut vf = [0.0; NDOF];
            let mut amix = [0.0; NDOF];
            for i in 0..NDOF {
                u1[i] = u[i] + dt * v[i] + dt * dt * ((0.5 - beta) * a[i] + beta * a1[i]);
                v1[i] = v[i] + dt * ((1.0 - gamma) * a[i] + gamma * a1[i]);
                uf[i] = cf * u1[i] + af * u[i];
                vf[i] = cf * v1[i] + af * v[i];
                amix[i] = cm * a1[i] + am * a[i];
            }
            ms = self.model.residual(tf, &uf, &vf, &amix, None, &mut r);
            let delta = self
                .solve_tangent(tf, &uf, &ms, cm, cf, cg, ck, &r)
                .ok_or_else(|| Error::Singular {
                    matrix: "Newton tangent",
                    time: t1,
                    step,
                    state: *u,
                })?;
            let mut corr: f64 = 0.0;
            for i in 0..NDOF {
                a1[i] += delta[i];
                corr = corr.max((ck * delta[i] * self.weights[i]).abs());
            }
            if !corr.is_finite() {
                return Err(Error::NonFinite {
                    quantity: "Newton correction".into(),
                    time: t1,
                    step,
                    state: *u,
                });
            }
            if corr <= self.tol {
                break;
            }
            if iters >= self.max_iter {
                return Err(Error::NewtonNotConverged {
                    time: t1,
                    step,
                    iterations: iters,
                    correction: corr,
                    residual: r.iter().fold(0.0, |m: f64, x| m.max(x.abs())),
                    state: *u,
                });
            }
        }
        for i in 0..NDOF {
            u1[i] = u[i] + dt * v[i] + dt * dt * ((0.5 - beta) * a[i] + beta * a1[i]);
            v1[i] = v[i] + dt * ((1.0 - gamma) * a[i] + gamma * a1[i]);
        }
        if u1.iter().chain(v1.iter()).any(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                quantity: "state".into(),
                time: t1,
                step,
                state: u1,
            });
        }
        Ok(StepOut {
            u: u1,
            v: v1,
            a: a1,
            ms,
            iters,
        })
    }

    /// Solves S delta = -r in O(n) for the tangent
    /// S = A + w g g_h^T, A = (1 - a_m) M(u) + (1 - a_f)(gamma dt C_s + beta dt^2 K_s),
    /// w = (1 - a_f)(beta dt^2 k_m + gamma dt c_m) in contact: A is block diagonal
    /// with one arrow-shaped 3 x 3 block per gear (the unbalance couples x and y
    /// to the rotation only), solved by eliminating the translations; the rank-one
    /// mesh term by Sherman-Morrison.
    #[allow(clippy::too_many_arguments)]
    fn solve_tangent(
        &self,
        t: f64,
        u: &Vec6,
        ms: &MeshState,
        cm: f64,
        cf: f64,
        cg: f64,
        ck: f64,
        r: &Vec6,
    ) -> Option<Vec6> {
        let p = &self.model.params;
        let me = self.model.unbalance_moments();
        let mut d = [0.0; NDOF];
        for i in 0..NDOF {
            d[i] = cm * self.mass_diag[i] + cf * (ck * self.ks[i] + cg * self.cs[i]);
        }
        if me == [0.0; 2] {
            // No unbalance: A is diagonal.
            let mut dinv = [0.0; NDOF];
            for i in 0..NDOF {
                if d[i] == 0.0 || !d[i].is_finite() {
                    return None;
                }
                dinv[i] = 1.0 / d[i];
            }
            let mut x = [0.0; NDOF];
            for i in 0..NDOF {
                x[i] = -r[i] * dinv[i];
            }
            if ms.contact != Contact::Separated {
                let w = cf * (ck * ms.stiffness + cg * ms.damping);
                let (mut gx, mut gy) = (0.0, 0.0);
                for i in 0..NDOF {
                    gx += ms.grad_h[i] * x[i];
                    gy += ms.grad_h[i] * ms.grad[i] * dinv[i];
                }
                let den = 1.0 + w * gy;
                if den == 0.0 || !den.is_finite() {
                    return None;
                }
                let f = w * gx / den;
                for i in 0..NDOF {
                    x[i] -= f * ms.grad[i] * dinv[i];
                }
            }
            return Some(x);
        }
        // Arrow couplings (x-th, y-th) per gear.
        let mut pq = [[0.0; 2]; 2];
        for k in 0..2 {
            if me[k] != 0.0 {
                let th = p.speeds[k] * t + u[3 * k + 2] + p.unbalance[k].phase;
                let (s, c) = th.sin_cos();
                pq[k] = [-cm * me[k] * s, cm * me[k] * c];
            }
        }
        let arrow = |b: &Vec6| -> Option<Vec6> {
            let mut x = [0.0; NDOF];
            for k in 0..2 {
                let o = 3 * k;
                let [pp, qq] = pq[k];
                let (dx, dy, dz) = (d[o], d[o + 1], d[o + 2]);
                let schur = dz - pp * pp / dx - qq * qq / dy;
                if dx == 0.0 || dy == 0.0 || schur == 0.0 || !schur.is_finite() {
                    return None;
                }
                let z = (b[o + 2] - pp * b[o] / dx - qq * b[o + 1] / dy) / schur;
                x[o] = (b[o] - pp * z) / dx;
                x[o + 1] = (b[o + 1] - qq * z) / dy;
                x[o + 2] = z;
            }
            Some(x)
        };
        let mut x = arrow(&r.map(|v| -v))?;
        if ms.contact != Contact::Separated {
            let w = cf * (ck * ms.stiffness + cg * ms.damping);
            let ag = arrow(&ms.grad)?;
            let gx: f64 = (0..NDOF).map(|i| ms.grad_h[i] * x[i]).sum();
            let gy: f64 = (0..NDOF).map(|i| ms.grad_h[i] * ag[i]).sum();
            let den = 1.0 + w * gy;
            if den == 0.0 || !den.is_finite() {
                return None;
            }
            let f = w * gx / den;
            for i in 0..NDOF {
                x[i] -= f * ag[i];
            }
        }
        Some(x)
    }

    /// Local error estimate of a step (m).
    fn error(&self, dt: f64, a0: &Vec6, a1: &Vec6) -> f64 {
        let c = dt * dt * (self.beta - 1.0 / 6.0).abs();
        (0..NDOF)
            .map(|i| (c * (a1[i] - a0[i]) * self.weights[i]).abs())
            .fold(0.0, f64::max)
    }
}

fn check_runaway(settings: &Settings, out: &StepOut, t: f64, step: u64) -> Result<()> {
    let lim = settings.runaway_limit;
    let u = &out.u;
    if [u[0], u[1], u[3], u[4], out.ms.h]
        .iter()
        .any(|x| x.abs() > lim)
    {
        return Err(Error::Runaway {
            limit: lim,
            time: t,
            step,
            state: *u,
        });
    }
    Ok(())
}

fn count_contact(stats: &mut Stats, last: &mut Contact, now: Contact) {
    if now != *last {
        if now == Contact::Separated {
            stats.contact_losses += 1;
        } else if now == Contact::Back {
            stats.back_contacts += 1;
        }
        *last = now;
    }
}

fn record(
    model: &GearPairModel,
    t: f64,
    u: &Vec6,
    v: &Vec6,
    stats: &mut Stats,
    sink: &mut dyn RecordSink,
) -> Result<()> {
    let mesh = model.mesh_state(t, u, v, None);
    sink.record(&Record {
        t,
        u: *u,
        v: *v,
        mesh,
    })?;
    stats.records += 1;
    Ok(())
}

/// The state (u, v, a) at t = 0 and its contact: the initial condition and
/// the acceleration from M a = -f(u, v, 0).
fn start(
    model: &GearPairModel,
    stepper: &Stepper,
    ic: &InitialCondition,
) -> Result<(fast::State, Contact)> {
    let (u, v) = initial_state(model, ic)?;
    let a = stepper.acceleration(0.0, &u, &v, 0)?;
    Ok(((u, v, a), model.mesh_state(0.0, &u, &v, None).contact))
}

/// Integrates `model` from the initial condition, streaming records to `sink`:
/// fixed steps of `settings.dt`, or error-controlled steps with event location
/// when `settings.adaptive` is set.
pub fn simulate(
    model: &GearPairModel,
    settings: &Settings,
    ic: &InitialCondition,
    sink: &mut dyn RecordSink,
) -> Result<Stats> {
    settings.validate()?;
    if let Some(ad) = settings.adaptive {
        return simulate_adaptive(model, settings, &ad, ic, sink);
    }
    let clock = Instant::now();
    let dt = settings.dt;
    let n_steps = settings.steps();
    let stepper = Stepper::new(model, settings);
    let ((mut u, mut v, mut a), mut last_contact) = start(model, &stepper, ic)?;
    let mut stats = Stats::default();
    if settings.record_every > 0 {
        record(model, 0.0, &u, &v, &mut stats, sink)?;
    }
    if let Some(mut kernel) = fast::FastNewmark::new(model, settings, &stepper, &u) {
        kernel.run(fast::Run {
            settings,
            stepper: &stepper,
            state: (&mut u, &mut v, &mut a),
            stats: &mut stats,
            last_contact: &mut last_contact,
            sink,
            n_steps,
        })?;
        sink.progress(n_steps, n_steps);
        stats.wall_time_s = clock.elapsed().as_secs_f64();
        return Ok(stats);
    }
    for n in 0..n_steps {
        let t0 = n as f64 * dt;
        let t1 = (n + 1) as f64 * dt;
        let out = stepper.step(t0, t1 - t0, &u, &v, &a, n + 1)?;
        stats.newton_iterations += out.iters as u64;
        stats.max_newton_iterations = stats.max_newton_iterations.max(out.iters);
        check_runaway(settings, &out, t1, n + 1)?;
        count_contact(&mut stats, &mut last_contact, out.ms.contact);
        u = out.u;
        v = out.v;
        a = out.a;
        stats.steps = n + 1;
        if settings.record_every > 0 && (n + 1) % settings.record_every == 0 {
            record(model, t1, &u, &v, &mut stats, sink)?;
        }
        if settings.progress_every > 0 && (n + 1) % settings.progress_every == 0 {
            sink.progress(n + 1, n_steps);
        }
    }
    sink.progress(n_steps, n_steps);
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(stats)
}

/// Integrates several models with the same settings, each from its own
/// initial condition into its own sink, with the results of [`simulate`] bit
/// for bit: at fixed Newmark steps, models whose kernels can share a batch
/// (the same mesh law and stiffness tables; speeds, supports, loads, unbalance
/// and transmission error may differ) are stepped up to four at a time, one
/// per lane of the kernel's four-lane arithmetic (AVX registers, where the
/// processor has AVX and FMA); the rest one by one.
/// Each result is that model's own; a failing model does not stop the others.
/// The wall time of a batch is reported for each of its models.
pub fn simulate_batch(
    models: &[&GearPairModel],
    settings: &Settings,
    ics: &[InitialCondition],
    sinks: &mut [&mut dyn RecordSink],
) -> Vec<Result<Stats>> {
    let n = models.len();
    if ics.len() != n || sinks.len() != n {
        let e = || {
            Error::invalid(
                "simulate_batch",
                format!(
                    "{n} models, {} initial conditions, {} sinks",
                    ics.len(),
                    sinks.len()
                ),
                "one initial condition and one sink per model",
                "equal lengths",
            )
        };
        return (0..n).map(|_| Err(e())).collect();
    }
    if let Err(e) = settings.validate() {
        return (0..n).map(|_| Err(e.clone())).collect();
    }
    let mut results: Vec<Option<Result<Stats>>> = (0..n).map(|_| None).collect();
    // Group the models that can share a batch, in order, four at a time.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let steppers: Vec<Stepper> = models.iter().map(|m| Stepper::new(m, settings)).collect();
    let mut starts: Vec<Option<(fast::State, Contact)>> = (0..n).map(|_| None).collect();
    let mut kernels: Vec<Option<fast::FastNewmark>> = (0..n).map(|_| None).collect();
    for i in 0..n {
        // (A model that cannot start runs alone, which reports why.)
        let Ok(begin) = start(models[i], &steppers[i], &ics[i]) else {
            continue;
        };
        let Some(k) = fast::FastNewmark::new(models[i], settings, &steppers[i], &begin.0 .0) else {
            continue;
        };
        starts[i] = Some(begin);
        let fits = |g: &Vec<usize>| {
            g.len() < 4
                && kernels[g[0]]
                    .as_ref()
                    .is_some_and(|first| first.batches_with(&k))
        };
        match groups.iter_mut().find(|g| fits(g)) {
            Some(members) => members.push(i),
            None => groups.push(vec![i]),
        }
        kernels[i] = Some(k);
    }
    for members in &groups {
        if members.len() < 2 || !fast::batches_available() {
            continue;
        }
        let clock = Instant::now();
        let mut lanes: Vec<fast::FastNewmark> = Vec::with_capacity(4);
        let mut states: Vec<fast::State> = Vec::with_capacity(4);
        let mut io: Vec<fast::LaneIo> = Vec::with_capacity(4);
        let mut null = [Discard, Discard, Discard];
        let mut extra = null.iter_mut();
        // Borrow each member's sink once; padded lanes repeat the first member.
        let mut member_sinks: Vec<Option<&mut dyn RecordSink>> =
            sinks.iter_mut().map(|s| Some(&mut **s)).collect();
        for slot in 0..4 {
            let (i, real) = match members.get(slot) {
                Some(&i) => (i, true),
                None => (members[0], false),
            };
            let (state, last) = starts[i].expect("grouped models have a start");
            let mut stats = Stats::default();
            let sink: &mut dyn RecordSink = if real {
                member_sinks[i].take().expect("each model is in one group")
            } else {
                extra.next().expect("at most three padded lanes")
            };
            let mut result = Ok(());
            if real && settings.record_every > 0 {
                result = record(models[i], 0.0, &state.0, &state.1, &mut stats, sink);
            }
            lanes.push(kernels[i].clone().expect("grouped models have a kernel"));
            states.push(state);
            io.push(fast::LaneIo {
                stepper: &steppers[i],
                stats,
                last,
                live: result.is_ok(),
                result,
                sink,
                parked: false,
            });
        }
        let n_steps = settings.steps();
        fast::run_lanes::<fast::X4>(&mut lanes, &mut io, &mut states, settings, n_steps);
        let wall = clock.elapsed().as_secs_f64();
        for (slot, o) in io.into_iter().enumerate() {
            let Some(&i) = members.get(slot) else {
                continue;
            };
            let fast::LaneIo {
                stats,
                result,
                sink,
                ..
            } = o;
            results[i] = Some(result.map(|()| {
                sink.progress(n_steps, n_steps);
                let mut st = stats;
                st.wall_time_s = wall;
                st
            }));
        }
    }
    for i in 0..n {
        if results[i].is_none() {
            results[i] = Some(simulate(models[i], settings, &ics[i], &mut *sinks[i]));
        }
    }
    results
        .into_iter()
        .map(|r| r.expect("every model ran"))
        .collect()
}

/// A sink that keeps nothing (the padded lanes of a batch).
struct Discard;

impl RecordSink for Discard {
    fn record(&mut self, _r: &Record) -> Result<()> {
        Ok(())
    }
}

/// Pinion angle that sets the mesh phase (as in [`GearPairModel::mesh_state`]).
fn mesh_angle(model: &GearPairModel, t: f64, u: &Vec6, v: &Vec6) -> (f64, f64, f64) {
    let ms = model.mesh_state(t, u, v, None);
    let p = &model.params;
    let extra = match p.mesh_law {
        crate::model::MeshLaw::Paper => 0.0,
        crate::model::MeshLaw::Exact => {
            ms.psi
                - model
                    .params
                    .pair
                    .window(p.pair.centre_distance)
                    .pressure_angle
        }
    };
    (
        p.speeds[0] * t + u[2] + extra,
        ms.centre_distance,
        p.speeds[0] + v[2],
    )
}

/// Adaptive stepping: the step follows the local error estimate; a step that
/// would cross a window edge of the contact (where k_m jumps) ends just before
/// it, and the edge is crossed with one step of dt_min; a step in which the
/// contact state changes (contact loss, re-contact) is retried with smaller
/// steps down to dt_min. Records fall on multiples of dt * record_every exactly.
fn simulate_adaptive(
    model: &GearPairModel,
    settings: &Settings,
    ad: &Adaptive,
    ic: &InitialCondition,
    sink: &mut dyn RecordSink,
) -> Result<Stats> {
    let clock = Instant::now();
    let (mut u, mut v) = initial_state(model, ic)?;
    let stepper = Stepper::new(model, settings);
    let mut a = stepper.acceleration(0.0, &u, &v, 0)?;
    let mut last_contact = model.mesh_state(0.0, &u, &v, None).contact;
    let mut stats = Stats::default();
    let interval = settings.dt * settings.record_every.max(1) as f64;
    let n_records = (settings.duration / interval).round() as u64;
    let t_end = n_records as f64 * interval;
    if settings.record_every > 0 {
        record(model, 0.0, &u, &v, &mut stats, sink)?;
    }
    let mesh = model.params.stiffness.mesh;
    let mut t = 0.0;
    let mut dt = ad.dt_max.min(interval);
    let mut next_record = 1u64;
    let mut step = 0u64;
    let mut crossing = false;
    while next_record <= n_records {
        let t_rec = next_record as f64 * interval;
        let mut h = dt.min(t_rec - t).max(ad.dt_min.min(t_rec - t));
        // Event location at the window edges: stop just short of the next edge.
        if model.params.mesh_enabled && !crossing {
            let (angle, d, w) = mesh_angle(model, t, &u, &v);
            let ds = mesh.distance_to_next_edge(angle, d);
            let rate = mesh.pinion_base_radius * w.abs();
            if rate > 0.0 {
                let t_edge = ds / rate;
                // Margin for the speed changing within the step.
                let margin = 0.5 * ad.dt_min + 1e-3 * h;
                if t_edge < h + margin {
                    if t_edge > margin + ad.dt_min {
                        h = t_edge - margin;
                    } else {
                        h = ad.dt_min;
                        crossing = true;
                    }
                }
            }
        }
        let h = h.min(t_rec - t);
        step += 1;
        let tiny = h <= ad.dt_min * 1.000_001;
        let out = match stepper.step(t, h, &u, &v, &a, step) {
            Ok(o) => o,
            // Newton may fail when a step is too long for the nonlinearity: retry shorter.
            Err(e) if e.is_step_failure() && !tiny => {
                dt = (0.25 * h).max(ad.dt_min);
                stats.rejected_steps += 1;
                continue;
            }
            Err(e) => return Err(e),
        };
        let err = stepper.error(h, &a, &out.a);
        let contact_changed = out.ms.contact != last_contact;
        if !tiny && !crossing && (err > ad.tolerance || contact_changed) {
            // Reject: shrink (to dt_min at most) and retry.
            let shrink = if contact_changed {
                0.25
            } else {
                (0.9 * (ad.tolerance / err).cbrt()).clamp(0.1, 0.9)
            };
            dt = (h * shrink).max(ad.dt_min);
            stats.rejected_steps += 1;
            continue;
        }
        stats.newton_iterations += out.iters as u64;
        stats.max_newton_iterations = stats.max_newton_iterations.max(out.iters);
        check_runaway(settings, &out, t + h, step)?;
        count_contact(&mut stats, &mut last_contact, out.ms.contact);
        t += h;
        if (t_rec - t).abs() <= 1e-9 * interval {
            t = t_rec;
        }
        u = out.u;
        v = out.v;
        a = out.a;
        stats.steps += 1;
        if crossing {
            // Start the next step from the force after the jump.
            a = stepper.acceleration(t, &u, &v, step)?;
            crossing = false;
        }
        // Next step from the error estimate (cubic in dt).
        let grow = if err > 0.0 {
            (0.9 * (ad.tolerance / err).cbrt()).clamp(0.2, 2.0)
        } else {
            2.0
        };
        dt = (h * grow).clamp(ad.dt_min, ad.dt_max);
        if t >= t_rec {
            if settings.record_every > 0 {
                record(model, t, &u, &v, &mut stats, sink)?;
            }
            next_record += 1;
            if settings.progress_every > 0 {
                let done = (t / t_end * settings.steps() as f64) as u64;
                sink.progress(done, settings.steps());
            }
        }
    }
    sink.progress(settings.steps(), settings.steps());
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(stats)
}

/// [`simulate`] into memory.
pub fn simulate_collect(
    model: &GearPairModel,
    settings: &Settings,
    ic: &InitialCondition,
) -> Result<(Vec<Record>, Stats)> {
    let mut out = Vec::new();
    let stats = simulate(model, settings, ic, &mut out)?;
    Ok((out, stats))
}
