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
//!   width 2e-6 about the current operating point ([`LocalGeometry`]),
//!   re-fitted when the state leaves the square: eight quantities, one
//!   vectorised Horner scheme of nine multiply-adds. The fourth-order terms
//!   left out are below 1e-22 of their scale (test
//!   `geometry_polynomials_match_the_functions`): exact to rounding.
//! - **One division for k_m.** The tooth-pair compliances come from the
//!   same per-tooth tables as the model; the pairs' stiffnesses are summed as
//!   one fraction, so double contact costs one division, not two.
//! - **The correction in one formula.** With A the tangent without the mesh
//!   (diagonal, or arrow-shaped with unbalance) and the mesh's rank-one term
//!   w g gh^T, Sherman-Morrison gives the Newton correction as
//!   x = P - lambda A^-1 g, P = A^-1 (the linear part of the residual),
//!   lambda = (F + w gh.P) / (1 + w gh.A^-1 g): two dot products and one
//!   division, and P does not wait for the mesh.
//! - **Unbalance angles by rotation.** cos and sin of Omega t + phase advance
//!   by a rotation each step, recomputed exactly every 64 steps (error below
//!   64 x 2 ulp); the small perturbation phi by its series. With equal x and y
//!   support terms the Schur complement of the arrow block is a constant.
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

use super::{RecordSink, Settings, Stats, Stepper};
use crate::error::{Error, Result};
use crate::fastmath::{self, Fused, MulAdd, Separate};
use crate::model::{Contact, GearPairModel, MeshLaw, Vec6, NDOF};
use crate::stiffness::table::UniformTable;
use crate::stiffness::{MeshStiffness, StiffnessShape, MAX_PAIRS};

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
/// 2e-6 d_0, 0.38 um for the paper's pair).
pub const GEO_HALF_WIDTH: f64 = 2e-6;
/// Chebyshev nodes per axis of the fit.
const NODES: usize = GEO_DEGREE + 1;
/// Number of geometric quantities the polynomials give.
const NQ: usize = 8;
/// The coast flanks must stay this far apart (m) for the kernel to take a step.
const BACK_MARGIN: f64 = 1e-12;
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
/// the tensor interpolant (below 1e-22 of the scale) are dropped.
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
}

impl LocalGeometry {
    /// The interpolants of `f` about (ex_c, ey_c), with `bt` the backlash b_t.
    fn fit(
        f: impl Fn(f64, f64) -> [f64; NQ],
        bt: impl Fn(f64, f64) -> f64,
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
        LocalGeometry {
            ex_c,
            ey_c,
            c,
            bt_lo: lo - (hi - lo),
        }
    }

    /// The quantities at (ex_c + dx, ey_c + dy), the multiply-adds done by `A`:
    /// Horner in dx for each power of dy, then Horner in dy (written out for
    /// degree 3, so that each line is one vector operation per four quantities).
    #[inline(always)]
    fn eval<A: MulAdd>(&self, dx: f64, dy: f64) -> [f64; NQ] {
        #[inline(always)]
        fn fma<A: MulAdd>(a: &[f64; NQ], b: f64, c: &[f64; NQ]) -> [f64; NQ] {
            std::array::from_fn(|q| A::mul_add(a[q], b, c[q]))
        }
        const _: () = assert!(GEO_DEGREE == 3);
        let c = &self.c;
        let a0 = fma::<A>(
            &fma::<A>(&fma::<A>(&c[0][3], dx, &c[0][2]), dx, &c[0][1]),
            dx,
            &c[0][0],
        );
        let a1 = fma::<A>(&fma::<A>(&c[1][2], dx, &c[1][1]), dx, &c[1][0]);
        let a2 = fma::<A>(&c[2][1], dx, &c[2][0]);
        let p = fma::<A>(&c[3][0], dy, &a2);
        let p = fma::<A>(&p, dy, &a1);
        fma::<A>(&p, dy, &a0)
    }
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
    /// b_0 - [2]) and the change of the line length d sin alpha [7]; the
    /// exact form adds psi - alpha_0 [3]; the paper form adds the translational
    /// gradient of p (x, y of the pinion) [3, 4] and the coefficients of the
    /// pinion's translational velocities in p' [5, 6].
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
                sp + sa * cb,
                cp + sa * sb,
                sp - c3,
                cp - c4,
                dline,
            ]
        } else {
            // q = ... - R beta, b_t = b_0 + R dinv.
            [sp, cp, r * (beta + dinv), dpsi, 0.0, 0.0, 0.0, dline]
        }
    }

    /// The change of the backlash with the centres, R (inv alpha - inv alpha_0).
    fn backlash_change(&self, ex: f64, ey: f64) -> f64 {
        self.rsum * self.dinv(ex * (2.0 + ex) + ey * ey)
    }
}
/// cos and sin of Omega t + phase, advanced by rotation.
#[derive(Debug, Clone, Copy)]
struct Rotor {
    speed: f64,
    phase: f64,
    dt: f64,
    step_cos: f64,
    step_sin: f64,
    index: u64,
    cos: f64,
    sin: f64,
}

impl Rotor {
    fn new(speed: f64, phase: f64, dt: f64) -> Self {
        let (s, c) = (speed * dt).sin_cos();
        let mut r = Rotor {
            speed,
            phase,
            dt,
            step_cos: c,
            step_sin: s,
            index: 0,
            cos: 1.0,
            sin: 0.0,
        };
        r.exact(0);
        r
    }

    fn exact(&mut self, m: u64) {
        let (s, c) = (self.speed * (m as f64 * self.dt) + self.phase).sin_cos();
        self.index = m;
        self.sin = s;
        self.cos = c;
    }

    /// (sin, cos) of Omega m dt + phase.
    #[inline(always)]
    fn at(&mut self, m: u64) -> (f64, f64) {
        if m == self.index + 1 && m % RESYNC != 0 {
            let (s, c) = (self.sin, self.cos);
            self.sin = s * self.step_cos + c * self.step_sin;
            self.cos = c * self.step_cos - s * self.step_sin;
            self.index = m;
        } else if m != self.index {
            self.exact(m);
        }
        (self.sin, self.cos)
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

/// The kernel's constants and state.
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
    /// fext, M, C and K scaled by dinv (the linear part of the correction).
    fd: Vec6,
    md: Vec6,
    cd: Vec6,
    kd: Vec6,
    /// dinv_xp + dinv_xg, dinv_yp + dinv_yg and r_bp^2 dinv_thp + r_bg^2 dinv_thg.
    d03: f64,
    d14: f64,
    rr: f64,
    /// Newton stops when |x_i| w_i <= 1 for every i (w_i = weight / limit).
    x_weights: Vec6,
    me: [f64; 2],
    gravity: [f64; 2],
    geo: LocalGeometry,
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
        let mut kernel = FastNewmark {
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
            fd: std::array::from_fn(|i| fext[i] * dinv[i]),
            md: std::array::from_fn(|i| mass[i] * dinv[i]),
            cd: std::array::from_fn(|i| cs[i] * dinv[i]),
            kd: std::array::from_fn(|i| ks[i] * dinv[i]),
            d03: dinv[0] + dinv[3],
            d14: dinv[1] + dinv[4],
            rr: rb[0] * rb[0] * dinv[2] + rb[1] * rb[1] * dinv[5],
            x_weights: stepper.weights.map(|w| w / x_limit),
            me,
            gravity: g,
            geo: LocalGeometry::fit(|_, _| [0.0; NQ], |_, _| 0.0, 0.0, 0.0),
            shape,
            rotors: [
                Rotor::new(p.speeds[0], p.unbalance[0].phase, dt),
                Rotor::new(p.speeds[1], p.unbalance[1].phase, dt),
            ],
            stiff,
            max_iter: stepper.max_iter,
        };
        let ex = (start[3] - start[0]) / d0;
        let ey = (start[4] - start[1]) / d0;
        let ok = ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25;
        let (ex, ey) = if ok { (ex, ey) } else { (0.0, 0.0) };
        kernel.refit(ex, ey);
        Some(kernel)
    }

    /// Fits the local geometry polynomials about (ex, ey).
    #[cold]
    #[inline(never)]
    fn refit(&mut self, ex: f64, ey: f64) {
        let (sh, paper, hb) = (self.shape, self.paper, self.half_backlash);
        self.geo = LocalGeometry::fit(
            |x, y| sh.quantities(paper, x, y),
            |x, y| hb + sh.backlash_change(x, y),
            ex,
            ey,
        );
    }

    /// The mesh stiffness shape at pinion angle `angle` with the line length
    /// changed by `dline` and the centre distance sigma.
    #[inline(always)]
    fn stiffness<A: MulAdd>(&self, angle: f64, dline: f64, sigma: f64) -> f64 {
        match &self.stiff {
            Stiff::Pem(p) => {
                let x = p.pinion_base_radius * angle * p.inv_base_pitch;
                let mut f = x - (x as i64) as f64;
                if f < 0.0 {
                    f += 1.0;
                }
                let line = self.shape.line0 + dline;
                let start = line - p.gear_tip_roll;
                let mut s = A::mul_add(f, p.base_pitch, p.start0 - p.base_pitch);
                // Sum of 1 / c_j as one fraction num / den.
                let (mut num, mut den) = (0.0, 1.0);
                let mut count = 0;
                for _ in 0..p.candidates {
                    if s >= start && s < p.pinion_tip_roll && count < MAX_PAIRS {
                        let c = p.hertz + p.pinion.eval_by::<A>(s) + p.gear.eval_by::<A>(line - s);
                        num = A::mul_add(num, c, den);
                        den *= c;
                        count += 1;
                    }
                    s += p.base_pitch;
                }
                A::mul_add(p.factor, num / den, p.offset)
            }
            Stiff::Other(m) => m.value(angle, self.shape.d0 * (1.0 + sigma).sqrt()),
        }
    }

    /// Solves the arrow-shaped block system A x = b (unbalance couplings), with
    /// (sin, cos) of each gear's angle and the inverse Schur complements.
    #[inline(always)]
    fn arrow(&self, trig: &[(f64, f64); 2], schur_inv: &[f64; 2], b: &Vec6) -> Vec6 {
        let mut x = [0.0; NDOF];
        for i in 0..2 {
            let o = 3 * i;
            let (s, c) = trig[i];
            let (pp, qq) = (-self.me[i] * s, self.me[i] * c);
            let (ix, iy) = (self.dinv[o], self.dinv[o + 1]);
            let z = (b[o + 2] - pp * b[o] * ix - qq * b[o + 1] * iy) * schur_inv[i];
            x[o] = (b[o] - pp * z) * ix;
            x[o + 1] = (b[o + 1] - qq * z) * iy;
            x[o + 2] = z;
        }
        x
    }

    /// The linear part P = A^-1 (fext - M a1 - C v1 - K u1 + unbalance terms)
    /// of the Newton correction and A^-1 g, with A the tangent without the
    /// mesh (diagonal, or arrow-shaped with unbalance).
    #[inline(always)]
    fn linear_part<A: MulAdd>(
        &mut self,
        u1: &Vec6,
        v1: &Vec6,
        a1: &Vec6,
        g: &Vec6,
        m: u64,
    ) -> (Vec6, Vec6) {
        if !self.unbalance {
            let mut p = [0.0; NDOF];
            let mut ag = [0.0; NDOF];
            for i in 0..NDOF {
                p[i] = A::mul_add(
                    -self.md[i],
                    a1[i],
                    A::mul_add(
                        -self.cd[i],
                        v1[i],
                        A::mul_add(-self.kd[i], u1[i], self.fd[i]),
                    ),
                );
                ag[i] = g[i] * self.dinv[i];
            }
            return (p, ag);
        }
        let mut b = [0.0; NDOF];
        for i in 0..NDOF {
            let r = A::mul_add(
                self.mass[i],
                a1[i],
                A::mul_add(self.cs[i], v1[i], self.ks[i] * u1[i]),
            );
            b[i] = self.fext[i] - r;
        }
        let mut trig = [(0.0, 1.0); 2];
        let mut schur_inv = [0.0; 2];
        for i in 0..2 {
            let o = 3 * i;
            let me = self.me[i];
            let (sn, cn) = self.rotors[i].at(m);
            let (sf, cf) = fastmath::sin_cos_small_by::<A>(u1[o + 2]);
            let (s, c) = (sn * cf + cn * sf, cn * cf - sn * sf);
            trig[i] = (s, c);
            let w = self.speeds[i] + v1[o + 2];
            let w2 = w * w;
            b[o] += me * (a1[o + 2] * s + w2 * c);
            b[o + 1] -= me * (a1[o + 2] * c - w2 * s);
            b[o + 2] -=
                me * (a1[o + 1] * c - a1[o] * s) + me * (self.gravity[0] * s - self.gravity[1] * c);
            let (pp, qq) = (-me * s, me * c);
            schur_inv[i] = match self.schur_inv_const[i] {
                // Equal x and y support terms: pp^2 + qq^2 = me^2, a constant.
                Some(c) => c,
                None => {
                    let schur =
                        self.mass[o + 2] + self.ck * self.ks[o + 2] + self.cg * self.cs[o + 2]
                            - pp * pp * self.dinv[o]
                            - qq * qq * self.dinv[o + 1];
                    1.0 / schur
                }
            };
        }
        (
            self.arrow(&trig, &schur_inv, &b),
            self.arrow(&trig, &schur_inv, g),
        )
    }

    /// One Newton iteration at the iterate (u1, v1, a1) of step index m (t = m dt):
    /// the correction x of a1 (Sherman-Morrison on the tangent A + w g gh^T,
    /// w = beta dt^2 k_m + gamma dt c_m, in the form x = P - lambda A^-1 g with
    /// lambda = (F + w gh.P) / (1 + w gh.A^-1 g)), whether the drive flanks are
    /// in contact, and h; None where the kernel cannot take the step
    /// (coast-side contact, a state outside the geometry's range).
    #[inline(always)]
    fn newton<A: MulAdd>(
        &mut self,
        u1: &Vec6,
        v1: &Vec6,
        a1: &Vec6,
        m: u64,
    ) -> Option<(Vec6, bool, f64)> {
        let t = m as f64 * self.dt;
        let ex = (u1[3] - u1[0]) * self.inv_d0;
        let ey = (u1[4] - u1[1]) * self.inv_d0;
        let mut dx = ex - self.geo.ex_c;
        let mut dy = ey - self.geo.ey_c;
        if !(dx.abs() <= GEO_HALF_WIDTH && dy.abs() <= GEO_HALF_WIDTH) {
            if !(ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25) {
                return None;
            }
            self.refit(ex, ey);
            dx = 0.0;
            dy = 0.0;
        }
        let q = self.geo.eval::<A>(dx, dy);
        let (sp, cp) = (q[0], q[1]);
        let (ghx, ghy, hvx, hvy, dpsi) = if self.paper {
            (q[3], q[4], q[5], q[6], 0.0)
        } else {
            (sp, cp, sp, cp, q[3])
        };
        let [rb0, rb1] = self.rb;
        let rot = A::mul_add(rb0, u1[2], A::mul_add(rb1, u1[5], self.rot_rate_offset * t));
        let (e, e_rate) = if self.has_ste {
            self.model.params.ste.eval(t)
        } else {
            (0.0, 0.0)
        };
        let h = rot - e - self.half_backlash - q[2];
        // The coast flanks: q + b_t >= h + 2 b_t,lo (a NaN also hands the step over).
        let coast = A::mul_add(2.0, self.geo.bt_lo, h);
        if coast.is_nan() || coast < BACK_MARGIN {
            return None;
        }
        let g = [sp, cp, rb0, -sp, -cp, rb1];
        let (p, ag) = self.linear_part::<A>(u1, v1, a1, &g, m);
        let drive = h > 0.0;
        if !drive {
            return Some((p, false, 0.0));
        }
        let sigma = if matches!(self.stiff, Stiff::Other(_)) {
            A::mul_add(ex, 2.0 + ex, ey * ey)
        } else {
            0.0
        };
        let angle = A::mul_add(self.speeds[0], t, u1[2] + dpsi);
        let k = self.stiffness::<A>(angle, q[7], sigma);
        let c = self.damping_factor * k.max(0.0).sqrt();
        let w = A::mul_add(self.ck, k, self.cg * c);
        let hd = A::mul_add(
            hvx,
            v1[0] - v1[3],
            A::mul_add(
                hvy,
                v1[1] - v1[4],
                A::mul_add(
                    rb0,
                    v1[2],
                    A::mul_add(rb1, v1[5], self.rot_rate_offset - e_rate),
                ),
            ),
        );
        let force = A::mul_add(k, h, c * hd);
        // gh = (ghx, ghy, r_bp, -ghx, -ghy, r_bg).
        let gh_dot = |x: &Vec6| {
            A::mul_add(
                ghx,
                x[0] - x[3],
                A::mul_add(ghy, x[1] - x[4], A::mul_add(rb0, x[2], rb1 * x[5])),
            )
        };
        let ghp = gh_dot(&p);
        let gy = if self.unbalance {
            gh_dot(&ag)
        } else {
            A::mul_add(ghx * sp, self.d03, A::mul_add(ghy * cp, self.d14, self.rr))
        };
        let lambda = A::mul_add(w, ghp, force) / A::mul_add(w, gy, 1.0);
        let mut x = [0.0; NDOF];
        for i in 0..NDOF {
            x[i] = A::mul_add(-lambda, ag[i], p[i]);
        }
        Some((x, true, h))
    }

    /// One step from (u, v, a) at step index m: Newton from the predictor
    /// (u + dt v + dt^2 a / 2, v + dt a, a) until the correction is below the
    /// tolerance. The new state, whether the drive flanks are in contact, h of
    /// the last iterate and the iterations, or None where the reference
    /// stepper must take the step.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn step<A: MulAdd>(
        &mut self,
        u: &Vec6,
        v: &Vec6,
        a: &Vec6,
        m: u64,
    ) -> Option<(Vec6, Vec6, Vec6, bool, f64, u32)> {
        let mut u1 = [0.0; NDOF];
        let mut v1 = [0.0; NDOF];
        for i in 0..NDOF {
            u1[i] = A::mul_add(self.half_dt2, a[i], A::mul_add(self.dt, v[i], u[i]));
            v1[i] = A::mul_add(self.dt, a[i], v[i]);
        }
        let mut a1 = *a;
        let mut iters = 0u32;
        loop {
            iters += 1;
            let (x, drive, h) = self.newton::<A>(&u1, &v1, &a1, m)?;
            // |x_i| w_i <= 1 for every i, without a maximum (NaN fails it).
            let mut converged = true;
            for i in 0..NDOF {
                converged &= (x[i] * self.x_weights[i]).abs() <= 1.0;
                u1[i] = A::mul_add(self.ck, x[i], u1[i]);
                v1[i] = A::mul_add(self.cg, x[i], v1[i]);
                a1[i] += x[i];
            }
            if converged {
                return Some((u1, v1, a1, drive, h, iters));
            }
            let mut finite = true;
            for xi in x {
                finite &= xi.is_finite();
            }
            if !finite || iters >= self.max_iter {
                return None;
            }
        }
    }

    /// Runs the fixed-step loop of [`super::simulate`] from step 0 to `n_steps`.
    pub(super) fn run(&mut self, run: Run) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if std::env::var_os("GEARDYN_NO_FMA").is_none()
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx")
        {
            // SAFETY: the processor has the AVX and FMA instructions.
            return unsafe { self.run_fma(run) };
        }
        #[cfg(target_arch = "aarch64")]
        return self.run_with::<Fused>(run);
        #[allow(unreachable_code)]
        self.run_with::<Separate>(run)
    }

    /// [`Self::run_with`] compiled with the AVX and FMA instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,fma")]
    unsafe fn run_fma(&mut self, run: Run) -> Result<()> {
        self.run_with::<Fused>(run)
    }

    /// The loop, with the multiply-adds done by `A`.
    #[inline(always)]
    fn run_with<A: MulAdd>(&mut self, run: Run) -> Result<()> {
        let Run {
            settings,
            stepper,
            state,
            stats,
            last_contact,
            sink,
            n_steps,
        } = run;
        let (u, v, a) = state;
        let dt = self.dt;
        let lim = settings.runaway_limit;
        // Countdowns instead of m % k (a 64-bit division per step).
        let mut to_record = settings.record_every;
        let mut to_progress = settings.progress_every;
        let mut fast_steps = 0u64;
        let mut iterations = 0u64;
        let mut max_iters = 0u32;
        for n in 0..n_steps {
            let m = n + 1;
            // (No closure here: it would be compiled without the FMA feature.)
            let (contact, h) = match self.step::<A>(u, v, a, m) {
                Some((u1, v1, a1, drive, h, iters)) => {
                    *u = u1;
                    *v = v1;
                    *a = a1;
                    fast_steps += 1;
                    iterations += iters as u64;
                    max_iters = max_iters.max(iters);
                    let contact = if drive {
                        Contact::Drive
                    } else {
                        Contact::Separated
                    };
                    (contact, h)
                }
                None => {
                    let t0 = n as f64 * dt;
                    let t1 = m as f64 * dt;
                    let out = stepper.step(t0, t1 - t0, u, v, a, m)?;
                    iterations += out.iters as u64;
                    max_iters = max_iters.max(out.iters);
                    *u = out.u;
                    *v = out.v;
                    *a = out.a;
                    (out.ms.contact, out.ms.h)
                }
            };
            if u[0].abs() > lim
                || u[1].abs() > lim
                || u[3].abs() > lim
                || u[4].abs() > lim
                || h.abs() > lim
            {
                return Err(Error::Integration {
                    reason: format!(
                        "runaway: a displacement or the mesh deflection exceeds {lim:e} m"
                    ),
                    time: m as f64 * dt,
                    step: m,
                    state: *u,
                });
            }
            if contact != *last_contact {
                super::count_contact(stats, last_contact, contact);
            }
            to_record = to_record.wrapping_sub(1);
            if to_record == 0 {
                to_record = settings.record_every;
                stats.steps = m;
                super::record(self.model, m as f64 * dt, u, v, stats, sink)?;
            }
            to_progress = to_progress.wrapping_sub(1);
            if to_progress == 0 {
                to_progress = settings.progress_every;
                sink.progress(m, n_steps);
            }
        }
        stats.steps = n_steps;
        stats.kernel_steps += fast_steps;
        stats.newton_iterations += iterations;
        stats.max_newton_iterations = stats.max_newton_iterations.max(max_iters);
        Ok(())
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

    #[test]
    fn geometry_polynomials_match_the_functions() {
        let pair = crate::geometry::GearPair::new(&crate::presets::paper_pair()).unwrap();
        let rsum = pair.base_radius_sum();
        let d0 = pair.centre_distance;
        let sh = Shape::new(rsum, d0);
        // Lengths (the centre-dependent part of h, the line length) scale with d0.
        let scale = [1.0, 1.0, d0, 1.0, 1.0, 1.0, 1.0, d0];
        for paper in [false, true] {
            for (exc, eyc) in [(0.0, 0.0), (1e-5, -3e-5), (-2e-4, 1e-4)] {
                let geo = LocalGeometry::fit(
                    |x, y| sh.quantities(paper, x, y),
                    |x, y| sh.backlash_change(x, y),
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
                            // 1e-22 of its scale.
                            let err = (got[q] - want[q]).abs();
                            let tol = 1e-22 * scale[q] + 32.0 * f64::EPSILON * big[q];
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

    #[test]
    fn rotor_follows_the_angle() {
        let mut r = Rotor::new(628.3, 0.3, 1e-9);
        for m in 1..=100_000u64 {
            let (s, c) = r.at(m);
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
        let (s, _) = r.at(5_000_000);
        assert_eq!(s, (628.3 * (5_000_000f64 * 1e-9) + 0.3).sin());
    }
}
