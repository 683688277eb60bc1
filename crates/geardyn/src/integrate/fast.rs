//! The fixed-step Newmark kernel written for speed ([`Kernel::Specialised`]).
//!
//! It integrates the same scheme as the reference stepper (Newmark, Newton on
//! a_{n+1} from the predictor, the O(n) tangent, the same convergence test)
//! and hands every step it cannot take exactly to that stepper: coast-side
//! contact, a non-finite value, a Newton iteration that does not converge.
//! What makes it fast:
//!
//! - **Geometry without library calls.** Everything the mesh law needs of the
//!   moving centres is a function of sigma = (d^2 - d_0^2) / d_0^2 (alpha,
//!   inv alpha, the line length d sin alpha, the rate factors) or of
//!   e_x = (x_g - x_p) / d_0 (1 / (1 + e_x)). Each is replaced by its degree-5
//!   Chebyshev interpolant on an interval of half width 1e-4 about the current
//!   operating point ([`LocalPoly`]), re-fitted when the state leaves the
//!   interval. The interpolants agree with the functions within 1e-18 of their
//!   scale plus 4 ulp (test `polynomials_match_the_functions`): exact to
//!   rounding.
//! - **One division for k_m.** The tooth-pair compliances come from the
//!   same per-tooth tables as the model; the pairs' stiffnesses are summed as
//!   one fraction, so double contact costs one division, not two.
//! - **Unbalance angles by rotation.** cos and sin of Omega t + phase advance
//!   by a rotation each step, recomputed exactly every 64 steps (error below
//!   64 x 2 ulp); the small perturbation phi by its series. With equal x and y
//!   support terms the Schur complement of the arrow block is a constant.
//! - **Fused multiply-adds where the processor has them.** The loop is
//!   compiled twice, with and without the FMA instructions, and the FMA copy
//!   runs where `is_x86_feature_detected!("fma")` says so (always on aarch64).
//!   Set the environment variable `GEARDYN_NO_FMA` to run the other copy, for
//!   results that match a processor without FMA to the last bit.
//! - **Lean data flow.** Each Newton iterate evaluates the mesh once into a
//!   small linearisation ([`Lin`]: h, dh/du, the force direction, the rate
//!   vector of h', k_m, c_m and the Sherman-Morrison factors), and the
//!   residual, the O(n) solve and the update use only that.
//!
//! It does not change the results beyond rounding: test
//! `the_specialised_kernel_follows_the_reference_stepper` (tests/dynamics.rs)
//! runs both on the paper's cases, on the rectangular and transmission-error
//! models and on a backlash-impact case.

#[cfg(target_arch = "x86_64")]
pub(super) mod batch;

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

/// Degree of the local polynomials.
const DEG: usize = 5;
/// Half width of the sigma interval of the local polynomials (a change of
/// the centre distance of about 1e-4 d_0 / 2 = 9.5 um for the paper's pair).
pub const SIGMA_HALF_WIDTH: f64 = 1e-4;
/// Half width of the e_x interval.
pub const EX_HALF_WIDTH: f64 = 1e-4;
/// The coast flanks must stay this far apart (m) for the kernel to take a step.
const BACK_MARGIN: f64 = 1e-12;
/// Steps between exact recomputations of the unbalance angles' cosine and sine.
pub(super) const RESYNC: u64 = 64;

/// A polynomial in powers of (x - centre) that interpolates a function at
/// the Chebyshev nodes of [centre - half_width, centre + half_width].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPoly {
    /// Centre of the interval.
    pub centre: f64,
    /// Coefficients of (x - centre)^k.
    pub coeffs: [f64; DEG + 1],
}

impl LocalPoly {
    /// The interpolant of `f` of degree 5 on the interval.
    pub fn fit(f: impl Fn(f64) -> f64, centre: f64, half_width: f64) -> Self {
        let n = DEG + 1;
        let nodes: Vec<f64> = (0..n)
            .map(|j| (std::f64::consts::PI * (j as f64 + 0.5) / n as f64).cos())
            .collect();
        let values: Vec<f64> = nodes.iter().map(|z| f(centre + half_width * z)).collect();
        // Chebyshev coefficients, then monomials of z = (x - centre) / half_width.
        let mut mono = [0.0; DEG + 1];
        let (mut t_prev, mut t_cur) = ([0.0; DEG + 1], [0.0; DEG + 1]);
        t_prev[0] = 1.0; // T_0
        t_cur[1] = 1.0; // T_1
        for m in 0..n {
            let tm = if m == 0 { t_prev } else { t_cur };
            let mut a: f64 = nodes
                .iter()
                .zip(&values)
                .map(|(z, v)| v * (m as f64 * z.acos()).cos())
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
                // T_{m+1} = 2 z T_m - T_{m-1}.
                let mut next = [0.0; DEG + 1];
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
        let mut coeffs = [0.0; DEG + 1];
        let mut scale = 1.0;
        for k in 0..n {
            coeffs[k] = mono[k] * scale;
            scale /= half_width;
        }
        LocalPoly { centre, coeffs }
    }

    /// The value at centre + dx.
    #[inline(always)]
    pub fn eval(&self, dx: f64) -> f64 {
        self.eval_by::<Separate>(dx)
    }

    /// The value at centre + dx, the Horner steps done by `A`.
    #[inline(always)]
    pub fn eval_by<A: MulAdd>(&self, dx: f64) -> f64 {
        let c = &self.coeffs;
        let mut p = c[5];
        for k in (0..DEG).rev() {
            p = A::mul_add(p, dx, c[k]);
        }
        p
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
    /// inv alpha - inv alpha_0.
    fn dinv(&self, sigma: f64) -> f64 {
        self.dtan(sigma).0 - self.dalpha(sigma)
    }
    /// d sin alpha - d_0 sin alpha_0 = d_0^2 sigma / (line + line_0).
    fn dline(&self, sigma: f64) -> f64 {
        let line = (self.d0 * self.d0 * (1.0 + sigma) - self.rsum * self.rsum).sqrt();
        self.d0 * self.d0 * sigma / (line + self.line0)
    }
    fn tan(&self, sigma: f64) -> f64 {
        self.dtan(sigma).1
    }
}

/// The local polynomials about one operating point.
#[derive(Debug, Clone, Copy)]
struct Polys {
    sigma_c: f64,
    ex_c: f64,
    dalpha: LocalPoly,
    dinv: LocalPoly,
    dline: LocalPoly,
    /// 1 / ((1 + sigma) tan alpha).
    g: LocalPoly,
    /// R tan alpha / (1 + sigma).
    b: LocalPoly,
    /// 1 / (1 + sigma).
    h: LocalPoly,
    /// 1 / (1 + e_x).
    r1: LocalPoly,
}

impl Polys {
    fn fit(sh: &Shape, sigma_c: f64, ex_c: f64) -> Self {
        let hw = SIGMA_HALF_WIDTH;
        let rsum = sh.rsum;
        Polys {
            sigma_c,
            ex_c,
            dalpha: LocalPoly::fit(|s| sh.dalpha(s), sigma_c, hw),
            dinv: LocalPoly::fit(|s| sh.dinv(s), sigma_c, hw),
            dline: LocalPoly::fit(|s| sh.dline(s), sigma_c, hw),
            g: LocalPoly::fit(|s| 1.0 / ((1.0 + s) * sh.tan(s)), sigma_c, hw),
            b: LocalPoly::fit(|s| rsum * sh.tan(s) / (1.0 + s), sigma_c, hw),
            h: LocalPoly::fit(|s| 1.0 / (1.0 + s), sigma_c, hw),
            r1: LocalPoly::fit(|e| 1.0 / (1.0 + e), ex_c, EX_HALF_WIDTH),
        }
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

/// The mesh linearised about one Newton iterate.
#[derive(Debug, Clone, Copy, Default)]
struct Lin {
    /// Drive-flank deflection h = dte - b_t (m).
    h0: f64,
    /// dh/du (drive flank).
    gh: Vec6,
    /// Direction of the force, Q = -F g.
    g: Vec6,
    /// h' = hv . v + hv0.
    hv: Vec6,
    hv0: f64,
    k: f64,
    c: f64,
    /// Sherman-Morrison: w / (1 + w gh . A^-1 g).
    sm: f64,
    /// A^-1 g.
    ag: Vec6,
    /// Unbalance: (sin, cos) of each gear's angle.
    trig: [(f64, f64); 2],
    /// 1 / Schur complement of each gear's arrow block.
    schur_inv: [f64; 2],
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
    dinv: Vec6,
    weights: Vec6,
    me: [f64; 2],
    gravity: [f64; 2],
    polys: Polys,
    rotors: [Rotor; 2],
    stiff: Stiff,
    /// Newton stops when |x_i w_i| <= tol / (beta dt^2) for every i.
    x_limit: f64,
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
        Some(FastNewmark {
            schur_inv_const,
            model,
            paper: p.mesh_law == MeshLaw::Paper,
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
            weights: stepper.weights,
            me,
            gravity: g,
            polys: {
                let ex = (start[3] - start[0]) / d0;
                let ey = (start[4] - start[1]) / d0;
                let sigma = ex * (2.0 + ex) + ey * ey;
                let ok = sigma.is_finite() && sigma > -0.5 && ex.abs() < 0.5;
                let (sc, ec) = if ok { (sigma, ex) } else { (0.0, 0.0) };
                Polys::fit(&shape, sc, ec)
            },
            shape,
            rotors: [
                Rotor::new(p.speeds[0], p.unbalance[0].phase, dt),
                Rotor::new(p.speeds[1], p.unbalance[1].phase, dt),
            ],
            stiff,
            x_limit: stepper.tol / ck,
            max_iter: stepper.max_iter,
        })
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

    /// The mesh at the iterate q at step index m (t = m dt); None where the kernel
    /// cannot take the step (coast-side contact, a singular tangent).
    #[inline(always)]
    fn eval<A: MulAdd>(&mut self, q: &Vec6, m: u64) -> Option<Lin> {
        let t = m as f64 * self.dt;
        let ex = (q[3] - q[0]) * self.inv_d0;
        let ey = (q[4] - q[1]) * self.inv_d0;
        let sigma = A::mul_add(ex, 2.0 + ex, ey * ey);
        let mut ds = sigma - self.polys.sigma_c;
        let mut de = ex - self.polys.ex_c;
        if !(ds.abs() <= SIGMA_HALF_WIDTH && de.abs() <= EX_HALF_WIDTH) {
            if !(sigma.is_finite() && ex.is_finite() && sigma > -0.5 && ex.abs() < 0.5) {
                return None;
            }
            self.polys = Polys::fit(&self.shape, sigma, ex);
            ds = 0.0;
            de = 0.0;
        }
        let sh = self.shape;
        let p = &self.polys;
        let da = p.dalpha.eval_by::<A>(ds);
        let beta = fastmath::atan_by::<A>(ey * p.r1.eval_by::<A>(de));
        let dpsi = da - beta;
        let (sd, cd) = fastmath::sin_cos_by::<A>(dpsi);
        let sp = A::mul_add(sh.sin_a0, cd, sh.cos_a0 * sd);
        let cp = A::mul_add(sh.cos_a0, cd, -sh.sin_a0 * sd);
        let bt = A::mul_add(sh.rsum, p.dinv.eval_by::<A>(ds), self.half_backlash);
        let [rb0, rb1] = self.rb;
        let rot = A::mul_add(rb0, q[2], A::mul_add(rb1, q[5], self.rot_rate_offset * t));
        let (e, e_rate) = if self.has_ste {
            self.model.params.ste.eval(t)
        } else {
            (0.0, 0.0)
        };
        let g = [sp, cp, rb0, -sp, -cp, rb1];
        let (dte, gh, hv) = if self.paper {
            let dx = q[0] - q[3];
            let dy = q[1] - q[4];
            let dte = A::mul_add(dx, sp, A::mul_add(dy, cp, rot - e));
            let (sb, cb) = fastmath::sin_cos_by::<A>(beta);
            let (sda, cda) = fastmath::sin_cos_by::<A>(da);
            let sa = sh.sin_a0 * cda + sh.cos_a0 * sda;
            let (bx, by) = (sa * cb, sa * sb);
            let gh = [sp + bx, cp + by, rb0, -sp - bx, -cp - by, rb1];
            let a = 1.0 + ex;
            let pp = dx * cp - dy * sp;
            let ka = A::mul_add(pp, p.g.eval_by::<A>(ds), -p.b.eval_by::<A>(ds)) * self.inv_d0;
            let kb = -pp * p.h.eval_by::<A>(ds) * self.inv_d0;
            let c3 = ka * a - kb * ey;
            let c4 = ka * ey + kb * a;
            (dte, gh, [sp - c3, cp - c4, rb0, -sp + c3, -cp + c4, rb1])
        } else {
            (A::mul_add(-sh.rsum, beta, rot - e), g, g)
        };
        // (Written so that a NaN also hands the step over.)
        if (dte + bt).is_nan() || dte + bt < BACK_MARGIN {
            return None;
        }
        let angle = A::mul_add(
            self.speeds[0],
            t,
            q[2] + if self.paper { 0.0 } else { dpsi },
        );
        let k = self.stiffness::<A>(angle, p.dline.eval_by::<A>(ds), sigma);
        let c = self.damping_factor * k.max(0.0).sqrt();
        let w = A::mul_add(self.ck, k, self.cg * c);
        let mut lin = Lin {
            h0: dte - bt,
            gh,
            g,
            hv,
            hv0: self.rot_rate_offset - e_rate,
            k,
            c,
            ..Default::default()
        };
        if self.unbalance {
            for i in 0..2 {
                let o = 3 * i;
                let (sn, cn) = self.rotors[i].at(m);
                let (sf, cf) = fastmath::sin_cos_by::<A>(q[o + 2]);
                let (s, c) = (sn * cf + cn * sf, cn * cf - sn * sf);
                lin.trig[i] = (s, c);
                let (pp, qq) = (-self.me[i] * s, self.me[i] * c);
                lin.schur_inv[i] = match self.schur_inv_const[i] {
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
            lin.ag = self.arrow(&lin, &g);
        } else {
            for i in 0..NDOF {
                lin.ag[i] = g[i] * self.dinv[i];
            }
        }
        let mut gy = 0.0;
        for i in 0..NDOF {
            gy = A::mul_add(gh[i], lin.ag[i], gy);
        }
        let den = 1.0 + w * gy;
        lin.sm = w / den;
        if !(lin.sm.is_finite() && lin.schur_inv[0].is_finite() && lin.schur_inv[1].is_finite()) {
            return None;
        }
        Some(lin)
    }

    /// Solves the arrow-shaped block system A x = b (unbalance couplings).
    #[inline(always)]
    fn arrow(&self, lin: &Lin, b: &Vec6) -> Vec6 {
        let mut x = [0.0; NDOF];
        for i in 0..2 {
            let o = 3 * i;
            let (s, c) = lin.trig[i];
            let (pp, qq) = (-self.me[i] * s, self.me[i] * c);
            let (ix, iy) = (self.dinv[o], self.dinv[o + 1]);
            let z = (b[o + 2] - pp * b[o] * ix - qq * b[o + 1] * iy) * lin.schur_inv[i];
            x[o] = (b[o] - pp * z) * ix;
            x[o + 1] = (b[o + 1] - qq * z) * iy;
            x[o + 2] = z;
        }
        x
    }

    /// One Newton iteration at the iterate (u1, v1, a1) with the mesh `lin`:
    /// the correction of a1 and whether the teeth are in contact, with h.
    #[inline(always)]
    fn iteration<A: MulAdd>(
        &self,
        lin: &Lin,
        u1: &Vec6,
        v1: &Vec6,
        a1: &Vec6,
    ) -> (Vec6, bool, f64) {
        let h = lin.h0;
        let drive = h > 0.0;
        let force = if drive {
            let mut hd = lin.hv0;
            for i in 0..NDOF {
                hd = A::mul_add(lin.hv[i], v1[i], hd);
            }
            A::mul_add(lin.k, h, lin.c * hd)
        } else {
            0.0
        };
        let mut b = [0.0; NDOF];
        for i in 0..NDOF {
            let r = A::mul_add(
                self.mass[i],
                a1[i],
                A::mul_add(self.cs[i], v1[i], self.ks[i] * u1[i]),
            );
            b[i] = A::mul_add(-force, lin.g[i], self.fext[i] - r);
        }
        let mut x = if self.unbalance {
            for i in 0..2 {
                let o = 3 * i;
                let me = self.me[i];
                let (s, c) = lin.trig[i];
                let w = self.speeds[i] + v1[o + 2];
                let w2 = w * w;
                b[o] += me * (a1[o + 2] * s + w2 * c);
                b[o + 1] -= me * (a1[o + 2] * c - w2 * s);
                b[o + 2] -= me * (a1[o + 1] * c - a1[o] * s)
                    + me * (self.gravity[0] * s - self.gravity[1] * c);
            }
            self.arrow(lin, &b)
        } else {
            let mut x = [0.0; NDOF];
            for i in 0..NDOF {
                x[i] = b[i] * self.dinv[i];
            }
            x
        };
        if drive {
            let mut gx = 0.0;
            for i in 0..NDOF {
                gx = A::mul_add(lin.gh[i], x[i], gx);
            }
            let f = lin.sm * gx;
            for i in 0..NDOF {
                x[i] = A::mul_add(-f, lin.ag[i], x[i]);
            }
        }
        (x, drive, if drive { h } else { 0.0 })
    }

    /// One step from (u, v, a) with the predictor (up, vp) at step index m and
    /// the mesh `lin` about (nearly) the predictor: Newton until the correction
    /// is below the tolerance, the mesh re-evaluated at each further iterate.
    /// The new state, (contact, h) of the last iterate and the iterations, or
    /// None where the reference stepper must take the step.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn step<A>(
        &mut self,
        lin: &Lin,
        up: &Vec6,
        vp: &Vec6,
        a: &Vec6,
        m: u64,
    ) -> Option<(Vec6, Vec6, Vec6, Contact, f64, u32)>
    where
        A: MulAdd,
    {
        let (mut u1, mut v1, mut a1) = (*up, *vp, *a);
        let mut lin = *lin;
        let mut iters = 0u32;
        loop {
            iters += 1;
            let (x, drive, h) = self.iteration::<A>(&lin, &u1, &v1, &a1);
            // |ck x_i w_i| <= tol for every i, without a maximum (NaN fails it).
            let mut converged = true;
            for i in 0..NDOF {
                converged &= (x[i] * self.weights[i]).abs() <= self.x_limit;
                u1[i] = A::mul_add(self.ck, x[i], u1[i]);
                v1[i] = A::mul_add(self.cg, x[i], v1[i]);
                a1[i] += x[i];
            }
            if converged {
                let contact = if drive {
                    Contact::Drive
                } else {
                    Contact::Separated
                };
                return Some((u1, v1, a1, contact, h, iters));
            }
            let mut finite = true;
            for xi in x {
                finite &= xi.is_finite();
            }
            if !finite || iters >= self.max_iter {
                return None;
            }
            lin = self.eval::<A>(&u1, m)?;
        }
    }

    /// The predictor of a step from (u, v, a): u + dt v + dt^2 a / 2, v + dt a.
    #[inline(always)]
    fn predict<A: MulAdd>(&self, u: &Vec6, v: &Vec6, a: &Vec6) -> (Vec6, Vec6) {
        let mut up = [0.0; NDOF];
        let mut vp = [0.0; NDOF];
        for i in 0..NDOF {
            up[i] = A::mul_add(self.half_dt2, a[i], A::mul_add(self.dt, v[i], u[i]));
            vp[i] = A::mul_add(self.dt, a[i], v[i]);
        }
        (up, vp)
    }

    /// Runs the fixed-step loop of [`super::simulate`] from step 0 to `n_steps`.
    pub(super) fn run(&mut self, run: Run) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if std::env::var_os("GEARDYN_NO_FMA").is_none()
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the processor has the FMA instructions.
            return unsafe { self.run_fma(run) };
        }
        #[cfg(target_arch = "aarch64")]
        return self.run_with::<Fused>(run);
        #[allow(unreachable_code)]
        self.run_with::<Separate>(run)
    }

    /// [`Self::run_with`] compiled with the FMA instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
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
        let mut max_iters = 0u32;
        for n in 0..n_steps {
            let m = n + 1;
            let (up, vp) = self.predict::<A>(u, v, a);
            let lin = self.eval::<A>(&up, m);
            // (No closure here: it would be compiled without the FMA feature.)
            let taken = match lin {
                Some(l) => self.step::<A>(&l, &up, &vp, a, m),
                None => None,
            };
            let (contact, h) = match taken {
                Some((u1, v1, a1, contact, h, iters)) => {
                    *u = u1;
                    *v = v1;
                    *a = a1;
                    fast_steps += 1;
                    stats.newton_iterations += iters as u64;
                    max_iters = max_iters.max(iters);
                    (contact, h)
                }
                None => {
                    let t0 = n as f64 * dt;
                    let t1 = m as f64 * dt;
                    let out = stepper.step(t0, t1 - t0, u, v, a, m)?;
                    stats.newton_iterations += out.iters as u64;
                    stats.max_newton_iterations = stats.max_newton_iterations.max(out.iters);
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
            super::count_contact(stats, last_contact, contact);
            stats.steps = m;
            to_record = to_record.wrapping_sub(1);
            if to_record == 0 {
                to_record = settings.record_every;
                super::record(self.model, m as f64 * dt, u, v, stats, sink)?;
            }
            to_progress = to_progress.wrapping_sub(1);
            if to_progress == 0 {
                to_progress = settings.progress_every;
                sink.progress(m, n_steps);
            }
        }
        stats.kernel_steps += fast_steps;
        stats.max_newton_iterations = stats.max_newton_iterations.max(max_iters);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomials_match_the_functions() {
        let pair = crate::geometry::GearPair::new(&crate::presets::paper_pair()).unwrap();
        let rsum = pair.base_radius_sum();
        let d0 = pair.centre_distance;
        let sh = Shape::new(rsum, d0);
        for centre in [0.0, 1e-3, -2e-3] {
            let p = Polys::fit(&sh, centre, centre);
            let mut worst: f64 = 0.0;
            for k in 0..=2000 {
                let ds = SIGMA_HALF_WIDTH * (k as f64 / 1000.0 - 1.0);
                let s = centre + ds;
                let checks = [
                    (p.dalpha.eval(ds), sh.dalpha(s), 1.0),
                    (p.dinv.eval(ds), sh.dinv(s), 1.0),
                    (p.dline.eval(ds), sh.dline(s), d0),
                    (p.g.eval(ds), 1.0 / ((1.0 + s) * sh.tan(s)), 1.0),
                    (p.b.eval(ds), rsum * sh.tan(s) / (1.0 + s), rsum),
                    (p.h.eval(ds), 1.0 / (1.0 + s), 1.0),
                    (p.r1.eval(ds), 1.0 / (1.0 + s), 1.0),
                ];
                for (i, (a, b, scale)) in checks.iter().enumerate() {
                    // A few ulp of the value, or 1e-18 of the scale for the small
                    // differences (alpha - alpha_0 and the like).
                    let err = (a - b).abs();
                    let tol = 1e-18 * scale + 4.0 * f64::EPSILON * b.abs();
                    worst = worst.max(err / tol);
                    assert!(err < tol, "function {i} at sigma {s}: {a} vs {b}");
                }
            }
            assert!(worst > 0.0);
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
