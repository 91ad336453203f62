//! Shared fixtures for the phantom-rs benchmarks (criterion benches live in
//! `benches/`, one file per area; `cargo xtask bench` runs them and prints a
//! table).

use sph_core::{Domain, Vec3};
use sph_setup::{LatticeKind, lattice, perturb};

/// A glass-like particle set: an `n^3` cubic lattice in the unit periodic box
/// `[-0.5, 0.5]^3`, each particle displaced uniformly by up to 0.2 of the
/// spacing per axis (seeded, so every run benchmarks the same positions).
/// Returns the domain, the positions and the lattice spacing.
pub fn perturbed_lattice(n: usize) -> (Domain, Vec<Vec3>, f64) {
    let domain = Domain::periodic_cube(-0.5, 0.5).expect("unit box is valid");
    let mut grid =
        lattice(&domain, LatticeKind::Cubic, n).expect("cubic lattice fits the unit box");
    perturb(&mut grid.positions, &domain, 0.2 * grid.spacing, 2012);
    (domain, grid.positions, grid.spacing)
}
