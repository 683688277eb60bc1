//! Cost of one Newmark step on the paper's simulation 1 at dt = 1e-9 s:
//! `cargo bench -p geardyn --bench step`.
#![allow(missing_docs)] // criterion macros generate undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use geardyn::integrate::{
    simulate, simulate_batch, InitialCondition, Kernel, Record, RecordSink, Settings,
};
use geardyn::model::{GearPairModel, MeshLaw};
use geardyn::presets::paper_system;

struct Null;
impl RecordSink for Null {
    fn record(&mut self, r: &Record) -> geardyn::Result<()> {
        black_box(r);
        Ok(())
    }
}

fn steps(c: &mut Criterion) {
    let n = 10_000u64;
    for (name, sim, law, kernel) in [
        (
            "newmark_step_paper_form",
            1,
            MeshLaw::Paper,
            Kernel::Specialised,
        ),
        (
            "newmark_step_exact_form",
            1,
            MeshLaw::Exact,
            Kernel::Specialised,
        ),
        (
            "newmark_step_paper_form_unbalance",
            4,
            MeshLaw::Paper,
            Kernel::Specialised,
        ),
        (
            "newmark_step_exact_form_unbalance",
            4,
            MeshLaw::Exact,
            Kernel::Specialised,
        ),
        (
            "newmark_step_paper_form_reference",
            1,
            MeshLaw::Paper,
            Kernel::Reference,
        ),
        (
            "newmark_step_exact_form_reference",
            1,
            MeshLaw::Exact,
            Kernel::Reference,
        ),
    ] {
        let m = GearPairModel::new(paper_system(sim, law)).unwrap();
        let s = Settings {
            dt: 1e-9,
            duration: n as f64 * 1e-9,
            record_every: 0,
            kernel,
            ..Default::default()
        };
        let u0 = geardyn::integrate::static_equilibrium(&m).unwrap();
        let ic = InitialCondition::Given { u: u0, v: [0.0; 6] };
        let mut g = c.benchmark_group(name);
        g.throughput(criterion::Throughput::Elements(n));
        g.sample_size(20);
        g.bench_function("10000 steps", |b| {
            b.iter(|| simulate(&m, &s, &ic, &mut Null).unwrap())
        });
        g.finish();
    }
    // Simulations 1 to 4 (three with unbalance) as one batch (throughput: steps of all four).
    for (name, law) in [
        ("batch_of_4_paper_form", MeshLaw::Paper),
        ("batch_of_4_exact_form", MeshLaw::Exact),
    ] {
        let models: Vec<GearPairModel> = (1..=4)
            .map(|sim| GearPairModel::new(paper_system(sim, law)).unwrap())
            .collect();
        let refs: Vec<&GearPairModel> = models.iter().collect();
        let ics: Vec<InitialCondition> = models
            .iter()
            .map(|m| InitialCondition::Given {
                u: geardyn::integrate::static_equilibrium(m).unwrap(),
                v: [0.0; 6],
            })
            .collect();
        let s = Settings {
            dt: 1e-9,
            duration: n as f64 * 1e-9,
            record_every: 0,
            ..Default::default()
        };
        let mut g = c.benchmark_group(name);
        g.throughput(criterion::Throughput::Elements(4 * n));
        g.sample_size(20);
        g.bench_function("4 x 10000 steps", |b| {
            b.iter(|| {
                let mut sinks = [Null, Null, Null, Null];
                let mut dyn_sinks: Vec<&mut dyn RecordSink> =
                    sinks.iter_mut().map(|x| x as &mut dyn RecordSink).collect();
                simulate_batch(&refs, &s, &ics, &mut dyn_sinks)
            })
        });
        g.finish();
    }
    let m = GearPairModel::new(paper_system(1, MeshLaw::Exact)).unwrap();
    let u = geardyn::integrate::static_equilibrium(&m).unwrap();
    let v = [1e-3, -2e-3, 0.1, 1e-3, 1e-3, -0.02];
    let a = [0.0; 6];
    c.bench_function("mesh_state_exact", |b| {
        b.iter(|| m.mesh_state(black_box(1e-4), black_box(&u), black_box(&v), None))
    });
    c.bench_function("residual_exact", |b| {
        let mut r = [0.0; 6];
        b.iter(|| {
            m.residual(
                black_box(1e-4),
                black_box(&u),
                black_box(&v),
                black_box(&a),
                None,
                &mut r,
            );
            r
        })
    });
    c.bench_function("mass_matrix", |b| {
        b.iter(|| m.mass_matrix(black_box(1e-4), black_box(&u)))
    });
}

criterion_group!(benches, steps);
criterion_main!(benches);
