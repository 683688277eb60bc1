//! The fixed-step Newmark kernel written for speed ([`Kernel::Specialised`]).
//!
//! It integrates the same scheme as the reference stepper (Newmark, Newton on
//! a_{n+1} from the predictor, the O(n) tangent, the same convergence test)
//! and hands every step it cannot take exactly to that stepper: coast-side
//! contact, a non-finite value, a Newton iteration that does not converge.
//! What makes it fast:
//!
//! - **Geometry without library calls.** Everything the mesh law needs of the
//!   moving centres (sin psi and cos psi, the part of the deflection that
//!   depends on the centres, the backlash change R (inv alpha - inv alpha_0),
//!   the line length d sin alpha, the paper form's gradient and rate
//!   coefficients) is a function of e_x = (x_g - x_p) / d_0 and
//!   e_y = (y_g - y_p) / d_0 alone. Each is replaced by its polynomial of
//!   total degree 3 interpolating at the Chebyshev nodes of a square of half
//!   width 5e-6 about the current operating point ([`LocalGeometry`]),
//!   re-fitted when the state leaves the square: five quantities (exact form)
//!   or eight (paper form). The polynomials agree with the functions within
//!   32 ulp of each quantity's largest value on the square plus 1/16 ulp of
//!   what the quantity is added to (test
//!   `geometry_polynomials_match_the_functions`): exact to rounding. A step
//!   evaluates the cubics' Taylor polynomials of degree 2 about a point of the
//!   square ([`Taylor`], four multiply-adds a quantity), moved when the state
//!   leaves a smaller square about that point on which their truncation (the
//!   cubics' terms of degree 3) stays below another 1/16 ulp of what each
//!   quantity is added to: half width 7.2e-8 (paper form) or 1.1e-7 (exact
//!   form) for the paper's pair, a move every few hundred steps at dt = 1e-9.
//!   A simulation whose polynomials move too often to pay (eight moves in a
//!   row less than 32 steps apart: at dt = 1e-7 after some 500 steps) turns
//!   to evaluating the cubics for the rest of its run, lane by lane.
//! - **One division a Newton iteration.** The tooth-pair compliances come
//!   from the same per-tooth tables as the model; the pairs' stiffnesses are
//!   summed as one fraction k_m = kn / kd, and the fraction of the correction
//!   below is multiplied through by kd, so that an iteration divides once,
//!   with single or double contact alike.
//! - **Table arguments without the fraction of a pitch.** The integer part
//!   of the pitches rolled is kept while it holds; each table's argument is
//!   then a multiply-add in the pinion angle (and one in the line length's
//!   change) from a base that changes with that integer alone, so that the
//!   lookup waits for the angle by one multiply-add.
//! - **The correction in one formula.** With A the tangent without the mesh
//!   (diagonal, or arrow-shaped with unbalance) and the mesh's rank-one term
//!   w g gh^T, Sherman-Morrison gives the Newton correction as
//!   x = P - lambda A^-1 g, P = A^-1 (the linear part of the residual),
//!   lambda = (F + w gh.P) / (1 + w gh.A^-1 g): two dot products and one
//!   division (with numerator and denominator times kd), and P does not
//!   wait for the mesh.
//! - **Unbalance angles by rotation.** cos and sin of Omega t + phase advance
//!   by a rotation each step, recomputed exactly every 64 steps (error below
//!   64 x 2 ulp); the small perturbation phi by its series. With equal x and y
//!   support terms the Schur complement of the arrow block is a constant.
//! - **Several simulations at once.** The loop is written once, generic over
//!   the lane type ([`lane::Lane`]): `f64` for one simulation, [`X4`] for four
//!   side by side in AVX registers (`simulate_batch`). Every lane performs the
//!   same operations in the same order, so a lane's results are a single
//!   run's bit for bit; what differs between lanes is data (masks select per
//!   lane, table rows are read per lane and transposed), and what cannot be
//!   done in lanes (a refit, a library sin/cos, a step handed to the
//!   reference stepper) is done lane by lane.
//! - **Fused multiply-adds where the processor has them.** The loop is
//!   compiled twice, with and without the AVX and FMA instructions, and the
//!   FMA copy runs where `is_x86_feature_detected!` says so (always on
//!   aarch64). Set the environment variable `GEARDYN_NO_FMA` to run the other
//!   copy, for results that match a processor without FMA to the last bit.
//!
//! It does not change the results beyond rounding: test
//! `the_specialised_kernel_follows_the_reference_stepper` (tests/dynamics.rs)
//! runs both on the paper's cases, on the rectangular and transmission-error
//! models and on a backlash-impact case.

mod lane;

use super::{RecordSink, Settings, Stats, Stepper};
use crate::error::{Error, Result};
use crate::fastmath::{self, Fused, MulAdd, Separate};
use crate::model::{Contact, GearPairModel, MeshLaw, Vec6, NDOF};
use crate::stiffness::table::UniformTable;
use crate::stiffness::{MeshStiffness, StiffnessShape, MAX_PAIRS};
pub(super) use lane::X4;
use lane::{Lane, Mask};

/// Which implementation of the fixed-step integration to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// The specialised kernel where it applies (Newmark, fixed steps, meshing
    /// gears), the reference stepper otherwise.
    #[default]
    Specialised,
    /// Always the reference stepper (the general residual and tangent).
    Reference,
}

/// Total degree of the local geometry polynomials in (e_x, e_y).
pub const GEO_DEGREE: usize = 3;
/// Half width of the square of (e_x, e_y) about the operating point on which
/// the geometry polynomials are fitted (a relative centre displacement of
/// 5e-6 d_0, 0.95 um for the paper's pair).
pub const GEO_HALF_WIDTH: f64 = 5e-6;
/// Chebyshev nodes per axis of the fit.
const NODES: usize = GEO_DEGREE + 1;
/// Number of geometric quantities the polynomials give.
const NQ: usize = 8;
/// The coast flanks must stay this far apart (m) for the kernel to take a step.
const BACK_MARGIN: f64 = 1e-12;
/// Moves of the Taylor polynomials less than this many steps apart count
/// towards [`STRIKES`].
const SHORT_MOVE: u64 = 32;
/// This many short moves in a row turn a simulation to the cubics.
const STRIKES: u32 = 8;
/// Steps between exact recomputations of the unbalance angles' cosine and sine.
pub(super) const RESYNC: u64 = 64;

/// The Chebyshev nodes z_j = cos(pi (j + 1/2) / n) of [-1, 1].
fn chebyshev_nodes() -> [f64; NODES] {
    std::array::from_fn(|j| (std::f64::consts::PI * (j as f64 + 0.5) / NODES as f64).cos())
}

/// The monomial coefficients (of z^k) of the polynomial of degree NODES - 1
/// through `values` at the Chebyshev nodes: the Chebyshev coefficients by the
/// discrete orthogonality of T_m at the nodes, then T_m in monomials.
fn chebyshev_monomials(values: &[f64; NODES]) -> [f64; NODES] {
    let n = NODES;
    let theta: [f64; NODES] =
        std::array::from_fn(|j| std::f64::consts::PI * (j as f64 + 0.5) / n as f64);
    let mut mono = [0.0; NODES];
    // T_m as monomials, by T_{m+1} = 2 z T_m - T_{m-1}.
    let (mut t_prev, mut t_cur) = ([0.0; NODES], [0.0; NODES]);
    t_prev[0] = 1.0;
    if n > 1 {
        t_cur[1] = 1.0;
    }
    for m in 0..n {
        let tm = if m == 0 { t_prev } else { t_cur };
        let mut a: f64 = (0..n)
            .map(|j| values[j] * (m as f64 * theta[j]).cos())
            .sum::<f64>()
            * 2.0
            / n as f64;
        if m == 0 {
            a *= 0.5;
        }
        for k in 0..n {
            mono[k] += a * tm[k];
        }
        if m >= 1 {
            let mut next = [0.0; NODES];
            for k in 0..n {
                if k + 1 < n {
                    next[k + 1] += 2.0 * t_cur[k];
                }
                next[k] -= t_prev[k];
            }
            t_prev = t_cur;
            t_cur = next;
        }
    }
    mono
}

/// Polynomials of total degree [`GEO_DEGREE`] in (dx, dy) = (e_x - e_x,c,
/// e_y - e_y,c), one per geometric quantity, that interpolate the quantities
/// on the tensor grid of Chebyshev nodes of the square of half width
/// [`GEO_HALF_WIDTH`] about (e_x,c, e_y,c); the terms of higher total degree of
/// the tensor interpolant (below 1e-22 of the scale) are dropped. The loop
/// evaluates their Taylor polynomials of degree 2 about a point of the
/// square, valid on a smaller square about it (the cubics themselves where
/// those would move too often).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalGeometry {
    /// e_x at the centre of the square.
    pub ex_c: f64,
    /// e_y at the centre of the square.
    pub ey_c: f64,
    /// c[l][k][q]: coefficient of dx^k dy^l of quantity q (zero for k + l > degree).
    c: [[[f64; NQ]; NODES]; NODES],
    /// A lower bound of the backlash b_t (m) on the square.
    bt_lo: f64,
    /// Whether the quantities are the paper form's.
    paper: bool,
    /// The half width of the squares on which the Taylor polynomials stay
    /// within `LocalGeometry::tolerance` of the cubics.
    taylor_radius: f64,
}

/// The largest half width of a [`Taylor`] polynomial's square; a Taylor
/// polynomial is centred at most GEO_HALF_WIDTH - TAYLOR_MAX from the
/// centre of its cubic's square, so that its square lies inside that one.
const TAYLOR_MAX: f64 = GEO_HALF_WIDTH / 32.0;

impl LocalGeometry {
    /// The interpolants of `f` about (ex_c, ey_c), with `bt` the backlash b_t;
    /// `added[q]` is the scale of what quantity q is added to (the Taylor
    /// polynomials' truncation stays below 1/16 ulp of it).
    fn fit(
        f: impl Fn(f64, f64) -> [f64; NQ],
        bt: impl Fn(f64, f64) -> f64,
        paper: bool,
        added: [f64; NQ],
        ex_c: f64,
        ey_c: f64,
    ) -> Self {
        let hw = GEO_HALF_WIDTH;
        let z = chebyshev_nodes();
        // values[j][i][q] at (ex_c + hw z_i, ey_c + hw z_j).
        let values: [[[f64; NQ]; NODES]; NODES] =
            std::array::from_fn(|j| std::array::from_fn(|i| f(ex_c + hw * z[i], ey_c + hw * z[j])));
        let mut c = [[[0.0; NQ]; NODES]; NODES];
        for q in 0..NQ {
            // Along x for each y node: mx[j][k], then along y for each k.
            let mx: [[f64; NODES]; NODES] = std::array::from_fn(|j| {
                chebyshev_monomials(&std::array::from_fn(|i| values[j][i][q]))
            });
            for k in 0..NODES {
                let my = chebyshev_monomials(&std::array::from_fn(|j| mx[j][k]));
                for (l, m) in my.iter().enumerate() {
                    if k + l <= GEO_DEGREE {
                        c[l][k][q] = m / hw.powi((k + l) as i32);
                    }
                }
            }
        }
        // b_t is smooth and nearly linear on the square: its least value on a
        // 5 x 5 grid less its whole range there bounds it from below.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for j in 0..5 {
            for i in 0..5 {
                let b = bt(
                    ex_c + hw * (i as f64 / 2.0 - 1.0),
                    ey_c + hw * (j as f64 / 2.0 - 1.0),
                );
                lo = lo.min(b);
                hi = hi.max(b);
            }
        }
        let mut geo = LocalGeometry {
            ex_c,
            ey_c,
            c,
            bt_lo: lo - (hi - lo),
            paper,
            taylor_radius: TAYLOR_MAX,
        };
        let mut big = [0.0f64; NQ];
        for row in &values {
            for v in row {
                for q in 0..NQ {
                    big[q] = big[q].max(v[q].abs());
                }
            }
        }
        geo.taylor_radius = geo.radius(std::array::from_fn(|q| {
            Self::tolerance(added[q].max(big[q]))
        }));
        geo
    }

    /// The truncation tolerance of the Taylor polynomials of a quantity added
    /// to something of size `scale`: 1/16 ulp of it.
    fn tolerance(scale: f64) -> f64 {
        f64::EPSILON / 16.0 * scale
    }

    /// The largest half width r <= [`TAYLOR_MAX`] for which, about any point
    /// of the square, each quantity's Taylor polynomial of degree 2 differs
    /// from its cubic by at most `tol[q]` where |dx|, |dy| <= r: the difference
    /// is the cubic's terms of degree 3, the same about every point, at most
    /// S3 r^3 with S3 the sum of their |coefficients|.
    fn radius(&self, tol: [f64; NQ]) -> f64 {
        let m = if self.paper { NQ } else { 5 };
        let mut r = TAYLOR_MAX;
        for (q, &tol) in tol.iter().enumerate().take(m) {
            let s3 = self.c[0][3][q].abs()
                + self.c[1][2][q].abs()
                + self.c[2][1][q].abs()
                + self.c[3][0][q].abs();
            if s3 > 0.0 {
                r = r.min((tol / s3).cbrt());
            }
        }
        r
    }

    /// The Taylor polynomials of the cubics about (ex, ey), or None where
    /// (ex, ey) is not within GEO_HALF_WIDTH - TAYLOR_MAX of the centre (or
    /// not finite).
    fn taylor(&self, ex: f64, ey: f64) -> Option<Taylor> {
        let (a, b) = (ex - self.ex_c, ey - self.ey_c);
        let lim = GEO_HALF_WIDTH - TAYLOR_MAX;
        if !(a.abs() <= lim && b.abs() <= lim) {
            return None;
        }
        // The coefficients of s^i t^j of p(a + s, b + t), p = sum C(k, l) x^k y^l,
        // written out for degree 3 (C(k, l) = self.c[l][k]).
        const _: () = assert!(GEO_DEGREE == 3);
        let b2 = b * b;
        let mut c = [[0.0; NQ]; 6];
        for q in 0..NQ {
            let k = |i: usize, j: usize| self.c[j][i][q];
            c[0][q] = k(0, 0)
                + a * (k(1, 0) + a * (k(2, 0) + a * k(3, 0)))
                + b * (k(0, 1) + a * (k(1, 1) + a * k(2, 1)))
                + b2 * (k(0, 2) + a * k(1, 2) + b * k(0, 3));
            c[1][q] = k(1, 0)
                + a * (2.0 * k(2, 0) + 3.0 * a * k(3, 0))
                + b * (k(1, 1) + 2.0 * a * k(2, 1) + b * k(1, 2));
            c[2][q] = k(0, 1)
                + a * (k(1, 1) + a * k(2, 1))
                + b * (2.0 * k(0, 2) + 2.0 * a * k(1, 2) + 3.0 * b * k(0, 3));
            c[3][q] = k(2, 0) + 3.0 * a * k(3, 0) + b * k(2, 1);
            c[4][q] = k(1, 1) + 2.0 * a * k(2, 1) + 2.0 * b * k(1, 2);
            c[5][q] = k(0, 2) + a * k(1, 2) + 3.0 * b * k(0, 3);
        }
        Some(Taylor { ex, ey, c })
    }

    /// The quantities at (ex_c + dx, ey_c + dy), the multiply-adds done by `A`.
    #[cfg(test)]
    fn eval<A: MulAdd>(&self, dx: f64, dy: f64) -> [f64; NQ] {
        eval_geometry::<f64, A, NQ>(&self.c, dx, dy)
    }
}

/// The Taylor polynomials of degree 2 of the cubics of a [`LocalGeometry`]
/// about a point (e_x,t, e_y,t) of its square, each within 1/16 ulp of what
/// the quantity is added to of its cubic where |e_x - e_x,t| and
/// |e_y - e_y,t| are at most the cubics' `taylor_radius` (7.2e-8 for the
/// paper's pair in the paper form, 14 nm of relative centre displacement): the
/// loop's geometry, four multiply-adds per quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Taylor {
    ex: f64,
    ey: f64,
    /// c[j][q]: the coefficient of the j-th of 1, s, t, s^2, s t, t^2 of
    /// quantity q, with (s, t) = (e_x - e_x,t, e_y - e_y,t).
    c: [[f64; NQ]; 6],
}

/// The Taylor polynomials `c` at (s, t) = (lx, ly), lane by lane: the first
/// five quantities (exact form) or all eight (paper form), the others zero.
#[inline(always)]
fn eval_taylor<L: Lane, A: MulAdd, const PAPER: bool>(c: &[[L; NQ]; 6], lx: L, ly: L) -> [L; NQ] {
    // (A function, not a closure: a closure is compiled without the loop's
    // target features.)
    #[inline(always)]
    fn f<L: Lane, A: MulAdd>(a: L, b: L, c: L) -> L {
        L::fma::<A>(a, b, c)
    }
    let f = f::<L, A>;
    let m = if PAPER { NQ } else { 5 };
    let mut r = [L::splat(0.0); NQ];
    for (q, rq) in r.iter_mut().enumerate().take(m) {
        // (c00 + t (c01 + c02 t)) + s (c10 + c11 t + c20 s)
        let y = f(f(c[5][q], ly, c[2][q]), ly, c[0][q]);
        *rq = f(f(c[3][q], lx, f(c[4][q], ly, c[1][q])), lx, y);
    }
    r
}

/// The first M polynomials of [`LocalGeometry`] with coefficients `c` at
/// (dx, dy) (the others zero): for each quantity, Horner in dx for each power
/// of dy, then Horner in dy (written out for degree 3).
#[inline(always)]
fn eval_geometry<L: Lane, A: MulAdd, const M: usize>(
    c: &[[[L; NQ]; NODES]; NODES],
    dx: L,
    dy: L,
) -> [L; NQ] {
    const _: () = assert!(GEO_DEGREE == 3);
    // (A function, not a closure: a closure is compiled without the loop's
    // target features.)
    #[inline(always)]
    fn f<L: Lane, A: MulAdd>(a: L, b: L, c: L) -> L {
        L::fma::<A>(a, b, c)
    }
    let f = f::<L, A>;
    let mut r = [L::splat(0.0); NQ];
    for (q, rq) in r.iter_mut().enumerate().take(M) {
        let a0 = f(
            f(f(c[0][3][q], dx, c[0][2][q]), dx, c[0][1][q]),
            dx,
            c[0][0][q],
        );
        let a1 = f(f(c[1][2][q], dx, c[1][1][q]), dx, c[1][0][q]);
        let a2 = f(c[2][1][q], dx, c[2][0][q]);
        let p = f(c[3][0][q], dy, a2);
        let p = f(p, dy, a1);
        *rq = f(p, dy, a0);
    }
    r
}

/// The constants of the centre-distance geometry.
#[derive(Debug, Clone, Copy)]
struct Shape {
    d0: f64,
    rsum: f64,
    sin_a0: f64,
    cos_a0: f64,
    tan_a0: f64,
    line0: f64,
}

impl Shape {
    fn new(rsum: f64, d0: f64) -> Self {
        let alpha0 = (rsum / d0).acos();
        Shape {
            d0,
            rsum,
            sin_a0: alpha0.sin(),
            cos_a0: alpha0.cos(),
            tan_a0: alpha0.tan(),
            line0: (d0 * d0 - rsum * rsum).sqrt(),
        }
    }

    /// tan alpha - tan alpha_0 and tan alpha, without cancellation:
    /// tan^2 alpha = (1 + sigma) / cos^2 alpha_0 - 1 = tan^2 alpha_0 + sigma / cos^2 alpha_0.
    fn dtan(&self, sigma: f64) -> (f64, f64) {
        let c2 = self.cos_a0 * self.cos_a0;
        let tan = (self.tan_a0 * self.tan_a0 + sigma / c2).sqrt();
        (sigma / c2 / (tan + self.tan_a0), tan)
    }
    /// alpha - alpha_0 = atan((tan alpha - tan alpha_0) / (1 + tan alpha tan alpha_0)).
    fn dalpha(&self, sigma: f64) -> f64 {
        let (dt, tan) = self.dtan(sigma);
        (dt / (1.0 + tan * self.tan_a0)).atan()
    }
    /// inv alpha - inv alpha_0 = dt - atan(u), u = dt / (1 + tan alpha tan alpha_0),
    /// dt = tan alpha - tan alpha_0, without cancellation:
    /// dt tan alpha tan alpha_0 / (1 + tan alpha tan alpha_0) + (u - atan u).
    fn dinv(&self, sigma: f64) -> f64 {
        let (dt, tan) = self.dtan(sigma);
        let q = 1.0 + tan * self.tan_a0;
        let u = dt / q;
        // u - atan u = u^3/3 - u^5/5 + ... (omitted from u^13: below 1e-22 of u^3/3).
        let rest = if u.abs() < 1e-2 {
            let u2 = u * u;
            u * u2
                * (1.0 / 3.0 - u2 * (1.0 / 5.0 - u2 * (1.0 / 7.0 - u2 * (1.0 / 9.0 - u2 / 11.0))))
        } else {
            u - u.atan()
        };
        dt * tan * self.tan_a0 / q + rest
    }
    /// d sin alpha - d_0 sin alpha_0 = d_0^2 sigma / (line + line_0).
    fn dline(&self, sigma: f64) -> f64 {
        let line = (self.d0 * self.d0 * (1.0 + sigma) - self.rsum * self.rsum).sqrt();
        self.d0 * self.d0 * sigma / (line + self.line0)
    }
    fn tan(&self, sigma: f64) -> f64 {
        self.dtan(sigma).1
    }

    /// The geometric quantities at e_x = (x_g - x_p) / d_0, e_y = (y_g - y_p) / d_0,
    /// from the library's functions (the values the local polynomials
    /// interpolate). Both forms: sin psi, cos psi, the part of the mesh
    /// deflection that depends on the centres (h = r_bp th_p + r_bg th_g - e -
    /// b_0 - [2]) and the change of the line length d sin alpha [3]; the
    /// exact form adds psi - alpha_0 [4] (and three zeros); the paper form adds
    /// the translational gradient of p (x, y of the pinion) [4, 5] and the
    /// coefficients of the pinion's translational velocities in p' [6, 7].
    fn quantities(&self, paper: bool, ex: f64, ey: f64) -> [f64; NQ] {
        let sigma = ex * (2.0 + ex) + ey * ey;
        let da = self.dalpha(sigma);
        let beta = (ey / (1.0 + ex)).atan();
        let dpsi = da - beta;
        let (sd, cd) = dpsi.sin_cos();
        let sp = self.sin_a0 * cd + self.cos_a0 * sd;
        let cp = self.cos_a0 * cd - self.sin_a0 * sd;
        let r = self.rsum;
        let dinv = self.dinv(sigma);
        let dline = self.dline(sigma);
        if paper {
            // p = (x_p - x_g) sin psi + (y_p - y_g) cos psi + ..., b_t = b_0 + R dinv.
            let part = self.d0 * (ex * sp + ey * cp) + r * dinv;
            let (sb, cb) = beta.sin_cos();
            let (sda, cda) = da.sin_cos();
            let sa = self.sin_a0 * cda + self.cos_a0 * sda;
            let tan = self.tan(sigma);
            let a = 1.0 + ex;
            let pp = -self.d0 * (ex * cp - ey * sp);
            let ka = (pp / ((1.0 + sigma) * tan) - r * tan / (1.0 + sigma)) / self.d0;
            let kb = -pp / (1.0 + sigma) / self.d0;
            let c3 = ka * a - kb * ey;
            let c4 = ka * ey + kb * a;
            [
                sp,
                cp,
                part,
                dline,
                sp + sa * cb,
                cp + sa * sb,
                sp - c3,
                cp - c4,
            ]
        } else {
            // q = ... - R beta, b_t = b_0 + R dinv.
            [sp, cp, r * (beta + dinv), dline, dpsi, 0.0, 0.0, 0.0]
        }
    }

    /// The scale of what each quantity of [`Shape::quantities`] is added to:
    /// 1 for sin psi and cos psi, the rate and direction coefficients and
    /// psi - alpha_0 (in an angle of order 1 rad), d_0 sin alpha_0 for the line
    /// length change; 0 for the part of h, whose own largest value on the
    /// square then sets the scale (it is subtracted from r_bp th_p + r_bg th_g,
    /// of the same size, to give h).
    fn added(&self) -> [f64; NQ] {
        [1.0, 1.0, 0.0, self.line0, 1.0, 1.0, 1.0, 1.0]
    }

    /// The change of the backlash with the centres, R (inv alpha - inv alpha_0).
    fn backlash_change(&self, ex: f64, ey: f64) -> f64 {
        self.rsum * self.dinv(ex * (2.0 + ex) + ey * ey)
    }
}

/// The constants of one gear's unbalance angle Omega t + phase: its speed,
/// phase, the step and the rotation by Omega dt ([`Rotors`] advances it).
#[derive(Debug, Clone, Copy)]
struct Rotor {
    speed: f64,
    phase: f64,
    step_cos: f64,
    step_sin: f64,
}

impl Rotor {
    fn new(speed: f64, phase: f64, dt: f64) -> Self {
        let (s, c) = (speed * dt).sin_cos();
        Rotor {
            speed,
            phase,
            step_cos: c,
            step_sin: s,
        }
    }
}

/// The potential-energy tables and the mesh constants the kernel's k_m needs.
#[derive(Debug, Clone, PartialEq)]
struct PemLookup {
    pinion: UniformTable,
    gear: UniformTable,
    hertz: f64,
    start0: f64,
    base_pitch: f64,
    inv_base_pitch: f64,
    pinion_base_radius: f64,
    pinion_tip_roll: f64,
    gear_tip_roll: f64,
    offset: f64,
    factor: f64,
    /// r_b / h of the pinion's table: its argument (in intervals) per radian.
    pinion_per_angle: f64,
    /// r_b / h of the gear's table.
    gear_per_angle: f64,
    /// Candidate pairs base - p_b + j p_b, j = 0, 1, ..., with base in
    /// [start_0, start_0 + p_b): j - 1 < (end - start_0) / p_b.
    candidates: usize,
}

/// The mesh stiffness as the kernel evaluates it.
#[derive(Debug, Clone)]
enum Stiff {
    /// Potential-energy tables: line length from the local polynomial, one division.
    Pem(PemLookup),
    /// Any other shape, through the model.
    Other(MeshStiffness),
}

/// What the fixed-step loop works on: the settings, the reference stepper
/// for the steps the kernel hands over, the state (u, v, a), the statistics,
/// the last contact state, the sink and the number of steps.
pub(super) struct Run<'r, 's> {
    pub settings: &'r Settings,
    pub stepper: &'r Stepper<'s>,
    pub state: (&'r mut Vec6, &'r mut Vec6, &'r mut Vec6),
    pub stats: &'r mut Stats,
    pub last_contact: &'r mut Contact,
    pub sink: &'r mut dyn RecordSink,
    pub n_steps: u64,
}

/// The kernel's constants and state for one simulation.
#[derive(Clone)]
pub(super) struct FastNewmark<'a> {
    model: &'a GearPairModel,
    paper: bool,
    unbalance: bool,
    has_ste: bool,
    dt: f64,
    half_dt2: f64,
    ck: f64,
    cg: f64,
    shape: Shape,
    inv_d0: f64,
    rb: [f64; 2],
    half_backlash: f64,
    rot_rate_offset: f64,
    speeds: [f64; 2],
    damping_factor: f64,
    mass: Vec6,
    ks: Vec6,
    cs: Vec6,
    fext: Vec6,
    /// 1 / (M + gamma dt C + beta dt^2 K), the diagonal of the tangent.
    dinv: Vec6,
    /// Newton stops when |x_i| w_i <= 1 for every i (w_i = weight / limit).
    x_weights: Vec6,
    me: [f64; 2],
    gravity: [f64; 2],
    geo: LocalGeometry,
    /// The Taylor polynomials of `geo` that the loop evaluates.
    taylor: Taylor,
    /// Whether the loop evaluates the cubics instead (the state moves too
    /// fast for the Taylor polynomials to pay, see [`FastNewmark::relocate`]).
    cubic_mode: bool,
    /// The step of the last move of the Taylor polynomials, and how many moves
    /// in a row came less than [`SHORT_MOVE`] steps after the one before.
    last_move: u64,
    strikes: u32,
    /// The step at which it turned to the cubics.
    cubic_from: Option<u64>,
    rotors: [Rotor; 2],
    stiff: Stiff,
    /// Per gear with equal x and y diagonal terms, 1 / (d_th - me^2 / d_x): the
    /// Schur complement of the arrow block does not depend on the angle then.
    schur_inv_const: [Option<f64>; 2],
    max_iter: u32,
}

impl<'a> FastNewmark<'a> {
    /// The kernel for `model` and `settings`, or None where it does not apply
    /// (generalized-alpha, adaptive steps, no mesh); its local polynomials are
    /// fitted about the displacements `start`.
    pub(super) fn new(
        model: &'a GearPairModel,
        settings: &Settings,
        stepper: &Stepper,
        start: &Vec6,
    ) -> Option<Self> {
        let p = &model.params;
        let (gamma, beta) = match settings.method {
            super::Method::Newmark { gamma, beta } => (gamma, beta),
            _ => return None,
        };
        if settings.kernel != Kernel::Specialised || settings.adaptive.is_some() || !p.mesh_enabled
        {
            return None;
        }
        let dt = settings.dt;
        let rb = model.base_radii();
        let rsum = rb[0] + rb[1];
        let d0 = p.pair.centre_distance;
        let shape = Shape::new(rsum, d0);
        let m = model.masses();
        let j = model.inertias();
        let me2 = model.unbalance_inertias();
        let mass = [m[0], m[0], j[0] + me2[0], m[1], m[1], j[1] + me2[1]];
        let g = p.gravity;
        let fext = [
            m[0] * g[0],
            m[0] * g[1],
            p.drive_torque,
            m[1] * g[0],
            m[1] * g[1],
            p.load_torque,
        ];
        let ck = beta * dt * dt;
        let cg = gamma * dt;
        let (ks, cs) = model.support_matrices();
        let mut dinv = [0.0; NDOF];
        for i in 0..NDOF {
            let d = mass[i] + ck * ks[i] + cg * cs[i];
            if !(d.is_finite() && d > 0.0) {
                return None;
            }
            dinv[i] = 1.0 / d;
        }
        let ms = &p.stiffness;
        let stiff = match &ms.shape {
            StiffnessShape::PotentialEnergy(t) => {
                let (pin, gear, hertz) = t.parts();
                Stiff::Pem(PemLookup {
                    pinion: pin.clone(),
                    gear: gear.clone(),
                    hertz,
                    start0: ms.mesh.nominal_start,
                    base_pitch: ms.mesh.base_pitch,
                    inv_base_pitch: ms.mesh.inv_base_pitch,
                    pinion_base_radius: ms.mesh.pinion_base_radius,
                    pinion_tip_roll: ms.mesh.pinion_tip_roll,
                    gear_tip_roll: ms.mesh.gear_tip_roll,
                    offset: ms.offset,
                    factor: ms.factor,
                    pinion_per_angle: ms.mesh.pinion_base_radius * pin.raw().1,
                    gear_per_angle: ms.mesh.pinion_base_radius * gear.raw().1,
                    candidates: (((ms.mesh.pinion_tip_roll - ms.mesh.nominal_start)
                        * ms.mesh.inv_base_pitch)
                        .floor() as usize
                        + 2)
                    .min(MAX_PAIRS + 2),
                })
            }
            _ => Stiff::Other(ms.clone()),
        };
        let me = model.unbalance_moments();
        let schur_inv_const = [0, 1].map(|i| {
            let o = 3 * i;
            (dinv[o] == dinv[o + 1]).then(|| {
                1.0 / (mass[o + 2] + ck * ks[o + 2] + cg * cs[o + 2] - me[i] * me[i] * dinv[o])
            })
        });
        let paper = p.mesh_law == MeshLaw::Paper;
        let x_limit = stepper.tol / ck;
        // The local geometry about the start (about the nominal centres if
        // the start is out of range).
        let ex = (start[3] - start[0]) / d0;
        let ey = (start[4] - start[1]) / d0;
        let ok = ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25;
        let (ex, ey) = if ok { (ex, ey) } else { (0.0, 0.0) };
        let geo = fit_geometry(&shape, paper, p.half_backlash, ex, ey);
        let taylor = geo.taylor(ex, ey)?;
        let kernel = FastNewmark {
            schur_inv_const,
            model,
            paper,
            unbalance: me != [0.0; 2],
            has_ste: !matches!(p.ste, crate::model::StaticTransmissionError::None),
            dt,
            half_dt2: 0.5 * dt * dt,
            ck,
            cg,
            inv_d0: 1.0 / d0,
            rb,
            half_backlash: p.half_backlash,
            rot_rate_offset: rb[0] * p.speeds[0] + rb[1] * p.speeds[1],
            speeds: p.speeds,
            damping_factor: model.mesh_damping(1.0),
            mass,
            ks,
            cs,
            fext,
            dinv,
            x_weights: stepper.weights.map(|w| w / x_limit),
            me,
            gravity: g,
            geo,
            taylor,
            cubic_mode: false,
            last_move: 0,
            strikes: 0,
            cubic_from: None,
            shape,
            rotors: [
                Rotor::new(p.speeds[0], p.unbalance[0].phase, dt),
                Rotor::new(p.speeds[1], p.unbalance[1].phase, dt),
            ],
            stiff,
            max_iter: stepper.max_iter,
        };
        Some(kernel)
    }

    /// Whether `self` and `other` can share a batch: the same mesh law, the
    /// same stiffness tables (or both another stiffness model, evaluated lane
    /// by lane) and the same pattern of constant Schur complements (each
    /// selects code). Unbalance and transmission error may differ: without
    /// them a lane's terms are exact zeros.
    pub(super) fn batches_with(&self, other: &FastNewmark) -> bool {
        let same_stiffness = match (&self.stiff, &other.stiff) {
            (Stiff::Pem(a), Stiff::Pem(b)) => a == b,
            (Stiff::Other(_), Stiff::Other(_)) => true,
            _ => false,
        };
        self.paper == other.paper
            && same_stiffness
            && self.dt == other.dt
            && self.schur_inv_const.map(|c| c.is_some())
                == other.schur_inv_const.map(|c| c.is_some())
    }

    /// Moves the Taylor polynomials to (ex, ey) at step m, first fitting the
    /// cubics about it where it is too near the edge of their square; false
    /// where (ex, ey) is out of range (not finite, or a centre displacement of
    /// a quarter of d_0). After [`STRIKES`] moves in a row less than
    /// [`SHORT_MOVE`] steps apart (large steps: a move costs about as much as
    /// the Taylor polynomials save in 20 steps) the simulation turns to the
    /// cubics for the rest of the run, and a move re-fits them about (ex, ey)
    /// when the state leaves their square. The decision depends on the
    /// simulation's own states alone, so a batch's lanes take it at the same
    /// steps as single runs.
    #[cold]
    #[inline(never)]
    fn relocate(&mut self, ex: f64, ey: f64, m: u64) -> bool {
        if !(ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25) {
            return false;
        }
        let refit = |k: &mut Self| {
            k.geo = fit_geometry(&k.shape, k.paper, k.half_backlash, ex, ey);
        };
        if self.cubic_mode {
            refit(self);
            return true;
        }
        let short = m.wrapping_sub(self.last_move) < SHORT_MOVE;
        self.last_move = m;
        self.strikes = if short { self.strikes + 1 } else { 0 };
        if self.strikes >= STRIKES {
            self.cubic_mode = true;
            self.cubic_from = Some(m);
            let hw = GEO_HALF_WIDTH;
            if !((ex - self.geo.ex_c).abs() <= hw && (ey - self.geo.ey_c).abs() <= hw) {
                refit(self);
            }
            return true;
        }
        if let Some(t) = self.geo.taylor(ex, ey) {
            self.taylor = t;
            return true;
        }
        refit(self);
        match self.geo.taylor(ex, ey) {
            Some(t) => {
                self.taylor = t;
                true
            }
            None => false,
        }
    }

    /// Runs the fixed-step loop of [`super::simulate`] from step 0 to `n_steps`.
    pub(super) fn run(&mut self, run: Run) -> Result<()> {
        let Run {
            settings,
            stepper,
            state,
            stats,
            last_contact,
            sink,
            n_steps,
        } = run;
        let mut io = [LaneIo {
            stepper,
            stats: std::mem::take(stats),
            last: *last_contact,
            sink,
            result: Ok(()),
            live: true,
            parked: false,
        }];
        let mut st = [(*state.0, *state.1, *state.2)];
        run_lanes::<f64>(
            std::slice::from_mut(self),
            &mut io,
            &mut st,
            settings,
            n_steps,
        );
        let [io] = io;
        *stats = io.stats;
        *last_contact = io.last;
        (*state.0, *state.1, *state.2) = st[0];
        io.result
    }
}

/// Whether [`run_lanes`] can run batches of [`X4`] here: on x86-64 only with
/// AVX and FMA (and without `GEARDYN_NO_FMA`, which selects the plain copy of
/// the loop for single runs, so that batches would not match them).
pub(super) fn batches_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return fma_copy_available();
    #[allow(unreachable_code)]
    true
}

/// Whether the AVX and FMA copy of the loop runs here (x86-64 with both, and
/// no `GEARDYN_NO_FMA`).
#[cfg(target_arch = "x86_64")]
fn fma_copy_available() -> bool {
    std::env::var_os("GEARDYN_NO_FMA").is_none()
        && std::arch::is_x86_feature_detected!("fma")
        && std::arch::is_x86_feature_detected!("avx")
}

/// The local geometry polynomials of `shape` (paper or exact form, half
/// backlash `hb`) about (ex, ey).
fn fit_geometry(shape: &Shape, paper: bool, hb: f64, ex: f64, ey: f64) -> LocalGeometry {
    LocalGeometry::fit(
        |x, y| shape.quantities(paper, x, y),
        |x, y| hb + shape.backlash_change(x, y),
        paper,
        shape.added(),
        ex,
        ey,
    )
}

/// What the loop keeps per simulation besides its kernel: the reference
/// stepper, the statistics, the last contact state, the sink, the first error
/// whether the lane still runs, and whether it has been replaced by a copy
/// of a live lane after it stopped.
pub(super) struct LaneIo<'r, 's> {
    pub stepper: &'r Stepper<'s>,
    pub stats: Stats,
    pub last: Contact,
    pub sink: &'r mut dyn RecordSink,
    pub result: Result<()>,
    pub live: bool,
    pub parked: bool,
}

/// (u, v, a) of one simulation.
pub(super) type State = (Vec6, Vec6, Vec6);

/// Runs `lanes` (one per lane of `L`) from step 0 to `n_steps`, each with its
/// own statistics, sink and result in `io` and state in `states`: the AVX and
/// FMA copy where the processor has them, the plain one otherwise.
pub(super) fn run_lanes<L: Lane>(
    lanes: &mut [FastNewmark],
    io: &mut [LaneIo],
    states: &mut [State],
    settings: &Settings,
    n_steps: u64,
) {
    #[cfg(target_arch = "x86_64")]
    if fma_copy_available() {
        // SAFETY: the processor has the AVX and FMA instructions.
        return unsafe { run_lanes_fma::<L>(lanes, io, states, settings, n_steps) };
    }
    #[cfg(target_arch = "aarch64")]
    return Engine::<L>::new(lanes).run::<Fused>(io, states, settings, n_steps);
    #[allow(unreachable_code)]
    Engine::<L>::new(lanes).run::<Separate>(io, states, settings, n_steps)
}

/// [`run_lanes`] compiled with the AVX and FMA instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
unsafe fn run_lanes_fma<L: Lane>(
    lanes: &mut [FastNewmark],
    io: &mut [LaneIo],
    states: &mut [State],
    settings: &Settings,
    n_steps: u64,
) {
    Engine::<L>::new(lanes).run::<Fused>(io, states, settings, n_steps)
}

/// The per-simulation constants side by side, one lane each.
struct Pack<L: Lane> {
    inv_d0: L,
    rb: [L; 2],
    half_backlash: L,
    rot_rate_offset: L,
    speeds: [L; 2],
    /// The square of the damping factor f of c_m = f sqrt(k_m).
    damping_sq: L,
    /// d_0 sin alpha_0 (m).
    line0: L,
    mass: [L; NDOF],
    ks: [L; NDOF],
    cs: [L; NDOF],
    fext: [L; NDOF],
    dinv: [L; NDOF],
    x_weights: [L; NDOF],
    me: [L; 2],
    gravity: [L; 2],
    schur_const: [L; 2],
    /// The centre of each lane's [`Taylor`] polynomials, their half width.
    ex_t: L,
    ey_t: L,
    radius: L,
    bt_lo: L,
    /// geo[j][q]: the coefficients of the [`Taylor`] polynomials, lane by lane.
    geo: [[L; NQ]; 6],
    /// cubic[l][k][q]: the coefficients of the cubics of [`LocalGeometry`],
    /// for the lanes that evaluate them (whose ex_t, ey_t and radius are then
    /// the centre and half width of the cubics' square).
    cubic: [[[L; NQ]; NODES]; NODES],
    /// The lanes that evaluate the cubics.
    is_cubic: L::M,
}

/// The loop over the lanes of `L`.
struct Engine<'l, 'a, L: Lane> {
    lanes: &'l mut [FastNewmark<'a>],
    p: Pack<L>,
    // The same in every lane (a batch only groups such simulations).
    dt: f64,
    half_dt2: f64,
    ck: f64,
    cg: f64,
    paper: bool,
    unbalance: bool,
    has_ste: bool,
    other_stiffness: bool,
    schur_is_const: [bool; 2],
    max_iter: u32,
    /// The potential-energy tables all lanes share (None: each lane's own
    /// stiffness model, evaluated lane by lane).
    pem: Option<PemLookup>,
    rotors: Rotors<L>,
    /// The table intervals each candidate pair read last.
    intervals: [[Interval<L>; 2]; MAX_PAIRS + 2],
    /// floor(r_b angle / p_b) at the last lookup, NaN where not known.
    pitch: L,
    /// Which geometry polynomials the lanes evaluate.
    mode: GeoMode,
}

/// Which geometry polynomials the lanes of a batch evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GeoMode {
    /// The Taylor polynomials, every lane.
    Taylor,
    /// The cubics, every lane.
    Cubic,
    /// Some each: both, selected lane by lane.
    Mixed,
}

/// [`Rotor`] for each gear and lane: cos and sin of Omega t + phase advanced
/// by the same rotation, recomputed exactly at the same steps.
struct Rotors<L: Lane> {
    speed: [L; 2],
    phase: [L; 2],
    step_cos: [L; 2],
    step_sin: [L; 2],
    sin: [L; 2],
    cos: [L; 2],
    index: u64,
    dt: f64,
}

impl<L: Lane> Rotors<L> {
    fn new(lanes: &[FastNewmark]) -> Self {
        let rotors: Vec<[Rotor; 2]> = lanes.iter().map(|k| k.rotors).collect();
        Self::of(&rotors, lanes[0].dt)
    }

    /// The rotors of each lane, for steps of `dt`.
    fn of(rotors: &[[Rotor; 2]], dt: f64) -> Self {
        let g = |f: &dyn Fn(&Rotor) -> f64, i: usize| {
            let mut x = L::splat(0.0);
            for (l, r) in rotors.iter().enumerate() {
                x.put(l, f(&r[i]));
            }
            x
        };
        let pair = |f: &dyn Fn(&Rotor) -> f64| [g(f, 0), g(f, 1)];
        let mut r = Rotors {
            speed: pair(&|r| r.speed),
            phase: pair(&|r| r.phase),
            step_cos: pair(&|r| r.step_cos),
            step_sin: pair(&|r| r.step_sin),
            sin: pair(&|_| 0.0),
            cos: pair(&|_| 1.0),
            index: 0,
            dt,
        };
        r.exact(0);
        r
    }

    /// Exact values at step m, as [`Rotor::exact`].
    fn exact(&mut self, m: u64) {
        for i in 0..2 {
            for l in 0..L::N {
                let arg = self.speed[i].get(l) * (m as f64 * self.dt) + self.phase[i].get(l);
                let (s, c) = arg.sin_cos();
                self.sin[i].put(l, s);
                self.cos[i].put(l, c);
            }
        }
        self.index = m;
    }

    /// (sin, cos) of each gear's Omega m dt + phase: the last step's turned by
    /// Omega dt, recomputed exactly every RESYNC steps and after a jump.
    #[inline(always)]
    fn at<A: MulAdd>(&mut self, m: u64) -> ([L; 2], [L; 2]) {
        if m == self.index + 1 && m % RESYNC != 0 {
            for i in 0..2 {
                let (s, c) = (self.sin[i], self.cos[i]);
                let (sc, ss) = (self.step_cos[i], self.step_sin[i]);
                self.sin[i] = L::fma::<A>(s, sc, c * ss);
                self.cos[i] = L::fma::<A>(c, sc, -(s * ss));
            }
            self.index = m;
        } else if m != self.index {
            self.exact(m);
        }
        (self.sin, self.cos)
    }
}

/// One Newton iteration's outcome, lane by lane: lambda of the correction
/// x = P - lambda A^-1 g of a (P and A^-1 g are in [`Scratch`]), whether the
/// drive flanks are in contact, h, and whether the kernel can take the step.
struct Iteration<L: Lane> {
    lambda: L,
    drive: L::M,
    h: L,
    ok: L::M,
}

/// What one Newton iteration leaves in memory for the update: the linear part
/// P and A^-1 g (see [`Engine::newton`]).
#[derive(Clone, Copy)]
struct Scratch<L: Lane> {
    p: [L; NDOF],
    ag: [L; NDOF],
}

/// Tells the compiler that the memory of `x` may have changed: what was stored
/// there is read back from memory afterwards instead of being kept in a
/// register. Sixteen vector registers do not hold a step's arrays, and the
/// compiler's own spills of them cost more loads and stores than reading them
/// back where they are used (a batch step on this code's first machine, a Zen 1
/// core, is bound by its loads and stores).
#[inline(always)]
fn reload<T>(x: &mut T) {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    // SAFETY: an empty assembly block: it reads, writes and jumps nowhere.
    unsafe {
        std::arch::asm!("/* {0} */", in(reg) x as *mut T, options(nostack, preserves_flags))
    };
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    std::hint::black_box(x);
}

/// One step's outcome, lane by lane: contact, h, iterations and whether the
/// kernel took the step (else the reference stepper must).
struct StepOut<L: Lane> {
    drive: L::M,
    h: L,
    iters: [u32; 4],
    ok: L::M,
}

#[inline(always)]
fn gather<L: Lane>(lanes: &[FastNewmark], f: impl Fn(&FastNewmark) -> f64) -> L {
    let mut x = L::splat(0.0);
    for (l, k) in lanes.iter().enumerate() {
        x.put(l, f(k));
    }
    x
}

#[inline(always)]
fn gather6<L: Lane>(lanes: &[FastNewmark], f: impl Fn(&FastNewmark) -> Vec6) -> [L; NDOF] {
    let mut x = [L::splat(0.0); NDOF];
    for (l, k) in lanes.iter().enumerate() {
        let v = f(k);
        for i in 0..NDOF {
            x[i].put(l, v[i]);
        }
    }
    x
}

impl<'l, 'a, L: Lane> Engine<'l, 'a, L> {
    /// The engine for `lanes` (L::N of them, alike in everything a batch groups by).
    fn new(lanes: &'l mut [FastNewmark<'a>]) -> Self {
        let k0 = &lanes[0];
        let p = pack(lanes);
        let mut e = Engine {
            dt: k0.dt,
            half_dt2: k0.half_dt2,
            ck: k0.ck,
            cg: k0.cg,
            paper: k0.paper,
            unbalance: lanes.iter().any(|k| k.unbalance),
            has_ste: lanes.iter().any(|k| k.has_ste),
            other_stiffness: matches!(k0.stiff, Stiff::Other(_)),
            schur_is_const: k0.schur_inv_const.map(|c| c.is_some()),
            max_iter: k0.max_iter,
            pem: match &k0.stiff {
                Stiff::Pem(t) => Some(t.clone()),
                Stiff::Other(_) => None,
            },
            rotors: Rotors::new(lanes),
            intervals: [[Interval::none(); 2]; MAX_PAIRS + 2],
            pitch: L::splat(f64::NAN),
            mode: GeoMode::Taylor,
            lanes,
            p,
        };
        for l in 0..L::N {
            e.load_geometry(l);
        }
        e
    }

    /// Copies lane `l`'s local geometry into the pack.
    fn load_geometry(&mut self, l: usize) {
        let k = &self.lanes[l];
        self.p.bt_lo.put(l, k.geo.bt_lo);
        self.p.is_cubic.put(l, k.cubic_mode);
        if k.cubic_mode {
            let g = &k.geo;
            self.p.ex_t.put(l, g.ex_c);
            self.p.ey_t.put(l, g.ey_c);
            self.p.radius.put(l, GEO_HALF_WIDTH);
            for (pl, gl) in self.p.cubic.iter_mut().zip(&g.c) {
                for (pk, gk) in pl.iter_mut().zip(gl) {
                    for (pq, gq) in pk.iter_mut().zip(gk) {
                        pq.put(l, *gq);
                    }
                }
            }
        } else {
            let t = &k.taylor;
            self.p.ex_t.put(l, t.ex);
            self.p.ey_t.put(l, t.ey);
            self.p.radius.put(l, k.geo.taylor_radius);
            for (pj, tj) in self.p.geo.iter_mut().zip(&t.c) {
                for (pc, tc) in pj.iter_mut().zip(tj) {
                    pc.put(l, *tc);
                }
            }
        }
        let cubic = self.lanes.iter().filter(|k| k.cubic_mode).count();
        self.mode = match cubic {
            0 => GeoMode::Taylor,
            n if n == self.lanes.len() => GeoMode::Cubic,
            _ => GeoMode::Mixed,
        };
    }

    /// (sin d, cos d) as [`fastmath::sin_cos_small_by`], lane by lane: its
    /// short series below [`fastmath::SHORT`], its long one below [`fastmath::SMALL`], both
    /// in vector operations where every lane is below SMALL.
    #[inline(always)]
    fn sin_cos_small<A: MulAdd>(d: L) -> (L, L) {
        let ad = d.abs();
        let tiny = ad.lt(L::splat(fastmath::SHORT));
        let d2 = d * d;
        let one = L::splat(1.0);
        #[inline(always)]
        fn short<L: Lane, A: MulAdd>(d: L, d2: L, one: L) -> (L, L) {
            let s = L::fma::<A>(-d2, L::splat(1.0 / 120.0), L::splat(1.0 / 6.0));
            let s = L::fma::<A>(-d2, s, one);
            let c = L::fma::<A>(-d2, L::splat(1.0 / 24.0), L::splat(0.5));
            let c = L::fma::<A>(-d2, c, one);
            (d * s, c)
        }
        if tiny.all() {
            return short::<L, A>(d, d2, one);
        }
        if ad.lt(L::splat(fastmath::SMALL)).all() {
            let s = L::fma::<A>(-d2, L::splat(1.0 / 5040.0), L::splat(1.0 / 120.0));
            let s = L::fma::<A>(-d2, s, L::splat(1.0 / 6.0));
            let s = L::fma::<A>(-d2, s, one);
            let c = L::fma::<A>(-d2, L::splat(1.0 / 40320.0), L::splat(1.0 / 720.0));
            let c = L::fma::<A>(-d2, c, L::splat(1.0 / 24.0));
            let c = L::fma::<A>(-d2, c, L::splat(0.5));
            let c = L::fma::<A>(-d2, c, one);
            let (s, c) = (d * s, c);
            if !tiny.any() {
                return (s, c);
            }
            let (ss, cs) = short::<L, A>(d, d2, one);
            return (L::select(tiny, ss, s), L::select(tiny, cs, c));
        }
        let (mut s, mut c) = (d, d);
        for l in 0..L::N {
            let (sl, cl) = fastmath::sin_cos_small_by::<A>(d.get(l));
            s.put(l, sl);
            c.put(l, cl);
        }
        (s, c)
    }

    /// Solves gear `i`'s arrow-shaped block of A x = b (unbalance couplings)
    /// for its three unknowns, with the couplings (pp, qq) = (-me sin, me cos)
    /// of the gear's angle, (pp, qq) times the x and y diagonal's inverses, and
    /// the inverse Schur complement. (With me = 0 it gives b times the
    /// diagonal's inverse exactly.)
    #[inline(always)]
    fn arrow<A: MulAdd>(
        &self,
        i: usize,
        (pp, qq): (L, L),
        (ppi, qqi): (L, L),
        schur_inv: L,
        b: [L; 3],
    ) -> [L; 3] {
        let o = 3 * i;
        let (ix, iy) = (self.p.dinv[o], self.p.dinv[o + 1]);
        let z = L::fma::<A>(-ppi, b[0], L::fma::<A>(-qqi, b[1], b[2])) * schur_inv;
        [
            L::fma::<A>(-pp, z, b[0]) * ix,
            L::fma::<A>(-qq, z, b[1]) * iy,
            z,
        ]
    }

    /// The linear part P = A^-1 (fext - M a1 - C v1 - K u1 + unbalance terms)
    /// of the Newton correction and A^-1 g, with A the tangent without the
    /// mesh (diagonal, or arrow-shaped with unbalance), into `out`; gear by
    /// gear, so that each gear's terms are used where they are computed.
    #[inline(always)]
    fn linear_part<A: MulAdd>(
        &mut self,
        u1: &[L; NDOF],
        v1: &[L; NDOF],
        a1: &[L; NDOF],
        g: &[L; NDOF],
        m: u64,
        out: &mut Scratch<L>,
    ) {
        let rotors = if self.unbalance {
            Some(self.rotors.at::<A>(m))
        } else {
            None
        };
        self.gear_part::<A, 0>(u1, v1, a1, g, rotors, out);
        self.gear_part::<A, 1>(u1, v1, a1, g, rotors, out);
    }

    /// Gear I's three entries of [`Engine::linear_part`], with (sin, cos) of
    /// Omega t + phase of each gear where there is unbalance.
    #[inline(always)]
    fn gear_part<A: MulAdd, const I: usize>(
        &self,
        u1: &[L; NDOF],
        v1: &[L; NDOF],
        a1: &[L; NDOF],
        g: &[L; NDOF],
        rotors: Option<([L; 2], [L; 2])>,
        out: &mut Scratch<L>,
    ) {
        let p = &self.p;
        let o = 3 * I;
        let mut b = [L::splat(0.0); 3];
        for j in 0..3 {
            let k = o + j;
            let r = L::fma::<A>(
                p.mass[k],
                a1[k],
                L::fma::<A>(p.cs[k], v1[k], p.ks[k] * u1[k]),
            );
            b[j] = p.fext[k] - r;
        }
        let Some((rs, rc)) = rotors else {
            // What the arrow solve gives with me = 0, bit for bit: the
            // unbalance terms add exact zeros and the Schur complement is the
            // diagonal.
            for j in 0..3 {
                out.p[o + j] = b[j] * p.dinv[o + j];
                out.ag[o + j] = g[o + j] * p.dinv[o + j];
            }
            return;
        };
        let (sn, cn) = (rs[I], rc[I]);
        let me = p.me[I];
        let (sf, cf) = Self::sin_cos_small::<A>(u1[o + 2]);
        // (A function, not a closure: a closure is compiled without the loop's
        // target features.)
        #[inline(always)]
        fn f<L: Lane, A: MulAdd>(a: L, b: L, c: L) -> L {
            L::fma::<A>(a, b, c)
        }
        let f = f::<L, A>;
        let s = f(sn, cf, cn * sf);
        let c = f(cn, cf, -(sn * sf));
        let w = p.speeds[I] + v1[o + 2];
        let w2 = w * w;
        let th = a1[o + 2];
        b[0] = f(me, f(th, s, w2 * c), b[0]);
        b[1] = f(-me, f(th, c, -(w2 * s)), b[1]);
        let t = f(a1[o + 1], c, -(a1[o] * s)) + f(p.gravity[0], s, -(p.gravity[1] * c));
        b[2] = f(-me, t, b[2]);
        let (pp, qq) = (-me * s, me * c);
        let schur_inv = if self.schur_is_const[I] {
            // Equal x and y support terms: pp^2 + qq^2 = me^2, a constant.
            p.schur_const[I]
        } else {
            let ck = L::splat(self.ck);
            let cg = L::splat(self.cg);
            let schur = p.mass[o + 2] + ck * p.ks[o + 2] + cg * p.cs[o + 2]
                - pp * pp * p.dinv[o]
                - qq * qq * p.dinv[o + 1];
            L::splat(1.0) / schur
        };
        let pq = (pp, qq);
        let pqi = (pp * p.dinv[o], qq * p.dinv[o + 1]);
        let x = self.arrow::<A>(I, pq, pqi, schur_inv, b);
        let y = self.arrow::<A>(I, pq, pqi, schur_inv, [g[o], g[o + 1], g[o + 2]]);
        out.p[o..o + 3].copy_from_slice(&x);
        out.ag[o..o + 3].copy_from_slice(&y);
    }

    /// One Newton iteration at the iterate (u1, v1, a1) of step index m (t = m dt)
    /// for the lanes in `active`: the correction x of a1 (Sherman-Morrison on the
    /// tangent A + w g gh^T, w = beta dt^2 k_m + gamma dt c_m, in the form
    /// x = P - lambda A^-1 g with lambda = (F + w gh.P) / (1 + w gh.A^-1 g);
    /// P and A^-1 g are left in `scratch`),
    /// whether the drive flanks are in contact, h, and whether the kernel can take
    /// the step (not at coast-side contact or outside the geometry's range).
    #[inline(always)]
    fn newton<A: MulAdd>(
        &mut self,
        u1: &[L; NDOF],
        v1: &[L; NDOF],
        a1: &[L; NDOF],
        m: u64,
        active: L::M,
        scratch: &mut Scratch<L>,
    ) -> Iteration<L> {
        let t = m as f64 * self.dt;
        let tl = L::splat(t);
        let zero = L::splat(0.0);
        let ex = (u1[3] - u1[0]) * self.p.inv_d0;
        let ey = (u1[4] - u1[1]) * self.p.inv_d0;
        let mut lx = ex - self.p.ex_t;
        let mut ly = ey - self.p.ey_t;
        let r = self.p.radius;
        let inside = lx.abs().le(r).and(ly.abs().le(r));
        let mut ok = active;
        if !inside.or(active.not()).all() {
            for l in 0..L::N {
                if active.test(l) && !inside.test(l) {
                    if self.lanes[l].relocate(ex.get(l), ey.get(l), m) {
                        self.load_geometry(l);
                        // Zero where the polynomials moved to (ex, ey).
                        lx.put(l, ex.get(l) - self.p.ex_t.get(l));
                        ly.put(l, ey.get(l) - self.p.ey_t.get(l));
                    } else {
                        ok.put(l, false);
                    }
                }
            }
        }
        // The exact form needs five quantities, the paper form eight. (Functions,
        // not closures: a closure is compiled without the loop's target features.)
        #[inline(always)]
        fn taylor<L: Lane, A: MulAdd>(p: &Pack<L>, paper: bool, lx: L, ly: L) -> [L; NQ] {
            if paper {
                eval_taylor::<L, A, true>(&p.geo, lx, ly)
            } else {
                eval_taylor::<L, A, false>(&p.geo, lx, ly)
            }
        }
        #[inline(always)]
        fn cubic<L: Lane, A: MulAdd>(p: &Pack<L>, paper: bool, lx: L, ly: L) -> [L; NQ] {
            if paper {
                eval_geometry::<L, A, NQ>(&p.cubic, lx, ly)
            } else {
                eval_geometry::<L, A, 5>(&p.cubic, lx, ly)
            }
        }
        let q = match self.mode {
            GeoMode::Taylor => taylor::<L, A>(&self.p, self.paper, lx, ly),
            GeoMode::Cubic => cubic::<L, A>(&self.p, self.paper, lx, ly),
            GeoMode::Mixed => {
                let t = taylor::<L, A>(&self.p, self.paper, lx, ly);
                let c = cubic::<L, A>(&self.p, self.paper, lx, ly);
                let mut q = t;
                for i in 0..NQ {
                    q[i] = L::select(self.p.is_cubic, c[i], t[i]);
                }
                q
            }
        };
        let p = &self.p;
        let (sp, cp) = (q[0], q[1]);
        let (ghx, ghy, hvx, hvy, dpsi) = if self.paper {
            (q[4], q[5], q[6], q[7], zero)
        } else {
            (sp, cp, sp, cp, q[4])
        };
        let [rb0, rb1] = p.rb;
        let rot = L::fma::<A>(rb0, u1[2], L::fma::<A>(rb1, u1[5], p.rot_rate_offset * tl));
        let (mut e, mut e_rate) = (zero, zero);
        if self.has_ste {
            for l in 0..L::N {
                let (el, rl) = self.lanes[l].model.params.ste.eval(t);
                e.put(l, el);
                e_rate.put(l, rl);
            }
        }
        let h = rot - e - p.half_backlash - q[2];
        // The coast flanks: q + b_t >= h + 2 b_t,lo (a NaN also hands the step over).
        let coast = L::fma::<A>(L::splat(2.0), p.bt_lo, h);
        ok = ok.and(coast.is_nan().or(coast.lt(L::splat(BACK_MARGIN))).not());
        let drive = h.gt(zero);
        let sigma = if self.other_stiffness {
            L::fma::<A>(ex, L::splat(2.0) + ex, ey * ey)
        } else {
            zero
        };
        let angle = L::fma::<A>(p.speeds[0], tl, u1[2] + dpsi);
        let one = L::splat(1.0);
        // k_m as a fraction kn / kd.
        let (kn, kd) = match &self.pem {
            Some(pem) if drive.any() => pem_stiffness::<L, A>(
                pem,
                p.line0,
                angle,
                q[3],
                &mut self.pitch,
                &mut self.intervals,
            ),
            Some(_) => (zero, one),
            None => {
                let mut k = zero;
                for l in 0..L::N {
                    if drive.test(l) {
                        let d = self.lanes[l].shape.d0 * (1.0 + sigma.get(l)).sqrt();
                        if let Stiff::Other(ms) = &self.lanes[l].stiff {
                            k.put(l, ms.value(angle.get(l), d));
                        }
                    }
                }
                (k, one)
            }
        };
        // The linear part after the branches of the lookup: its twelve
        // results would not stay in registers across them.
        let g = [sp, cp, rb0, -sp, -cp, rb1];
        self.linear_part::<A>(u1, v1, a1, &g, m, scratch);
        let p = &self.p;
        // k_m = kn / kd and c_m = f sqrt(k_m) = sqrt(f^2 kn kd) / kd. Every
        // term of lambda's fraction is multiplied by kd, so that lambda needs
        // one division and no other: kd w = ck kn + cg kd c_m and
        // kd F = kn h + kd c_m h' (with kd = 1, the quantities themselves).
        let kn = kn;
        let kdc = (kn * (kd * p.damping_sq)).max(zero).sqrt();
        let wk = L::fma::<A>(L::splat(self.cg), kdc, L::splat(self.ck) * kn);
        let hd = L::fma::<A>(
            hvx,
            v1[0] - v1[3],
            L::fma::<A>(
                hvy,
                v1[1] - v1[4],
                L::fma::<A>(
                    rb0,
                    v1[2],
                    L::fma::<A>(rb1, v1[5], p.rot_rate_offset - e_rate),
                ),
            ),
        );
        let force = L::fma::<A>(kdc, hd, kn * h);
        // gh = (ghx, ghy, r_bp, -ghx, -ghy, r_bg). (A function, not a closure:
        // a closure is compiled without the loop's target features.)
        #[inline(always)]
        fn gh_dot<L: Lane, A: MulAdd>(gh: [L; 4], x: &[L; NDOF]) -> L {
            let [ghx, ghy, rb0, rb1] = gh;
            L::fma::<A>(
                ghx,
                x[0] - x[3],
                L::fma::<A>(ghy, x[1] - x[4], L::fma::<A>(rb0, x[2], rb1 * x[5])),
            )
        }
        if L::N > 1 {
            reload(scratch);
        }
        let ghp = gh_dot::<L, A>([ghx, ghy, rb0, rb1], &scratch.p);
        let gy = gh_dot::<L, A>([ghx, ghy, rb0, rb1], &scratch.ag);
        let lambda = L::fma::<A>(wk, ghp, force) / L::fma::<A>(wk, gy, kd);
        if L::N > 1 {
            // The update reads P and A^-1 g again rather than keep them.
            reload(scratch);
        }
        Iteration {
            lambda: L::select(drive, lambda, zero),
            drive,
            h: L::select(drive, h, zero),
            ok,
        }
    }

    /// One step from the state (u, v, a) in `start` at step index m to the
    /// state in `new`: Newton from the predictor
    /// (u + dt v + dt^2 a / 2, v + dt a, a) until the correction is below the
    /// tolerance, lane by lane. (Two buffers: the start of a step stays where
    /// it is for a lane that the reference stepper must take.)
    #[inline(always)]
    fn step<A: MulAdd>(
        &mut self,
        start: &[[L; NDOF]; 3],
        new: &mut [[L; NDOF]; 3],
        scratch: &mut Scratch<L>,
        m: u64,
    ) -> StepOut<L> {
        let (dt, hdt2) = (L::splat(self.dt), L::splat(self.half_dt2));
        let (ck, cg) = (L::splat(self.ck), L::splat(self.cg));
        let one = L::splat(1.0);
        let [u, v, a] = start;
        let [u1, v1, a1] = new;
        for i in 0..NDOF {
            u1[i] = L::fma::<A>(hdt2, a[i], L::fma::<A>(dt, v[i], u[i]));
            v1[i] = L::fma::<A>(dt, a[i], v[i]);
        }
        let mut active = L::M::yes();
        let mut done = L::M::no();
        let mut iters = [0u32; 4];
        // The first iteration: a1 = a, every lane iterates (no selection).
        let it = self.newton::<A>(u1, v1, a, m, active, scratch);
        // |x_i| w_i <= 1 for every i, without a maximum (NaN fails it).
        let mut converged = L::M::yes();
        for i in 0..NDOF {
            let x = L::fma::<A>(-it.lambda, scratch.ag[i], scratch.p[i]);
            converged = converged.and((x * self.p.x_weights[i]).abs().le(one));
            u1[i] = L::fma::<A>(ck, x, u1[i]);
            v1[i] = L::fma::<A>(cg, x, v1[i]);
            a1[i] = a[i] + x;
        }
        // The common step of a batch: every lane converged in the kernel at
        // once. (Not for single runs, whose loop came out slower with it.)
        if L::N > 1 && converged.and(it.ok).all() {
            return StepOut {
                drive: it.drive,
                h: it.h,
                iters: [1; 4],
                ok: L::M::yes(),
            };
        }
        let mut drive = it.drive;
        let mut h = it.h;
        let mut n = 1u32;
        let mut ok = it.ok;
        let mut lambda = it.lambda;
        loop {
            if n > 1 {
                let it = self.newton::<A>(u1, v1, a1, m, active, scratch);
                lambda = it.lambda;
                converged = L::M::yes();
                for i in 0..NDOF {
                    let x = L::fma::<A>(-it.lambda, scratch.ag[i], scratch.p[i]);
                    converged = converged.and((x * self.p.x_weights[i]).abs().le(one));
                    u1[i] = L::select(active, L::fma::<A>(ck, x, u1[i]), u1[i]);
                    v1[i] = L::select(active, L::fma::<A>(cg, x, v1[i]), v1[i]);
                    a1[i] = L::select(active, a1[i] + x, a1[i]);
                }
                drive = active.pick(it.drive, drive);
                h = L::select(active, it.h, h);
                ok = it.ok;
            }
            for (l, k) in iters.iter_mut().enumerate().take(L::N) {
                if active.test(l) {
                    *k = n;
                }
            }
            // Whether the correction was finite, only where some lane did not
            // converge (a lane that did had a finite one).
            let mut finite = L::M::yes();
            if !converged.all() {
                for i in 0..NDOF {
                    let x = L::fma::<A>(-lambda, scratch.ag[i], scratch.p[i]);
                    finite = finite.and(x.is_finite());
                }
            }
            let go_on = ok.and(converged.not());
            done = done.or(active.and(ok).and(converged));
            active = active.and(go_on).and(finite).and(if n >= self.max_iter {
                L::M::no()
            } else {
                L::M::yes()
            });
            if !active.any() {
                return StepOut {
                    drive,
                    h,
                    iters,
                    ok: done,
                };
            }
            n += 1;
        }
    }

    /// Replaces dead lane `l` by a copy of live lane `src`, whose results it
    /// then repeats (they are not used).
    fn park(&mut self, l: usize, src: usize) {
        self.lanes[l] = self.lanes[src].clone();
        self.p = pack(self.lanes);
        // The tables' bases depend on the lane's constants.
        self.pitch = L::splat(f64::NAN);
        let r = &mut self.rotors;
        for x in [
            &mut r.speed,
            &mut r.phase,
            &mut r.step_cos,
            &mut r.step_sin,
            &mut r.sin,
            &mut r.cos,
        ] {
            for xi in x.iter_mut() {
                let v = xi.get(src);
                xi.put(l, v);
            }
        }
        for k in 0..L::N {
            self.load_geometry(k);
        }
    }

    /// The loop: every lane from step 0 to `n_steps`, each handing the steps
    /// the kernel cannot take to its own reference stepper; a lane that fails
    /// keeps its error and is replaced by a copy of a live lane.
    #[inline(always)]
    fn run<A: MulAdd>(
        mut self,
        io: &mut [LaneIo],
        states: &mut [State],
        settings: &Settings,
        n_steps: u64,
    ) {
        let zero = L::splat(0.0);
        // The latest state and a spare buffer: a step writes the spare, and the
        // two swap (the spare then holds the step's start).
        let mut buf0 = [[zero; NDOF]; 3];
        let mut buf1 = [[zero; NDOF]; 3];
        for (l, s) in states.iter().enumerate() {
            for i in 0..NDOF {
                buf0[0][i].put(l, s.0[i]);
                buf0[1][i].put(l, s.1[i]);
                buf0[2][i].put(l, s.2[i]);
            }
        }
        let (mut state, mut spare) = (&mut buf0, &mut buf1);
        let mut scratch = Scratch {
            p: [zero; NDOF],
            ag: [zero; NDOF],
        };
        let lane_of = |x: &[L; NDOF], l: usize| -> Vec6 { std::array::from_fn(|i| x[i].get(l)) };
        let dt = self.dt;
        let lim = L::splat(settings.runaway_limit);
        // Countdowns instead of m % k (a 64-bit division per step).
        let mut to_record = settings.record_every;
        let mut to_progress = settings.progress_every;
        let mut fast_steps = [0u64; 4];
        let mut iterations = [0u64; 4];
        let mut max_iters = [0u32; 4];
        // Steps every lane took in the kernel with one Newton iteration.
        let mut common = 0u64;
        // Whether a lane stopped in this step.
        let mut died = false;
        // Lane by lane: whether the last contact was on the drive flanks, and
        // whether any lane's last contact was on the coast flanks.
        let mut last_drive = L::M::no();
        for (l, o) in io.iter().enumerate() {
            last_drive.put(l, o.last == Contact::Drive);
        }
        let mut any_back = io.iter().any(|o| o.last == Contact::Back);
        for n in 0..n_steps {
            let m = n + 1;
            let out = self.step::<A>(state, spare, &mut scratch, m);
            std::mem::swap(&mut state, &mut spare);
            let [u, v, a] = &mut *state;
            let mut h = out.h;
            let mut drive = out.drive;
            let mut now = [Contact::Separated; 4];
            if out.ok.all() {
                if out.iters == [1; 4] {
                    // The common step: every lane in the kernel, one iteration.
                    common += 1;
                } else {
                    for l in 0..L::N {
                        fast_steps[l] += 1;
                        iterations[l] += out.iters[l] as u64;
                        max_iters[l] = max_iters[l].max(out.iters[l]);
                    }
                }
            } else {
                let [u0, v0, a0] = &*spare;
                for l in 0..L::N {
                    if out.ok.test(l) {
                        fast_steps[l] += 1;
                        iterations[l] += out.iters[l] as u64;
                        max_iters[l] = max_iters[l].max(out.iters[l]);
                        continue;
                    }
                    let t0 = n as f64 * dt;
                    let t1 = m as f64 * dt;
                    let (ul, vl, al) = (lane_of(u0, l), lane_of(v0, l), lane_of(a0, l));
                    match io[l].stepper.step(t0, t1 - t0, &ul, &vl, &al, m) {
                        Ok(r) => {
                            iterations[l] += r.iters as u64;
                            max_iters[l] = max_iters[l].max(r.iters);
                            for i in 0..NDOF {
                                u[i].put(l, r.u[i]);
                                v[i].put(l, r.v[i]);
                                a[i].put(l, r.a[i]);
                            }
                            h.put(l, r.ms.h);
                            drive.put(l, r.ms.contact == Contact::Drive);
                            now[l] = r.ms.contact;
                        }
                        Err(e) => {
                            if io[l].live {
                                io[l].result = Err(e);
                                io[l].live = false;
                                died = true;
                            }
                        }
                    }
                }
            }
            // Runaway: x or y of either gear, or h, beyond the limit.
            let run_away = h
                .abs()
                .gt(lim)
                .or(u[0].abs().gt(lim))
                .or(u[1].abs().gt(lim))
                .or(u[3].abs().gt(lim))
                .or(u[4].abs().gt(lim));
            if run_away.any() {
                for (l, o) in io.iter_mut().enumerate() {
                    if run_away.test(l) && o.live {
                        o.result = Err(Error::Runaway {
                            limit: settings.runaway_limit,
                            time: m as f64 * dt,
                            step: m,
                            state: lane_of(u, l),
                        });
                        o.live = false;
                        died = true;
                    }
                }
            }
            // Contact changes: only where a lane's drive state changed, a lane
            // was or is on the coast flanks, or the reference stepper stepped.
            let changed = drive.pick(last_drive.not(), last_drive);
            if changed.any() || any_back || !out.ok.all() {
                any_back = false;
                for (l, o) in io.iter_mut().enumerate() {
                    let c = if drive.test(l) {
                        Contact::Drive
                    } else if out.ok.test(l) {
                        Contact::Separated
                    } else {
                        now[l]
                    };
                    super::count_contact(&mut o.stats, &mut o.last, c);
                    any_back |= o.last == Contact::Back;
                }
            }
            last_drive = drive;
            to_record = to_record.wrapping_sub(1);
            if to_record == 0 {
                to_record = settings.record_every;
                for (l, o) in io.iter_mut().enumerate() {
                    if !o.live {
                        continue;
                    }
                    o.stats.steps = m;
                    let (ul, vl) = (lane_of(u, l), lane_of(v, l));
                    let model = self.lanes[l].model;
                    if let Err(e) =
                        super::record(model, m as f64 * dt, &ul, &vl, &mut o.stats, o.sink)
                    {
                        o.result = Err(e);
                        o.live = false;
                        died = true;
                    }
                }
            }
            to_progress = to_progress.wrapping_sub(1);
            if to_progress == 0 {
                to_progress = settings.progress_every;
                for o in io.iter_mut().filter(|o| o.live) {
                    o.sink.progress(m, n_steps);
                }
            }
            if died {
                died = false;
                // Park each newly dead lane on a live one; stop when none is left.
                let Some(src) = io.iter().position(|o| o.live) else {
                    return;
                };
                for l in 0..L::N {
                    if !io[l].live && !io[l].parked {
                        io[l].parked = true;
                        self.park(l, src);
                        for x in [&mut *u, &mut *v, &mut *a] {
                            for xi in x.iter_mut() {
                                let val = xi.get(src);
                                xi.put(l, val);
                            }
                        }
                    }
                }
            }
        }
        for (l, o) in io.iter_mut().enumerate() {
            o.stats.steps = n_steps;
            o.stats.kernel_steps += fast_steps[l] + common;
            o.stats.newton_iterations += iterations[l] + common;
            let most = if common > 0 {
                max_iters[l].max(1)
            } else {
                max_iters[l]
            };
            o.stats.max_newton_iterations = o.stats.max_newton_iterations.max(most);
            let [u, v, a] = &*state;
            states[l] = (lane_of(u, l), lane_of(v, l), lane_of(a, l));
        }
    }
}

/// The interval of a uniform table that one candidate pair read last, lane by
/// lane, with its cubic's coefficients: the next lookup in the same interval
/// (the next few hundred steps at the paper's dt) needs neither the index nor
/// the load.
#[derive(Clone, Copy)]
struct Interval<L: Lane> {
    i: L,
    c: [L; 4],
    /// The part of the table's argument u (in intervals) that does not
    /// change while the pitches rolled keep their integer part (see
    /// [`pem_stiffness`]).
    base: L,
}

impl<L: Lane> Interval<L> {
    /// No interval yet (the first lookup reads one).
    fn none() -> Self {
        Interval {
            i: L::splat(-10.0),
            c: [L::splat(0.0); 4],
            base: L::splat(0.0),
        }
    }
}

/// A uniform table's cubic at the argument `u` (in intervals: (x - x_0) / h
/// at the abscissa x), lane by lane, as [`UniformTable::eval_by`] evaluates
/// it, the interval read from `last` when every lane is still in it.
#[inline(always)]
fn table<L: Lane, A: MulAdd>(t: &UniformTable, u: L, last: &mut Interval<L>) -> L {
    let (_, _, coeffs) = t.raw();
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    // u - i is exact here, and lies in [0, 1) exactly when i = floor(u).
    let mut w = u - last.i;
    if !w.ge(zero).and(w.lt(one)).all() {
        // Truncation clamped to the intervals, as the scalar lookup does.
        let i = u
            .trunc()
            .max(zero)
            .min_of(L::splat((coeffs.len() - 1) as f64));
        // SAFETY: i is an integer in 0..coeffs.len() (max and min of a
        // truncation; f64::max gives 0 for a NaN).
        last.c = unsafe { L::rows(coeffs, i) };
        last.i = i;
        w = u - i;
    }
    let [c0, c1, c2, c3] = last.c;
    L::fma::<A>(L::fma::<A>(L::fma::<A>(c3, w, c2), w, c1), w, c0)
}

/// k_m from the potential-energy tables at pinion angle `angle` with the line
/// length d sin alpha = `line0` + `dline`, lane by lane, as a fraction
/// (n, d), k_m = n / d: the pairs in contact among the candidates
/// base - p_b + j p_b, their stiffnesses summed as one fraction num / den,
/// then scaled, n = factor num + offset den, d = den (the caller folds d into
/// the correction's one division).
///
/// The tables' arguments do not wait for the fraction of a pitch. With
/// x = r_b angle / p_b the pitches rolled and n = floor(x) (kept while x stays
/// in [n, n + 1)), candidate j's roll is s_j = (x - n + j - 1) p_b + start_0,
/// and the tables' arguments (s_j - x_0) / h and (line - s_j - x_0) / h are
/// one multiply-add in the angle, a second one in dline, from a base that
/// changes with n alone (`Interval::base`). Each is evaluated as the
/// multiply-add of its terms, as exact as (s_j - x_0) / h was: both err by a
/// few units in the last place of x p_b / h.
#[inline(always)]
fn pem_stiffness<L: Lane, A: MulAdd>(
    p: &PemLookup,
    line0: L,
    angle: L,
    dline: L,
    pitch: &mut L,
    last: &mut [[Interval<L>; 2]; MAX_PAIRS + 2],
) -> (L, L) {
    let x = L::splat(p.pinion_base_radius) * angle * L::splat(p.inv_base_pitch);
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    // x - n is exact where n <= x < n + 1 (and NaN where the pitch is not known).
    let mut f = x - *pitch;
    if !f.ge(zero).and(f.lt(one)).all() {
        let t = x.trunc();
        let n = L::select(x.lt(t), t - one, t);
        *pitch = n;
        f = x - n;
        let (xp, hp) = (p.pinion.raw().0, p.pinion.raw().1);
        let (xg, hg) = (p.gear.raw().0, p.gear.raw().1);
        for (j, last) in last.iter_mut().enumerate().take(p.candidates) {
            let shift = L::splat(j as f64 - 1.0) - n;
            let s0 = L::fma::<A>(shift, L::splat(p.base_pitch), L::splat(p.start0));
            last[0].base = (s0 - L::splat(xp)) * L::splat(hp);
            last[1].base = (line0 - s0 - L::splat(xg)) * L::splat(hg);
        }
    }
    let line = line0 + dline;
    let start = line - L::splat(p.gear_tip_roll);
    let pb = L::splat(p.base_pitch);
    let mut s = L::fma::<A>(f, pb, L::splat(p.start0 - p.base_pitch));
    let (mut num, mut den) = (L::splat(0.0), one);
    let mut count = L::splat(0.0);
    let (tip, max) = (L::splat(p.pinion_tip_roll), L::splat(MAX_PAIRS as f64));
    for last in last.iter_mut().take(p.candidates) {
        let m = s.ge(start).and(s.lt(tip)).and(count.lt(max));
        if m.any() {
            let up = L::fma::<A>(angle, L::splat(p.pinion_per_angle), last[0].base);
            let ug = L::fma::<A>(
                dline,
                L::splat(p.gear.raw().1),
                L::fma::<A>(angle, L::splat(-p.gear_per_angle), last[1].base),
            );
            let c = L::splat(p.hertz)
                + table::<L, A>(&p.pinion, up, &mut last[0])
                + table::<L, A>(&p.gear, ug, &mut last[1]);
            num = L::select(m, L::fma::<A>(num, c, den), num);
            den = L::select(m, den * c, den);
            count = L::select(m, count + one, count);
        }
        s = s + pb;
    }
    (
        L::fma::<A>(L::splat(p.factor), num, L::splat(p.offset) * den),
        den,
    )
}

/// The per-simulation constants of `lanes` side by side (the local geometry
/// is loaded separately).
fn pack<L: Lane>(lanes: &[FastNewmark]) -> Pack<L> {
    Pack {
        inv_d0: gather(lanes, |k| k.inv_d0),
        rb: [gather(lanes, |k| k.rb[0]), gather(lanes, |k| k.rb[1])],
        half_backlash: gather(lanes, |k| k.half_backlash),
        rot_rate_offset: gather(lanes, |k| k.rot_rate_offset),
        speeds: [
            gather(lanes, |k| k.speeds[0]),
            gather(lanes, |k| k.speeds[1]),
        ],
        damping_sq: gather(lanes, |k| k.damping_factor * k.damping_factor),
        line0: gather(lanes, |k| k.shape.line0),
        mass: gather6(lanes, |k| k.mass),
        ks: gather6(lanes, |k| k.ks),
        cs: gather6(lanes, |k| k.cs),
        fext: gather6(lanes, |k| k.fext),
        dinv: gather6(lanes, |k| k.dinv),
        x_weights: gather6(lanes, |k| k.x_weights),
        me: [gather(lanes, |k| k.me[0]), gather(lanes, |k| k.me[1])],
        gravity: [
            gather(lanes, |k| k.gravity[0]),
            gather(lanes, |k| k.gravity[1]),
        ],
        schur_const: [
            gather(lanes, |k| k.schur_inv_const[0].unwrap_or(0.0)),
            gather(lanes, |k| k.schur_inv_const[1].unwrap_or(0.0)),
        ],
        ex_t: L::splat(0.0),
        ey_t: L::splat(0.0),
        radius: L::splat(0.0),
        bt_lo: L::splat(0.0),
        geo: [[L::splat(0.0); NQ]; 6],
        cubic: [[[L::splat(0.0); NQ]; NODES]; NODES],
        is_cubic: L::M::no(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_fit_reproduces_cubics() {
        let z = chebyshev_nodes();
        let f = |x: f64| 0.5 - 2.0 * x + 0.25 * x * x - 3.0 * x * x * x;
        let c = chebyshev_monomials(&z.map(f));
        for (got, want) in c.iter().zip([0.5, -2.0, 0.25, -3.0]) {
            assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        }
    }

    /// [`eval_taylor`] for either form.
    fn eval_taylor_any<A: MulAdd>(paper: bool, c: &[[f64; NQ]; 6], s: f64, t: f64) -> [f64; NQ] {
        if paper {
            eval_taylor::<f64, A, true>(c, s, t)
        } else {
            eval_taylor::<f64, A, false>(c, s, t)
        }
    }

    #[test]
    fn geometry_polynomials_match_the_functions() {
        let pair = crate::geometry::GearPair::new(&crate::presets::paper_pair()).unwrap();
        let rsum = pair.base_radius_sum();
        let d0 = pair.centre_distance;
        let sh = Shape::new(rsum, d0);
        // What each quantity is added to, whose rounding its error must stay
        // below: sin psi and cos psi, the direction and rate coefficients and
        // psi - alpha_0 (in an angle of order 1 rad) are of order 1; the
        // centre-dependent part of h enters h (micrometres: 1e-5 m); the line
        // length change enters d_0 sin alpha_0.
        let scale = [1.0, 1.0, 1e-5, sh.line0, 1.0, 1.0, 1.0, 1.0];
        for paper in [false, true] {
            for (exc, eyc) in [(0.0, 0.0), (1e-5, -3e-5), (-2e-4, 1e-4)] {
                let geo = LocalGeometry::fit(
                    |x, y| sh.quantities(paper, x, y),
                    |x, y| sh.backlash_change(x, y),
                    paper,
                    sh.added(),
                    exc,
                    eyc,
                );
                let point = |i: usize, j: usize| {
                    (
                        GEO_HALF_WIDTH * (i as f64 / 20.0 - 1.0),
                        GEO_HALF_WIDTH * (j as f64 / 20.0 - 1.0),
                    )
                };
                // The largest magnitude of each quantity on the square.
                let mut big = [0.0f64; NQ];
                for j in 0..=40 {
                    for i in 0..=40 {
                        let (dx, dy) = point(i, j);
                        let want = sh.quantities(paper, exc + dx, eyc + dy);
                        for q in 0..NQ {
                            big[q] = big[q].max(want[q].abs());
                        }
                    }
                }
                let mut worst: f64 = 0.0;
                for j in 0..=40 {
                    for i in 0..=40 {
                        let (dx, dy) = point(i, j);
                        let got = geo.eval::<Separate>(dx, dy);
                        let want = sh.quantities(paper, exc + dx, eyc + dy);
                        for q in 0..NQ {
                            // Rounding (amplified by the monomial form): 32 ulp of the
                            // quantity's largest value on the square; truncation:
                            // below 1/16 ulp of what it is added to.
                            let err = (got[q] - want[q]).abs();
                            let tol = f64::EPSILON / 16.0 * scale[q] + 32.0 * f64::EPSILON * big[q];
                            worst = worst.max(err / tol);
                            assert!(
                                err <= tol,
                                "paper {paper}, quantity {q} at ({dx:e}, {dy:e}): {} vs {}",
                                got[q],
                                want[q]
                            );
                        }
                        let bt = sh.backlash_change(exc + dx, eyc + dy);
                        assert!(geo.bt_lo <= bt, "{} > {bt}", geo.bt_lo);
                    }
                }
                assert!(worst > 0.0);
                // The Taylor polynomials about points of the square, on their
                // own squares: the cubic's tolerance plus 1/16 ulp of what the
                // quantity is added to for the truncation.
                let r = geo.taylor_radius;
                assert!(r > 1e-8 && r <= TAYLOR_MAX, "radius {r:e}");
                let lim = GEO_HALF_WIDTH - TAYLOR_MAX;
                assert!(geo.taylor(exc + 1.01 * lim, eyc).is_none());
                assert!(geo.taylor(exc, eyc - 1.01 * lim).is_none());
                let m = if paper { NQ } else { 5 };
                let mut worst: f64 = 0.0;
                for (a, b) in [
                    (0.0, 0.0),
                    (0.999 * lim, -0.999 * lim),
                    (-0.3 * lim, 0.7 * lim),
                ] {
                    let (tx, ty) = (exc + a, eyc + b);
                    let t = geo.taylor(tx, ty).unwrap();
                    for j in 0..=10 {
                        for i in 0..=10 {
                            let s = r * (i as f64 / 5.0 - 1.0);
                            let u = r * (j as f64 / 5.0 - 1.0);
                            let got = eval_taylor_any::<Separate>(paper, &t.c, s, u);
                            let want = sh.quantities(paper, tx + s, ty + u);
                            for q in 0..NQ {
                                let err = (got[q] - want[q]).abs();
                                if q >= m {
                                    assert_eq!(got[q], 0.0);
                                    continue;
                                }
                                let tol =
                                    f64::EPSILON / 8.0 * scale[q] + 32.0 * f64::EPSILON * big[q];
                                worst = worst.max(err / tol);
                                assert!(
                                    err <= tol,
                                    "paper {paper}, Taylor about ({a:e}, {b:e}), quantity {q} at \
                                     ({s:e}, {u:e}): {} vs {}",
                                    got[q],
                                    want[q]
                                );
                            }
                        }
                    }
                }
                assert!(worst > 0.0);
            }
        }
        // The functions themselves against the model's formulas (acos and asin of
        // rounded cosines, so only to about 1e-15).
        for k in 0..=200 {
            let s = 2e-3 * (k as f64 / 100.0 - 1.0);
            let d = d0 * (1.0 + s).sqrt();
            let alpha = (rsum / d).acos();
            let alpha0 = (rsum / d0).acos();
            assert!((sh.dalpha(s) - (alpha - alpha0)).abs() < 2e-15, "{s}");
            let inv = |a: f64| a.tan() - a;
            assert!(
                (sh.dinv(s) - (inv(alpha) - inv(alpha0))).abs() < 2e-15,
                "{s}"
            );
            assert!((sh.tan(s) - alpha.tan()).abs() < 4e-15, "{s}");
            let line = d * alpha.sin() - d0 * alpha0.sin();
            assert!(
                (sh.dline(s) - line).abs() < 2e-16,
                "{s}: {:e}",
                sh.dline(s) - line
            );
        }
    }

    /// Runs `sims` of the paper (paper form) for `steps` steps of `dt` in the
    /// kernel, as a batch of four and one by one: the final states and the
    /// steps at which each turned to the cubics.
    fn batch_and_single(
        sims: [usize; 4],
        dt: f64,
        steps: u64,
    ) -> [(Vec<State>, Vec<Option<u64>>); 2] {
        use crate::integrate::{start, InitialCondition, Record};
        let models: Vec<GearPairModel> = sims
            .iter()
            .map(|&s| GearPairModel::new(crate::presets::paper_system(s, MeshLaw::Paper)).unwrap())
            .collect();
        let settings = Settings {
            dt,
            duration: steps as f64 * dt,
            record_every: 0,
            ..Default::default()
        };
        let steppers: Vec<Stepper> = models.iter().map(|m| Stepper::new(m, &settings)).collect();
        let begin: Vec<(State, Contact)> = models
            .iter()
            .zip(&steppers)
            .map(|(m, st)| start(m, st, &InitialCondition::StaticEquilibrium).unwrap())
            .collect();
        let kernels: Vec<FastNewmark> = (0..4)
            .map(|i| FastNewmark::new(&models[i], &settings, &steppers[i], &begin[i].0 .0).unwrap())
            .collect();
        let mut sinks: Vec<Vec<Record>> = vec![Vec::new(); 4];
        let run = |lanes: &mut [FastNewmark], idx: &[usize], sinks: &mut [Vec<Record>]| {
            let mut states: Vec<State> = idx.iter().map(|&i| begin[i].0).collect();
            let mut io: Vec<LaneIo> = idx
                .iter()
                .zip(sinks.iter_mut())
                .map(|(&i, sink)| LaneIo {
                    stepper: &steppers[i],
                    stats: Stats::default(),
                    last: begin[i].1,
                    sink,
                    result: Ok(()),
                    live: true,
                    parked: false,
                })
                .collect();
            if idx.len() == 4 {
                run_lanes::<X4>(lanes, &mut io, &mut states, &settings, steps);
            } else {
                run_lanes::<f64>(lanes, &mut io, &mut states, &settings, steps);
            }
            for o in &io {
                assert!(o.result.is_ok());
            }
            states
        };
        let mut batch = kernels.clone();
        let states = run(&mut batch, &[0, 1, 2, 3], &mut sinks);
        let from = batch.iter().map(|k| k.cubic_from).collect();
        let mut one = (Vec::new(), Vec::new());
        for i in 0..4 {
            let mut lane = [kernels[i].clone()];
            let st = run(&mut lane, &[i], &mut sinks[i..i + 1]);
            one.0.push(st[0]);
            one.1.push(lane[0].cubic_from);
        }
        [(states, from), one]
    }

    #[test]
    fn fast_moving_states_turn_to_the_cubics_lane_by_lane() {
        if !batches_available() {
            return;
        }
        // At dt = 1e-7 the Taylor polynomials move every few steps: each
        // simulation turns to the cubics, at its own step, the same in a
        // batch as alone, and the batch's results equal the single runs' bit
        // for bit through the steps where its lanes evaluate different
        // polynomials.
        let [(bs, bf), (ss, sf)] = batch_and_single([1, 4, 6, 7], 1e-7, 3000);
        eprintln!("turned to the cubics at steps {bf:?}");
        assert_eq!(bf, sf);
        assert!(bf.iter().all(|f| f.is_some()), "{bf:?}");
        assert!(
            bf.iter().any(|f| f != &bf[0]),
            "all at the same step: {bf:?}"
        );
        for (b, s) in bs.iter().zip(&ss) {
            assert_eq!(b.0.map(f64::to_bits), s.0.map(f64::to_bits));
            assert_eq!(b.1.map(f64::to_bits), s.1.map(f64::to_bits));
            assert_eq!(b.2.map(f64::to_bits), s.2.map(f64::to_bits));
        }
        // At the paper's dt = 1e-9 they move one step in hundreds: none turns.
        let [(_, bf), (_, sf)] = batch_and_single([1, 4, 6, 7], 1e-9, 30_000);
        assert_eq!(bf, [None; 4]);
        assert_eq!(sf, [None; 4]);
    }

    #[test]
    fn rotor_follows_the_angle() {
        rotor_follows_the_angle_by::<Separate>();
        rotor_follows_the_angle_by::<Fused>();
    }

    fn rotor_follows_the_angle_by<A: MulAdd>() {
        let rotor = Rotor::new(628.3, 0.3, 1e-9);
        let mut r = Rotors::<f64>::of(&[[rotor, rotor]], 1e-9);
        for m in 1..=100_000u64 {
            let (s, c) = r.at::<A>(m);
            let (s, c) = (s[1], c[1]);
            let (se, ce) = (628.3 * (m as f64 * 1e-9) + 0.3).sin_cos();
            // Each rotation adds at most about 2 ulp; the exact recomputation
            // every RESYNC steps bounds the drift.
            let bound = 2.0 * RESYNC as f64 * f64::EPSILON;
            assert!(
                (s - se).abs() < bound && (c - ce).abs() < bound,
                "step {m}: {:e} {:e}",
                s - se,
                c - ce
            );
        }
        // A jump recomputes exactly.
        let (s, _) = r.at::<A>(5_000_000);
        assert_eq!(s[0], (628.3 * (5_000_000f64 * 1e-9) + 0.3).sin());
    }
}
