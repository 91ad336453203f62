//! Workspace-level validation for phantom-rs: tests that span several crates
//! (kernels, neighbour search, lattices, the engine) and the exact solutions
//! they are measured against. The tests live in `tests/tests/*.rs` and run in
//! the optimised test profile.

pub mod atlas;
pub mod lattice_modes;
pub mod mhd_riemann;
/// The exact ideal-gas Riemann solver, now part of `sph-setup` (shock-tube
/// set-ups size their slab from it).
pub use sph_setup::riemann;

/// Mean absolute difference between `values` and `exact` (the particle-averaged
/// L1 norm of PHYSICS_REFERENCE §2).
pub fn l1_error(values: &[f64], exact: &[f64]) -> f64 {
    let n = values.len().max(1) as f64;
    values
        .iter()
        .zip(exact)
        .map(|(v, e)| (v - e).abs())
        .sum::<f64>()
        / n
}
