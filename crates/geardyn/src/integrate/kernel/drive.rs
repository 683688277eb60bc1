//! The nominal rotation along a speed profile as the kernel evaluates it: the
//! profile's pieces with the current one ([`Track`], one per simulation) and the
//! step's nominal quantities lane by lane ([`Drive`]).

use super::Sim;
use crate::integrate::lane::Lane;
use crate::model::{GearPairModel, SpeedProfile};

/// A piece of a speed profile on which the speed is linear in time: from
/// `start` to `end` (s) the angle is `angle + w dt + a dt^2 / 2`, the speed
/// `w + a dt` (dt = t - start); `half_a` is a / 2 (exact).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    start: f64,
    end: f64,
    angle: f64,
    w: f64,
    a: f64,
    half_a: f64,
}

impl Piece {
    fn new(start: f64, end: f64, angle: f64, w: f64, a: f64) -> Self {
        Piece {
            start,
            end,
            angle,
            w,
            a,
            half_a: 0.5 * a,
        }
    }
}

/// A pinion speed profile as pieces with their start angles summed once, and
/// the piece of the last evaluation: [`Drive`] evaluates it as
/// [`SpeedProfile::eval`] does, bit for bit, without its sum over the table's
/// earlier segments.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Track {
    /// The pieces in time order (a ramp's first starts at t = 0 with angle 0,
    /// so that it is evaluated as [`SpeedProfile::eval`] evaluates the ramp).
    pieces: Vec<Piece>,
    /// The piece of the last evaluation.
    piece: Piece,
    /// Omega_g / Omega_p.
    pub(super) ratio: f64,
    /// r_bp + r_bg Omega_g / Omega_p (m): the nominal rotations' share of the
    /// mesh deflection per radian of the pinion.
    pub(super) offset: f64,
    /// The drive's added torque per pinion acceleration (kg m^2): J_eq of
    /// [`GearPairModel::drive_inertia`].
    pub(super) drive_inertia: f64,
    /// The drive torque T_p at constant speed (N m).
    pub(super) drive_torque: f64,
}

impl Track {
    /// The track of `model`'s speed profile, None at constant speed (also
    /// where the profile is `Constant`: its speed is the model's, and the
    /// constant-speed loop runs it).
    pub(super) fn new(model: &GearPairModel) -> Option<Self> {
        let profile = model.params.speed_profile.as_ref()?;
        let mut pieces = Vec::new();
        match profile {
            SpeedProfile::Constant(_) => return None,
            SpeedProfile::Ramp { from, to, duration } => {
                pieces.push(Piece::new(
                    0.0,
                    *duration,
                    0.0,
                    *from,
                    (to - from) / duration,
                ));
                pieces.push(Piece::new(
                    *duration,
                    f64::INFINITY,
                    0.5 * (from + to) * duration,
                    *to,
                    0.0,
                ));
            }
            SpeedProfile::Table { times, speeds } => {
                let n = times.len();
                let mut angle = 0.0;
                for k in 0..n {
                    let a = if k + 1 < n {
                        (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
                    } else {
                        0.0
                    };
                    let end = times.get(k + 1).copied().unwrap_or(f64::INFINITY);
                    pieces.push(Piece::new(times[k], end, angle, speeds[k], a));
                    if k + 1 < n {
                        angle += 0.5 * (speeds[k] + speeds[k + 1]) * (times[k + 1] - times[k]);
                    }
                }
            }
        }
        let ratio = model.speed_ratio();
        let rb = model.base_radii();
        Some(Track {
            piece: pieces[0],
            pieces,
            ratio,
            offset: rb[0] + rb[1] * ratio,
            drive_inertia: model.drive_inertia(),
            drive_torque: model.params.drive_torque,
        })
    }

    /// Moves to the piece holding t >= 0.
    fn seek(&mut self, t: f64) {
        if t >= self.piece.start && t < self.piece.end {
            return;
        }
        let i = self
            .pieces
            .partition_point(|p| p.start <= t)
            .saturating_sub(1);
        self.piece = self.pieces[i];
    }
}

/// The first step index m >= 0 whose time m dt (as the loop computes it) is
/// at least `x` (u64::MAX where there is none: x infinite).
fn first_step_at(x: f64, dt: f64) -> u64 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    let guess = (x / dt).ceil();
    if guess >= 2f64.powi(62) {
        return u64::MAX;
    }
    // m dt rises with m: step from the guess to the first m that reaches x.
    let mut m = guess as u64;
    while m > 0 && (m - 1) as f64 * dt >= x {
        m -= 1;
    }
    while (m as f64 * dt) < x {
        m += 1;
    }
    m
}

/// The nominal quantities of one step, lane by lane: the pinion's nominal
/// angle phi_n(t) and the gear's, the nominal rotations' mesh deflection
/// (r_bp + rho r_bg) phi_n and its rate, each gear's nominal speed and
/// acceleration, and the torques on the deviations (the drive's with
/// J_eq Omega_p' added).
///
/// A step evaluates its lanes' current pieces side by side (the pieces'
/// constants are held lane by lane, and the steps at which every lane's piece
/// holds are known, so that a step tests one integer range); the gear's
/// angle and both speeds only where some lane has unbalance (nothing else
/// reads them); the accelerations and torques, constant on a piece, where a
/// lane moves to another piece.
#[derive(Debug, Clone, Copy)]
pub(super) struct Drive<L: Lane> {
    pub(super) angle: [L; 2],
    pub(super) offset: L,
    pub(super) offset_rate: L,
    /// Where some lane has unbalance (else not evaluated).
    pub(super) speed: [L; 2],
    pub(super) accel: [L; 2],
    pub(super) torque: [L; 2],
    // Each lane's piece: its start time, angle, speed, acceleration and half
    // of it; the track's offset and ratio.
    start: L,
    angle0: L,
    w0: L,
    a: L,
    half_a: L,
    off: L,
    ratio: L,
    /// Every lane's piece holds for the steps `first..first + span`.
    first: u64,
    span: u64,
    dt: f64,
    /// Whether the gear's angle and the speeds are evaluated.
    unbalance: bool,
}

impl<L: Lane> Drive<L> {
    /// The quantities at t = 0 of `lanes`' profiles (the gear's torque, the
    /// load, stays).
    pub(super) fn new(lanes: &mut [Sim]) -> Self {
        let dt = lanes[0].scheme.dt;
        let unbalance = lanes.iter().any(|k| k.unbalance);
        let mut d = Self::empty(dt, unbalance);
        for (l, k) in lanes.iter().enumerate() {
            d.torque[1].put(l, k.c.fext[5]);
        }
        d.seek(lanes.iter_mut().map(|k| k.track.as_mut()), 0);
        d.eval(0.0);
        d
    }

    /// No lane's piece loaded (the first step seeks them), steps of `dt`.
    fn empty(dt: f64, unbalance: bool) -> Self {
        let z = L::splat(0.0);
        Drive {
            angle: [z; 2],
            offset: z,
            offset_rate: z,
            speed: [z; 2],
            accel: [z; 2],
            torque: [z; 2],
            start: z,
            angle0: z,
            w0: z,
            a: z,
            half_a: z,
            off: z,
            ratio: z,
            first: 0,
            span: 0,
            dt,
            unbalance,
        }
    }

    /// Makes the next step load every lane's piece again (a lane's track was
    /// replaced).
    pub(super) fn reload(&mut self) {
        self.span = 0;
    }

    /// The quantities at step m, whose time t is m dt as the loop computes
    /// it, of each lane's profile (every lane of a batch on a profile has
    /// one, [`Sim::batches_with`]).
    #[inline(always)]
    pub(super) fn at(&mut self, lanes: &mut [Sim], m: u64, t: f64) {
        if !self.holds(m) {
            self.seek(lanes.iter_mut().map(|k| k.track.as_mut()), m);
        }
        self.eval(t);
    }

    /// Whether every lane's loaded piece holds at step m.
    #[inline(always)]
    fn holds(&self, m: u64) -> bool {
        m.wrapping_sub(self.first) < self.span
    }

    /// The per-step quantities at time t from the loaded pieces, as
    /// [`SpeedProfile::eval`] computes them: angle + w dt + (a / 2) dt^2
    /// (a / 2 is exact), w + a dt.
    #[inline(always)]
    fn eval(&mut self, t: f64) {
        let t = L::splat(t);
        let d = t - self.start;
        let angle = self.angle0 + self.w0 * d + self.half_a * d * d;
        self.angle[0] = angle;
        self.offset = self.off * angle;
        if self.unbalance {
            let w = self.w0 + self.a * d;
            self.offset_rate = self.off * w;
            self.angle[1] = self.ratio * angle;
            self.speed = [w, self.ratio * w];
        } else {
            self.offset_rate = self.off * (self.w0 + self.a * d);
        }
    }

    /// Moves each lane's track to the piece holding t = m dt and loads it
    /// (a lane without a track keeps zeros); the steps at which all hold.
    #[cold]
    #[inline(never)]
    fn seek<'t>(&mut self, tracks: impl Iterator<Item = Option<&'t mut Track>>, m: u64) {
        let t = m as f64 * self.dt;
        let (mut first, mut end) = (0u64, u64::MAX);
        for (l, track) in tracks.enumerate() {
            let Some(track) = track else {
                continue;
            };
            track.seek(t);
            let p = track.piece;
            self.start.put(l, p.start);
            self.angle0.put(l, p.angle);
            self.w0.put(l, p.w);
            self.a.put(l, p.a);
            self.half_a.put(l, p.half_a);
            self.off.put(l, track.offset);
            self.ratio.put(l, track.ratio);
            self.accel[0].put(l, p.a);
            self.accel[1].put(l, track.ratio * p.a);
            self.torque[0].put(l, track.drive_torque + track.drive_inertia * p.a);
            first = first.max(first_step_at(p.start, self.dt));
            end = end.min(first_step_at(p.end, self.dt));
        }
        self.first = first;
        self.span = end - first;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::lane::X4;
    use crate::model::MeshLaw;

    fn track_of(profile: &SpeedProfile) -> Option<Track> {
        let mut params = crate::presets::paper_system(1, MeshLaw::Paper);
        let ratio = params.speeds[1] / params.speeds[0];
        params.speeds = [profile.start_speed(), profile.start_speed() * ratio];
        params.speed_profile = Some(profile.clone());
        Track::new(&GearPairModel::new(params).unwrap())
    }

    /// Steps a drive of one lane per profile through the step indices `steps`
    /// at `dt`, checking every quantity against [`SpeedProfile::eval`] bit
    /// for bit; the number of times it loaded pieces.
    fn follow<L: Lane>(
        profiles: &[SpeedProfile],
        dt: f64,
        unbalance: bool,
        steps: impl Iterator<Item = u64>,
    ) -> usize {
        let mut tracks: Vec<Track> = profiles.iter().map(|p| track_of(p).unwrap()).collect();
        let mut drive = Drive::<L>::empty(dt, unbalance);
        let mut seeks = 0;
        for m in steps {
            if !drive.holds(m) {
                drive.seek(tracks.iter_mut().map(Some), m);
                seeks += 1;
            }
            drive.eval(m as f64 * dt);
            for (l, (profile, track)) in profiles.iter().zip(&tracks).enumerate() {
                let (a, w, acc) = profile.eval(m as f64 * dt);
                let r = track.ratio;
                let mut want = vec![
                    ("angle", drive.angle[0], a),
                    ("offset", drive.offset, track.offset * a),
                    ("offset rate", drive.offset_rate, track.offset * w),
                    ("acceleration", drive.accel[0], acc),
                    ("gear acceleration", drive.accel[1], r * acc),
                    (
                        "drive torque",
                        drive.torque[0],
                        track.drive_torque + track.drive_inertia * acc,
                    ),
                ];
                if unbalance {
                    want.push(("gear angle", drive.angle[1], r * a));
                    want.push(("speed", drive.speed[0], w));
                    want.push(("gear speed", drive.speed[1], r * w));
                }
                for (what, got, want) in want {
                    assert_eq!(
                        got.get(l).to_bits(),
                        want.to_bits(),
                        "{profile:?}, dt = {dt}, step {m}: {what} {} against {want}",
                        got.get(l)
                    );
                }
            }
        }
        seeks
    }

    /// The drive's quantities are the profile's evaluation bit for bit, alone
    /// and four profiles side by side, with and without the unbalance's
    /// quantities, at steps that rise (loading each lane's pieces once) and
    /// that jump back and forth; a constant profile has no track (the
    /// constant-speed loop runs it).
    #[test]
    fn the_drive_is_the_profiles_evaluation() {
        let profiles = [
            SpeedProfile::Ramp {
                from: 60.0,
                to: 1300.0,
                duration: 0.7,
            },
            SpeedProfile::Table {
                times: vec![0.0, 0.2, 0.5, 0.9],
                speeds: vec![400.0, 600.0, 600.0, 200.0],
            },
            SpeedProfile::Ramp {
                from: 900.0,
                to: 100.0,
                duration: 0.3,
            },
            SpeedProfile::Table {
                times: vec![0.0, 1e-3, 0.25, 0.2501, 0.6],
                speeds: vec![80.0, 90.0, 700.0, 710.0, 300.0],
            },
        ];
        let pieces: usize = profiles
            .iter()
            .map(|p| track_of(p).unwrap().pieces.len())
            .sum();
        for dt in [2.7e-4, 1e-3, 1e-2 / 3.0, 0.1] {
            let rising = || 0..(1.2 / dt) as u64;
            let jumping = || (0..400u64).map(|i| (i * 7919) % (1.2 / dt) as u64);
            for unbalance in [false, true] {
                for p in &profiles {
                    let one = std::slice::from_ref(p);
                    let seeks = follow::<f64>(one, dt, unbalance, rising());
                    assert!(seeks <= track_of(p).unwrap().pieces.len(), "{p:?}: {seeks}");
                    follow::<f64>(one, dt, unbalance, jumping());
                }
                let seeks = follow::<X4>(&profiles, dt, unbalance, rising());
                assert!(seeks <= pieces, "{seeks} loads for {pieces} pieces");
                follow::<X4>(&profiles, dt, unbalance, jumping());
            }
        }
        let mut params = crate::presets::paper_system(1, MeshLaw::Paper);
        params.speed_profile = Some(SpeedProfile::Constant(params.speeds[0]));
        assert!(Track::new(&GearPairModel::new(params).unwrap()).is_none());
    }

    /// The first step at or after a time, as the loop computes the step's time.
    #[test]
    fn first_step_at_is_the_first_step_reaching_the_time() {
        for dt in [1e-7, 2.7e-4, 1e-3, 0.1] {
            for x in [0.0, -1.0, 1e-9, 0.2, 0.25, 0.7, 1.0, 3.3e-3, 0.9] {
                let m = first_step_at(x, dt);
                assert!(m as f64 * dt >= x, "dt {dt}, x {x}: {m}");
                assert!(m == 0 || ((m - 1) as f64 * dt) < x, "dt {dt}, x {x}: {m}");
            }
            assert_eq!(first_step_at(f64::INFINITY, dt), u64::MAX);
        }
    }
}
