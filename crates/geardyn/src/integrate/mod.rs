//! Time integration of the gear-pair model: Newmark (average acceleration by
//! default) and generalized-alpha (Chung & Hulbert 1993), with Newton
//! iterations on the tangent at every step, streamed output and static
//! equilibrium initial conditions.

use crate::error::{Error, Result};
use crate::linalg::solve_in_place;
use crate::model::{Contact, GearPairModel, Mat6, MeshState, Vec6, NDOF};
use std::time::Instant;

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
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            dt: 1e-9,
            duration: 0.125,
            method: Method::default(),
            record_every: 1000,
            newton_tolerance: 1e-15,
            max_newton_iterations: 30,
            runaway_limit: 1e-3,
            progress_every: 1_000_000,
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
        if !(self.newton_tolerance.is_finite() && self.newton_tolerance > 0.0) {
            return Err(Error::invalid(
                "integrator.newton_tolerance_m",
                self.newton_tolerance,
                "must be > 0",
                "finite values > 0",
            ));
        }
        if self.max_newton_iterations == 0 {
            return Err(Error::invalid(
                "integrator.max_newton_iterations",
                0,
                "must be at least 1",
                ">= 1",
            ));
        }
        if !(self.runaway_limit.is_finite() && self.runaway_limit > 0.0) {
            return Err(Error::invalid(
                "integrator.runaway_limit_m",
                self.runaway_limit,
                "must be > 0",
                "finite values > 0",
            ));
        }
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
    fn record(&mut self, r: &Record) -> std::result::Result<(), String>;
    /// Progress hook: `done` of `total` steps.
    fn progress(&mut self, _done: u64, _total: u64) {}
}

impl RecordSink for Vec<Record> {
    fn record(&mut self, r: &Record) -> std::result::Result<(), String> {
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
    Err(Error::Integration {
        reason: "the static equilibrium did not converge in 100 Newton iterations".into(),
        time: 0.0,
        step: 0,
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

/// The tangent (1 - a_m) M + (1 - a_f) (gamma dt C_t + beta dt^2 K_t).
#[allow(clippy::too_many_arguments)]
fn tangent(
    model: &GearPairModel,
    t: f64,
    u: &Vec6,
    ms: &MeshState,
    cm: f64,
    cf: f64,
    cg: f64,
    ck: f64,
    ks: &Vec6,
    cs: &Vec6,
) -> Mat6 {
    let mut s = model.mass_matrix(t, u);
    for i in 0..NDOF {
        for j in 0..NDOF {
            s[i][j] *= cm;
        }
        s[i][i] += cf * (ck * ks[i] + cg * cs[i]);
    }
    if ms.contact != Contact::Separated {
        let w = cf * (ck * ms.stiffness + cg * ms.damping);
        for i in 0..NDOF {
            for j in 0..NDOF {
                s[i][j] += w * ms.grad[i] * ms.grad_h[j];
            }
        }
    }
    s
}

/// Integrates `model` from the initial condition, streaming records to `sink`.
pub fn simulate(
    model: &GearPairModel,
    settings: &Settings,
    ic: &InitialCondition,
    sink: &mut dyn RecordSink,
) -> Result<Stats> {
    settings.validate()?;
    let clock = Instant::now();
    let (mut u, mut v) = initial_state(model, ic)?;
    let dt = settings.dt;
    let n_steps = settings.steps();
    let (am, af, gamma, beta) = settings.method.coefficients();
    let (ks, cs) = model.support_matrices();
    let weights = rotation_weights(model);
    // Initial acceleration from M a0 = -f(u0, v0, 0).
    let zero = [0.0; NDOF];
    let mut r = [0.0; NDOF];
    let mut ms = model.residual(0.0, &u, &v, &zero, None, &mut r);
    let mut a = r.map(|x| -x);
    let mut m0 = model.mass_matrix(0.0, &u);
    if !solve_in_place(&mut m0, &mut a) {
        return Err(Error::Integration {
            reason: "singular mass matrix".into(),
            time: 0.0,
            step: 0,
            state: u,
        });
    }
    let mut stats = Stats::default();
    let record =
        |t: f64, u: &Vec6, v: &Vec6, stats: &mut Stats, sink: &mut dyn RecordSink| -> Result<()> {
            let mesh = model.mesh_state(t, u, v, None);
            sink.record(&Record {
                t,
                u: *u,
                v: *v,
                mesh,
            })
            .map_err(|e| Error::Output { reason: e })?;
            stats.records += 1;
            Ok(())
        };
    if settings.record_every > 0 {
        record(0.0, &u, &v, &mut stats, sink)?;
    }
    let mut last_contact = ms.contact;
    let (cm, cf) = (1.0 - am, 1.0 - af);
    let ck = beta * dt * dt;
    let cg = gamma * dt;
    for n in 0..n_steps {
        let t0 = n as f64 * dt;
        let t1 = (n + 1) as f64 * dt;
        let tf = t0 + cf * dt;
        let mut a1 = a;
        let mut u1 = [0.0; NDOF];
        let mut v1 = [0.0; NDOF];
        let mut iters = 0u32;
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
            ms = model.residual(tf, &uf, &vf, &amix, None, &mut r);
            let mut s = tangent(model, tf, &uf, &ms, cm, cf, cg, ck, &ks, &cs);
            let mut delta = r.map(|x| -x);
            if !solve_in_place(&mut s, &mut delta) {
                return Err(Error::Integration {
                    reason: "singular Newton tangent".into(),
                    time: t1,
                    step: n + 1,
                    state: u,
                });
            }
            let mut corr: f64 = 0.0;
            for i in 0..NDOF {
                a1[i] += delta[i];
                corr = corr.max((ck * delta[i] * weights[i]).abs());
            }
            if !corr.is_finite() {
                return Err(Error::Integration {
                    reason: "non-finite Newton correction (NaN)".into(),
                    time: t1,
                    step: n + 1,
                    state: u,
                });
            }
            if corr <= settings.newton_tolerance {
                break;
            }
            if iters >= settings.max_newton_iterations {
                return Err(Error::Integration {
                    reason: format!("Newton did not converge in {iters} iterations (last correction {corr:.3e} m)"),
                    time: t1,
                    step: n + 1,
                    state: u,
                });
            }
        }
        for i in 0..NDOF {
            u1[i] = u[i] + dt * v[i] + dt * dt * ((0.5 - beta) * a[i] + beta * a1[i]);
            v1[i] = v[i] + dt * ((1.0 - gamma) * a[i] + gamma * a1[i]);
        }
        stats.newton_iterations += iters as u64;
        stats.max_newton_iterations = stats.max_newton_iterations.max(iters);
        if u1.iter().chain(v1.iter()).any(|x| !x.is_finite()) {
            return Err(Error::Integration {
                reason: "non-finite state (NaN or infinity)".into(),
                time: t1,
                step: n + 1,
                state: u1,
            });
        }
        let lim = settings.runaway_limit;
        if [u1[0], u1[1], u1[3], u1[4], ms.h]
            .iter()
            .any(|x| x.abs() > lim)
        {
            return Err(Error::Integration {
                reason: format!("runaway: a displacement or the mesh deflection exceeds {lim:e} m"),
                time: t1,
                step: n + 1,
                state: u1,
            });
        }
        if ms.contact != last_contact {
            if ms.contact == Contact::Separated {
                stats.contact_losses += 1;
            } else if ms.contact == Contact::Back {
                stats.back_contacts += 1;
            }
            last_contact = ms.contact;
        }
        u = u1;
        v = v1;
        a = a1;
        stats.steps = n + 1;
        if settings.record_every > 0 && (n + 1) % settings.record_every == 0 {
            record(t1, &u, &v, &mut stats, sink)?;
        }
        if settings.progress_every > 0 && (n + 1) % settings.progress_every == 0 {
            sink.progress(n + 1, n_steps);
        }
    }
    sink.progress(n_steps, n_steps);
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
