//! A test particle's orbit in the point-mass potential, integrated with the
//! engine's kick-drift-kick leapfrog: energy is conserved to 1e-6 over ten
//! orbits with small steps, the error falls as dt^2 (the leapfrog is second
//! order and symplectic: the error oscillates, it does not grow), and a
//! force that is not minus the potential's gradient fails the same bound
//! (the negative control).

use sph_core::Vec3;
use sph_external::ExternalPotential;
use std::f64::consts::PI;

const STAR: ExternalPotential = ExternalPotential::PointMass {
    mass: 1.0,
    softening: 0.0,
    position: [0.0; 3],
};

/// The largest |E(t) - E(0)| / |E(0)| of a particle started at apocentre
/// of an orbit of semi-major axis 1 and eccentricity `e` (period 2 pi),
/// over `orbits` orbits of `steps_per_orbit` leapfrog steps, with the
/// acceleration `force` (the potential's own, or a wrong one).
fn largest_energy_error(
    e: f64,
    orbits: usize,
    steps_per_orbit: usize,
    force: impl Fn(Vec3) -> Vec3,
) -> (f64, Vec3) {
    // At apocentre r = a (1 + e), v = sqrt(GM/a (1 - e)/(1 + e)).
    let mut x = Vec3::new(1.0 + e, 0.0, 0.0);
    let mut v = Vec3::new(0.0, ((1.0 - e) / (1.0 + e)).sqrt(), 0.0);
    let energy = |x: Vec3, v: Vec3| 0.5 * v.length_squared() + STAR.potential(x);
    let e0 = energy(x, v);
    let dt = 2.0 * PI / steps_per_orbit as f64;
    let mut largest = 0.0f64;
    for _ in 0..orbits * steps_per_orbit {
        v += 0.5 * dt * force(x);
        x += dt * v;
        v += 0.5 * dt * force(x);
        largest = largest.max(((energy(x, v) - e0) / e0).abs());
    }
    (largest, x)
}

#[test]
fn an_orbit_keeps_its_energy_over_ten_orbits() {
    let accelerate = |x| STAR.acceleration(x);
    // e = 0.5: the pericentre passage (r = 0.5) is where a step errs most.
    let (error, x) = largest_energy_error(0.5, 10, 16_000, accelerate);
    // 16 000 steps per orbit: measured 4.1e-7 (6.6e-6 with 4000). The
    // leapfrog's energy error peaks at pericentre, as (dt/t_peri)^2, and
    // does not grow from orbit to orbit.
    assert!(error < 1e-6, "energy error {error:e} over ten orbits");
    // After ten whole periods the particle is back at apocentre (the
    // leapfrog's phase error is also second order): measured 8.8e-6 away.
    assert!(
        (x - Vec3::new(1.5, 0.0, 0.0)).length() < 1e-4,
        "after ten orbits at {x}"
    );
    // Second order: half the step, a quarter of the error (2^2 = 4, to 10%;
    // measured 4.0000).
    let (finer, _) = largest_energy_error(0.5, 10, 32_000, accelerate);
    let ratio = error / finer;
    eprintln!("energy error {error:e}, at dt/2 {finer:e}, ratio {ratio}, back at {x}");
    assert!((ratio - 4.0).abs() < 0.4, "error ratio {ratio} for dt/2");
}

/// The negative control: an acceleration 1e-4 stronger than the
/// potential's gradient breaks energy conservation by far more than the
/// bound above (measured 2.7e-4), so the test can tell a consistent pair
/// from a wrong one.
#[test]
fn a_force_that_is_not_the_gradient_of_the_potential_fails_the_bound() {
    let wrong = |x| STAR.acceleration(x) * (1.0 + 1e-4);
    let (error, _) = largest_energy_error(0.5, 10, 16_000, wrong);
    assert!(error > 1e-5, "a wrong force kept the energy to {error:e}");
}
