//! Cost of a mesh-stiffness lookup: `cargo bench -p geardyn --bench stiffness`.
#![allow(missing_docs)] // criterion macros generate undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use geardyn::geometry::GearPair;
use geardyn::presets::paper_pair;
use geardyn::stiffness::{
    MeshStiffness, PairStiffness, PemTables, StiffnessShape, StiffnessTerms, DEFAULT_TABLE_NODES,
};

fn lookups(c: &mut Criterion) {
    let pair = GearPair::new(&paper_pair()).unwrap();
    let direct = PairStiffness::new(&pair, StiffnessTerms::ALL);
    let tables = PemTables::build(&direct, DEFAULT_TABLE_NODES);
    let d = pair.centre_distance;
    let (line, start, end) = direct.mesh.window(d);
    let model = MeshStiffness::new(
        direct.mesh,
        StiffnessShape::PotentialEnergy(Box::new(tables.clone())),
    );
    // 1024 pseudo-random query points, cycled, so that the branch predictor sees varied input.
    let pts: Vec<f64> = (0..1024)
        .map(|i| (i as f64 * 0.618_033_988_749_895) % 1.0)
        .collect();
    let mut i = 0usize;
    c.bench_function("pair_stiffness_table", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            tables.pair(black_box(start + pts[i] * (end - start)), black_box(line))
        })
    });
    c.bench_function("mesh_stiffness_table", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            tables.mesh(
                black_box(pts[i] * 0.3),
                black_box(d + pts[(i + 7) & 1023] * 1e-5),
            )
        })
    });
    c.bench_function("mesh_stiffness_model", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            model.value(black_box(pts[i] * 0.3), black_box(d))
        })
    });
    c.bench_function("pair_stiffness_direct", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            direct.pair_stiffness(black_box(start + pts[i] * (end - start)), black_box(d))
        })
    });
}

criterion_group!(benches, lookups);
criterion_main!(benches);
