//! Neighbour search on glass-like perturbed lattices of 32^3 and 64^3
//! particles (M4 kernel, hfact 1.2, search radius 1.05 x 2h as the density
//! iteration uses): the grid build alone, and build + query, with the
//! throughput counted in neighbours found (so the report reads as ns per
//! neighbour found).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, black_box, criterion_group, criterion_main};
use phantom_rs_benchmarks::perturbed_lattice;
use sph_kernels::{CubicM4, Kernel};
use sph_neighbours::{Criterion as Pairs, NeighbourGrid};

fn neighbours(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbour_search");
    group.sample_size(10);
    for n in [32usize, 64] {
        let (domain, positions, spacing) = perturbed_lattice(n);
        let h = CubicM4.default_hfact() * spacing;
        let radius = 1.05 * CubicM4.support(h);
        let radii = vec![radius; positions.len()];
        let grid = NeighbourGrid::build(&domain, &positions, radius).unwrap();
        let counts = grid.count_neighbours(&radii, Pairs::Gather).unwrap();
        eprintln!(
            "{n}^3: {:.1} neighbours and {:.1} trial candidates per particle (ratio {:.2})",
            counts.neighbours as f64 / positions.len() as f64,
            counts.candidates as f64 / positions.len() as f64,
            counts.candidates as f64 / counts.neighbours as f64
        );

        group.throughput(Throughput::Elements(positions.len() as u64));
        group.bench_function(BenchmarkId::new("build_per_particle", n), |b| {
            b.iter(|| NeighbourGrid::build(&domain, black_box(&positions), radius).unwrap())
        });
        group.throughput(Throughput::Elements(counts.neighbours));
        group.bench_function(BenchmarkId::new("build_and_query_per_neighbour", n), |b| {
            b.iter(|| {
                let grid = NeighbourGrid::build(&domain, black_box(&positions), radius).unwrap();
                grid.count_neighbours(&radii, Pairs::Gather).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, neighbours);
criterion_main!(benches);
