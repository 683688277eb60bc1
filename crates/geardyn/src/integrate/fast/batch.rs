//! Four simulations stepped together, one per SIMD lane ([`super::super::simulate_batch`]).
//!
//! Every lane does exactly the arithmetic of the scalar kernel (the same
//! operations in the same order, so a lane's results equal the scalar
//! kernel's bit for bit, test `batched_runs_equal_single_runs_bit_for_bit`);
//! the four lanes sit side by side in AVX2 registers (`__m256d`) and every
//! operation is an AVX2 or FMA intrinsic; table lookups load each lane's
//! interval and transpose. A lane the kernel cannot step (coast-side contact, a
//! second Newton iteration that fails) is handed to its reference stepper for
//! that step, as the scalar kernel does; the other lanes go on.

use super::{
    FastNewmark, LocalPoly, Polys, Rotor, Stiff, BACK_MARGIN, DEG, EX_HALF_WIDTH, RESYNC,
    SIGMA_HALF_WIDTH,
};
use crate::error::{Error, Result};
use crate::fastmath::SMALL;
use crate::integrate::{count_contact, record, RecordSink, Settings, Stats, Stepper};
use crate::model::{Contact, Vec6, NDOF};
use crate::stiffness::table::UniformTable;
use std::arch::x86_64::*;

/// Lanes per batch.
pub const LANES: usize = 4;
type V = __m256d;
/// A lane mask: all bits set in a lane where true.
type Mask = __m256d;

/// Whether this processor can run batches (AVX2 and FMA, and no `GEARDYN_NO_FMA`).
pub fn available() -> bool {
    std::env::var_os("GEARDYN_NO_FMA").is_none()
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn splat(x: f64) -> V {
    _mm256_set1_pd(x)
}
/// Lane-wise binary operations and comparisons (each one intrinsic).
macro_rules! lanewise {
    ($($name:ident($out:ty) = $e:expr;)*) => {
        $(
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            fn $name(a: V, b: V) -> $out {
                $e(a, b)
            }
        )*
    };
}

lanewise! {
    add(V) = _mm256_add_pd;
    sub(V) = _mm256_sub_pd;
    mul(V) = _mm256_mul_pd;
    div(V) = _mm256_div_pd;
    and(Mask) = _mm256_and_pd;
    gt(Mask) = _mm256_cmp_pd::<_CMP_GT_OQ>;
    ge(Mask) = _mm256_cmp_pd::<_CMP_GE_OQ>;
    lt(Mask) = _mm256_cmp_pd::<_CMP_LT_OQ>;
    le(Mask) = _mm256_cmp_pd::<_CMP_LE_OQ>;
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn neg(a: V) -> V {
    _mm256_xor_pd(a, _mm256_set1_pd(-0.0))
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn fma(a: V, b: V, c: V) -> V {
    _mm256_fmadd_pd(a, b, c)
}
/// m ? a : b per lane.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn select(m: Mask, a: V, b: V) -> V {
    _mm256_blendv_pd(b, a, m)
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn abs(a: V) -> V {
    _mm256_andnot_pd(_mm256_set1_pd(-0.0), a)
}
/// |x| < SMALL per lane (false for NaN).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn small(x: V) -> Mask {
    _mm256_cmp_pd::<_CMP_LT_OQ>(abs(x), splat(SMALL))
}
/// Finite per lane (|x| < infinity; false for NaN).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn finite(x: V) -> Mask {
    lt(abs(x), splat(f64::INFINITY))
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn bits(m: Mask) -> u8 {
    _mm256_movemask_pd(m) as u8
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn all_true() -> Mask {
    _mm256_castsi256_pd(_mm256_set1_epi64x(-1))
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn lanes(v: V) -> [f64; LANES] {
    // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid.
    unsafe { std::mem::transmute::<V, [f64; LANES]>(v) }
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn from_lanes(a: [f64; LANES]) -> V {
    // SAFETY: as in `lanes`.
    unsafe { std::mem::transmute::<[f64; LANES], V>(a) }
}
#[inline]
#[target_feature(enable = "avx2,fma")]
fn mask_from(b: [bool; LANES]) -> Mask {
    let m = |x: bool| if x { -1i64 } else { 0 };
    _mm256_castsi256_pd(_mm256_set_epi64x(m(b[3]), m(b[2]), m(b[1]), m(b[0])))
}

fn lanes_plain(v: V) -> [f64; LANES] {
    // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid.
    unsafe { std::mem::transmute::<V, [f64; LANES]>(v) }
}
fn from_lanes_plain(a: [f64; LANES]) -> V {
    // SAFETY: as in `lanes_plain`.
    unsafe { std::mem::transmute::<[f64; LANES], V>(a) }
}

/// A gradient of the mesh's form (x, y, r_bp, -x, -y, r_bg): (-a) - b and
/// -(a + b) are the same number, so this equals the scalar kernel's arrays.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn along(x: V, y: V, rb0: V, rb1: V) -> [V; NDOF] {
    [x, y, rb0, neg(x), neg(y), rb1]
}

/// The lane masks of the 16 bit patterns.
const MASKS: [[i64; 4]; 16] = {
    let mut t = [[0i64; 4]; 16];
    let mut b = 0;
    while b < 16 {
        let mut l = 0;
        while l < 4 {
            if b >> l & 1 == 1 {
                t[b][l] = -1;
            }
            l += 1;
        }
        b += 1;
    }
    t
};

/// Writes the state of each live simulation from its lane.
fn store(
    u: &[V; NDOF],
    v: &[V; NDOF],
    a: &[V; NDOF],
    live: &[bool],
    states: &mut [(Vec6, Vec6, Vec6)],
) {
    let (ua, va, aa) = (u.map(lanes_plain), v.map(lanes_plain), a.map(lanes_plain));
    for (l, st) in states.iter_mut().enumerate() {
        if live[l] {
            *st = (
                std::array::from_fn(|i| ua[i][l]),
                std::array::from_fn(|i| va[i][l]),
                std::array::from_fn(|i| aa[i][l]),
            );
        }
    }
}

/// [`UniformTable::eval_by`] in four lanes: the same interval, the same Horner steps.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn table(t: &UniformTable, x: V) -> V {
    let (x0, inv_h, coeffs) = t.raw();
    let tt = mul(sub(x, splat(x0)), splat(inv_h));
    let idx = _mm256_cvttpd_epi32(tt);
    let idx = _mm_min_epi32(
        _mm_max_epi32(idx, _mm_setzero_si128()),
        _mm_set1_epi32(coeffs.len() as i32 - 1),
    );
    let u = sub(tt, _mm256_cvtepi32_pd(idx));
    // SAFETY: __m128i and [i32; 4] have the same size.
    let i: [i32; 4] = unsafe { std::mem::transmute::<__m128i, [i32; 4]>(idx) };
    // Each lane's interval: its four coefficients, one vector per lane, transposed.
    let r = [
        from_lanes(coeffs[i[0] as usize]),
        from_lanes(coeffs[i[1] as usize]),
        from_lanes(coeffs[i[2] as usize]),
        from_lanes(coeffs[i[3] as usize]),
    ];
    let t0 = _mm256_unpacklo_pd(r[0], r[1]); // c0 l0, c0 l1, c2 l0, c2 l1
    let t1 = _mm256_unpackhi_pd(r[0], r[1]); // c1 l0, c1 l1, c3 l0, c3 l1
    let t2 = _mm256_unpacklo_pd(r[2], r[3]);
    let t3 = _mm256_unpackhi_pd(r[2], r[3]);
    let c0 = _mm256_permute2f128_pd::<0x20>(t0, t2);
    let c1 = _mm256_permute2f128_pd::<0x20>(t1, t3);
    let c2 = _mm256_permute2f128_pd::<0x31>(t0, t2);
    let c3 = _mm256_permute2f128_pd::<0x31>(t1, t3);
    fma(fma(fma(c3, u, c2), u, c1), u, c0)
}

/// [`crate::fastmath::atan_by`] in four lanes: the series, and the library
/// function in the lanes outside its range (as the scalar branch).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn atan(t: V) -> V {
    let t2 = mul(t, t);
    let p = fma(neg(t2), splat(1.0 / 7.0), splat(1.0 / 5.0));
    let p = fma(neg(t2), p, splat(1.0 / 3.0));
    let p = fma(neg(t2), p, splat(1.0));
    let r = mul(t, p);
    let inside = bits(small(t));
    if inside == 0b1111 {
        return r;
    }
    let (tl, mut rl) = (lanes(t), lanes(r));
    for l in 0..LANES {
        if inside >> l & 1 == 0 {
            rl[l] = tl[l].atan();
        }
    }
    from_lanes(rl)
}

/// [`crate::fastmath::sin_cos_by`] in four lanes (series, or the library
/// function outside its range, as the scalar branch).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sin_cos(d: V) -> (V, V) {
    let d2 = mul(d, d);
    let m = neg(d2);
    let s = fma(m, splat(1.0 / 5040.0), splat(1.0 / 120.0));
    let s = fma(m, s, splat(1.0 / 6.0));
    let s = fma(m, s, splat(1.0));
    let c = fma(m, splat(1.0 / 40320.0), splat(1.0 / 720.0));
    let c = fma(m, c, splat(1.0 / 24.0));
    let c = fma(m, c, splat(0.5));
    let c = fma(m, c, splat(1.0));
    let (s, c) = (mul(d, s), c);
    let inside = bits(small(d));
    if inside == 0b1111 {
        return (s, c);
    }
    let (dl, mut sl, mut cl) = (lanes(d), lanes(s), lanes(c));
    for l in 0..LANES {
        if inside >> l & 1 == 0 {
            (sl[l], cl[l]) = dl[l].sin_cos();
        }
    }
    (from_lanes(sl), from_lanes(cl))
}

/// A local polynomial per lane.
#[derive(Clone, Copy)]
struct PolyV {
    c: [[f64; LANES]; DEG + 1],
}

impl PolyV {
    fn set(&mut self, l: usize, p: &LocalPoly) {
        for k in 0..=DEG {
            self.c[k][l] = p.coeffs[k];
        }
    }
    fn copy_lane(&mut self, l: usize, src: usize) {
        for k in 0..=DEG {
            self.c[k][l] = self.c[k][src];
        }
    }
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn eval(&self, dx: V) -> V {
        let mut p = from_lanes(self.c[DEG]);
        for k in (0..DEG).rev() {
            p = fma(p, dx, from_lanes(self.c[k]));
        }
        p
    }
}

/// The polynomials of all lanes.
#[derive(Clone, Copy)]
struct PolysV {
    sigma_c: [f64; LANES],
    ex_c: [f64; LANES],
    p: [PolyV; 7],
}

/// Indices into [`PolysV::p`].
const DALPHA: usize = 0;
const DINV: usize = 1;
const DLINE: usize = 2;
const G: usize = 3;
const B: usize = 4;
const H: usize = 5;
const R1: usize = 6;

impl PolysV {
    fn set(&mut self, l: usize, p: &Polys) {
        self.sigma_c[l] = p.sigma_c;
        self.ex_c[l] = p.ex_c;
        for (k, q) in [p.dalpha, p.dinv, p.dline, p.g, p.b, p.h, p.r1]
            .iter()
            .enumerate()
        {
            self.p[k].set(l, q);
        }
    }
    fn copy_lane(&mut self, l: usize, src: usize) {
        self.sigma_c[l] = self.sigma_c[src];
        self.ex_c[l] = self.ex_c[src];
        for q in &mut self.p {
            q.copy_lane(l, src);
        }
    }
}

/// The mesh of all lanes linearised about one iterate.
#[derive(Clone, Copy)]
struct LinV {
    h0: V,
    gh: [V; NDOF],
    g: [V; NDOF],
    hv: [V; NDOF],
    hv0: V,
    k: V,
    c: V,
    sm: V,
    ag: [V; NDOF],
    trig: [(V, V); 2],
    schur_inv: [V; 2],
}

/// Per-lane constants as lane arrays.
fn gather(lanes: &[FastNewmark], f: impl Fn(&FastNewmark) -> f64) -> [f64; LANES] {
    std::array::from_fn(|l| f(&lanes[l.min(lanes.len() - 1)]))
}

fn gather6(lanes: &[FastNewmark], f: impl Fn(&FastNewmark) -> Vec6) -> [[f64; LANES]; NDOF] {
    std::array::from_fn(|i| std::array::from_fn(|l| f(&lanes[l.min(lanes.len() - 1)])[i]))
}

/// Per-lane constants of a batch.
#[derive(Clone, Copy)]
struct Consts {
    mass: [[f64; LANES]; NDOF],
    ks: [[f64; LANES]; NDOF],
    cs: [[f64; LANES]; NDOF],
    fext: [[f64; LANES]; NDOF],
    dinv: [[f64; LANES]; NDOF],
    weights: [[f64; LANES]; NDOF],
    me: [[f64; LANES]; 2],
    gravity: [[f64; LANES]; 2],
    speeds: [[f64; LANES]; 2],
    half_backlash: [f64; LANES],
    rot_rate_offset: [f64; LANES],
    damping_factor: [f64; LANES],
    x_limit: [f64; LANES],
}

impl Consts {
    fn of(lanes: &[FastNewmark]) -> Self {
        Consts {
            mass: gather6(lanes, |k| k.mass),
            ks: gather6(lanes, |k| k.ks),
            cs: gather6(lanes, |k| k.cs),
            fext: gather6(lanes, |k| k.fext),
            dinv: gather6(lanes, |k| k.dinv),
            weights: gather6(lanes, |k| k.weights),
            me: [gather(lanes, |k| k.me[0]), gather(lanes, |k| k.me[1])],
            gravity: [
                gather(lanes, |k| k.gravity[0]),
                gather(lanes, |k| k.gravity[1]),
            ],
            speeds: [
                gather(lanes, |k| k.speeds[0]),
                gather(lanes, |k| k.speeds[1]),
            ],
            half_backlash: gather(lanes, |k| k.half_backlash),
            rot_rate_offset: gather(lanes, |k| k.rot_rate_offset),
            damping_factor: gather(lanes, |k| k.damping_factor),
            x_limit: gather(lanes, |k| k.x_limit),
        }
    }

    fn copy_lane(&mut self, l: usize, src: usize) {
        for i in 0..NDOF {
            for a in [
                &mut self.mass,
                &mut self.ks,
                &mut self.cs,
                &mut self.fext,
                &mut self.dinv,
                &mut self.weights,
            ] {
                a[i][l] = a[i][src];
            }
        }
        for i in 0..2 {
            self.me[i][l] = self.me[i][src];
            self.gravity[i][l] = self.gravity[i][src];
            self.speeds[i][l] = self.speeds[i][src];
        }
        for a in [
            &mut self.half_backlash,
            &mut self.rot_rate_offset,
            &mut self.damping_factor,
            &mut self.x_limit,
        ] {
            a[l] = a[src];
        }
    }
}

/// What the batch loop works on, per simulation: its reference stepper,
/// state (u, v, a), statistics, last contact state, sink and result; and the
/// settings and number of steps they share.
pub(in crate::integrate) struct BatchRun<'r, 's, 'k> {
    pub settings: &'r Settings,
    pub steppers: &'r [Stepper<'s>],
    pub states: &'r mut [(Vec6, Vec6, Vec6)],
    pub stats: &'r mut [Stats],
    pub last: &'r mut [Contact],
    pub sinks: &'r mut [&'k mut dyn RecordSink],
    pub results: &'r mut [Result<()>],
    pub n_steps: u64,
}

/// Four scalar kernels side by side.
pub(in crate::integrate) struct Batch<'a, 'b> {
    lanes: &'b mut [FastNewmark<'a>],
    /// Which kernel's rotors and constants each lane uses.
    source: [usize; LANES],
    paper: bool,
    unbalance: bool,
    dt: f64,
    half_dt2: f64,
    ck: f64,
    cg: f64,
    k: Consts,
    polys: PolysV,
    candidates: usize,
    /// Per gear: the lanes' rotors (the scalar kernel's, for the exact
    /// recomputations) and their current (sin, cos), advanced together.
    rot_index: u64,
    rot: [([Rotor; LANES], V, V); 2],
    /// Per gear, the lanes' (cos, sin) of Omega dt.
    rot_step: [([f64; LANES], [f64; LANES]); 2],
    /// Per gear, the lanes' constant 1 / Schur complement where every lane has one.
    schur_inv_const: [Option<[f64; LANES]>; 2],
}

impl<'a, 'b> Batch<'a, 'b> {
    /// The batch of `lanes` (1 to 4 kernels of the same pair, mesh law, step
    /// and stiffness tables, without transmission error), or None.
    pub(in crate::integrate) fn new(lanes: &'b mut [FastNewmark<'a>]) -> Option<Self> {
        if lanes.is_empty() || lanes.len() > LANES || !available() {
            return None;
        }
        let first = &lanes[0];
        let Stiff::Pem(pem) = &first.stiff else {
            return None;
        };
        if pem.candidates > crate::stiffness::MAX_PAIRS {
            return None;
        }
        let candidates = pem.candidates;
        for k in lanes.iter() {
            let same_tables = matches!(&k.stiff, Stiff::Pem(p) if p == pem);
            let same = k.paper == first.paper
                && !k.has_ste
                && k.dt == first.dt
                && k.ck == first.ck
                && k.cg == first.cg
                && k.rb == first.rb
                && k.inv_d0 == first.inv_d0
                && k.shape.sin_a0 == first.shape.sin_a0
                && k.shape.cos_a0 == first.shape.cos_a0
                && k.shape.rsum == first.shape.rsum
                && k.shape.line0 == first.shape.line0
                && k.max_iter == first.max_iter;
            if !(same && same_tables) {
                return None;
            }
        }
        let mut polys = PolysV {
            sigma_c: [0.0; LANES],
            ex_c: [0.0; LANES],
            p: [PolyV {
                c: [[0.0; LANES]; DEG + 1],
            }; 7],
        };
        for l in 0..LANES {
            polys.set(l, &lanes[l.min(lanes.len() - 1)].polys);
        }
        let rotors = |i: usize| -> [Rotor; LANES] {
            std::array::from_fn(|l| lanes[l.min(lanes.len() - 1)].rotors[i])
        };
        // The rotors start where the scalar kernels' are (index 0, exact values).
        let start = |i: usize| {
            let r = rotors(i);
            (
                r,
                from_lanes_plain(std::array::from_fn(|l| r[l].sin)),
                from_lanes_plain(std::array::from_fn(|l| r[l].cos)),
            )
        };
        let schur_inv_const = [0, 1].map(|i| {
            let c: Vec<f64> = (0..LANES)
                .filter_map(|l| lanes[l.min(lanes.len() - 1)].schur_inv_const[i])
                .collect();
            (c.len() == LANES).then(|| std::array::from_fn(|l| c[l]))
        });
        let rot_step = [0, 1].map(|i| {
            let r = rotors(i);
            (
                std::array::from_fn(|l| r[l].step_cos),
                std::array::from_fn(|l| r[l].step_sin),
            )
        });
        Some(Batch {
            rot_step,
            schur_inv_const,
            rot_index: lanes[0].rotors[0].index,
            rot: [start(0), start(1)],
            source: std::array::from_fn(|l| l.min(lanes.len() - 1)),
            paper: first.paper,
            unbalance: lanes.iter().any(|k| k.unbalance),
            dt: first.dt,
            half_dt2: first.half_dt2,
            ck: first.ck,
            cg: first.cg,
            k: Consts::of(lanes),
            polys,
            candidates,
            lanes,
        })
    }

    /// Re-fits the polynomials of the lanes whose state left their interval;
    /// false for a lane whose state is out of all range.
    #[inline(never)]
    fn refit(&mut self, sigma: [f64; LANES], ex: [f64; LANES], active: u8) -> [bool; LANES] {
        let mut ok = [true; LANES];
        for l in 0..LANES {
            // Only lanes still iterating: a lane that has converged must not
            // re-fit at a state its scalar kernel never evaluates.
            if active >> l & 1 == 0 {
                continue;
            }
            let ds = sigma[l] - self.polys.sigma_c[l];
            let de = ex[l] - self.polys.ex_c[l];
            if !(ds.abs() <= SIGMA_HALF_WIDTH && de.abs() <= EX_HALF_WIDTH) {
                let shape = self.lanes[self.source[l]].shape;
                if sigma[l].is_finite() && ex[l].is_finite() && sigma[l] > -0.5 && ex[l].abs() < 0.5
                {
                    self.polys.set(l, &Polys::fit(&shape, sigma[l], ex[l]));
                } else {
                    ok[l] = false;
                }
            }
        }
        ok
    }

    /// The mesh of all lanes at the iterates q, step index m, and the mask of
    /// the lanes the kernel can step (the scalar kernel's `eval`, lane by lane).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn eval(&mut self, q: &[V; NDOF], m: u64, active: u8) -> (LinV, Mask) {
        let k0 = &self.lanes[0];
        let sh = k0.shape;
        let [rb0, rb1] = k0.rb;
        let inv_d0 = splat(k0.inv_d0);
        let t = m as f64 * self.dt;
        let ex = mul(sub(q[3], q[0]), inv_d0);
        let ey = mul(sub(q[4], q[1]), inv_d0);
        let sigma = fma(ex, add(splat(2.0), ex), mul(ey, ey));
        let mut ds = sub(sigma, from_lanes(self.polys.sigma_c));
        let mut de = sub(ex, from_lanes(self.polys.ex_c));
        let inside = and(
            le(abs(ds), splat(SIGMA_HALF_WIDTH)),
            le(abs(de), splat(EX_HALF_WIDTH)),
        );
        let mut ok = all_true();
        if bits(inside) != 0b1111 {
            ok = mask_from(self.refit(lanes(sigma), lanes(ex), active));
            ds = sub(sigma, from_lanes(self.polys.sigma_c));
            de = sub(ex, from_lanes(self.polys.ex_c));
        }
        let p = &self.polys.p;
        let da = p[DALPHA].eval(ds);
        let tb = mul(ey, p[R1].eval(de));
        let beta = atan(tb);
        let dpsi = sub(da, beta);
        let (sd, cd) = sin_cos(dpsi);
        let (sa0, ca0) = (splat(sh.sin_a0), splat(sh.cos_a0));
        let sp = fma(sa0, cd, mul(ca0, sd));
        let cp = fma(ca0, cd, mul(neg(sa0), sd));
        let bt = fma(
            splat(sh.rsum),
            p[DINV].eval(ds),
            from_lanes(self.k.half_backlash),
        );
        let rro = from_lanes(self.k.rot_rate_offset);
        let rot = fma(splat(rb0), q[2], fma(splat(rb1), q[5], mul(rro, splat(t))));
        let (vrb0, vrb1) = (splat(rb0), splat(rb1));
        let g = along(sp, cp, vrb0, vrb1);
        // No transmission error in a batch: rot - e is rot - 0.
        let rot_e = sub(rot, splat(0.0));
        let (dte, gh, hv) = if self.paper {
            let dx = sub(q[0], q[3]);
            let dy = sub(q[1], q[4]);
            let dte = fma(dx, sp, fma(dy, cp, rot_e));
            let (sb, cb) = sin_cos(beta);
            let (sda, cda) = sin_cos(da);
            let sa = fma(sa0, cda, mul(ca0, sda));
            let (bx, by) = (mul(sa, cb), mul(sa, sb));
            let gh = along(add(sp, bx), add(cp, by), vrb0, vrb1);
            let a = add(splat(1.0), ex);
            let pp = sub(mul(dx, cp), mul(dy, sp));
            let ka = mul(fma(pp, p[G].eval(ds), neg(p[B].eval(ds))), inv_d0);
            let kb = mul(mul(neg(pp), p[H].eval(ds)), inv_d0);
            let c3 = sub(mul(ka, a), mul(kb, ey));
            let c4 = add(mul(ka, ey), mul(kb, a));
            let hv = along(sub(sp, c3), sub(cp, c4), vrb0, vrb1);
            (dte, gh, hv)
        } else {
            (fma(splat(-sh.rsum), beta, rot_e), g, g)
        };
        // ge is false for NaN, as the scalar kernel's test.
        ok = and(ok, ge(add(dte, bt), splat(BACK_MARGIN)));
        let shift = if self.paper { splat(0.0) } else { dpsi };
        let angle = fma(from_lanes(self.k.speeds[0]), splat(t), add(q[2], shift));
        let k = self.stiffness(angle, p[DLINE].eval(ds));
        let c = mul(
            from_lanes(self.k.damping_factor),
            _mm256_sqrt_pd(_mm256_max_pd(k, splat(0.0))),
        );
        let w = fma(splat(self.ck), k, mul(splat(self.cg), c));
        let zero = splat(0.0);
        let mut lin = LinV {
            h0: sub(dte, bt),
            gh,
            g,
            hv,
            hv0: sub(rro, zero),
            k,
            c,
            sm: zero,
            ag: [zero; NDOF],
            trig: [(zero, zero); 2],
            schur_inv: [zero; 2],
        };
        let mut dinv = [splat(0.0); NDOF];
        for i in 0..NDOF {
            dinv[i] = from_lanes(self.k.dinv[i]);
        }
        if self.unbalance {
            for i in 0..2 {
                let o = 3 * i;
                let (sn, cn) = self.rotor(i, m);
                let (sf, cf) = sin_cos(q[o + 2]);
                // As the scalar kernel: products, then the sum.
                let s = add(mul(sn, cf), mul(cn, sf));
                let cc = sub(mul(cn, cf), mul(sn, sf));
                lin.trig[i] = (s, cc);
                let me = from_lanes(self.k.me[i]);
                let pp = mul(neg(me), s);
                let qq = mul(me, cc);
                lin.schur_inv[i] = match self.schur_inv_const[i] {
                    Some(c) => from_lanes(c),
                    None => {
                        let d = add(
                            add(
                                from_lanes(self.k.mass[o + 2]),
                                mul(splat(self.ck), from_lanes(self.k.ks[o + 2])),
                            ),
                            mul(splat(self.cg), from_lanes(self.k.cs[o + 2])),
                        );
                        let schur = sub(
                            sub(d, mul(mul(pp, pp), dinv[o])),
                            mul(mul(qq, qq), dinv[o + 1]),
                        );
                        div(splat(1.0), schur)
                    }
                };
                ok = and(ok, finite(lin.schur_inv[i]));
            }
            lin.ag = self.arrow(&lin, &g, &dinv);
        } else {
            for i in 0..NDOF {
                lin.ag[i] = mul(g[i], dinv[i]);
            }
        }
        let mut gy = zero;
        for i in 0..NDOF {
            gy = fma(gh[i], lin.ag[i], gy);
        }
        lin.sm = div(w, add(splat(1.0), mul(w, gy)));
        ok = and(ok, finite(lin.sm));
        (lin, ok)
    }

    /// (sin, cos) of Omega_i m dt + phase in every lane: the scalar rotors'
    /// rotation (products, then the sums, as there) or their exact values.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn rotor(&mut self, i: usize, m: u64) -> (V, V) {
        if i == 0 && m != self.rot_index {
            let next = m == self.rot_index.wrapping_add(1) && m % RESYNC != 0;
            for g in 0..2 {
                let (rs, s, c) = &mut self.rot[g];
                if next {
                    let (sc, ss) = (
                        from_lanes(self.rot_step[g].0),
                        from_lanes(self.rot_step[g].1),
                    );
                    let (s0, c0) = (*s, *c);
                    *s = add(mul(s0, sc), mul(c0, ss));
                    *c = sub(mul(c0, sc), mul(s0, ss));
                } else {
                    let mut sv = [0.0; LANES];
                    let mut cv = [0.0; LANES];
                    for l in 0..LANES {
                        rs[l].exact(m);
                        (sv[l], cv[l]) = (rs[l].sin, rs[l].cos);
                    }
                    *s = from_lanes(sv);
                    *c = from_lanes(cv);
                }
            }
            self.rot_index = m;
        }
        (self.rot[i].1, self.rot[i].2)
    }

    /// k_m of all lanes (the scalar kernel's PEM branch, lane by lane).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn stiffness(&self, angle: V, dline: V) -> V {
        let Stiff::Pem(p) = &self.lanes[0].stiff else {
            // Batch::new admits only potential-energy tables.
            return splat(f64::NAN);
        };
        let line0 = self.lanes[0].shape.line0;
        let x = mul(
            mul(splat(p.pinion_base_radius), angle),
            splat(p.inv_base_pitch),
        );
        let r = sub(
            x,
            _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(x),
        );
        let f = select(lt(r, splat(0.0)), add(r, splat(1.0)), r);
        let line = add(splat(line0), dline);
        let start = sub(line, splat(p.gear_tip_roll));
        let pb = splat(p.base_pitch);
        let mut s = fma(f, pb, splat(p.start0 - p.base_pitch));
        let (mut num, mut den) = (splat(0.0), splat(1.0));
        let end = splat(p.pinion_tip_roll);
        let hz = splat(p.hertz);
        for _ in 0..self.candidates {
            let inside = and(ge(s, start), lt(s, end));
            if bits(inside) != 0 {
                let c = add(add(hz, table(&p.pinion, s)), table(&p.gear, sub(line, s)));
                num = select(inside, fma(num, c, den), num);
                den = select(inside, mul(den, c), den);
            }
            s = add(s, pb);
        }
        fma(splat(p.factor), div(num, den), splat(p.offset))
    }

    /// The arrow-shaped block solve of all lanes.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn arrow(&self, lin: &LinV, b: &[V; NDOF], dinv: &[V; NDOF]) -> [V; NDOF] {
        let zero = splat(0.0);
        let mut x = [zero; NDOF];
        for i in 0..2 {
            let o = 3 * i;
            let (s, c) = lin.trig[i];
            let me = from_lanes(self.k.me[i]);
            let (pp, qq) = (mul(neg(me), s), mul(me, c));
            let (ix, iy) = (dinv[o], dinv[o + 1]);
            let z = mul(
                sub(
                    sub(b[o + 2], mul(mul(pp, b[o]), ix)),
                    mul(mul(qq, b[o + 1]), iy),
                ),
                lin.schur_inv[i],
            );
            x[o] = mul(sub(b[o], mul(pp, z)), ix);
            x[o + 1] = mul(sub(b[o + 1], mul(qq, z)), iy);
            x[o + 2] = z;
        }
        x
    }

    /// One Newton iteration of all lanes (the scalar kernel's `iteration`):
    /// the correction, the drive mask and h.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn iteration(
        &self,
        lin: &LinV,
        u1: &[V; NDOF],
        v1: &[V; NDOF],
        a1: &[V; NDOF],
    ) -> ([V; NDOF], Mask, V) {
        let zero = splat(0.0);
        let h = lin.h0;
        let drive = gt(h, zero);
        let mut hd = lin.hv0;
        for i in 0..NDOF {
            hd = fma(lin.hv[i], v1[i], hd);
        }
        let force = select(drive, fma(lin.k, h, mul(lin.c, hd)), zero);
        let mut dinv = [splat(0.0); NDOF];
        for i in 0..NDOF {
            dinv[i] = from_lanes(self.k.dinv[i]);
        }
        let mut b = [zero; NDOF];
        for i in 0..NDOF {
            let r = fma(
                from_lanes(self.k.mass[i]),
                a1[i],
                fma(
                    from_lanes(self.k.cs[i]),
                    v1[i],
                    mul(from_lanes(self.k.ks[i]), u1[i]),
                ),
            );
            b[i] = fma(neg(force), lin.g[i], sub(from_lanes(self.k.fext[i]), r));
        }
        let mut x = if self.unbalance {
            for i in 0..2 {
                let o = 3 * i;
                let me = from_lanes(self.k.me[i]);
                let (s, c) = lin.trig[i];
                let w = add(from_lanes(self.k.speeds[i]), v1[o + 2]);
                let w2 = mul(w, w);
                b[o] = add(b[o], mul(me, add(mul(a1[o + 2], s), mul(w2, c))));
                b[o + 1] = sub(b[o + 1], mul(me, sub(mul(a1[o + 2], c), mul(w2, s))));
                let g0 = from_lanes(self.k.gravity[0]);
                let g1 = from_lanes(self.k.gravity[1]);
                b[o + 2] = sub(
                    b[o + 2],
                    add(
                        mul(me, sub(mul(a1[o + 1], c), mul(a1[o], s))),
                        mul(me, sub(mul(g0, s), mul(g1, c))),
                    ),
                );
            }
            self.arrow(lin, &b, &dinv)
        } else {
            let mut x = [zero; NDOF];
            for i in 0..NDOF {
                x[i] = mul(b[i], dinv[i]);
            }
            x
        };
        let mut gx = zero;
        for i in 0..NDOF {
            gx = fma(lin.gh[i], x[i], gx);
        }
        let f = mul(lin.sm, gx);
        for i in 0..NDOF {
            x[i] = select(drive, fma(neg(f), lin.ag[i], x[i]), x[i]);
        }
        (x, drive, select(drive, h, zero))
    }

    /// Runs the fixed-step loop of every lane, each with its own statistics,
    /// contact state, sink and result.
    pub(in crate::integrate) fn run(&mut self, run: BatchRun) {
        // SAFETY: a Batch exists only where `available()` found AVX2 and FMA.
        unsafe { self.run_avx(run) }
    }

    #[target_feature(enable = "avx2,fma")]
    fn run_avx(&mut self, run: BatchRun) {
        let BatchRun {
            settings,
            steppers,
            states,
            stats,
            last,
            sinks,
            results,
            n_steps,
        } = run;
        let n = self.lanes.len();
        let dt = self.dt;
        let lim = settings.runaway_limit;
        // Countdowns instead of m % k (a 64-bit division per step).
        let (mut to_record, mut to_progress) = (settings.record_every, settings.progress_every);
        let max_iter = self.lanes[0].max_iter;
        let zero = splat(0.0);
        // Lane l of the vectors holds simulation source[l]; a finished or
        // failed simulation's lane is parked on a copy of a live one. The
        // vectors hold the state; `states` is written where a step needs it.
        let mut u = [zero; NDOF];
        let mut v = [zero; NDOF];
        let mut a = [zero; NDOF];
        self.load(&mut u, &mut v, &mut a, states);
        let full: u8 = 0b1111;
        // A simulation whose first record failed does not start.
        let mut live = [false; LANES];
        let mut live_bits: u8 = 0;
        for l in 0..n {
            live[l] = results[l].is_ok();
            live_bits |= u8::from(live[l]) << l;
        }
        if live_bits == 0 {
            return;
        }
        // Steps every live lane took in the kernel with one iteration (counted at the end).
        let mut common_steps = 0u64;
        let mut kernel_steps = [0u64; LANES];
        let mut iterations = [0u64; LANES];
        let mut max_iters = [1u32; LANES];
        let (mut last_drive, mut last_back): (u8, u8) = (0, 0);
        for l in 0..n {
            match last[l] {
                Contact::Drive => last_drive |= 1 << l,
                Contact::Back => last_back |= 1 << l,
                Contact::Separated => {}
            }
        }
        let (vdt, vh2, vck, vcg) = (
            splat(dt),
            splat(self.half_dt2),
            splat(self.ck),
            splat(self.cg),
        );
        let mut weights = [zero; NDOF];
        for i in 0..NDOF {
            weights[i] = from_lanes(self.k.weights[i]);
        }
        let x_limit = from_lanes(self.k.x_limit);
        let vlim = splat(lim);
        for step in 0..n_steps {
            let m = step + 1;
            let (u0, v0, a0) = (u, v, a);
            let mut u1 = u;
            let mut v1 = v;
            let mut a1 = a;
            for i in 0..NDOF {
                u1[i] = fma(vh2, a[i], fma(vdt, v[i], u[i]));
                v1[i] = fma(vdt, a[i], v[i]);
            }
            let mut ok = full;
            let mut active = full;
            let mut drive_bits: u8 = 0;
            let mut hv = zero;
            let mut it = 0u32;
            let mut iters = [0u32; LANES];
            loop {
                it += 1;
                let (lin, okm) = self.eval(&u1, m, active);
                let bad = active & !bits(okm);
                ok &= !bad;
                active &= !bad;
                if active == 0 {
                    break;
                }
                let (x, drive, h) = self.iteration(&lin, &u1, &v1, &a1);
                let mut conv = all_true();
                let mut fin = all_true();
                for i in 0..NDOF {
                    conv = and(conv, le(abs(mul(x[i], weights[i])), x_limit));
                    fin = and(fin, finite(x[i]));
                }
                let act = MASKS[active as usize];
                let act = _mm256_castsi256_pd(_mm256_set_epi64x(act[3], act[2], act[1], act[0]));
                for i in 0..NDOF {
                    u1[i] = select(act, fma(vck, x[i], u1[i]), u1[i]);
                    v1[i] = select(act, fma(vcg, x[i], v1[i]), v1[i]);
                    a1[i] = select(act, add(a1[i], x[i]), a1[i]);
                }
                hv = select(act, h, hv);
                drive_bits = (drive_bits & !active) | (bits(drive) & active);
                if it > 1 {
                    for (l, c) in iters.iter_mut().enumerate() {
                        if active >> l & 1 == 1 {
                            *c = it;
                        }
                    }
                }
                let (conv, fin) = (bits(conv), bits(fin));
                let stop = if it >= max_iter { full } else { 0 };
                let failed = active & !conv & (!fin | stop);
                ok &= !failed;
                active &= !conv & !failed;
                if active == 0 {
                    break;
                }
            }
            u = u1;
            v = v1;
            a = a1;
            let ok_live = ok & live_bits;
            if ok_live == live_bits && it == 1 {
                common_steps += 1;
            } else {
                for l in 0..n {
                    if live[l] && ok >> l & 1 == 1 {
                        kernel_steps[l] += 1;
                        let k = iters[l].max(1);
                        iterations[l] += k as u64;
                        max_iters[l] = max_iters[l].max(k);
                    }
                }
            }
            let mut fell_back = false;
            let mut hs = lanes(hv);
            let mut back_bits: u8 = 0;
            if ok_live != live_bits {
                // The reference stepper takes these lanes' steps from their old state.
                let (mut ua, mut va, mut aa) = (
                    [[0.0; LANES]; NDOF],
                    [[0.0; LANES]; NDOF],
                    [[0.0; LANES]; NDOF],
                );
                for i in 0..NDOF {
                    ua[i] = lanes(u[i]);
                    va[i] = lanes(v[i]);
                    aa[i] = lanes(a[i]);
                }
                let (u0a, v0a, a0a) = (
                    u0.map(lanes_plain),
                    v0.map(lanes_plain),
                    a0.map(lanes_plain),
                );
                for l in 0..n {
                    if !live[l] || ok >> l & 1 == 1 {
                        continue;
                    }
                    let su: Vec6 = std::array::from_fn(|i| u0a[i][l]);
                    let sv: Vec6 = std::array::from_fn(|i| v0a[i][l]);
                    let sa: Vec6 = std::array::from_fn(|i| a0a[i][l]);
                    let t0 = step as f64 * dt;
                    match steppers[l].step(t0, m as f64 * dt - t0, &su, &sv, &sa, m) {
                        Ok(out) => {
                            stats[l].newton_iterations += out.iters as u64;
                            stats[l].max_newton_iterations =
                                stats[l].max_newton_iterations.max(out.iters);
                            for i in 0..NDOF {
                                ua[i][l] = out.u[i];
                                va[i][l] = out.v[i];
                                aa[i][l] = out.a[i];
                            }
                            hs[l] = out.ms.h;
                            match out.ms.contact {
                                Contact::Drive => drive_bits |= 1 << l,
                                Contact::Separated => drive_bits &= !(1 << l),
                                Contact::Back => {
                                    drive_bits &= !(1 << l);
                                    back_bits |= 1 << l;
                                }
                            }
                        }
                        Err(e) => {
                            results[l] = Err(e);
                            live[l] = false;
                            live_bits &= !(1 << l);
                        }
                    }
                }
                for i in 0..NDOF {
                    u[i] = from_lanes(ua[i]);
                    v[i] = from_lanes(va[i]);
                    a[i] = from_lanes(aa[i]);
                }
                fell_back = true;
            }
            // Runaway: |x|, |y| of both gears and |h| against the limit, all lanes at once.
            let mut big = gt(abs(hv), vlim);
            for i in [0, 1, 3, 4] {
                big = _mm256_or_pd(big, gt(abs(u[i]), vlim));
            }
            let mut runaway = bits(big) & live_bits;
            if fell_back {
                // A fallback lane's h is the reference stepper's.
                runaway = 0;
                let ua: [[f64; LANES]; NDOF] = u.map(lanes_plain);
                for l in 0..n {
                    if live[l]
                        && ([0, 1, 3, 4].iter().any(|&i| ua[i][l].abs() > lim) || hs[l].abs() > lim)
                    {
                        runaway |= 1 << l;
                    }
                }
            }
            let contact_changed = ((drive_bits ^ last_drive) | (back_bits ^ last_back)) & live_bits;
            to_record = to_record.wrapping_sub(1);
            let record_now = to_record == 0;
            if record_now {
                to_record = settings.record_every;
            }
            to_progress = to_progress.wrapping_sub(1);
            let progress_now = to_progress == 0;
            if progress_now {
                to_progress = settings.progress_every;
            }
            if runaway | contact_changed != 0 || record_now || progress_now || fell_back {
                let ua: [[f64; LANES]; NDOF] = u.map(lanes_plain);
                let va: [[f64; LANES]; NDOF] = v.map(lanes_plain);
                for l in 0..n {
                    if !live[l] {
                        continue;
                    }
                    let ul: Vec6 = std::array::from_fn(|i| ua[i][l]);
                    if runaway >> l & 1 == 1 {
                        results[l] = Err(Error::Integration {
                            reason: format!(
                                "runaway: a displacement or the mesh deflection exceeds {lim:e} m"
                            ),
                            time: m as f64 * dt,
                            step: m,
                            state: ul,
                        });
                        live[l] = false;
                        live_bits &= !(1 << l);
                        stats[l].steps = m;
                        continue;
                    }
                    if contact_changed >> l & 1 == 1 {
                        let now = if back_bits >> l & 1 == 1 {
                            Contact::Back
                        } else if drive_bits >> l & 1 == 1 {
                            Contact::Drive
                        } else {
                            Contact::Separated
                        };
                        count_contact(&mut stats[l], &mut last[l], now);
                    }
                    if record_now {
                        let vl: Vec6 = std::array::from_fn(|i| va[i][l]);
                        let model = self.lanes[l].model;
                        if let Err(e) =
                            record(model, m as f64 * dt, &ul, &vl, &mut stats[l], sinks[l])
                        {
                            results[l] = Err(e);
                            live[l] = false;
                            live_bits &= !(1 << l);
                            stats[l].steps = m;
                            continue;
                        }
                    }
                    if progress_now {
                        sinks[l].progress(m, n_steps);
                    }
                }
            }
            last_drive = drive_bits;
            last_back = back_bits;
            if live_bits != (1u8 << n) - 1 || fell_back {
                // Lanes of finished simulations are parked on a live one.
                if live_bits == 0 {
                    break;
                }
                let src = live_bits.trailing_zeros() as usize;
                for l in 0..LANES {
                    if (l < n && !live[l]) || (l >= n && !live[self.source[l]]) {
                        self.park(l, src);
                    }
                }
                // Every lane restarts from its simulation's state.
                store(&u, &v, &a, &live[..n], states);
                self.load(&mut u, &mut v, &mut a, states);
            }
        }
        store(&u, &v, &a, &live[..n], states);
        for l in 0..n {
            if live[l] {
                stats[l].steps = n_steps;
                kernel_steps[l] += common_steps;
                iterations[l] += common_steps;
            } else {
                // A lane that stopped took its kernel steps before it stopped.
                kernel_steps[l] += common_steps.min(stats[l].steps);
                iterations[l] += common_steps.min(stats[l].steps);
            }
            stats[l].kernel_steps += kernel_steps[l];
            stats[l].newton_iterations += iterations[l];
            if kernel_steps[l] > 0 {
                stats[l].max_newton_iterations = stats[l].max_newton_iterations.max(max_iters[l]);
            }
        }
    }

    /// Loads every lane's state from its simulation's.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn load(
        &self,
        u: &mut [V; NDOF],
        v: &mut [V; NDOF],
        a: &mut [V; NDOF],
        states: &[(Vec6, Vec6, Vec6)],
    ) {
        let src = self.source;
        for i in 0..NDOF {
            let mut uu = [0.0; LANES];
            let mut vv = [0.0; LANES];
            let mut aa = [0.0; LANES];
            for l in 0..LANES {
                uu[l] = states[src[l]].0[i];
                vv[l] = states[src[l]].1[i];
                aa[l] = states[src[l]].2[i];
            }
            u[i] = from_lanes(uu);
            v[i] = from_lanes(vv);
            a[i] = from_lanes(aa);
        }
    }

    /// Gives lane `l` the constants and polynomials of simulation `src`.
    #[inline(never)]
    fn park(&mut self, l: usize, src: usize) {
        self.source[l] = src;
        self.k.copy_lane(l, src);
        for c in self.schur_inv_const.iter_mut().flatten() {
            c[l] = c[src];
        }
        for g in 0..2 {
            self.rot_step[g].0[l] = self.rot_step[g].0[src];
            self.rot_step[g].1[l] = self.rot_step[g].1[src];
            let (rs, sv, cv) = &mut self.rot[g];
            rs[l] = rs[src];
            let (mut a, mut b) = (lanes_plain(*sv), lanes_plain(*cv));
            a[l] = a[src];
            b[l] = b[src];
            *sv = from_lanes_plain(a);
            *cv = from_lanes_plain(b);
        }
        self.polys.copy_lane(l, src);
    }
}
