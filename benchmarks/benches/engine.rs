//! One full step (grid build, density, force, integration) with the two-pass
//! and the single-loop forms, on a stirred isothermal 32^3 box and on
//! PHANTOM's own developed Mach-7 state (the state its 6.9e4 particle-steps/s
//! on two threads were measured from); the throughput is in particle-steps.
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use phantom_rs_benchmarks::{phantom_turb32, stirred_box};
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
    for (name, form) in [
        ("phantom_turb32_two_pass", LoopForm::TwoPass),
        ("phantom_turb32_single_loop", LoopForm::SingleLoop),
    ] {
        let Some(mut sim) = phantom_turb32(form) else {
            eprintln!("PHANTOM fixture not found beside the checkout: {name} skipped");
            continue;
        };
        // Advance with the timestep the state allows, as PHANTOM did.
        group.throughput(Throughput::Elements(sim.particles().len() as u64));
        group.bench_function(BenchmarkId::new(name, 32), |b| {
            b.iter(|| sim.step().unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, engine);
criterion_main!(benches);
