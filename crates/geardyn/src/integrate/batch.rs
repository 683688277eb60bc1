//! Several simulations stepped side by side in the kernel's lanes.

use super::initial::start;
use super::kernel;
use super::reference::Stepper;
use super::{record, simulate, InitialCondition, Record, RecordSink, Settings, Stats};
use crate::error::{Error, Result};
use crate::model::{Contact, GearPairModel};
use std::time::Instant;

/// Integrates several models with the same settings, each from its own
/// initial condition into its own sink, with the results of [`simulate`] bit
/// for bit: at fixed Newmark steps, models whose kernels can share a batch
/// (the same mesh law and stiffness tables; speeds, supports, loads, unbalance
/// and transmission error may differ) are stepped up to four at a time, one
/// per lane of the kernel's four-lane arithmetic (AVX registers, where the
/// processor has AVX and FMA); the rest one by one.
/// Each result is that model's own; a failing model does not stop the others.
/// The wall time of a batch is reported for each of its models.
pub fn simulate_batch(
    models: &[&GearPairModel],
    settings: &Settings,
    ics: &[InitialCondition],
    sinks: &mut [&mut dyn RecordSink],
) -> Vec<Result<Stats>> {
    let n = models.len();
    if ics.len() != n || sinks.len() != n {
        let e = || {
            Error::invalid(
                "simulate_batch",
                format!(
                    "{n} models, {} initial conditions, {} sinks",
                    ics.len(),
                    sinks.len()
                ),
                "one initial condition and one sink per model",
                "equal lengths",
            )
        };
        return (0..n).map(|_| Err(e())).collect();
    }
    if let Err(e) = settings.validate() {
        return (0..n).map(|_| Err(e.clone())).collect();
    }
    let mut results: Vec<Option<Result<Stats>>> = (0..n).map(|_| None).collect();
    // Group the models that can share a batch, in order, four at a time.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let steppers: Vec<Stepper> = models.iter().map(|m| Stepper::new(m, settings)).collect();
    let mut starts: Vec<Option<(kernel::State, Contact)>> = (0..n).map(|_| None).collect();
    let mut kernels: Vec<Option<kernel::Sim>> = (0..n).map(|_| None).collect();
    for i in 0..n {
        // (A model that cannot start runs alone, which reports why.)
        if settings.check_mesh_steps(models[i]).is_err() {
            continue;
        }
        let Ok(begin) = start(models[i], &steppers[i], &ics[i]) else {
            continue;
        };
        let Some(k) = kernel::Sim::new(models[i], settings, &steppers[i], &begin.0 .0) else {
            continue;
        };
        starts[i] = Some(begin);
        let fits = |g: &Vec<usize>| {
            g.len() < 4
                && kernels[g[0]]
                    .as_ref()
                    .is_some_and(|first| first.batches_with(&k))
        };
        match groups.iter_mut().find(|g| fits(g)) {
            Some(members) => members.push(i),
            None => groups.push(vec![i]),
        }
        kernels[i] = Some(k);
    }
    for members in &groups {
        if members.len() < 2 || !kernel::batches_available() {
            continue;
        }
        let clock = Instant::now();
        let mut lanes: Vec<kernel::Sim> = Vec::with_capacity(4);
        let mut states: Vec<kernel::State> = Vec::with_capacity(4);
        let mut io: Vec<kernel::LaneIo> = Vec::with_capacity(4);
        let mut null = [Discard, Discard, Discard];
        let mut extra = null.iter_mut();
        // Borrow each member's sink once; padded lanes repeat the first member.
        let mut member_sinks: Vec<Option<&mut dyn RecordSink>> =
            sinks.iter_mut().map(|s| Some(&mut **s)).collect();
        for slot in 0..4 {
            let (i, real) = match members.get(slot) {
                Some(&i) => (i, true),
                None => (members[0], false),
            };
            let (state, last) = starts[i].expect("grouped models have a start");
            let mut stats = Stats::default();
            let sink: &mut dyn RecordSink = if real {
                member_sinks[i].take().expect("each model is in one group")
            } else {
                extra.next().expect("at most three padded lanes")
            };
            let mut result = Ok(());
            if real && settings.record_every > 0 {
                result = record(models[i], (0.0, 0), &state.0, &state.1, &mut stats, sink);
            }
            lanes.push(kernels[i].clone().expect("grouped models have a kernel"));
            states.push(state);
            io.push(kernel::LaneIo {
                stepper: &steppers[i],
                stats,
                last,
                live: result.is_ok(),
                result,
                sink,
                parked: false,
            });
        }
        let n_steps = settings.steps();
        kernel::run_lanes::<kernel::X4>(&mut lanes, &mut io, &mut states, settings, n_steps);
        let wall = clock.elapsed().as_secs_f64();
        for (slot, o) in io.into_iter().enumerate() {
            let Some(&i) = members.get(slot) else {
                continue;
            };
            let kernel::LaneIo {
                stats,
                result,
                sink,
                ..
            } = o;
            results[i] = Some(result.map(|()| {
                sink.progress(n_steps, n_steps);
                let mut st = stats;
                st.wall_time_s = wall;
                st
            }));
        }
    }
    for i in 0..n {
        if results[i].is_none() {
            results[i] = Some(simulate(models[i], settings, &ics[i], &mut *sinks[i]));
        }
    }
    results
        .into_iter()
        .map(|r| r.expect("every model ran"))
        .collect()
}

/// A sink that keeps nothing (the padded lanes of a batch).
pub(super) struct Discard;

impl RecordSink for Discard {
    fn record(&mut self, _r: &Record) -> Result<()> {
        Ok(())
    }
}
