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

/// A file of the shared fixtures (`../shared/fixtures/<relative>` beside the
/// clone, e.g. `phantom/turb32_developed.dump`).
///
/// On a developer's machine without `shared/` this is `None` and the caller
/// says it skipped; under CI (`CI` set to `true`, as every CI service sets
/// it) a missing fixture panics, because a test that skips there passes by
/// accident.
pub fn shared_fixture(relative: &str) -> Option<std::path::PathBuf> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/fixtures")
        .join(relative);
    if path.exists() {
        return Some(path);
    }
    let under_ci = std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"));
    assert!(
        !under_ci,
        "the fixture {} is missing under CI (CI=true): the shared/ directory must sit beside the clone",
        path.display()
    );
    eprintln!(
        "fixture {} not present: skipped (it ships in shared/, beside the clone)",
        path.display()
    );
    None
}

/// The analytic fields of the `test_derivs`-style tests (PHANTOM's set-up:
/// sinusoids in every component of the unit periodic box, non-zero
/// divergence and curl), shared by the hydro and MHD operator tests.
pub mod analytic {
    use sph_core::Vec3;
    use std::f64::consts::TAU;

    /// A smooth velocity field with non-zero divergence and curl.
    pub fn velocity(x: Vec3) -> Vec3 {
        Vec3::new(
            0.1 * (TAU * x.x).sin() + 0.05 * (TAU * x.y).cos(),
            0.1 * (TAU * x.z).cos() + 0.05 * (TAU * x.x).sin(),
            0.1 * (TAU * x.y).sin() + 0.05 * (TAU * x.z).sin(),
        )
    }

    /// d v^j / d x^i of [`velocity`], as rows i.
    pub fn velocity_gradient(x: Vec3) -> [Vec3; 3] {
        let (cx, cy, cz) = ((TAU * x.x).cos(), (TAU * x.y).cos(), (TAU * x.z).cos());
        let (sy, sz) = ((TAU * x.y).sin(), (TAU * x.z).sin());
        [
            Vec3::new(0.1 * TAU * cx, 0.05 * TAU * cx, 0.0),
            Vec3::new(-0.05 * TAU * sy, 0.0, 0.1 * TAU * cy),
            Vec3::new(0.0, -0.1 * TAU * sz, 0.05 * TAU * cz),
        ]
    }

    /// div v of [`velocity`].
    pub fn div_velocity(x: Vec3) -> f64 {
        let g = velocity_gradient(x);
        g[0].x + g[1].y + g[2].z
    }
}
