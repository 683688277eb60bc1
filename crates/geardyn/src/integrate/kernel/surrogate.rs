//! The kernel's surrogate of the centre-distance geometry: the quantities the
//! mesh law needs of the moving centres as polynomials in the relative centre
//! displacement (e_x, e_y), fitted at Chebyshev nodes ([`LocalGeometry`]), and
//! their Taylor polynomials that a step evaluates ([`Taylor`]).

use std::collections::HashMap;

use crate::fastmath::MulAdd;
use crate::integrate::lane::Lane;

/// Total degree of the local geometry polynomials in (e_x, e_y).
pub const GEO_DEGREE: usize = 3;
/// Half width of the square of (e_x, e_y) about the operating point on which
/// the geometry polynomials are fitted (a relative centre displacement of
/// 5e-6 d_0, 0.95 um for the paper's pair).
pub const GEO_HALF_WIDTH: f64 = 5e-6;
/// Chebyshev nodes per axis of the fit.
pub(super) const NODES: usize = GEO_DEGREE + 1;
/// Number of geometric quantities the polynomials give.
pub(super) const NQ: usize = 8;

/// The Chebyshev nodes z_j = cos(pi (j + 1/2) / n) of [-1, 1].
pub(super) fn chebyshev_nodes() -> [f64; NODES] {
    std::array::from_fn(|j| (std::f64::consts::PI * (j as f64 + 0.5) / NODES as f64).cos())
}

/// The monomial coefficients (of z^k) of the polynomial of degree NODES - 1
/// through `values` at the Chebyshev nodes: the Chebyshev coefficients by the
/// discrete orthogonality of T_m at the nodes, then T_m in monomials.
pub(super) fn chebyshev_monomials(values: &[f64; NODES]) -> [f64; NODES] {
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
    pub(super) c: [[[f64; NQ]; NODES]; NODES],
    /// A lower bound of the backlash b_t (m) on the square.
    pub(super) bt_lo: f64,
    /// Whether the quantities are the paper form's.
    pub(super) paper: bool,
    /// The half width of the squares on which the Taylor polynomials stay
    /// within `LocalGeometry::tolerance` of the cubics.
    pub(super) taylor_radius: f64,
}

/// The largest half width of a [`Taylor`] polynomial's square; a Taylor
/// polynomial is centred at most GEO_HALF_WIDTH - TAYLOR_MAX from the
/// centre of its cubic's square, so that its square lies inside that one.
pub(super) const TAYLOR_MAX: f64 = GEO_HALF_WIDTH / 32.0;

impl LocalGeometry {
    /// The interpolants of `f` about (ex_c, ey_c), with `bt` the backlash b_t;
    /// `added[q]` is the scale of what quantity q is added to (the Taylor
    /// polynomials' truncation stays below 1/16 ulp of it).
    pub(super) fn fit(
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
        // The interpolation is linear in the values: the monomial
        // coefficients of the node values v are sum_i v_i basis[i], with
        // basis[i] those of the i-th unit vector.
        let basis: [[f64; NODES]; NODES] = std::array::from_fn(|i| {
            chebyshev_monomials(&std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }))
        });
        let monomials = |v: [f64; NODES]| -> [f64; NODES] {
            std::array::from_fn(|k| (0..NODES).map(|i| v[i] * basis[i][k]).sum())
        };
        let mut c = [[[0.0; NQ]; NODES]; NODES];
        for q in 0..NQ {
            // Along x for each y node: mx[j][k], then along y for each k.
            let mx: [[f64; NODES]; NODES] =
                std::array::from_fn(|j| monomials(std::array::from_fn(|i| values[j][i][q])));
            for k in 0..NODES {
                let my = monomials(std::array::from_fn(|j| mx[j][k]));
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
    pub(super) fn tolerance(scale: f64) -> f64 {
        f64::EPSILON / 16.0 * scale
    }

    /// The largest half width r <= [`TAYLOR_MAX`] for which, about any point
    /// of the square, each quantity's Taylor polynomial of degree 2 differs
    /// from its cubic by at most `tol[q]` where |dx|, |dy| <= r: the difference
    /// is the cubic's terms of degree 3, the same about every point, at most
    /// S3 r^3 with S3 the sum of their |coefficients|.
    pub(super) fn radius(&self, tol: [f64; NQ]) -> f64 {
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
    pub(super) fn taylor(&self, ex: f64, ey: f64) -> Option<Taylor> {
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
    pub(super) fn eval<A: MulAdd>(&self, dx: f64, dy: f64) -> [f64; NQ] {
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
pub(super) struct Taylor {
    pub(super) ex: f64,
    pub(super) ey: f64,
    /// c[j][q]: the coefficient of the j-th of 1, s, t, s^2, s t, t^2 of
    /// quantity q, with (s, t) = (e_x - e_x,t, e_y - e_y,t).
    pub(super) c: [[f64; NQ]; 6],
}

/// The Taylor polynomials `c` at (s, t) = (lx, ly), lane by lane: the first
/// five quantities (exact form) or all eight (paper form), the others zero.
#[inline(always)]
pub(super) fn eval_taylor<L: Lane, A: MulAdd, const PAPER: bool>(
    c: &[[L; NQ]; 6],
    lx: L,
    ly: L,
) -> [L; NQ] {
    // (A function, not a closure: a closure is compiled without the loop's
    // target features.)
    #[inline(always)]
    pub(super) fn f<L: Lane, A: MulAdd>(a: L, b: L, c: L) -> L {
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
pub(super) fn eval_geometry<L: Lane, A: MulAdd, const M: usize>(
    c: &[[[L; NQ]; NODES]; NODES],
    dx: L,
    dy: L,
) -> [L; NQ] {
    const _: () = assert!(GEO_DEGREE == 3);
    // (A function, not a closure: a closure is compiled without the loop's
    // target features.)
    #[inline(always)]
    pub(super) fn f<L: Lane, A: MulAdd>(a: L, b: L, c: L) -> L {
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
pub(super) struct Shape {
    pub(super) d0: f64,
    pub(super) rsum: f64,
    pub(super) sin_a0: f64,
    pub(super) cos_a0: f64,
    pub(super) tan_a0: f64,
    pub(super) line0: f64,
}

impl Shape {
    pub(super) fn new(rsum: f64, d0: f64) -> Self {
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
    pub(super) fn dtan(&self, sigma: f64) -> (f64, f64) {
        let c2 = self.cos_a0 * self.cos_a0;
        let tan = (self.tan_a0 * self.tan_a0 + sigma / c2).sqrt();
        (sigma / c2 / (tan + self.tan_a0), tan)
    }
    /// alpha - alpha_0 = atan((tan alpha - tan alpha_0) / (1 + tan alpha tan alpha_0)).
    pub(super) fn dalpha(&self, sigma: f64) -> f64 {
        let (dt, tan) = self.dtan(sigma);
        (dt / (1.0 + tan * self.tan_a0)).atan()
    }
    /// inv alpha - inv alpha_0 = dt - atan(u), u = dt / (1 + tan alpha tan alpha_0),
    /// dt = tan alpha - tan alpha_0, without cancellation:
    /// dt tan alpha tan alpha_0 / (1 + tan alpha tan alpha_0) + (u - atan u).
    pub(super) fn dinv(&self, sigma: f64) -> f64 {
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
    pub(super) fn dline(&self, sigma: f64) -> f64 {
        let line = (self.d0 * self.d0 * (1.0 + sigma) - self.rsum * self.rsum).sqrt();
        self.d0 * self.d0 * sigma / (line + self.line0)
    }
    pub(super) fn tan(&self, sigma: f64) -> f64 {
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
    pub(super) fn quantities(&self, paper: bool, ex: f64, ey: f64) -> [f64; NQ] {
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
    pub(super) fn added(&self) -> [f64; NQ] {
        [1.0, 1.0, 0.0, self.line0, 1.0, 1.0, 1.0, 1.0]
    }

    /// The change of the backlash with the centres, R (inv alpha - inv alpha_0).
    pub(super) fn backlash_change(&self, ex: f64, ey: f64) -> f64 {
        self.rsum * self.dinv(ex * (2.0 + ex) + ey * ey)
    }
}

/// The local geometry polynomials of `shape` (paper or exact form, half
/// backlash `hb`) about (ex, ey).
pub(super) fn fit_geometry(shape: &Shape, paper: bool, hb: f64, ex: f64, ey: f64) -> LocalGeometry {
    LocalGeometry::fit(
        |x, y| shape.quantities(paper, x, y),
        |x, y| hb + shape.backlash_change(x, y),
        paper,
        shape.added(),
        ex,
        ey,
    )
}

/// The most fits a simulation keeps ([`Fits`]): about 4 MB. A state that
/// wanders over more squares than that starts the collection again.
pub(super) const FITS_KEPT: usize = 4096;

/// A simulation's fits of its local geometry, each about a node of the grid
/// of spacing [`GEO_HALF_WIDTH`] in (e_x, e_y): a state is fitted about the
/// node nearest it (at most half the square's half width away, so that the
/// state can move at least that far before it leaves the square, and a
/// Taylor polynomial about it lies inside the square), and a state that comes
/// back near a node it has visited takes the fit made there instead of 16
/// evaluations of the functions. A vibrating pair's centres sweep the same
/// few squares again and again: on the paper's run-up (dt = 1e-7) the state
/// leaves its square every few hundred steps, and almost every time for a
/// square it has been in before. The fit about a node depends on the node
/// alone, so which fits a lane of a batch uses depends on its own states
/// alone, as a single run's.
#[derive(Debug, Clone, Default)]
pub(super) struct Fits {
    kept: HashMap<(i64, i64), LocalGeometry>,
}

impl Fits {
    /// The fit of `shape` (paper or exact form, half backlash `hb`) about
    /// the node nearest (ex, ey), which must be finite and within the
    /// geometry's range (|e| < 1/4): the kept one, or a new one kept.
    pub(super) fn about(
        &mut self,
        shape: &Shape,
        paper: bool,
        hb: f64,
        ex: f64,
        ey: f64,
    ) -> LocalGeometry {
        let s = GEO_HALF_WIDTH;
        let node = ((ex / s).round() as i64, (ey / s).round() as i64);
        if let Some(g) = self.kept.get(&node) {
            return *g;
        }
        if self.kept.len() >= FITS_KEPT {
            self.kept.clear();
        }
        let g = fit_geometry(shape, paper, hb, node.0 as f64 * s, node.1 as f64 * s);
        self.kept.insert(node, g);
        g
    }

    /// How many fits are kept.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.kept.len()
    }
}
