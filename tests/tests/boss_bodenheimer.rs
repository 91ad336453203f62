//! Boss & Bodenheimer's (1979) rotating cloud, the preset
//! (`phantom-rs setup boss-bodenheimer`): its initial state has the
//! published energy ratios, alpha = E_therm/|E_grav| = 0.26 and beta =
//! E_rot/|E_grav| = 0.16 (Boss & Bodenheimer 1979; Bate & Burkert 1997),
//! and its free-fall time is 1.08e12 s.

use sph_engine::Simulation;
use sph_io::scene::Scene;

/// With 4664 particles: the gravitational energy within 1% of -3/5 G
/// M^2/R (the kernel-softened sum of a lattice sphere; measured -0.45%),
/// beta = E_kin/|E_grav| and alpha = (3/2) M c_s^2 / |E_grav| (PHANTOM's
/// thermal energy of an isothermal gas, as the sink checks count it)
/// within 1.5% of 0.16 and 0.26 (measured 0.1607 and 0.2607), the m = 2 perturbation present
/// (2 <cos 2 phi> = A = 0.1 to 1e-3), no internal energy array (the gas
/// is barotropic), and t_ff = sqrt(3 pi / (32 G rho_0)) = 1.08e12 s in
/// the scene's units (to 1%, the published 1.08e12 s quoted to three
/// figures).
#[test]
fn the_preset_has_the_published_energy_ratios() {
    let scene = Scene::preset("boss-bodenheimer", Some(5000)).unwrap();
    let physics = scene.physics();
    assert!(physics.gravity.is_some() && physics.sinks.is_some());
    let ic = scene.problem.build(&scene.setup_physics()).unwrap();
    let sim = Simulation::new(ic.domain, ic.particles, physics.clone()).unwrap();
    let d = sim.diagnostics();
    let w = d.gravitational_energy.unwrap();
    let p = sim.particles();
    assert!(p.thermal().is_none());
    let mass: f64 = p.mass.iter().sum();
    let sound = physics.eos.state(1e-3, 0.0).sound_speed;
    let alpha = 1.5 * mass * sound * sound / w.abs();
    let beta = d.kinetic_energy / w.abs();
    let amplitude = 2.0
        * p.position
            .iter()
            .map(|x| (2.0 * x.y.atan2(x.x)).cos())
            .sum::<f64>()
        / p.len() as f64;
    let units = scene.code_units();
    let rho0 = 3.0 / (4.0 * std::f64::consts::PI) * units.density_cgs();
    let t_ff = (3.0 * std::f64::consts::PI
        / (32.0 * sph_core::units::GRAVITATIONAL_CONSTANT_CGS * rho0))
        .sqrt();
    println!(
        "Boss-Bodenheimer, N = {}: W = {w:.4} (-3/5: {:+.2e}), alpha {alpha:.4}, beta {beta:.4}, A {amplitude:.4}, rho_0 {rho0:.3e} g/cm^3, t_ff {t_ff:.4e} s",
        p.len(),
        w / -0.6 - 1.0
    );
    assert!((w / -0.6 - 1.0).abs() < 0.01, "W = {w}");
    assert!((alpha / 0.26 - 1.0).abs() < 0.015, "alpha = {alpha}");
    assert!((beta / 0.16 - 1.0).abs() < 0.015, "beta = {beta}");
    assert!((amplitude - 0.1).abs() < 1e-3, "A = {amplitude}");
    assert!((t_ff / 1.08e12 - 1.0).abs() < 0.01, "t_ff = {t_ff:e} s");
}
