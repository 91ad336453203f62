//! The Euler-potential formulation (Price 2012 Eqs. 21-22; PHYSICS_REFERENCE
//! §12): B = grad alpha_E x grad beta_E with alpha_E = A_z, beta_E = z.
//!
//! * the field the engine derives from the potentials is the analytic one
//!   (Orszag-Tang's smooth field to second order in h; the field loop's
//!   |B| = A0 inside the loop);
//! * the field loop (Gardiner & Stone 2005), advected across the periodic
//!   slab on a jittered lattice, keeps its magnetic energy within 1% (the
//!   issue's criterion), where B evolved with cleaning and resistivity
//!   loses more;
//! * unsupported combinations are refused with the parameter named.

use sph_cleaning::EulerPotentialParams;
use sph_core::Vec3;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_mhd::{MhdParams, Resistivity};
use sph_setup::{FieldLoop, OrszagTang, with_planar_potentials};

fn physics(euler: bool) -> Physics {
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    if euler {
        physics.mhd = Some(MhdParams {
            resistivity: Resistivity::None,
            ..MhdParams::default()
        });
        physics.euler_potentials = Some(EulerPotentialParams::planar(1.0));
    } else {
        physics.mhd = Some(MhdParams::default());
        physics.cleaning = Some(sph_cleaning::CleaningParams::default());
    }
    physics
}

#[test]
fn orszag_tang_field_from_the_potentials_is_second_order() {
    let mut errors = Vec::new();
    for cells in [16, 32] {
        let ic = OrszagTang {
            cells,
            layers: 8,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        }
        .build()
        .unwrap();
        let ic = with_planar_potentials(ic, OrszagTang::vector_potential);
        let sim = Simulation::new(ic.domain, ic.particles, physics(true)).unwrap();
        let p = sim.particles();
        let m = p.magnetic().unwrap();
        let b0 = 1.0 / (4.0 * std::f64::consts::PI).sqrt();
        let mut worst: f64 = 0.0;
        let mut div_b: f64 = 0.0;
        for i in 0..p.len() {
            let x = p.position[i];
            let exact = b0
                * Vec3::new(
                    -(2.0 * std::f64::consts::PI * x.y).sin(),
                    (4.0 * std::f64::consts::PI * x.x).sin(),
                    0.0,
                );
            let b = m.field(i, p.density[i]);
            worst = worst.max((b - exact).length() / b0);
            div_b = div_b.max(p.smoothing_length[i] * m.div_b[i].abs() / b0);
        }
        eprintln!(
            "Orszag-Tang {cells}^2 from potentials: max |B - B_exact|/B0 = {worst:.3e}, max h|div B|/B0 = {div_b:.3e}"
        );
        errors.push(worst);
    }
    // Second order: halving h divides the error by about 4 (>= 3.0).
    assert!(errors[0] / errors[1] >= 3.0, "{errors:?}");
}

/// The largest |v - v0| of the field loop's particles: the lattice's noise.
fn velocity_noise(sim: &Simulation) -> f64 {
    sim.particles()
        .velocity
        .iter()
        .map(|v| (*v - Vec3::new(2.0, 1.0, 0.0)).length())
        .fold(0.0, f64::max)
}

/// E_mag(t)/E_mag(0) at t = 2 and t = 4 (two and four box crossings),
/// E_mag(0), and the slab thickness.
fn field_loop(euler: bool) -> ([f64; 2], f64, f64) {
    let ic = FieldLoop {
        cells: 16,
        layers: 4,
        jitter: 0.0,
        hfact: 1.2,
        gamma: 5.0 / 3.0,
    }
    .build()
    .unwrap();
    let ic = if euler {
        with_planar_potentials(ic, FieldLoop::vector_potential)
    } else {
        ic
    };
    let thickness = ic.domain.lengths().z;
    let mut sim = Simulation::new(ic.domain, ic.particles, physics(euler)).unwrap();
    let energy = |sim: &Simulation| sim.diagnostics().magnetic.unwrap().energy;
    let e0 = energy(&sim);
    let mut kept = [0.0; 2];
    for (k, t) in [2.0, 4.0].into_iter().enumerate() {
        sim.advance_to(t, |_| {}).unwrap();
        let noise = velocity_noise(&sim);
        kept[k] = energy(&sim) / e0;
        eprintln!(
            "field loop, {}: {} particles, {} steps, E_mag(t = {t})/E_mag(0) = {:.6}, max |v - v0| = {noise:.2e}",
            if euler {
                "euler-potentials"
            } else {
                "cleaning"
            },
            sim.particles().len(),
            sim.steps(),
            kept[k]
        );
    }
    (kept, e0, thickness)
}

#[test]
fn field_loop_keeps_its_energy_with_euler_potentials() {
    let (kept, e0, thickness) = field_loop(true);
    let (evolved, _, _) = field_loop(false);
    // The criterion: within 1% after two crossings (Gardiner &
    // Stone's t = 2). By t = 4 the lattice's own noise has grown from
    // round-off to |v - v0| ~ 3e-2 (docs/validation.md), the dissipation
    // acts on it, and both formulations lose energy; the potentials less.
    assert!((kept[0] - 1.0).abs() < 0.01, "E_mag ratio {kept:?}");
    assert!(
        kept[1] > evolved[1],
        "potentials {kept:?} vs B/rho {evolved:?}"
    );
    // E_mag(0) is below A0^2 pi R^2 T/2 by the kernel's smoothing of the
    // loop's edge and centre: over a band of about h on either side of
    // r = R (h/R = 0.16 here) |B| ramps from A0 to 0, which removes about
    // h/R of the energy.
    let analytic = 0.5
        * FieldLoop::AMPLITUDE
        * FieldLoop::AMPLITUDE
        * std::f64::consts::PI
        * FieldLoop::RADIUS
        * FieldLoop::RADIUS
        * thickness;
    eprintln!("field loop: E_mag(0) = {e0:.6e} (analytic {analytic:.6e})");
    assert!(
        e0 < analytic && e0 > (1.0 - 0.2) * analytic,
        "{e0} vs {analytic}"
    );
}

#[test]
fn euler_potentials_refuse_what_they_cannot_do() {
    let ic = FieldLoop {
        cells: 8,
        layers: 4,
        jitter: 0.0,
        hfact: 1.2,
        gamma: 5.0 / 3.0,
    }
    .build()
    .unwrap();
    // No potentials on the particles.
    let err = Simulation::new(ic.domain, ic.particles.clone(), physics(true)).unwrap_err();
    assert!(err.to_string().contains("euler_potentials"), "{err}");
    // Cleaning on top of potentials.
    let mut both = physics(true);
    both.cleaning = Some(sph_cleaning::CleaningParams::default());
    let err = both.validate().unwrap_err();
    assert!(err.to_string().contains("mhd.divergence"), "{err}");
    // Resistivity on B as well as dissipation on the potentials.
    let mut resistive = physics(true);
    resistive.mhd = Some(MhdParams::default());
    let err = resistive.validate().unwrap_err();
    assert!(err.to_string().contains("mhd.resistivity"), "{err}");
}

/// The field loop for ten periods with the MHD problems' defaults (the
/// quintic kernel at hfact 1.0, as PHANTOM runs its MHD tests; B/rho
/// evolved with resistivity and cleaning): the lattice in uniform motion
/// stays quiet and the loop keeps its energy. E_mag(t)/E_mag(0) at 12
/// cells (`-- --nocapture` prints each period): 0.99445 after one period
/// (the resistivity smooths the loop's edge and centre once), then
/// 0.0003-0.0008 per period, 0.99137 at t = 10, with velocity noise below
/// 1.6e-7 throughout. Asserted: above 0.98 at t = 10 (the first period's
/// loss twice over to spare) and noise below 1e-5. The negative control is
/// the cubic kernel at its hfact 1.2 (the old default): its noise grows
/// 5e-7 -> 1.4e-5 -> 6.1e-4 -> 2.7e-2 over t = 1-4 and the loop loses 3.5%
/// by t = 4 (asserted: noise above 1e-3).
#[test]
fn field_loop_keeps_its_energy_for_ten_periods_with_the_quintic_kernel() {
    let run = |kernel: KernelChoice, hfact: f64, periods: usize| {
        // Five layers: the quintic kernel's reach (3 h) needs a slab of
        // more than twice it.
        let ic = FieldLoop {
            cells: 12,
            layers: 5,
            jitter: 0.0,
            hfact,
            gamma: 5.0 / 3.0,
        }
        .build()
        .unwrap();
        let mut physics = physics(false);
        physics.kernel = kernel;
        physics.hfact = hfact;
        let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
        let energy = |sim: &Simulation| sim.diagnostics().magnetic.unwrap().energy;
        let e0 = energy(&sim);
        let mut worst_noise = 0.0f64;
        let mut kept = 1.0;
        for period in 1..=periods {
            sim.advance_to(period as f64, |_| {}).unwrap();
            let noise = velocity_noise(&sim);
            worst_noise = worst_noise.max(noise);
            kept = energy(&sim) / e0;
            eprintln!(
                "field loop {kernel} hfact {hfact}: t = {period}, E_mag/E_mag(0) = {kept:.5}, \
                 max |v - v0| = {noise:.2e}, mean h|div B|/|B| = {:.2e}",
                sim.diagnostics().magnetic.unwrap().div_b_mean
            );
        }
        (kept, worst_noise)
    };
    let (kept, noise) = run(KernelChoice::QuinticM6, 1.0, 10);
    assert!(kept > 0.98, "E_mag(10)/E_mag(0) = {kept}");
    assert!(noise < 1e-5, "velocity noise {noise}");
    let (_, cubic_noise) = run(KernelChoice::CubicM4, 1.2, 4);
    assert!(
        cubic_noise > 1e-3,
        "the cubic kernel's lattice stayed quiet: {cubic_noise}"
    );
}
