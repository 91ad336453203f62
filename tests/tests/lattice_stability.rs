//! Round-off noise on a lattice at rest grows or decays as the lattice's
//! linear modes say (`phantom_rs_validation::lattice_modes`, the fixed-h
//! analysis of a uniform SPH lattice): a cubic lattice is not a stable
//! equilibrium of SPH with the M4 kernel, and a lattice set-up relaxes
//! towards a glass at the rate of its fastest zone-edge mode. Measured
//! here, inviscid, from a 1e-11-spacing seed, growth rate over t = 2.5-4
//! against the analysis: see docs/validation.md ("Lattices at rest").

use phantom_rs_validation::lattice_modes::fastest_mode;
use sph_core::Vec3;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::{LatticeKind, Uniform, perturb};

/// The rms velocity at t = 0.5, 1, ..., `t_end` of an isothermal (c_s = 1)
/// unit-density lattice of `cells` cells across the unit box, at rest,
/// every particle displaced by up to `seed` spacings.
fn noise_history(
    kernel: KernelChoice,
    hfact: f64,
    lattice: LatticeKind,
    cells: usize,
    viscosity: ViscositySwitch,
    t_end: f64,
) -> Vec<f64> {
    let mut ic = Uniform {
        cells,
        lattice,
        density: 1.0,
        velocity: Vec3::ZERO,
        internal_energy: None,
        hfact,
        magnetic_field: None,
    }
    .build()
    .unwrap();
    let spacing = (1.0 / ic.particles.len() as f64).cbrt();
    perturb(&mut ic.particles.position, &ic.domain, 1e-11 * spacing, 3);
    let mut physics = Physics::new(kernel, EquationOfState::Isothermal { sound_speed: 1.0 });
    physics.hfact = hfact;
    physics.viscosity = viscosity;
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let mut out = Vec::new();
    for k in 1..=(2.0 * t_end).round() as usize {
        sim.advance_to(0.5 * k as f64, |_| {}).unwrap();
        let v = &sim.particles().velocity;
        out.push((v.iter().map(|v| v.length_squared()).sum::<f64>() / v.len() as f64).sqrt());
    }
    out
}

/// The e-folding rate of the rms noise over the last 1.5 time units.
fn late_rate(history: &[f64]) -> f64 {
    let n = history.len();
    (history[n - 1] / history[n - 4]).ln() / 1.5
}

#[test]
fn lattice_noise_grows_at_the_rate_of_the_fastest_lattice_mode() {
    let inviscid = ViscositySwitch::Constant { alpha: 0.0 };
    // (kernel, hfact, lattice, cells): the strongly unstable cases, where the
    // fastest mode dominates the noise well before t = 4.
    let cases = [
        (KernelChoice::CubicM4, 1.0, LatticeKind::Cubic, 12),
        (KernelChoice::CubicM4, 1.2, LatticeKind::Cubic, 12),
        (KernelChoice::CubicM4, 1.5, LatticeKind::Cubic, 12),
        (KernelChoice::CubicM4, 1.2, LatticeKind::ClosePacked, 8),
        (KernelChoice::WendlandC4, 1.5, LatticeKind::Cubic, 12),
    ];
    for (kernel, hfact, lattice, cells) in cases {
        let theory = fastest_mode(kernel, hfact, lattice, cells);
        let history = noise_history(kernel, hfact, lattice, cells, inviscid, 4.0);
        let measured = late_rate(&history);
        eprintln!(
            "{kernel:?} hfact {hfact} {lattice:?} {cells} cells: omega^2_min {:.4e} at k = 2 pi {:?}, rate {:.3} (theory) vs {measured:.3} (measured); rms {:.1e} -> {:.1e}",
            theory.omega2,
            theory.k,
            theory.growth_rate,
            history[0],
            history[history.len() - 1]
        );
        // Still linear (the seed is 1e-11 spacings): the rate is a property
        // of the modes, not of saturation.
        assert!(history.iter().all(|v| v.is_finite() && *v < 1e-2));
        // The analysis holds h fixed; the engine's h follows the density
        // (grad-h terms), which the oracle leaves out: 10%.
        assert!(
            (measured / theory.growth_rate - 1.0).abs() < 0.1,
            "{kernel:?} hfact {hfact} {lattice:?}: measured {measured} vs {}",
            theory.growth_rate
        );
    }
}

#[test]
fn viscosity_slows_the_lattice_instability_and_m6_keeps_the_lattice() {
    // Artificial viscosity (constant alpha = 1, the default) damps the
    // growing mode but does not remove it. The quintic M6 at its hfact 1.0
    // keeps the lattice at its seed level: its fastest fixed-h mode grows
    // 5x slower than M4's (rate 1.07 against 5.29), weakly enough that the
    // grad-h terms the analysis leaves out decide (measured: no growth).
    let m4_inviscid = late_rate(&noise_history(
        KernelChoice::CubicM4,
        1.2,
        LatticeKind::Cubic,
        12,
        ViscositySwitch::Constant { alpha: 0.0 },
        4.0,
    ));
    let m4_viscous = late_rate(&noise_history(
        KernelChoice::CubicM4,
        1.2,
        LatticeKind::Cubic,
        12,
        ViscositySwitch::default(),
        4.0,
    ));
    let m6 = noise_history(
        KernelChoice::QuinticM6,
        1.0,
        LatticeKind::Cubic,
        12,
        ViscositySwitch::Constant { alpha: 0.0 },
        4.0,
    );
    let m6_theory = fastest_mode(KernelChoice::QuinticM6, 1.0, LatticeKind::Cubic, 12);
    eprintln!(
        "M4 hfact 1.2 cubic: rate {m4_inviscid:.3} inviscid, {m4_viscous:.3} with alpha = 1; M6 hfact 1.0: rms {:.1e} -> {:.1e} (fixed-h theory: rate {:.3})",
        m6[0],
        m6[m6.len() - 1],
        m6_theory.growth_rate
    );
    assert!(m4_viscous > 0.0 && m4_viscous < m4_inviscid);
    assert!(m6.iter().all(|v| *v < 10.0 * m6[0]));
}
