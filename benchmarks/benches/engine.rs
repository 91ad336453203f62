//! One full step (grid build, density, force, integration) with the two-pass
//! and the single-loop forms, on a stirred isothermal 32^3 box and on
//! PHANTOM's own developed Mach-7 state (the state its 6.9e4 particle-steps/s
//! on two threads were measured from); and one step per physics set (hydro,
//! with MHD, with MHD and cleaning; the driving on) on the stirred box. The
//! throughput is in particle-steps. The per-pass split (neighbours, density,
//! force) of the same cases is the macro benchmark's (`cargo xtask bench
//! --macro`).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use phantom_rs_benchmarks::{phantom_turb32, physics_set, stirred_box, stirred_box_particles};
use sph_engine::{LoopForm, Simulation};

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

fn physics_sets(c: &mut Criterion) {
    let mut group = c.benchmark_group("engine_step_physics");
    group.sample_size(10);
    let n = 32;
    for name in ["hydro", "mhd", "cleaning"] {
        let (domain, particles) = stirred_box_particles(n, 3.0);
        let (physics, particles) = physics_set(name, "two-pass", particles).unwrap();
        let mut sim = Simulation::new(domain, particles, physics).unwrap();
        group.throughput(Throughput::Elements((n * n * n) as u64));
        group.bench_function(BenchmarkId::new(format!("{name}_two_pass"), n), |b| {
            b.iter(|| sim.step_with_dt(1e-4).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, engine, physics_sets);
criterion_main!(benches);
