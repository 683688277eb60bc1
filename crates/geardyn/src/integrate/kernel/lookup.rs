//! The mesh stiffness from the potential-energy tables as the kernel evaluates
//! it: the candidate tooth pairs, their compliances from the per-tooth tables
//! (the same cubic intervals as [`UniformTable::eval_by`]) and k_m as one fraction.

use crate::fastmath::MulAdd;
use crate::integrate::lane::{Lane, Mask};
use crate::stiffness::table::UniformTable;
use crate::stiffness::{MeshStiffness, PemTables, MAX_PAIRS};

/// The potential-energy tables and the mesh constants the kernel's k_m needs.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PemLookup {
    pub(super) pinion: UniformTable,
    pub(super) gear: UniformTable,
    pub(super) hertz: f64,
    pub(super) start0: f64,
    pub(super) base_pitch: f64,
    pub(super) inv_base_pitch: f64,
    pub(super) pinion_base_radius: f64,
    pub(super) pinion_tip_roll: f64,
    pub(super) gear_tip_roll: f64,
    pub(super) offset: f64,
    pub(super) factor: f64,
    /// r_b / h of the pinion's table: its argument (in intervals) per radian.
    pub(super) pinion_per_angle: f64,
    /// r_b / h of the gear's table.
    pub(super) gear_per_angle: f64,
    /// Candidate pairs base - p_b + j p_b, j = 0, 1, ..., with base in
    /// [start_0, start_0 + p_b): j - 1 < (end - start_0) / p_b.
    pub(super) candidates: usize,
}

impl PemLookup {
    /// The lookup of `ms`, whose shape is the potential-energy tables `t`.
    pub(super) fn new(ms: &MeshStiffness, t: &PemTables) -> Self {
        let (pin, gear, hertz) = t.parts();
        let mesh = &ms.mesh;
        PemLookup {
            pinion: pin.clone(),
            gear: gear.clone(),
            hertz,
            start0: mesh.nominal_start,
            base_pitch: mesh.base_pitch,
            inv_base_pitch: mesh.inv_base_pitch,
            pinion_base_radius: mesh.pinion_base_radius,
            pinion_tip_roll: mesh.pinion_tip_roll,
            gear_tip_roll: mesh.gear_tip_roll,
            offset: ms.offset,
            factor: ms.factor,
            pinion_per_angle: mesh.pinion_base_radius * pin.raw().1,
            gear_per_angle: mesh.pinion_base_radius * gear.raw().1,
            candidates:
                (((mesh.pinion_tip_roll - mesh.nominal_start) * mesh.inv_base_pitch).floor()
                    as usize
                    + 2)
                .min(MAX_PAIRS + 2),
        }
    }
}

/// The interval of a uniform table that one candidate pair read last, lane by
/// lane, with its cubic's coefficients: the next lookup in the same interval
/// (the next few hundred steps at the paper's dt) needs neither the index nor
/// the load.
#[derive(Clone, Copy)]
pub(super) struct Interval<L: Lane> {
    pub(super) i: L,
    pub(super) c: [L; 4],
    /// The part of the table's argument u (in intervals) that does not
    /// change while the pitches rolled keep their integer part (see
    /// [`pem_stiffness`]).
    pub(super) base: L,
}

impl<L: Lane> Interval<L> {
    /// No interval yet (the first lookup reads one).
    pub(super) fn none() -> Self {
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
pub(super) fn table<L: Lane, A: MulAdd>(t: &UniformTable, u: L, last: &mut Interval<L>) -> L {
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
pub(super) fn pem_stiffness<L: Lane, A: MulAdd>(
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
