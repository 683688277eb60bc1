//! Time integration of the gear-pair model: Newmark (average acceleration by
//! default) and generalized-alpha (Chung & Hulbert 1993), with Newton
//! iterations on the tangent at every step, streamed output and static
//! equilibrium initial conditions.
//!
//! The parts:
//!
//! - `settings`: what a run is asked to do ([`Method`], [`Settings`],
//!   [`Adaptive`], [`Kernel`]) and what it reports ([`Record`], [`RecordSink`], [`Stats`]);
//! - `initial`: the static equilibrium and the initial state ([`InitialCondition`]);
//! - `newmark`: the Newmark algebra (predictor, correction, the arrow and
//!   rank-one solve of the tangent, the convergence and runaway tests), written
//!   once, generic over the lane type, for both steppers below;
//! - `reference`: the reference stepper on the model's general residual and
//!   tangent ([`GearPairModel::residual`]), the oracle of the kernel;
//! - `kernel`: the specialised fixed-step Newmark kernel ([`Kernel::Specialised`]),
//!   one simulation or four side by side, handing the steps it cannot take
//!   to the reference stepper;
//! - `adaptive`: error-controlled steps with event location;
//! - `batch`: [`simulate_batch`], several simulations in the kernel's lanes.
//!
//! [`simulate`] picks among them: the kernel where it applies, the reference
//! stepper otherwise, adaptive steps where [`Settings::adaptive`] is set.

mod adaptive;
mod batch;
mod initial;
mod kernel;
mod lane;
mod newmark;
mod reference;
mod settings;
mod tangent;

pub use batch::simulate_batch;
pub use initial::{initial_state, static_equilibrium, InitialCondition};
pub use kernel::{LocalGeometry, GEO_DEGREE, GEO_HALF_WIDTH};
pub use settings::{
    Adaptive, Kernel, Method, Record, RecordSink, Settings, Stats, DEFAULT_NEWTON_TOLERANCE,
    MIN_STEPS_PER_MESH_PERIOD,
};
pub use tangent::{flow_map, FlowMap, Jacobian12, Keep};

use crate::error::{Error, Result};
use crate::model::{Contact, GearPairModel, Vec6};
use adaptive::simulate_adaptive;
use initial::start;
use reference::{check_runaway, Step, Stepper};
use std::time::Instant;

pub(crate) fn count_contact(stats: &mut Stats, last: &mut Contact, now: Contact) {
    if now != *last {
        if now == Contact::Separated {
            stats.contact_losses += 1;
        } else if now == Contact::Back {
            stats.back_contacts += 1;
        }
        *last = now;
    }
}

/// Records the state at time t (step `step`) into `sink`; a record with a
/// value that is not finite ends the run instead ([`Error::NonFinite`] naming
/// the channel), so that no run ends well with NaN in its results.
pub(crate) fn record(
    model: &GearPairModel,
    (t, step): (f64, u64),
    u: &Vec6,
    v: &Vec6,
    stats: &mut Stats,
    sink: &mut dyn RecordSink,
) -> Result<()> {
    let mesh = model.mesh_state(t, u, v, None);
    let r = Record {
        t,
        u: *u,
        v: *v,
        mesh,
    };
    if let Some(channel) = r.non_finite_channel() {
        return Err(Error::NonFinite {
            quantity: format!("the recorded channel {channel}"),
            time: t,
            step,
            state: *u,
        });
    }
    sink.record(&r)?;
    stats.records += 1;
    Ok(())
}

/// Integrates `model` from the initial condition, streaming records to `sink`:
/// fixed steps of `settings.dt`, or error-controlled steps with event location
/// when `settings.adaptive` is set.
///
/// One millisecond of the paper's simulation 1 at dt = 1e-7 s, a record every
/// 100 steps (and one at t = 0):
///
/// ```
/// use geardyn::integrate::{simulate, InitialCondition, Settings};
/// use geardyn::model::{GearPairModel, MeshLaw};
/// let model = GearPairModel::new(geardyn::presets::paper_system(1, MeshLaw::Exact))?;
/// let settings = Settings { dt: 1e-7, duration: 1e-3, record_every: 100, ..Default::default() };
/// let mut records = Vec::new();
/// let stats = simulate(&model, &settings, &InitialCondition::StaticEquilibrium, &mut records)?;
/// assert_eq!((stats.steps, records.len()), (10_000, 101));
/// // The mesh deflection stays a few micrometres, in drive-side contact.
/// assert!(records.iter().all(|r| r.mesh.h > 0.0 && r.mesh.h < 1e-4));
/// # Ok::<(), geardyn::Error>(())
/// ```
pub fn simulate(
    model: &GearPairModel,
    settings: &Settings,
    ic: &InitialCondition,
    sink: &mut dyn RecordSink,
) -> Result<Stats> {
    settings.validate()?;
    settings.check_mesh_steps(model)?;
    if let Some(ad) = settings.adaptive {
        return simulate_adaptive(model, settings, &ad, ic, sink);
    }
    let clock = Instant::now();
    let dt = settings.dt;
    let n_steps = settings.steps();
    let stepper = Stepper::new(model, settings);
    let ((mut u, mut v, mut a), mut last_contact) = start(model, &stepper, ic)?;
    let mut stats = Stats::default();
    if settings.record_every > 0 {
        record(model, (0.0, 0), &u, &v, &mut stats, sink)?;
    }
    if let Some(mut kernel) = kernel::Sim::new(model, settings, &stepper, &u) {
        kernel.run(kernel::Run {
            settings,
            stepper: &stepper,
            state: (&mut u, &mut v, &mut a),
            stats: &mut stats,
            last_contact: &mut last_contact,
            sink,
            n_steps,
        })?;
        sink.progress(n_steps, n_steps);
        stats.wall_time_s = clock.elapsed().as_secs_f64();
        return Ok(stats);
    }
    let mut out = Step::default();
    for n in 0..n_steps {
        let t0 = n as f64 * dt;
        let t1 = (n + 1) as f64 * dt;
        stepper.step_or_halve((t0, t1 - t0), [&u, &v, &a], n + 1, &mut out)?;
        stats.newton_iterations += out.iters as u64;
        stats.max_newton_iterations = stats.max_newton_iterations.max(out.iters);
        check_runaway(settings, &out, t1, n + 1)?;
        count_contact(&mut stats, &mut last_contact, out.ms.contact);
        u = out.u;
        v = out.v;
        a = out.a;
        stats.steps = n + 1;
        if settings.record_every > 0 && (n + 1) % settings.record_every == 0 {
            record(model, (t1, n + 1), &u, &v, &mut stats, sink)?;
        }
        if settings.progress_every > 0 && (n + 1) % settings.progress_every == 0 {
            sink.progress(n + 1, n_steps);
        }
    }
    sink.progress(n_steps, n_steps);
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(stats)
}

/// [`simulate`] into memory.
pub fn simulate_collect(
    model: &GearPairModel,
    settings: &Settings,
    ic: &InitialCondition,
) -> Result<(Vec<Record>, Stats)> {
    let mut out = Vec::new();
    let stats = simulate(model, settings, ic, &mut out)?;
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::MeshLaw;

    /// A record with a value that is not finite ends the run, naming the
    /// channel, the time and the step, and reaches no sink.
    #[test]
    fn a_non_finite_record_ends_the_run() {
        let m = GearPairModel::new(crate::presets::paper_system(1, MeshLaw::Exact)).unwrap();
        let mut sink: Vec<Record> = Vec::new();
        let mut stats = Stats::default();
        let mut v = [0.0; 6];
        v[1] = f64::NAN;
        let e = record(&m, (0.5, 7), &[0.0; 6], &v, &mut stats, &mut sink).unwrap_err();
        match e {
            Error::NonFinite {
                quantity,
                time,
                step,
                ..
            } => {
                assert!(quantity.contains("vy_p_m_s"), "{quantity}");
                assert_eq!((time, step), (0.5, 7));
            }
            other => panic!("{other}"),
        }
        assert!(sink.is_empty() && stats.records == 0);
    }
}
