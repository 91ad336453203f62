//! MHD waves and the tensile instability (PHYSICS_REFERENCE §§4, 7): the
//! circularly polarised Alfven wave converges at second order and keeps its
//! amplitude; a low-beta uniform field stays a lattice with the Borve
//! correction and clumps without it.

use phantom_rs_validation::atlas;
use sph_core::{Domain, Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::{MagneticVariable, MhdParams, Resistivity, TensileCorrection};
use sph_setup::TensileTest;

fn physics(kernel: KernelChoice, mhd: MhdParams, viscosity: ViscositySwitch) -> Physics {
    let mut p = Physics::new(kernel, EquationOfState::Adiabatic { gamma: 5.0 / 3.0 });
    p.hfact = if kernel == KernelChoice::QuinticM6 {
        1.0
    } else {
        1.2
    };
    p.viscosity = viscosity;
    p.mhd = Some(mhd);
    p
}

/// The wave after `periods` (`atlas::alfven`): L2(B_perp), the amplitude
/// kept, and the steps.
fn run_wave(cells: usize, kernel: KernelChoice, mhd: MhdParams, periods: f64) -> (f64, f64, u64) {
    let config = atlas::Config {
        kernel,
        resolution: cells,
        knob: atlas::Knob::Default,
    };
    let (o, amplitude) = atlas::alfven(config, mhd, periods).unwrap();
    (o.error, amplitude, o.steps)
}

/// Second order in space and time for either evolved variable: B/rho
/// (PHANTOM's) and B (Price 2012 Eq. 4), whose semi-discrete equations are
/// the same (`sph_core::MagneticVariable`), so their errors differ only by
/// the time integration's.
#[test]
fn alfven_wave_converges_at_second_order() {
    for variable in [MagneticVariable::BOverRho, MagneticVariable::Field] {
        let ideal = MhdParams {
            variable,
            resistivity: Resistivity::None,
            ..MhdParams::default()
        };
        let runs: Vec<(usize, f64)> = [16, 32, 64]
            .into_iter()
            .map(|cells| {
                let (error, amplitude, steps) =
                    run_wave(cells, KernelChoice::QuinticM6, ideal, 1.0);
                eprintln!(
                    "Alfven wave evolving {}, M6, {cells} per wavelength, one period: L2(B_perp) = {error:.3e}, amplitude {amplitude:.4}, {steps} steps",
                    variable.name()
                );
                (cells, error)
            })
            .collect();
        for pair in runs.windows(2) {
            let order = (pair[0].1 / pair[1].1).log2();
            eprintln!("  order {} -> {}: {order:.2}", pair[0].0, pair[1].0);
            assert!(
                order >= 1.8,
                "evolving {}: observed order {order} between {} and {}",
                variable.name(),
                pair[0].0,
                pair[1].0
            );
        }
    }
}

/// What a resistivity switch may cost the wave: at most a quarter of the
/// damping that constant resistivity adds. Measured at 32 per wavelength,
/// M6, 5 periods, Cullen-Dehnen viscosity: amplitude 0.9576 with no
/// resistivity and 0.9156 with constant alpha_B = 1 (0.042 more damping);
/// the floor is 0.9576 - 0.042 / 4 = 0.947. The switches measure 0.9567
/// (Tricco-Price, 2% of the constant's extra damping) and 0.9505 (the
/// Eq. 15 source form, 17%).
const SWITCHED_AMPLITUDE_FLOOR: f64 = 0.947;

#[test]
fn alfven_wave_keeps_its_amplitude_with_switched_dissipation() {
    for (label, resistivity) in [
        ("Tricco-Price", Resistivity::TriccoPrice { alpha_max: 1.0 }),
        (
            "Eq. 15 source",
            Resistivity::SourceTerm {
                alpha_min: 0.0,
                alpha_max: 1.0,
                decay: 0.1,
            },
        ),
    ] {
        let switched = MhdParams {
            resistivity,
            ..MhdParams::default()
        };
        let (error, amplitude, steps) = run_wave(32, KernelChoice::QuinticM6, switched, 5.0);
        eprintln!(
            "Alfven wave, M6, 32 per wavelength, 5 periods, Cullen-Dehnen + {label} switches: amplitude {amplitude:.4}, L2 {error:.3e}, {steps} steps"
        );
        assert!(
            amplitude >= SWITCHED_AMPLITUDE_FLOOR,
            "{label}: amplitude {amplitude} after 5 periods"
        );
    }
}

/// rms distance from the unjittered lattice site (in spacings, minimum
/// image) and the relative rms density spread.
fn lattice_disorder(domain: &Domain, lattice: &[Vec3], p: &Particles, spacing: f64) -> (f64, f64) {
    let n = p.len() as f64;
    let displacement = (0..p.len())
        .map(|i| {
            let site = lattice[p.id[i] as usize];
            domain.separation(p.position[i], site).length_squared()
        })
        .sum::<f64>();
    let mean = p.density.iter().sum::<f64>() / n;
    let variance = p.density.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    ((displacement / n).sqrt() / spacing, variance.sqrt() / mean)
}

#[test]
fn the_borve_correction_stops_the_tensile_instability() {
    let cells = 8;
    // Close-packed, as PHANTOM: on a cubic lattice the particles drift
    // slowly off their sites even when stable (the rms offset doubles by
    // t = 10 h/v_A while the density spread falls).
    let test = TensileTest::new(cells, 1.2);
    let sites = TensileTest {
        jitter: 0.0,
        ..test
    }
    .build()
    .unwrap()
    .particles
    .position;
    let spacing = 1.0 / (cells as f64 * 4f64.cbrt());
    // t = 10 h / v_A with v_A = |B|/sqrt(rho) = 1.
    let t_end = 10.0 * 1.2 * spacing;
    let mut growth = Vec::new();
    for tensile in [
        TensileCorrection::Phantom,
        TensileCorrection::Morris,
        TensileCorrection::Never,
    ] {
        let ic = test.build().unwrap();
        let domain = ic.domain;
        let mhd = MhdParams {
            tensile,
            ..MhdParams::default()
        };
        let mut sim = Simulation::new(
            domain,
            ic.particles,
            physics(KernelChoice::CubicM4, mhd, ViscositySwitch::default()),
        )
        .unwrap();
        let (d0, s0) = lattice_disorder(&domain, &sites, sim.particles(), spacing);
        let outcome = sim.advance_to(t_end, |_| {});
        let (d1, s1) = match outcome {
            Ok(_) => lattice_disorder(&domain, &sites, sim.particles(), spacing),
            Err(e) => {
                eprintln!("tensile {tensile:?}: the run failed ({e}), counted as clumped");
                (f64::INFINITY, f64::INFINITY)
            }
        };
        eprintln!(
            "tensile test beta = 0.1, {cells}^3, t = 10 h/v_A, correction {tensile:?}: rms offset {d0:.4} -> {d1:.4} spacings, density spread {s0:.2e} -> {s1:.2e}"
        );
        growth.push((tensile, d1 / d0, s1 / s0));
    }
    let (_, offset, spread) = growth[0];
    assert!(
        offset < 2.0 && spread < 2.0,
        "Phantom: growth {offset}, {spread}"
    );
    // Morris's form as Price (2012) prints Eq. 12 is recorded, not asserted:
    // it clumps here (see docs/validation.md); the derivation from the Borve
    // subtraction gives (B_b - B_a)(B_b . grad W(h_b)) instead.
    let (_, offset, spread) = growth[1];
    eprintln!("Morris (Eq. 12 as printed): growth {offset:.1}x, {spread:.1}x");
    // The negative control: without a correction the lattice clumps.
    let (_, offset, spread) = growth[2];
    assert!(
        offset > 2.0 || spread > 2.0,
        "without the correction: growth {offset}, {spread}"
    );
}
