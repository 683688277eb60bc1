//! The kernel's Newton step over the lanes of a [`Lane`] type: the
//! per-simulation constants side by side, the geometry, the stiffness and the
//! correction of one iteration, and one step.

use super::lane::{Lane, Mask};
use super::lookup::{pem_stiffness, Interval, PemLookup};
use super::rotors::Rotors;
use super::surrogate::{eval_geometry, eval_taylor, GEO_HALF_WIDTH, NODES, NQ};
use super::{Sim, Stiff, BACK_MARGIN};
use crate::fastmath::{self, MulAdd};
use crate::model::{Vec6, NDOF};
use crate::stiffness::MAX_PAIRS;

/// The per-simulation constants side by side, one lane each.
pub(super) struct Pack<L: Lane> {
    pub(super) inv_d0: L,
    pub(super) rb: [L; 2],
    pub(super) half_backlash: L,
    pub(super) rot_rate_offset: L,
    pub(super) speeds: [L; 2],
    /// The square of the damping factor f of c_m = f sqrt(k_m).
    pub(super) damping_sq: L,
    /// d_0 sin alpha_0 (m).
    pub(super) line0: L,
    pub(super) mass: [L; NDOF],
    pub(super) ks: [L; NDOF],
    pub(super) cs: [L; NDOF],
    pub(super) fext: [L; NDOF],
    pub(super) dinv: [L; NDOF],
    pub(super) x_weights: [L; NDOF],
    pub(super) me: [L; 2],
    pub(super) gravity: [L; 2],
    pub(super) schur_const: [L; 2],
    /// The centre of each lane's [`Taylor`] polynomials, their half width.
    pub(super) ex_t: L,
    pub(super) ey_t: L,
    pub(super) radius: L,
    pub(super) bt_lo: L,
    /// geo[j][q]: the coefficients of the [`Taylor`] polynomials, lane by lane.
    pub(super) geo: [[L; NQ]; 6],
    /// cubic[l][k][q]: the coefficients of the cubics of [`LocalGeometry`],
    /// for the lanes that evaluate them (whose ex_t, ey_t and radius are then
    /// the centre and half width of the cubics' square).
    pub(super) cubic: [[[L; NQ]; NODES]; NODES],
    /// The lanes that evaluate the cubics.
    pub(super) is_cubic: L::M,
}

/// The loop over the lanes of `L`.
pub(super) struct Engine<'l, 'a, L: Lane> {
    pub(super) lanes: &'l mut [Sim<'a>],
    pub(super) p: Pack<L>,
    // The same in every lane (a batch only groups such simulations).
    pub(super) dt: f64,
    pub(super) half_dt2: f64,
    pub(super) ck: f64,
    pub(super) cg: f64,
    pub(super) paper: bool,
    pub(super) unbalance: bool,
    pub(super) has_ste: bool,
    pub(super) other_stiffness: bool,
    pub(super) schur_is_const: [bool; 2],
    pub(super) max_iter: u32,
    /// The potential-energy tables all lanes share (None: each lane's own
    /// stiffness model, evaluated lane by lane).
    pub(super) pem: Option<PemLookup>,
    pub(super) rotors: Rotors<L>,
    /// The table intervals each candidate pair read last.
    pub(super) intervals: [[Interval<L>; 2]; MAX_PAIRS + 2],
    /// floor(r_b angle / p_b) at the last lookup, NaN where not known.
    pub(super) pitch: L,
    /// Which geometry polynomials the lanes evaluate.
    pub(super) mode: GeoMode,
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
/// back where they are used (a batch step on this code's first machine, a Zen 1
/// core, is bound by its loads and stores).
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
pub(super) struct StepOut<L: Lane> {
    pub(super) drive: L::M,
    pub(super) h: L,
    pub(super) iters: [u32; 4],
    pub(super) ok: L::M,
}

#[inline(always)]
pub(super) fn gather<L: Lane>(lanes: &[Sim], f: impl Fn(&Sim) -> f64) -> L {
    let mut x = L::splat(0.0);
    for (l, k) in lanes.iter().enumerate() {
        x.put(l, f(k));
    }
    x
}

#[inline(always)]
pub(super) fn gather6<L: Lane>(lanes: &[Sim], f: impl Fn(&Sim) -> Vec6) -> [L; NDOF] {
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
    pub(super) fn new(lanes: &'l mut [Sim<'a>]) -> Self {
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

    /// Solves gear `i`'s arrow-shaped block of A x = b (unbalance couplings)
    /// for its three unknowns, with the couplings (pp, qq) = (-me sin, me cos)
    /// of the gear's angle, (pp, qq) times the x and y diagonal's inverses, and
    /// the inverse Schur complement. (With me = 0 it gives b times the
    /// diagonal's inverse exactly.)
    #[inline(always)]
    pub(super) fn arrow<A: MulAdd>(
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
    pub(super) fn linear_part<A: MulAdd>(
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
    pub(super) fn gear_part<A: MulAdd, const I: usize>(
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
    pub(super) fn newton<A: MulAdd>(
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
    pub(super) fn step<A: MulAdd>(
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
}

/// The per-simulation constants of `lanes` side by side (the local geometry
/// is loaded separately).
pub(super) fn pack<L: Lane>(lanes: &[Sim]) -> Pack<L> {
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
