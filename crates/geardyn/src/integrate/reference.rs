//! The reference stepper: the general residual and tangent of the model
//! ([`GearPairModel::residual`]) in Newmark or generalized-alpha steps. It is
//! the oracle the specialised kernel is checked against, takes every step the
//! kernel hands over, and drives the adaptive stepping.

use super::initial::rotation_weights;
use super::Settings;
use crate::error::{Error, Result};
use crate::linalg::solve_in_place;
use crate::model::{Contact, GearPairModel, MeshState, Vec6, NDOF};

/// One accepted or tried step.
pub(super) struct StepOut {
    pub(super) u: Vec6,
    pub(super) v: Vec6,
    pub(super) a: Vec6,
    pub(super) ms: MeshState,
    pub(super) iters: u32,
}

/// The per-run constants of the scheme.
pub(super) struct Stepper<'a> {
    pub(super) model: &'a GearPairModel,
    pub(super) am: f64,
    pub(super) af: f64,
    pub(super) gamma: f64,
    pub(super) beta: f64,
    pub(super) ks: Vec6,
    pub(super) cs: Vec6,
    pub(super) mass_diag: Vec6,
    pub(super) weights: Vec6,
    pub(super) tol: f64,
    pub(super) max_iter: u32,
}

impl<'a> Stepper<'a> {
    pub(super) fn new(model: &'a GearPairModel, settings: &Settings) -> Self {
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
    pub(super) fn acceleration(&self, t: f64, u: &Vec6, v: &Vec6, step: u64) -> Result<Vec6> {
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
    pub(super) fn step(
        &self,
        t0: f64,
        dt: f64,
        u: &Vec6,
        v: &Vec6,
        a: &Vec6,
        step: u64,
    ) -> Result<StepOut> {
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
    pub(super) fn solve_tangent(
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
    pub(super) fn error(&self, dt: f64, a0: &Vec6, a1: &Vec6) -> f64 {
        let c = dt * dt * (self.beta - 1.0 / 6.0).abs();
        (0..NDOF)
            .map(|i| (c * (a1[i] - a0[i]) * self.weights[i]).abs())
            .fold(0.0, f64::max)
    }
}

pub(super) fn check_runaway(settings: &Settings, out: &StepOut, t: f64, step: u64) -> Result<()> {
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
