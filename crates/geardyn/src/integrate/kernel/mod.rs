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
//!   width 5e-6 about the node nearest the state of a grid of that spacing
//!   ([`LocalGeometry`]), re-fitted when the state leaves the square: five
//!   quantities (exact form) or eight (paper form). A simulation keeps its
//!   fits, and a state that comes back near a node takes the fit made there
//!   (a vibrating pair sweeps the same few squares again and again). The
//!   polynomials agree with the functions within 32 ulp of each quantity's
//!   largest value on the square plus 1/16 ulp of what the quantity is added
//!   to (test `geometry_polynomials_match_the_functions`): exact to rounding.
//!   A step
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
//!   with single or double contact alike. A tooth-resolved stiffness (tooth
//!   faults) is evaluated the same way, each pair from its own teeth's
//!   tables: which pinion and gear tooth a candidate pair holds changes only
//!   with the integer part of the pitches rolled, and is looked up there.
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
//!   the lane type ([`Lane`]): `f64` for one simulation, [`X4`] for four
//!   side by side in AVX registers (`simulate_batch`). Every lane performs the
//!   same operations in the same order, so a lane's results are a single
//!   run's bit for bit; what differs between lanes is data (masks select per
//!   lane, table rows are read per lane and transposed), and what cannot be
//!   done in lanes (a refit, a library sin/cos, a step handed to the
//!   reference stepper) is done lane by lane.
//! - **Speed profiles in a copy of the loop.** A run-up's nominal rotation
//!   is evaluated once a step in a second copy of the loop (`P = true`), so
//!   that the constant-speed copy does not test for it (`drive.rs`): the
//!   lanes' current profile pieces side by side, a change of piece found by
//!   one comparison of the step index, the accelerations and the drive's
//!   torque (constant on a piece) at a change of piece, and the gear's angle
//!   and the speeds only where there is unbalance (nothing else reads them).
//! - **Fused multiply-adds where the processor has them.** The loop is
//!   compiled twice, with and without the AVX and FMA instructions, and the
//!   FMA copy runs where `is_x86_feature_detected!` says so (always on
//!   aarch64). Set the environment variable `GEARDYN_NO_FMA` to run the other
//!   copy, for results that match a processor without FMA to the last bit.
//!
//! It does not change the results beyond rounding: test
//! `the_specialised_kernel_follows_the_reference_stepper` (tests/dynamics.rs)
//! runs both on the paper's cases, on the rectangular and transmission-error
//! models and on a backlash-impact case;
//! `the_specialised_kernel_follows_the_reference_stepper_with_tooth_faults`
//! (tests/faults.rs) on cracked, spalled and broken teeth of either gear.

mod constants;
mod drive;
mod driver;
mod engine;
mod lookup;
mod rotors;
mod surrogate;
#[cfg(test)]
mod tests;

use super::lane::Lane;
pub(super) use super::lane::X4;
use super::newmark::Scheme;
use super::reference::Stepper;
use super::{Kernel, Method, RecordSink, Settings, Stats};
use crate::error::Result;
use crate::fastmath::{Fused, Separate};
use crate::model::{Contact, GearPairModel, MeshLaw, Tensile, Vec6, NDOF};
use crate::stiffness::{MeshStiffness, StiffnessShape};
use constants::Constants;
use drive::Track;
use engine::Engine;
use lookup::{PemLookup, ToothLookup};
use rotors::Rotor;
use surrogate::{Fits, Shape, Taylor};
pub use surrogate::{LocalGeometry, GEO_DEGREE, GEO_HALF_WIDTH};

/// The coast flanks must stay this far apart (m) for the kernel to take a step.
const BACK_MARGIN: f64 = 1e-12;
/// Moves of the Taylor polynomials less than this many steps apart count
/// towards [`STRIKES`].
const SHORT_MOVE: u64 = 32;
/// This many short moves in a row turn a simulation to the cubics.
const STRIKES: u32 = 8;

/// The mesh stiffness as the kernel evaluates it.
#[derive(Debug, Clone)]
enum Stiff {
    /// Potential-energy tables: line length from the local polynomial, one division.
    Pem(PemLookup),
    /// The tooth-resolved tables, evaluated as [`Stiff::Pem`] with each
    /// pair's own teeth.
    Teeth(Box<ToothLookup>),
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
pub(super) struct Sim<'a> {
    model: &'a GearPairModel,
    paper: bool,
    /// [`Tensile::Clamp`]: no force where k h + c h' pulls.
    clamp: bool,
    unbalance: bool,
    has_ste: bool,
    scheme: Scheme,
    /// The constants the Newton step reads.
    c: Constants<f64>,
    /// Per gear, whether [`Constants::schur_const`] holds its Schur complement.
    schur_is_const: [bool; 2],
    shape: Shape,
    /// The fits of the local geometry made so far.
    fits: Fits,
    geo: LocalGeometry,
    /// The Taylor polynomials of `geo` that the loop evaluates.
    taylor: Taylor,
    /// Whether the loop evaluates the cubics instead (the state moves too
    /// fast for the Taylor polynomials to pay, see [`Sim::relocate`]).
    cubic_mode: bool,
    /// The step of the last move of the Taylor polynomials, and how many moves
    /// in a row came less than [`SHORT_MOVE`] steps after the one before.
    last_move: u64,
    strikes: u32,
    /// The step at which it turned to the cubics.
    cubic_from: Option<u64>,
    rotors: [Rotor; 2],
    /// The speed profile, None at constant speed.
    track: Option<Track>,
    stiff: Stiff,
    max_iter: u32,
}

impl<'a> Sim<'a> {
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
        if !matches!(settings.method, Method::Newmark { .. })
            || settings.kernel != Kernel::Specialised
            || settings.adaptive.is_some()
            || !p.mesh_enabled
        {
            return None;
        }
        let scheme = Scheme::new(&settings.method, settings.dt);
        let (ck, cg) = (scheme.ck, scheme.cg);
        let rb = model.base_radii();
        let d0 = p.pair.centre_distance;
        let shape = Shape::new(rb[0] + rb[1], d0);
        let m = model.masses();
        let mass = model.mass_diagonal();
        let g = p.gravity;
        let fext = [
            m[0] * g[0],
            m[0] * g[1],
            p.drive_torque,
            m[1] * g[0],
            m[1] * g[1],
            p.load_torque,
        ];
        let (ks, cs) = model.support_matrices();
        let mut dinv = [0.0; NDOF];
        for i in 0..NDOF {
            let d = mass[i] + ck * ks[i] + cg * cs[i];
            if !(d.is_finite() && d > 0.0) {
                return None;
            }
            dinv[i] = 1.0 / d;
        }
        let stiff = match &p.stiffness.shape {
            StiffnessShape::PotentialEnergy(t) => Stiff::Pem(PemLookup::new(&p.stiffness, t)),
            StiffnessShape::ToothResolved(t) => match ToothLookup::new(&p.stiffness, t) {
                Some(l) => Stiff::Teeth(Box::new(l)),
                None => Stiff::Other(p.stiffness.clone()),
            },
            _ => Stiff::Other(p.stiffness.clone()),
        };
        let me = model.unbalance_moments();
        let schur_is_const = [0, 1].map(|i| dinv[3 * i] == dinv[3 * i + 1]);
        let schur_const = [0, 1].map(|i| {
            let o = 3 * i;
            if schur_is_const[i] {
                1.0 / (mass[o + 2] + ck * ks[o + 2] + cg * cs[o + 2] - me[i] * me[i] * dinv[o])
            } else {
                0.0
            }
        });
        let paper = p.mesh_law == MeshLaw::Paper;
        // The local geometry about the start (about the nominal centres if
        // the start is out of range).
        let ex = (start[3] - start[0]) / d0;
        let ey = (start[4] - start[1]) / d0;
        let ok = ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25;
        let (ex, ey) = if ok { (ex, ey) } else { (0.0, 0.0) };
        let mut fits = Fits::default();
        let geo = fits.about(&shape, paper, p.half_backlash, ex, ey);
        let taylor = geo.taylor(ex, ey)?;
        let f = model.mesh_damping_factor();
        let c = Constants {
            inv_d0: 1.0 / d0,
            rb,
            half_backlash: p.half_backlash,
            rot_rate_offset: rb[0] * p.speeds[0] + rb[1] * p.speeds[1],
            speeds: p.speeds,
            damping_sq: f * f,
            line0: shape.line0,
            mass,
            ks,
            cs,
            fext,
            dinv,
            x_weights: scheme.convergence_weights(&stepper.weights, stepper.tol),
            me,
            gravity: g,
            schur_const,
        };
        Some(Sim {
            model,
            paper,
            clamp: p.tensile == Tensile::Clamp,
            unbalance: me != [0.0; 2],
            has_ste: !matches!(p.ste, crate::model::StaticTransmissionError::None),
            scheme,
            c,
            schur_is_const,
            shape,
            fits,
            geo,
            taylor,
            cubic_mode: false,
            last_move: 0,
            strikes: 0,
            cubic_from: None,
            rotors: [
                Rotor::new(p.speeds[0], p.unbalance[0].phase, settings.dt),
                Rotor::new(p.speeds[1], p.unbalance[1].phase, settings.dt),
            ],
            track: Track::new(model),
            stiff,
            max_iter: stepper.max_iter,
        })
    }

    /// Whether `self` and `other` can share a batch: the same mesh law, the
    /// same stiffness tables (healthy, or tooth-resolved with the same teeth
    /// and faults; or both another stiffness model, evaluated lane by lane),
    /// the same pattern of constant Schur complements and both at
    /// constant speed or both on a speed profile (each selects code). Unbalance and transmission error may differ: without
    /// them a lane's terms are exact zeros.
    pub(super) fn batches_with(&self, other: &Sim) -> bool {
        let same_stiffness = match (&self.stiff, &other.stiff) {
            (Stiff::Pem(a), Stiff::Pem(b)) => a == b,
            (Stiff::Teeth(a), Stiff::Teeth(b)) => a == b,
            (Stiff::Other(_), Stiff::Other(_)) => true,
            _ => false,
        };
        self.paper == other.paper
            && self.clamp == other.clamp
            && same_stiffness
            && self.scheme.dt == other.scheme.dt
            && self.schur_is_const == other.schur_is_const
            && self.track.is_some() == other.track.is_some()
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
    pub(super) fn relocate(&mut self, ex: f64, ey: f64, m: u64) -> bool {
        if !(ex.is_finite() && ey.is_finite() && ex.abs() < 0.25 && ey.abs() < 0.25) {
            return false;
        }
        let refit = |k: &mut Self| {
            k.geo = k.fits.about(&k.shape, k.paper, k.c.half_backlash, ex, ey);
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
pub(super) fn fma_copy_available() -> bool {
    std::env::var_os("GEARDYN_NO_FMA").is_none()
        && std::arch::is_x86_feature_detected!("fma")
        && std::arch::is_x86_feature_detected!("avx")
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
/// FMA copy where the processor has them, the plain one otherwise; the loop
/// for constant speeds or the one for speed profiles (a batch's lanes are all
/// one or the other), each a function of its own.
pub(super) fn run_lanes<L: Lane>(
    lanes: &mut [Sim],
    io: &mut [LaneIo],
    states: &mut [State],
    settings: &Settings,
    n_steps: u64,
) {
    if lanes[0].track.is_some() {
        run_lanes_on::<L, true>(lanes, io, states, settings, n_steps)
    } else {
        run_lanes_on::<L, false>(lanes, io, states, settings, n_steps)
    }
}

/// [`run_lanes`] on speed profiles (`P`) or at constant speed.
fn run_lanes_on<L: Lane, const P: bool>(
    lanes: &mut [Sim],
    io: &mut [LaneIo],
    states: &mut [State],
    settings: &Settings,
    n_steps: u64,
) {
    #[cfg(target_arch = "x86_64")]
    if fma_copy_available() {
        // SAFETY: the processor has the AVX and FMA instructions.
        return unsafe { run_lanes_fma::<L, P>(lanes, io, states, settings, n_steps) };
    }
    #[cfg(target_arch = "aarch64")]
    return Engine::<L>::new(lanes).run::<Fused, P>(io, states, settings, n_steps);
    #[allow(unreachable_code)]
    Engine::<L>::new(lanes).run::<Separate, P>(io, states, settings, n_steps)
}

/// [`run_lanes`] compiled with the AVX and FMA instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
pub(super) unsafe fn run_lanes_fma<L: Lane, const P: bool>(
    lanes: &mut [Sim],
    io: &mut [LaneIo],
    states: &mut [State],
    settings: &Settings,
    n_steps: u64,
) {
    Engine::<L>::new(lanes).run::<Fused, P>(io, states, settings, n_steps)
}
