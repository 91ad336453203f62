//! The Sod shock tube in 3D against the exact Riemann solution
//! (PHYSICS_REFERENCE §2; PHANTOM's `setup_shock`: gamma 5/3, t = 0.2,
//! close-packed lattice, alpha = 1, beta = 2, alpha_u = 1, hfact of the kernel).

use phantom_rs_validation::atlas::{self, Config, Knob};
use sph_kernels::KernelChoice;

#[derive(Debug, Clone, Copy)]
struct SodErrors {
    density: f64,
    velocity: f64,
    pressure: f64,
}

/// Run Sod to t = 0.2 (`atlas::sod`) and return the particle-averaged L1
/// errors of rho, v_x and P over the particles in [-0.5, 0.5].
fn run_sod(kernel: KernelChoice, resolution: usize, knob: Knob) -> SodErrors {
    let (o, [density, velocity, pressure]) = atlas::sod(Config {
        kernel,
        resolution,
        knob,
    })
    .unwrap();
    eprintln!(
        "sod {kernel} N_L = {resolution} {knob:?}: L1 rho {density:.3e} v {velocity:.3e} P {pressure:.3e}; {} particles, {} steps, \
         {:.1} s, {:.3e} particle-steps/s",
        o.particles,
        o.steps,
        o.wall_seconds,
        o.particle_steps() / o.wall_seconds
    );
    SodErrors {
        density,
        velocity,
        pressure,
    }
}

/// PHYSICS_REFERENCE §2 targets for N_L = 256 (3D, close-packed, M4, as
/// PHANTOM runs it): L1(rho) <= 6e-3, L1(v) <= 1e-2, L1(P) <= 6e-3.
///
/// Convergence: the 1D reference converges as N^-0.7 in rho and N^-1 in v
/// (factors 1.6 and 2 per doubling) until it flattens. In 3D with M4 at
/// hfact 1.2 it flattens already between 128 and 256 (measured 1.19x in rho,
/// 1.18x in v, 1.08x in P), the M4 kernel's lattice (E0) error, which does not
/// shrink with resolution at fixed neighbour number; with M6 (113 neighbours)
/// the errors fall by 1.72x, 2.13x and 1.84x from 64 to 128. So the order is
/// tested with M6 (next test); for M4 this test asks that every error falls.
#[test]
fn sod_shock_tube_matches_the_exact_solution() {
    let constant = Knob::Default;
    let m4 = KernelChoice::CubicM4;
    let coarse = run_sod(m4, 128, constant);
    let fine = run_sod(m4, 256, constant);
    assert!(fine.density <= 6e-3, "L1(rho) = {:.3e}", fine.density);
    assert!(fine.velocity <= 1e-2, "L1(v) = {:.3e}", fine.velocity);
    assert!(fine.pressure <= 6e-3, "L1(P) = {:.3e}", fine.pressure);
    let pairs = [
        ("rho", coarse.density, fine.density),
        ("v", coarse.velocity, fine.velocity),
        ("P", coarse.pressure, fine.pressure),
    ];
    for (name, c, f) in pairs {
        assert!(
            c > f,
            "M4: L1({name}) did not fall from 128 to 256: {c:.3e} -> {f:.3e}"
        );
    }
    // The Cullen & Dehnen switch: within 25% of constant alpha = 1 (the
    // reference sheet's "comparable (within ~20%)", with room for lattice noise).
    let switch = run_sod(m4, 128, Knob::ViscositySwitch);
    let pairs = [
        ("rho", switch.density, coarse.density),
        ("v", switch.velocity, coarse.velocity),
        ("P", switch.pressure, coarse.pressure),
    ];
    for (name, s, c) in pairs {
        assert!(
            (s / c - 1.0).abs() <= 0.25,
            "Cullen-Dehnen L1({name}) {s:.3e} vs constant alpha {c:.3e}"
        );
    }
}

/// With M6 the errors fall by at least 1.4x per doubling of the resolution.
#[test]
fn sod_converges_with_the_quintic_kernel() {
    let constant = Knob::Default;
    let coarse = run_sod(KernelChoice::QuinticM6, 64, constant);
    let fine = run_sod(KernelChoice::QuinticM6, 128, constant);
    let pairs = [
        ("rho", coarse.density, fine.density),
        ("v", coarse.velocity, fine.velocity),
        ("P", coarse.pressure, fine.pressure),
    ];
    for (name, c, f) in pairs {
        assert!(
            c / f >= 1.4,
            "M6: L1({name}) fell only {:.2}x from 64 to 128",
            c / f
        );
    }
}
