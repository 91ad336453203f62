//! The 3D Sedov-Taylor blast wave (PHYSICS_REFERENCE §8; PHANTOM's
//! `test_sedov`: alpha = 1, alpha_u = 1, beta = 2, C_cour = 0.1, t = 0.1).

use phantom_rs_validation::atlas;
use sph_engine::{Diagnostics, Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_setup::Sedov;
use std::time::Instant;

struct Blast {
    radius: f64,
    exact: f64,
    h0: f64,
    energy_error: f64,
    momentum_error: f64,
}

/// The density peak trails the analytic shock by a fraction of the
/// smoothing length (the shock is spread over ~2h): measured 0.08 h0 at
/// 16^3 and 0.10 h0 at 32^3; bound 2.5x that.
const RADIUS_TOLERANCE: f64 = 0.25;

fn run_sedov(cells: usize, gamma: f64) -> Blast {
    let sedov = Sedov::new(cells, KernelChoice::CubicM4);
    let ic = sedov.build().unwrap();
    let h0 = sedov.hfact / cells as f64;
    let mut physics = Physics::new(KernelChoice::CubicM4, EquationOfState::Adiabatic { gamma });
    physics.timestep.courant = 0.1;
    let start = Instant::now();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let initial: Diagnostics = sim.diagnostics();
    let t_end = 0.1;
    let last = sim.advance_to(t_end, |_| {}).unwrap();
    let elapsed = start.elapsed().as_secs_f64();

    // Radius of the density peak: 100 radial bins, refined by a parabola.
    let (radius, peak_density) = atlas::blast_radius(&sim, 100);
    let p = sim.particles();
    let momentum_scale: f64 = p
        .mass
        .iter()
        .zip(&p.velocity)
        .map(|(m, v)| m * v.length())
        .sum();
    let blast = Blast {
        radius,
        exact: sedov.shock_radius(t_end, gamma).unwrap(),
        h0,
        energy_error: (last.total_energy - initial.total_energy).abs() / initial.total_energy,
        momentum_error: last.linear_momentum.length() / momentum_scale,
    };
    eprintln!(
        "sedov {cells}^3, gamma {gamma:.4}: shock radius {:.4} vs {:.4} ({:.2} h0), peak density {:.3}, |dE|/E = {:.2e}, \
         |p|/sum m|v| = {:.2e}, {} steps in {elapsed:.1} s ({:.3e} particle-steps/s)",
        blast.radius,
        blast.exact,
        (blast.radius - blast.exact).abs() / h0,
        peak_density,
        blast.energy_error,
        blast.momentum_error,
        sim.steps(),
        p.len() as f64 * sim.steps() as f64 / elapsed
    );
    blast
}

/// 32^3: the shock (density peak) within 0.25 h0 of 1.15167 (E t^2/rho)^(1/5)
/// (measured 0.10 h0, 0.8% of the radius; 0.08 h0 at 16^3),
/// and momentum conserved to round-off. The energy error of the leapfrog
/// at this resolution is 2.3e-4 with C_cour = 0.1 (6.4e-5 with 0.05: it
/// falls as dt^2), so the energy criterion is checked where PHANTOM defines
/// it, at 16^3 (next test).
#[test]
fn sedov_shock_radius_at_32_cubed() {
    let b = run_sedov(32, 5.0 / 3.0);
    assert!(
        (b.radius - b.exact).abs() <= RADIUS_TOLERANCE * b.h0,
        "shock radius {} vs {}",
        b.radius,
        b.exact
    );
    assert!(
        b.momentum_error <= 1e-14,
        "momentum error {:e}",
        b.momentum_error
    );
}

/// PHANTOM's `test_sedov` configuration (16^3, C_cour 0.1, t = 0.1):
/// |dE|/E <= 2e-4 and momentum to round-off.
#[test]
fn sedov_conserves_energy_at_16_cubed() {
    let b = run_sedov(16, 5.0 / 3.0);
    assert!(b.energy_error <= 2e-4, "energy error {:e}", b.energy_error);
    assert!(
        b.momentum_error <= 1e-14,
        "momentum error {:e}",
        b.momentum_error
    );
    assert!((b.radius - b.exact).abs() <= RADIUS_TOLERANCE * b.h0);
}

/// gamma = 1.4 at 16^3: the shock follows xi0 = 1.03278 from the similarity
/// integral for this gamma (`sph_setup::sedov_xi0`), within the same
/// 0.25 h0; and the gamma = 5/3 constant, 11.5% larger, would miss it (the
/// negative control: the test can tell the two apart).
#[test]
fn sedov_at_gamma_1_4_follows_its_own_similarity_constant() {
    let b = run_sedov(16, 1.4);
    assert!(
        (b.radius - b.exact).abs() <= RADIUS_TOLERANCE * b.h0,
        "shock radius {} vs {}",
        b.radius,
        b.exact
    );
    let wrong =
        b.exact * sph_setup::sedov_xi0(5.0 / 3.0).unwrap() / sph_setup::sedov_xi0(1.4).unwrap();
    assert!(
        (b.radius - wrong).abs() > RADIUS_TOLERANCE * b.h0,
        "the gamma = 5/3 radius {wrong} fits too: the test cannot tell"
    );
}
