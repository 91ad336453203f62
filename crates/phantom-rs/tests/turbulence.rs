//! Driven isothermal turbulence at 16^3 for a few crossing times (seconds):
//! the rms Mach number rises into the driven regime and the net momentum
//! stays at round-off (issue 8, must-show list).

use sph_engine::Simulation;
use sph_io::Scene;

#[test]
fn a_small_driven_box_reaches_the_driven_regime_with_no_net_momentum() {
    let scene = Scene::turbulence(16);
    let physics = phantom_rs::physics_from_scene(&scene);
    let ic = phantom_rs::initial_conditions(&scene).unwrap();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let crossing = 0.05;
    let mut worst_momentum: f64 = 0.0;
    let mut mach_at = Vec::new();
    for crossings in 1..=4 {
        sim.advance_to(crossings as f64 * crossing, |d| {
            let p = d.linear_momentum.length();
            // Relative to the momentum scale sum m|v| ~ M (unit mass, c_s = 1).
            worst_momentum = worst_momentum.max(p);
        })
        .unwrap();
        let p = sim.particles();
        let mass: f64 = p.mass.iter().sum();
        let mach = (p
            .mass
            .iter()
            .zip(&p.velocity)
            .map(|(m, v)| m * v.length_squared())
            .sum::<f64>()
            / mass)
            .sqrt();
        mach_at.push(mach);
    }
    eprintln!(
        "16^3 driven box: rms Mach at 1, 2, 3, 4 T: {:.2?}; largest |sum m v| {worst_momentum:.2e}; {} steps",
        mach_at,
        sim.steps()
    );
    // Driven from rest to the target Mach 10 within a crossing time or two,
    // and held there.
    assert!(
        mach_at[1..].iter().all(|&m| (6.0..14.0).contains(&m)),
        "{mach_at:?}"
    );
    assert!(worst_momentum < 1e-12 * 10.0, "{worst_momentum}");
}
