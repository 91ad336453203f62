//! One full step (grid build, density, force, integration) of a stirred
//! isothermal 32^3 box, with the two-pass and the single-loop forms; the
//! throughput is in particle-steps.
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use phantom_rs_benchmarks::stirred_box;
use sph_engine::LoopForm;

fn engine(c: &mut Criterion) {
    let mut group = c.benchmark_group("engine_step");
    group.sample_size(10);
    let n = 32;
    for (name, form) in [
        ("two_pass", LoopForm::TwoPass),
        ("single_loop", LoopForm::SingleLoop),
    ] {
        let mut sim = stirred_box(n, 3.0, form);
        group.throughput(Throughput::Elements((n * n * n) as u64));
        group.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| sim.step_with_dt(1e-4).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, engine);
criterion_main!(benches);
