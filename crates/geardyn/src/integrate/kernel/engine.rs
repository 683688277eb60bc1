//! The kernel's Newton step over the lanes of a [`Lane`] type: the
//! per-simulation constants side by side, the geometry, the stiffness and the
//! correction of one iteration, and one step.

use super::constants::Constants;
use super::drive::Drive;
use super::lookup::{pem_stiffness, Interval, PemLookup, Slot, ToothLookup};
use super::rotors::Rotors;
use super::surrogate::{eval_geometry, eval_taylor, GEO_HALF_WIDTH, NODES, NQ};
use super::{Sim, Stiff, BACK_MARGIN};
use crate::fastmath::{self, MulAdd};
use crate::integrate::lane::{Lane, Mask};
use crate::integrate::newmark::{self, Scheme};
use crate::model::NDOF;
use crate::stiffness::MAX_PAIRS;

/// The per-simulation constants side by side, one lane each, with the
/// lanes' local geometry.
pub(super) struct Pack<L: Lane> {
    /// The constants of each lane.
    pub(super) c: Constants<L>,
    /// The centre of each lane's [`Taylor`](super::surrogate::Taylor) polynomials, their half width.
    pub(super) ex_t: L,
    pub(super) ey_t: L,
    pub(super) radius: L,
    pub(super) bt_lo: L,
    /// `geo[j][q]`: the coefficients of the [`Taylor`](super::surrogate::Taylor) polynomials, lane by lane.
    pub(super) geo: [[L; NQ]; 6],
    /// `cubic[l][k][q]`: the coefficients of the cubics of [`LocalGeometry`](super::LocalGeometry),
    /// for the lanes that evaluate them (whose ex_t, ey_t and radius are then
    /// the centre and half width of the cubics' square).
    pub(super) cubic: [[[L; NQ]; NODES]; NODES],
    /// The lanes that evaluate the cubics.
    pub(super) is_cubic: L::M,
}

impl<L: Lane> std::ops::Deref for Pack<L> {
    type Target = Constants<L>;
    fn deref(&self) -> &Constants<L> {
        &self.c
    }
}

/// The loop over the lanes of `L`.
pub(super) struct Engine<'l, 'a, L: Lane> {
    pub(super) lanes: &'l mut [Sim<'a>],
    pub(super) p: Pack<L>,
    // The same in every lane (a batch only groups such simulations).
    pub(super) scheme: Scheme,
    pub(super) paper: bool,
    /// The mesh force at or below which flanks in contact are separated: 0
    /// where the force is clamped at zero where it would pull, -inf where it may pull.
    pub(super) pull_floor: L,
    pub(super) unbalance: bool,
    pub(super) has_ste: bool,
    pub(super) other_stiffness: bool,
    pub(super) schur_is_const: [bool; 2],
    pub(super) max_iter: u32,
    /// The stiffness tables all lanes share.
    pub(super) lookup: Lookup,
    pub(super) rotors: Rotors<L>,
    /// The nominal rotation at the current step along the lanes' speed
    /// profiles (the loop for profiles fills it; see [`Engine::step`]).
    pub(super) drive: Drive<L>,
    /// The table intervals each candidate pair read last.
    pub(super) intervals: [[Interval<L>; 2]; MAX_PAIRS + 2],
    /// Each candidate pair's teeth (read with [`Lookup::Teeth`] only).
    pub(super) slots: [Slot<L>; MAX_PAIRS + 2],
    /// floor(r_b angle / p_b) at the last lookup, NaN where not known.
    pub(super) pitch: L,
    /// Which geometry polynomials the lanes evaluate.
    pub(super) mode: GeoMode,
}

/// The stiffness tables the lanes of a batch share.
pub(super) enum Lookup {
    /// The potential-energy tables.
    Pem(PemLookup),
    /// The tooth-resolved tables.
    Teeth(Box<ToothLookup>),
    /// None: each lane's own stiffness model, evaluated lane by lane.
    Other,
}

/// Which geometry polynomials the lanes of a batch evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum GeoMode {
    /// The Taylor polynomials, every lane.
    Taylor,
    /// The cubics, every lane.
    Cubic,
    /// Some each: both, selected lane by lane.
    Mixed,
}

/// One Newton iteration's outcome, lane by lane: lambda of the correction
/// x = P - lambda A^-1 g of a (P and A^-1 g are in [`Scratch`]), whether the
/// drive flanks are in contact, h, and whether the kernel can take the step.
pub(super) struct Iteration<L: Lane> {
    pub(super) lambda: L,
    pub(super) drive: L::M,
    pub(super) h: L,
    pub(super) ok: L::M,
}

/// What one Newton iteration leaves in memory for the update: the linear part
/// P and A^-1 g (see [`Engine::newton`]).
#[derive(Clone, Copy)]
pub(super) struct Scratch<L: Lane> {
    pub(super) p: [L; NDOF],
    pub(super) ag: [L; NDOF],
}

/// Tells the compiler that the memory of `x` may have changed: what was stored
/// there is read back from memory afterwards instead of being kept in a
/// register. Sixteen vector registers do not hold a step's arrays, and the
/// compiler's own spills of them cost more loads and stores than reading them
/// back where they are used (a batch step is bound by its loads and stores).
#[inline(always)]
pub(super) fn reload<T>(x: &mut T) {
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
pub(super) struct LaneStep<L: Lane> {
    pub(super) drive: L::M,
    pub(super) h: L,
    pub(super) iters: [u32; 4],
    pub(super) ok: L::M,
}

impl<'l, 'a, L: Lane> Engine<'l, 'a, L> {
    /// The engine for `lanes` (L::N of them, alike in everything a batch groups by).
    pub(super) fn new(lanes: &'l mut [Sim<'a>]) -> Self {
        let k0 = &lanes[0];
        let p = pack(lanes);
        let mut e = Engine {
            scheme: k0.scheme,
            paper: k0.paper,
            pull_floor: L::splat(if k0.clamp { 0.0 } else { f64::NEG_INFINITY }),
            unbalance: lanes.iter().any(|k| k.unbalance),
            has_ste: lanes.iter().any(|k| k.has_ste),
            other_stiffness: matches!(k0.stiff, Stiff::Other(_)),
            schur_is_const: k0.schur_is_const,
            max_iter: k0.max_iter,
            lookup: match &k0.stiff {
                Stiff::Pem(t) => Lookup::Pem(t.clone()),
                Stiff::Teeth(t) => Lookup::Teeth(t.clone()),
                Stiff::Other(_) => Lookup::Other,
            },
            rotors: Rotors::new(lanes),
            drive: Drive::new(lanes),
            intervals: [[Interval::none(); 2]; MAX_PAIRS + 2],
            slots: [Slot::healthy(); MAX_PAIRS + 2],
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
    pub(super) fn load_geometry(&mut self, l: usize) {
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
    pub(super) fn sin_cos_small<A: MulAdd>(d: L) -> (L, L) {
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

    /// The linear part P = A^-1 (fext - M a1 - C v1 - K u1 + unbalance terms)
    /// of the Newton correction and A^-1 g, with A the tangent without the
    /// mesh (diagonal, or arrow-shaped with unbalance), into `out`; gear by
    /// gear, so that each gear's terms are used where they are computed.
    /// `P`: along speed profiles, with the nominal rotation of [`Engine::drive`].
    #[inline(always)]
    pub(super) fn linear_part<A: MulAdd, const P: bool>(
        &mut self,
        u1: &[L; NDOF],
        v1: &[L; NDOF],
        a1: &[L; NDOF],
        g: &[L; NDOF],
        m: u64,
        out: &mut Scratch<L>,
    ) {
        let rotors = if !self.unbalance {
            None
        } else if P {
            Some(self.rotors.at_angles(&self.drive.angle))
        } else {
            Some(self.rotors.at::<A>(m))
        };
        self.gear_part::<A, P, 0>(u1, v1, a1, g, rotors, out);
        self.gear_part::<A, P, 1>(u1, v1, a1, g, rotors, out);
    }

    /// Gear I's three entries of [`Engine::linear_part`], with (sin, cos) of
    /// the nominal angle + phase of each gear where there is unbalance. Along
    /// a speed profile (`P`) the rotation's acceleration is Omega_i' + phi''
    /// and the torques are the drive's ([`Drive::torque`]), as in
    /// `GearPairModel::residual`.
    #[inline(always)]
    pub(super) fn gear_part<A: MulAdd, const P: bool, const I: usize>(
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
        // The rotation's acceleration theta'' (phi'' + Omega_i' along a profile).
        let th = if P {
            a1[o + 2] + self.drive.accel[I]
        } else {
            a1[o + 2]
        };
        for j in 0..3 {
            let k = o + j;
            let acc = if j == 2 { th } else { a1[k] };
            let r = L::fma::<A>(p.mass[k], acc, L::fma::<A>(p.cs[k], v1[k], p.ks[k] * u1[k]));
            let f = if P && j == 2 {
                self.drive.torque[I]
            } else {
                p.fext[k]
            };
            b[j] = f - r;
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
        let speed = if P { self.drive.speed[I] } else { p.speeds[I] };
        let w = speed + v1[o + 2];
        let w2 = w * w;
        b[0] = f(me, f(th, s, w2 * c), b[0]);
        b[1] = f(-me, f(th, c, -(w2 * s)), b[1]);
        let t = f(a1[o + 1], c, -(a1[o] * s)) + f(p.gravity[0], s, -(p.gravity[1] * c));
        b[2] = f(-me, t, b[2]);
        let (pp, qq) = (-me * s, me * c);
        let schur_inv = if self.schur_is_const[I] {
            // Equal x and y support terms: pp^2 + qq^2 = me^2, a constant.
            p.schur_const[I]
        } else {
            let ck = L::splat(self.scheme.ck);
            let cg = L::splat(self.scheme.cg);
            let d_theta = p.mass[o + 2] + ck * p.ks[o + 2] + cg * p.cs[o + 2];
            newmark::schur_inverse(d_theta, (pp, qq), (p.dinv[o], p.dinv[o + 1]))
        };
        let pq = (pp, qq);
        let pqi = (pp * p.dinv[o], qq * p.dinv[o + 1]);
        let dinv = (p.dinv[o], p.dinv[o + 1]);
        let x = newmark::arrow::<L, A>(pq, pqi, schur_inv, dinv, b);
        let y = newmark::arrow::<L, A>(pq, pqi, schur_inv, dinv, [g[o], g[o + 1], g[o + 2]]);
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
    /// `P`: along speed profiles, with the nominal rotation of [`Engine::drive`].
    #[inline(always)]
    pub(super) fn newton<A: MulAdd, const P: bool>(
        &mut self,
        u1: &[L; NDOF],
        v1: &[L; NDOF],
        a1: &[L; NDOF],
        (m, t): (u64, f64),
        active: L::M,
        scratch: &mut Scratch<L>,
    ) -> Iteration<L> {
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
        // The nominal rotations' own mesh deflection and its rate.
        let (offset, offset_rate) = if P {
            (self.drive.offset, self.drive.offset_rate)
        } else {
            (p.rot_rate_offset * tl, p.rot_rate_offset)
        };
        let rot = L::fma::<A>(rb0, u1[2], L::fma::<A>(rb1, u1[5], offset));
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
        let angle = if P {
            self.drive.angle[0] + (u1[2] + dpsi)
        } else {
            L::fma::<A>(p.speeds[0], tl, u1[2] + dpsi)
        };
        let one = L::splat(1.0);
        // k_m as a fraction kn / kd.
        let (kn, kd) = match &self.lookup {
            Lookup::Pem(pem) if drive.any() => pem_stiffness::<L, A, false>(
                pem,
                None,
                p.line0,
                angle,
                q[3],
                &mut self.pitch,
                &mut self.intervals,
                &mut self.slots,
            ),
            Lookup::Teeth(t) if drive.any() => pem_stiffness::<L, A, true>(
                &t.pem,
                Some(t),
                p.line0,
                angle,
                q[3],
                &mut self.pitch,
                &mut self.intervals,
                &mut self.slots,
            ),
            Lookup::Pem(_) | Lookup::Teeth(_) => (zero, one),
            Lookup::Other => {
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
        self.linear_part::<A, P>(u1, v1, a1, &g, m, scratch);
        let p = &self.p;
        // k_m = kn / kd and c_m = f sqrt(k_m) = sqrt(f^2 kn kd) / kd. Every
        // term of lambda's fraction is multiplied by kd, so that lambda needs
        // one division and no other: kd w = ck kn + cg kd c_m and
        // kd F = kn h + kd c_m h' (with kd = 1, the quantities themselves).
        let kdc = (kn * (kd * p.damping_sq)).max(zero).sqrt();
        let wk = L::fma::<A>(L::splat(self.scheme.cg), kdc, L::splat(self.scheme.ck) * kn);
        let hd = L::fma::<A>(
            hvx,
            v1[0] - v1[3],
            L::fma::<A>(
                hvy,
                v1[1] - v1[4],
                L::fma::<A>(rb0, v1[2], L::fma::<A>(rb1, v1[5], offset_rate - e_rate)),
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
        reload(scratch);
        let ghp = gh_dot::<L, A>([ghx, ghy, rb0, rb1], &scratch.p);
        let gy = gh_dot::<L, A>([ghx, ghy, rb0, rb1], &scratch.ag);
        let lambda = newmark::rank_one_lambda::<L, A>(wk, ghp, force, gy, kd);
        if L::N > 1 {
            // The update reads P and A^-1 g again rather than keep them.
            reload(scratch);
        }
        // With the clamp, flanks in contact whose force pulls are separated.
        let pushes = drive.and(force.le(self.pull_floor).not());
        Iteration {
            lambda: L::select(pushes, lambda, zero),
            drive: pushes,
            h: L::select(drive, h, zero),
            ok,
        }
    }

    /// One step from the state (u, v, a) in `start` at step index m to the
    /// state in `new`: Newton from the predictor
    /// (u + dt v + dt^2 a / 2, v + dt a, a) until the correction is below the
    /// tolerance, lane by lane. (Two buffers: the start of a step stays where
    /// it is for a lane that the reference stepper must take.) `P`: along
    /// speed profiles, whose nominal rotation at t = m dt it first evaluates.
    #[inline(always)]
    pub(super) fn step<A: MulAdd, const P: bool>(
        &mut self,
        start: &[[L; NDOF]; 3],
        new: &mut [[L; NDOF]; 3],
        scratch: &mut Scratch<L>,
        m: u64,
    ) -> LaneStep<L> {
        // The step's time, once for the profile and every iteration.
        let t = m as f64 * self.scheme.dt;
        if P {
            self.drive.at(self.lanes, m, t);
        }
        let s = &self.scheme;
        let (ck, cg) = (L::splat(s.ck), L::splat(s.cg));
        let [u, v, a] = start;
        let [u1, v1, a1] = new;
        newmark::predict::<L, A>(s, [u, v, a], u1, v1);
        let mut active = L::M::yes();
        let mut done = L::M::no();
        let mut iters = [0u32; 4];
        // The first iteration: a1 = a, every lane iterates (no selection).
        let it = self.newton::<A, P>(u1, v1, a, (m, t), active, scratch);
        // |x_i| w_i <= 1 for every i, without a maximum (NaN fails it).
        let mut converged = L::M::yes();
        for i in 0..NDOF {
            let x = newmark::correction::<L, A>(it.lambda, scratch.p[i], scratch.ag[i]);
            converged = converged.and(newmark::within(x, self.p.x_weights[i]));
            (u1[i], v1[i], a1[i]) = newmark::correct::<L, A>(ck, cg, x, (u1[i], v1[i], a[i]));
        }
        // The common step of a batch: every lane converged in the kernel at
        // once. (A single run goes on to the loop below: its own early exit
        // costs it more than it saves.)
        if L::N > 1 && converged.and(it.ok).all() {
            return LaneStep {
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
                let it = self.newton::<A, P>(u1, v1, a1, (m, t), active, scratch);
                lambda = it.lambda;
                converged = L::M::yes();
                for i in 0..NDOF {
                    let x = newmark::correction::<L, A>(it.lambda, scratch.p[i], scratch.ag[i]);
                    converged = converged.and(newmark::within(x, self.p.x_weights[i]));
                    let (u, v, a) = newmark::correct::<L, A>(ck, cg, x, (u1[i], v1[i], a1[i]));
                    u1[i] = L::select(active, u, u1[i]);
                    v1[i] = L::select(active, v, v1[i]);
                    a1[i] = L::select(active, a, a1[i]);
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
                    let x = newmark::correction::<L, A>(lambda, scratch.p[i], scratch.ag[i]);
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
                return LaneStep {
                    drive,
                    h,
                    iters,
                    ok: done,
                };
            }
            n += 1;
        }
    }
}

/// The per-simulation constants of `lanes` side by side (the local geometry
/// is loaded separately).
pub(super) fn pack<L: Lane>(lanes: &[Sim]) -> Pack<L> {
    Pack {
        c: Constants::gather(lanes.iter().map(|k| &k.c)),
        ex_t: L::splat(0.0),
        ey_t: L::splat(0.0),
        radius: L::splat(0.0),
        bt_lo: L::splat(0.0),
        geo: [[L::splat(0.0); NQ]; 6],
        cubic: [[[L::splat(0.0); NQ]; NODES]; NODES],
        is_cubic: L::M::no(),
    }
}
