//! The Sod shock tube in 3D against the exact Riemann solution
//! (PHYSICS_REFERENCE §2), at gamma = 1.4 (Sod's, Toro's) and 5/3 (PHANTOM's
//! and ndspmhd's decks), in PHANTOM's configuration: hexagonal close-packed
//! lattice (PHANTOM's `closepacked`), quintic kernel at hfact 1.0, the
//! Cullen-Dehnen switch, alpha_u = 1, equal masses, t = 0.2.
//!
//! PHANTOM itself, run side by side on this machine kind with its own Sod
//! set-up at gamma 1.4 (24 x 24 left-half spacings across), gives a
//! particle-averaged L1(rho) over |x| < 0.4 of 7.35e-3 / 4.89e-3 / 3.92e-3
//! / 2.64e-3 at 64 / 100 / 128 / 200 particles per left half (order 0.9).
//! On the fcc lattice this code's old default held a 4% pressure excess in
//! the left star region at every resolution (docs/validation.md).

use phantom_rs_validation::riemann::{ExactRiemann, sod_states};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::{LatticeKind, ShockTube};

/// Particle-averaged L1 errors of rho, v_x and P over |x| < `window`.
#[derive(Debug, Clone, Copy)]
struct SodErrors {
    density: f64,
    velocity: f64,
    pressure: f64,
}

/// One Sod run: PHANTOM's configuration with the given lattice and slab.
fn run_sod(gamma: f64, resolution: usize, lattice: LatticeKind, transverse: usize) -> SodErrors {
    let kernel = KernelChoice::QuinticM6;
    let tube = ShockTube {
        lattice,
        transverse_spacings: transverse,
        hfact: 1.0,
        ..ShockTube::sod(resolution, gamma, kernel)
    };
    let ic = tube.build().unwrap();
    let mut physics = Physics::new(kernel, EquationOfState::Adiabatic { gamma });
    physics.hfact = 1.0;
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    let started = std::time::Instant::now();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let t = 0.2;
    sim.advance_to(t, |_| {}).unwrap();
    let (left, right) = sod_states();
    let exact = ExactRiemann::solve(left, right, gamma).unwrap();
    let p = sim.particles();
    let u = &p.thermal().unwrap().internal_energy;
    let window = 0.4;
    let (mut sums, mut n) = ([0.0; 3], 0.0);
    for i in (0..p.len()).filter(|&i| !p.is_fixed(i) && p.position[i].x.abs() < window) {
        let e = exact.sample(p.position[i].x / t);
        let pressure = (gamma - 1.0) * p.density[i] * u[i];
        sums[0] += (p.density[i] - e.density).abs();
        sums[1] += (p.velocity[i].x - e.velocity).abs();
        sums[2] += (pressure - e.pressure).abs();
        n += 1.0;
    }
    let errors = SodErrors {
        density: sums[0] / n,
        velocity: sums[1] / n,
        pressure: sums[2] / n,
    };
    eprintln!(
        "sod gamma {gamma:.4} N_L = {resolution} {lattice:?} ({} particles, {} steps, {:.0} s): \
         L1 over |x| < {window}: rho {:.3e} v {:.3e} P {:.3e}",
        p.len(),
        sim.steps(),
        started.elapsed().as_secs_f64(),
        errors.density,
        errors.velocity,
        errors.pressure
    );
    errors
}

/// The order of convergence between two resolutions.
fn order(coarse: (usize, f64), fine: (usize, f64)) -> f64 {
    (coarse.1 / fine.1).ln() / (fine.0 as f64 / coarse.0 as f64).ln()
}

/// PHANTOM's slab: 24 x 24 left-half spacings across (12 hcp cells of the
/// left lattice in y and z, 6 of the right one): `transverse_spacings` 11
/// of the right side's mean spacing gives exactly that.
const PHANTOM_SLAB: usize = 11;

/// gamma = 1.4 at 64 and 100 per left half: L1(rho) within 10% of
/// PHANTOM's (measured 7.38e-3 and 4.86e-3: +0.4% and -0.6%), every error
/// falling with order >= 0.5 (measured 0.93 in rho; PHANTOM 0.91).
#[test]
fn sod_at_gamma_1_4_matches_phantom_and_converges() {
    let coarse = run_sod(1.4, 64, LatticeKind::Hexagonal, PHANTOM_SLAB);
    let fine = run_sod(1.4, 100, LatticeKind::Hexagonal, PHANTOM_SLAB);
    for (resolution, ours, phantom) in [(64, coarse.density, 7.35e-3), (100, fine.density, 4.89e-3)]
    {
        assert!(
            (ours / phantom - 1.0).abs() <= 0.10,
            "N_L = {resolution}: L1(rho) {ours:.3e} against PHANTOM's {phantom:.3e}"
        );
    }
    for (name, c, f) in [
        ("rho", coarse.density, fine.density),
        ("v", coarse.velocity, fine.velocity),
        ("P", coarse.pressure, fine.pressure),
    ] {
        let q = order((64, c), (100, f));
        assert!(
            q >= 0.5,
            "gamma 1.4: L1({name}) order {q:.2} from 64 to 100"
        );
    }
}

/// gamma = 5/3 (the decks' value) converges too, with order >= 0.5 in every
/// error from 32 to 64 per left half (measured 0.88 in rho, 0.73 in v, 0.92
/// in P; 0.91 / 0.99 / 0.99 from 64 to 100, a pair that costs 2.7x more
/// and is left to the ignored test below at 100 and 200).
#[test]
fn sod_at_gamma_5_3_converges() {
    let gamma = 5.0 / 3.0;
    let coarse = run_sod(gamma, 32, LatticeKind::Hexagonal, PHANTOM_SLAB);
    let fine = run_sod(gamma, 64, LatticeKind::Hexagonal, PHANTOM_SLAB);
    for (name, c, f) in [
        ("rho", coarse.density, fine.density),
        ("v", coarse.velocity, fine.velocity),
        ("P", coarse.pressure, fine.pressure),
    ] {
        let q = order((32, c), (64, f));
        eprintln!("gamma 5/3: L1({name}) order {q:.3} from 32 to 64");
        assert!(q >= 0.5, "gamma 5/3: L1({name}) order {q:.2} from 32 to 64");
    }
}

/// The finer pair (`cargo test --profile test -p phantom-rs-validation
/// --test sod -- --ignored --nocapture`, about 30 minutes on 2 threads):
/// PHANTOM's L1(rho) within 10% at 200 per left half, and order >= 0.5
/// from 100 to 200 at both gammas.
#[test]
#[ignore = "about 30 minutes on 2 threads; run by hand (docs/validation.md)"]
fn sod_at_200_per_left_half_matches_phantom() {
    for gamma in [1.4, 5.0 / 3.0] {
        let coarse = run_sod(gamma, 100, LatticeKind::Hexagonal, PHANTOM_SLAB);
        let fine = run_sod(gamma, 200, LatticeKind::Hexagonal, PHANTOM_SLAB);
        if gamma == 1.4 {
            assert!(
                (fine.density / 2.64e-3 - 1.0).abs() <= 0.10,
                "N_L = 200: L1(rho) {:.3e} against PHANTOM's 2.64e-3",
                fine.density
            );
        }
        let q = order((100, coarse.density), (200, fine.density));
        assert!(
            q >= 0.5,
            "gamma {gamma}: L1(rho) order {q:.2} from 100 to 200"
        );
    }
}

/// The fcc lattice, stretched 2.3x along x by the rarefaction, holds the
/// left star state's pressure 4-5% high at every resolution (its (100)
/// layers meet the contact differently from the compressed right side's);
/// PHANTOM's hexagonal lattice, with its rows along x, does not. Measured
/// at N_L = 64 in the middle of the left star region: fcc P/P* 1.047,
/// hcp 0.989. This test keeps the comparison (the negative control of the
/// lattice choice): the fcc error is at least 3x the hcp one.
#[test]
fn the_fcc_lattice_holds_the_star_pressure_high() {
    let star_pressure = |lattice: LatticeKind, resolution: usize| {
        let kernel = KernelChoice::CubicM4;
        let gamma = 1.4;
        let ic = ShockTube {
            lattice,
            ..ShockTube::sod(resolution, gamma, kernel)
        }
        .build()
        .unwrap();
        let physics = Physics::new(kernel, EquationOfState::Adiabatic { gamma });
        let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
        sim.advance_to(0.2, |_| {}).unwrap();
        let p = sim.particles();
        let u = &p.thermal().unwrap().internal_energy;
        // The left star region: rarefaction tail at -0.014, contact at
        // 0.186 (Toro's u* = 0.92745); its middle, clear of both.
        let inside: Vec<f64> = (0..p.len())
            .filter(|&i| !p.is_fixed(i) && p.position[i].x > 0.04 && p.position[i].x < 0.12)
            .map(|i| 0.4 * p.density[i] * u[i])
            .collect();
        inside.iter().sum::<f64>() / inside.len() as f64 / 0.30313
    };
    // The same mean particle spacing: fcc 64 layers, hcp 45 rows.
    let fcc = star_pressure(LatticeKind::ClosePacked, 64);
    let hcp = star_pressure(LatticeKind::Hexagonal, 45);
    eprintln!("left star pressure / exact: fcc {fcc:.4}, hcp {hcp:.4}");
    assert!(fcc - 1.0 > 0.03, "fcc {fcc}");
    assert!(
        (fcc - 1.0).abs() > 3.0 * (hcp - 1.0).abs(),
        "fcc {fcc}, hcp {hcp}"
    );
}
