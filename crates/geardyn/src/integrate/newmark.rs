//! The Newmark algebra, written once for the reference stepper (`f64`) and
//! the specialised kernel (one simulation per lane of a [`Lane`] type).
//!
//! A step from (u, v, a) at t_n to t_{n+1} = t_n + dt solves for a_{n+1} by
//! Newton's method. With the scheme's constants c_k = beta dt^2 and
//! c_g = gamma dt, the Newmark relations
//!
//!   u_{n+1} = u_n + dt v_n + dt^2 ((1/2 - beta) a_n + beta a_{n+1}),
//!   v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1})
//!
//! start from the predictor a_{n+1} = a_n ([`predict`]) and follow a correction
//! x of a_{n+1} by u += c_k x, v += c_g x, a += x ([`correct`]). The Newton
//! tangent is A + w g g_h^T: A = c_m M + c_f (c_g C_s + c_k K_s) is diagonal,
//! or block diagonal with one arrow-shaped 3 x 3 block per gear where an
//! unbalance couples its translations to its rotation ([`arrow`],
//! [`schur_inverse`]), and the mesh adds the rank-one term
//! w = c_f (c_k k_m + c_g c_m) along the mesh gradient g (g_h the gradient of
//! the deflection). Sherman-Morrison gives the correction as
//! x = P - lambda A^-1 g with P = A^-1 b ([`rank_one_lambda`], [`correction`]).
//! A correction has converged when |x_i| c_k w_i <= tol for every i, with w_i
//! 1 for translations and the base radius for rotations ([`within`],
//! [`converged`]), and a
//! run has run away when a translation or the mesh deflection exceeds a limit
//! ([`runaway`]).

use super::lane::{Lane, Mask};
use super::Method;
use crate::fastmath::MulAdd;
use crate::model::NDOF;

/// The constants of the scheme for one step size: the generalized-alpha
/// parameters (alpha_m = alpha_f = 0 for Newmark) and their products with dt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Scheme {
    /// Step (s).
    pub dt: f64,
    /// dt^2 / 2 (s^2).
    pub half_dt2: f64,
    /// beta dt^2 (s^2): the displacement's change per unit change of a_{n+1}.
    pub ck: f64,
    /// gamma dt (s): the velocity's change per unit change of a_{n+1}.
    pub cg: f64,
    /// alpha_m.
    pub am: f64,
    /// alpha_f.
    pub af: f64,
    /// gamma.
    pub gamma: f64,
    /// beta.
    pub beta: f64,
}

impl Scheme {
    /// The constants of `method` for steps of `dt`.
    pub fn new(method: &Method, dt: f64) -> Self {
        let (am, af, gamma, beta) = method.coefficients();
        Scheme {
            dt,
            half_dt2: 0.5 * dt * dt,
            ck: beta * dt * dt,
            cg: gamma * dt,
            am,
            af,
            gamma,
            beta,
        }
    }

    /// The weights that turn the convergence test into |x_i| w_i <= 1:
    /// `weights[i]` c_k / `tol` (see [`converged`]).
    pub fn convergence_weights(&self, weights: &[f64; NDOF], tol: f64) -> [f64; NDOF] {
        let x_limit = tol / self.ck;
        weights.map(|w| w / x_limit)
    }
}

/// The predictor of a step: u_{n+1} = u + dt v + dt^2/2 a and
/// v_{n+1} = v + dt a, the Newmark relations at a_{n+1} = a.
#[inline(always)]
pub(crate) fn predict<L: Lane, A: MulAdd>(
    s: &Scheme,
    [u, v, a]: [&[L; NDOF]; 3],
    u1: &mut [L; NDOF],
    v1: &mut [L; NDOF],
) {
    let (dt, hdt2) = (L::splat(s.dt), L::splat(s.half_dt2));
    for i in 0..NDOF {
        u1[i] = L::fma::<A>(hdt2, a[i], L::fma::<A>(dt, v[i], u[i]));
        v1[i] = L::fma::<A>(dt, a[i], v[i]);
    }
}

/// The correction x of a_{n+1} carried into one component of the iterate:
/// (u + c_k x, v + c_g x, a + x), with `ck` = c_k and `cg` = c_g. On the first
/// iteration, whose iterate is the predictor's, `a` is a_n.
#[inline(always)]
pub(crate) fn correct<L: Lane, A: MulAdd>(ck: L, cg: L, x: L, (u, v, a): (L, L, L)) -> (L, L, L) {
    (L::fma::<A>(ck, x, u), L::fma::<A>(cg, x, v), a + x)
}

/// 1 / (d_th - pp^2 / d_x - qq^2 / d_y): the inverse Schur complement of a
/// gear's arrow block with diagonal (d_x, d_y, d_th), couplings (pp, qq) of
/// the rotation to the translations and `dinv` = (1 / d_x, 1 / d_y).
#[inline(always)]
pub(crate) fn schur_inverse<L: Lane>(d_theta: L, (pp, qq): (L, L), dinv: (L, L)) -> L {
    L::splat(1.0) / (d_theta - pp * pp * dinv.0 - qq * qq * dinv.1)
}

/// Solves a gear's arrow block for its three unknowns (x, y, rotation): the
/// couplings (pp, qq), the same times the x and y diagonal's inverses
/// (`pqi`), the inverse Schur complement and `dinv` = (1 / d_x, 1 / d_y).
/// With pp = qq = 0 it gives b times the diagonal's inverse exactly.
#[inline(always)]
pub(crate) fn arrow<L: Lane, A: MulAdd>(
    (pp, qq): (L, L),
    (ppi, qqi): (L, L),
    schur_inv: L,
    (ix, iy): (L, L),
    b: [L; 3],
) -> [L; 3] {
    let z = L::fma::<A>(-ppi, b[0], L::fma::<A>(-qqi, b[1], b[2])) * schur_inv;
    [
        L::fma::<A>(-pp, z, b[0]) * ix,
        L::fma::<A>(-qq, z, b[1]) * iy,
        z,
    ]
}

/// lambda of the correction x = P - lambda A^-1 g under the rank-one tangent
/// term w g g_h^T (Sherman-Morrison): (F + w g_h.P) / (1 + w g_h.A^-1 g), with
/// F the mesh force where P leaves it out (zero where P holds it). Numerator
/// and denominator may both be scaled by `kd` (then `w` and `force` are kd
/// times theirs): the quotient needs one division either way.
#[inline(always)]
pub(crate) fn rank_one_lambda<L: Lane, A: MulAdd>(w: L, gh_p: L, force: L, gh_ag: L, kd: L) -> L {
    L::fma::<A>(w, gh_p, force) / L::fma::<A>(w, gh_ag, kd)
}

/// Component x_i = P_i - lambda (A^-1 g)_i of the correction.
#[inline(always)]
pub(crate) fn correction<L: Lane, A: MulAdd>(lambda: L, p: L, ag: L) -> L {
    L::fma::<A>(-lambda, ag, p)
}

/// Whether |x| w <= 1 for one component x of a correction and its weight w
/// ([`Scheme::convergence_weights`]), lane by lane; a NaN fails.
#[inline(always)]
pub(crate) fn within<L: Lane>(x: L, w: L) -> L::M {
    (x * w).abs().le(L::splat(1.0))
}

/// Whether every component of the correction `x` is [`within`] its weight.
#[inline(always)]
pub(crate) fn converged<L: Lane>(x: &[L; NDOF], x_weights: &[L; NDOF]) -> L::M {
    let mut ok = L::M::yes();
    for i in 0..NDOF {
        ok = ok.and(within(x[i], x_weights[i]));
    }
    ok
}

/// The lanes whose translations (x and y of either gear) or mesh deflection
/// `h` exceed `limit` in magnitude (m).
#[inline(always)]
pub(crate) fn runaway<L: Lane>(u: &[L; NDOF], h: L, limit: L) -> L::M {
    h.abs()
        .gt(limit)
        .or(u[0].abs().gt(limit))
        .or(u[1].abs().gt(limit))
        .or(u[3].abs().gt(limit))
        .or(u[4].abs().gt(limit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fastmath::Separate;

    /// The arrow solve against Gaussian elimination of the full 3 x 3 block.
    #[test]
    fn arrow_solves_the_block() {
        let (dx, dy, dz) = (3.0, 5.0, 7.0);
        let (pp, qq) = (0.4, -0.9);
        let b = [1.0, -2.0, 0.5];
        let si = schur_inverse::<f64>(dz, (pp, qq), (1.0 / dx, 1.0 / dy));
        let x = arrow::<f64, Separate>((pp, qq), (pp / dx, qq / dy), si, (1.0 / dx, 1.0 / dy), b);
        // [dx 0 pp; 0 dy qq; pp qq dz] x = b
        let r = [
            dx * x[0] + pp * x[2] - b[0],
            dy * x[1] + qq * x[2] - b[1],
            pp * x[0] + qq * x[1] + dz * x[2] - b[2],
        ];
        assert!(r.iter().all(|e| e.abs() < 1e-15), "{r:?}");
    }

    /// Sherman-Morrison: (A + w g gh^T) x = b for x = P - lambda A^-1 g.
    #[test]
    fn rank_one_correction_solves_the_tangent() {
        let d = [2.0, 3.0, 5.0, 7.0, 11.0, 13.0];
        let g = [0.3, -0.4, 0.05, -0.3, 0.4, 0.08];
        let gh = [0.2, 0.1, 0.05, -0.2, -0.1, 0.09];
        let b = [1.0, 2.0, -1.0, 0.5, 0.25, -3.0];
        let w = 40.0;
        let p: [f64; NDOF] = std::array::from_fn(|i| b[i] / d[i]);
        let ag: [f64; NDOF] = std::array::from_fn(|i| g[i] / d[i]);
        let dot = |a: &[f64; NDOF], c: &[f64; NDOF]| (0..NDOF).map(|i| a[i] * c[i]).sum::<f64>();
        let lambda = rank_one_lambda::<f64, Separate>(w, dot(&gh, &p), 0.0, dot(&gh, &ag), 1.0);
        let x: [f64; NDOF] =
            std::array::from_fn(|i| correction::<f64, Separate>(lambda, p[i], ag[i]));
        let ghx = dot(&gh, &x);
        for i in 0..NDOF {
            let lhs = d[i] * x[i] + w * g[i] * ghx;
            assert!((lhs - b[i]).abs() < 1e-13, "row {i}: {lhs} vs {}", b[i]);
        }
    }

    /// The predictor and one correction give the Newmark relations at the corrected a_{n+1}.
    #[test]
    fn predictor_and_correction_follow_the_newmark_relations() {
        let s = Scheme::new(&Method::default(), 1e-3);
        let u = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let v = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6];
        let a = [10.0, 20.0, -30.0, 40.0, -50.0, 60.0];
        let (mut u1, mut v1, mut a1) = ([0.0; NDOF], [0.0; NDOF], a);
        predict::<f64, Separate>(&s, [&u, &v, &a], &mut u1, &mut v1);
        let x = [1.0, -1.0, 2.0, -2.0, 3.0, -3.0];
        for i in 0..NDOF {
            (u1[i], v1[i], a1[i]) =
                correct::<f64, Separate>(s.ck, s.cg, x[i], (u1[i], v1[i], a[i]));
        }
        for i in 0..NDOF {
            let (dt, b, g) = (s.dt, s.beta, s.gamma);
            let uw = u[i] + dt * v[i] + dt * dt * ((0.5 - b) * a[i] + b * a1[i]);
            let vw = v[i] + dt * ((1.0 - g) * a[i] + g * a1[i]);
            assert!((u1[i] - uw).abs() <= 1e-15 * uw.abs().max(1.0));
            assert!((v1[i] - vw).abs() <= 1e-15 * vw.abs().max(1.0));
        }
    }
}
