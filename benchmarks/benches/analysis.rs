//! Analysis: kernel deposition of a jittered lattice (density and three
//! Shepard-normalised velocity components, as the turbulence spectra need)
//! and the velocity spectra (three 3D FFTs and the Helmholtz split), at 64^3
//! and 128^3 particles and cells.
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, black_box, criterion_group, criterion_main};
use sph_analysis::grid::{GridSpec, Normalisation, ParticleView, deposit};
use sph_analysis::spectrum::velocity_spectra;
use sph_core::Vec3;
use sph_core::rng::Xoshiro256StarStar;
use sph_kernels::CubicM4;

struct Lattice {
    position: Vec<Vec3>,
    mass: Vec<f64>,
    h: Vec<f64>,
    rho: Vec<f64>,
    velocity: [Vec<f64>; 3],
}

fn lattice(n: usize) -> Lattice {
    let dx = 1.0 / n as f64;
    let mut rng = Xoshiro256StarStar::seed_from_u64(1);
    let position: Vec<Vec3> = (0..n * n * n)
        .map(|i| {
            let cell = Vec3::new((i / (n * n)) as f64, ((i / n) % n) as f64, (i % n) as f64);
            let jitter = Vec3::new(
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.2, 0.2),
            );
            (cell + Vec3::splat(0.5) + jitter) * dx
        })
        .collect();
    let count = position.len();
    let velocity = [0, 1, 2].map(|d| {
        position
            .iter()
            .map(|x| (std::f64::consts::TAU * x[(d + 1) % 3]).sin())
            .collect()
    });
    Lattice {
        position,
        mass: vec![dx.powi(3); count],
        h: vec![1.2 * dx; count],
        rho: vec![1.0; count],
        velocity,
    }
}

fn analysis(c: &mut Criterion) {
    let mut group = c.benchmark_group("analysis");
    group.sample_size(10);
    for n in [64usize, 128] {
        let p = lattice(n);
        let view = ParticleView {
            position: &p.position,
            mass: &p.mass,
            smoothing_length: &p.h,
            density: &p.rho,
        };
        let grid = GridSpec::periodic_cube(Vec3::ZERO, 1.0, n).unwrap();
        let fields: Vec<&[f64]> = p.velocity.iter().map(|v| v.as_slice()).collect();
        group.throughput(Throughput::Elements(p.position.len() as u64));
        group.bench_with_input(
            BenchmarkId::new("deposit_density_velocity", n),
            &n,
            |b, _| {
                b.iter(|| {
                    deposit(
                        CubicM4,
                        black_box(&view),
                        &grid,
                        &fields,
                        Normalisation::Shepard,
                    )
                    .unwrap()
                })
            },
        );
        let out = deposit(CubicM4, &view, &grid, &fields, Normalisation::Shepard).unwrap();
        group.throughput(Throughput::Elements((n * n * n) as u64));
        group.bench_with_input(BenchmarkId::new("velocity_spectra", n), &n, |b, _| {
            b.iter(|| velocity_spectra([&out.fields[0], &out.fields[1], &out.fields[2]]).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, analysis);
criterion_main!(benches);
