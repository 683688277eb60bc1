//! `[operating.speed_profile]` into a [`SpeedProfile`] (a torque-driven one
//! into the speed table its rigid-body rotation follows).

use super::{SpeedProfileConfig, SpeedProfileKind};
use crate::error::{num, Error, Result};
use crate::model::SpeedProfile;

const KEY: &str = "operating.speed_profile";

fn need<T: Clone>(v: &Option<T>, field: &str, kind: &str) -> Result<T> {
    v.clone().ok_or_else(|| {
        Error::invalid(
            format!("{KEY}.{field}"),
            "none",
            format!("a `{kind}` speed profile needs {field}"),
            "a value",
        )
    })
}

/// A profile as the configuration gives it: a speed profile, or the drive
/// torques over time whose speeds need the pair's inertia ([`torque_speeds`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Planned {
    /// The pinion speed against time.
    Speed(SpeedProfile),
    /// `time_s` and the drive torque (N m) over each of its intervals.
    Torque(Vec<f64>, Vec<f64>),
}

/// The profile of `sp` with `pinion_speed` the configuration's
/// `operating.pinion_speed_rad_s`: None for a constant speed (the model's
/// constant-speed path), an error if the profile does not start at that speed
/// or names a key its kind does not use. Its values are checked by
/// [`SpeedProfile::validate`] when the model is built.
pub(super) fn speed_profile(sp: &SpeedProfileConfig, pinion_speed: f64) -> Result<Option<Planned>> {
    let unused = |field: &str, set: bool, kind: &str| -> Result<()> {
        if set {
            Err(Error::invalid(
                format!("{KEY}.{field}"),
                "set",
                format!("a `{kind}` speed profile does not use {field}"),
                "only the keys of the profile's kind",
            ))
        } else {
            Ok(())
        }
    };
    let ramp_keys = sp.from_rad_s.is_some() || sp.to_rad_s.is_some() || sp.duration_s.is_some();
    let table_keys = sp.time_s.is_some() || sp.speed_rad_s.is_some();
    let torque_key = sp.drive_torque_n_m.is_some();
    let profile = match sp.kind {
        SpeedProfileKind::Constant => {
            unused("from_rad_s", ramp_keys, "constant")?;
            unused("time_s", table_keys, "constant")?;
            unused("drive_torque_n_m", torque_key, "constant")?;
            return Ok(None);
        }
        SpeedProfileKind::Torque => {
            unused("from_rad_s", ramp_keys, "torque")?;
            unused("speed_rad_s", sp.speed_rad_s.is_some(), "torque")?;
            let times = need(&sp.time_s, "time_s", "torque")?;
            let torques = need(&sp.drive_torque_n_m, "drive_torque_n_m", "torque")?;
            return Ok(Some(Planned::Torque(times, torques)));
        }
        SpeedProfileKind::Ramp => {
            unused("time_s", table_keys, "ramp")?;
            unused("drive_torque_n_m", torque_key, "ramp")?;
            SpeedProfile::Ramp {
                from: need(&sp.from_rad_s, "from_rad_s", "ramp")?,
                to: need(&sp.to_rad_s, "to_rad_s", "ramp")?,
                duration: need(&sp.duration_s, "duration_s", "ramp")?,
            }
        }
        SpeedProfileKind::Table => {
            unused("from_rad_s", ramp_keys, "table")?;
            unused("drive_torque_n_m", torque_key, "table")?;
            SpeedProfile::Table {
                times: need(&sp.time_s, "time_s", "table")?,
                speeds: need(&sp.speed_rad_s, "speed_rad_s", "table")?,
            }
        }
    };
    let start = profile.start_speed();
    if start != pinion_speed {
        return Err(Error::invalid(
            "operating.pinion_speed_rad_s",
            pinion_speed,
            format!(
                "differs from the speed profile's speed at t = 0 ({} rad/s); the static \
                 state and the linear modes are taken at that speed",
                num(start)
            ),
            num(start),
        ));
    }
    Ok(Some(Planned::Speed(profile)))
}

/// The speed table of a torque-driven profile: the drive torque `torques[i]`
/// (N m) from `times[i]` to `times[i + 1]` accelerates the pair's rigid-body
/// rotation by (T_i - `drive_torque`) / `inertia` (J_eq Omega_p' = T - T_p,
/// `GearPairModel::drive_inertia`; the kinematic drive's torque
/// T_p + J_eq Omega_p' is then T_i), from `pinion_speed` at t = 0: the speed
/// is linear over each interval, constant after the last time. Refused: a
/// torque list that is not one shorter than the times, a torque that is not
/// finite, and torques that bring the speed to zero or below.
pub(super) fn torque_speeds(
    (times, torques): (&[f64], &[f64]),
    pinion_speed: f64,
    drive_torque: f64,
    inertia: f64,
) -> Result<SpeedProfile> {
    if times.len() < 2 || torques.len() + 1 != times.len() {
        return Err(Error::invalid(
            format!("{KEY}.drive_torque_n_m"),
            format!("{} torques, {} times", torques.len(), times.len()),
            "a torque acts over each interval between two times: one torque fewer than times",
            "at least two times and one torque fewer",
        ));
    }
    if let Some((i, t)) = torques.iter().enumerate().find(|(_, t)| !t.is_finite()) {
        return Err(Error::invalid(
            format!("{KEY}.drive_torque_n_m[{i}]"),
            *t,
            "is not a finite number",
            "finite torques (N m)",
        ));
    }
    // The times as a table checks them (from 0, strictly ascending).
    let probe = SpeedProfile::Table {
        times: times.to_vec(),
        speeds: vec![pinion_speed; times.len()],
    };
    probe.validate(KEY, 1)?;
    let mut speeds = vec![pinion_speed];
    for (i, t) in torques.iter().enumerate() {
        let w = speeds[i] + (t - drive_torque) / inertia * (times[i + 1] - times[i]);
        if !(w.is_finite() && w > 0.0) {
            return Err(Error::invalid(
                format!("{KEY}.drive_torque_n_m[{i}]"),
                *t,
                format!(
                    "brings the pinion speed to {w} rad/s at t = {} s (J_eq = {inertia} kg m^2 \
                     against operating.drive_torque_n_m = {drive_torque} N m): the mesh \
                     frequency needs a speed > 0",
                    times[i + 1]
                ),
                "torques that keep the speed > 0",
            ));
        }
        speeds.push(w);
    }
    Ok(SpeedProfile::Table {
        times: times.to_vec(),
        speeds,
    })
}
