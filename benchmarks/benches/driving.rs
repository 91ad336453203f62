//! The turbulence driving evaluated at every particle (the per-step cost of
//! `sph-driving`): the Mach-10 parameters (61 modes) on the glass-like 32^3
//! set; the throughput is in particle-modes, for comparison with PHANTOM's
//! ~30 ns per particle-mode (112 modes; `../shared/PERFORMANCE_NOTES.md`).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use phantom_rs_benchmarks::perturbed_lattice;
use sph_driving::{Driving, DrivingParams};

fn driving(c: &mut Criterion) {
    let mut group = c.benchmark_group("driving");
    group.sample_size(10);
    let (domain, positions, _) = perturbed_lattice(32);
    let mass = vec![1.0 / positions.len() as f64; positions.len()];
    let mut drive = Driving::new(DrivingParams::default(), domain.min(), domain.lengths())
        .expect("the default driving is valid");
    drive.advance_to(0.1);
    let modes = drive.modes().len();
    eprintln!("driving: {modes} modes");
    group.throughput(Throughput::Elements((positions.len() * modes) as u64));
    group.bench_function("accelerations_per_particle_mode/32", |b| {
        b.iter(|| drive.accelerations(&positions, &mass))
    });
    group.finish();
}

criterion_group!(benches, driving);
criterion_main!(benches);
