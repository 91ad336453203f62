//! Scene presets through `physics_from_scene` and `initial_conditions` into
//! a running simulation, for the paths only a scene takes.

use sph_engine::Simulation;
use sph_io::Scene;
use sph_io::scene::DivergenceControl;

/// `divergence = "euler-potentials"` on the field loop: the particles carry
/// the potentials, B is derived from them (|B| = A0 inside the loop, 0 far
/// outside) and the run keeps it.
#[test]
fn a_field_loop_scene_runs_on_euler_potentials() {
    let mut scene = Scene::preset("field-loop", Some(16)).unwrap();
    if let Some(m) = scene.mhd.as_mut() {
        m.divergence = DivergenceControl::EulerPotentials;
    }
    let physics = phantom_rs::physics_from_scene(&scene);
    assert!(physics.euler_potentials.is_some() && physics.cleaning.is_none());
    let ic = phantom_rs::initial_conditions(&scene).unwrap();
    assert!(ic.particles.euler_potentials().is_some());
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let e0 = sim.diagnostics().magnetic.unwrap().energy;
    sim.advance_to(0.2, |_| {}).unwrap();
    let p = sim.particles();
    let m = p.magnetic().unwrap();
    let (mut inside, mut outside) = (Vec::new(), Vec::new());
    for i in 0..p.len() {
        // Where the loop is now (it moves at (2, 1, 0)): well inside or out.
        let centre = sph_core::Vec3::new(0.4, 0.2, p.position[i].z);
        let r = sim.domain().separation(p.position[i], centre).length();
        let b = (m.b_over_rho[i] * p.density[i]).length();
        if r > 0.1 && r < 0.2 {
            inside.push(b);
        } else if r > 0.45 {
            outside.push(b);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        (mean(&inside) / 1e-3 - 1.0).abs() < 0.05,
        "{}",
        mean(&inside)
    );
    assert!(mean(&outside) < 1e-6, "{}", mean(&outside));
    let e1 = sim.diagnostics().magnetic.unwrap().energy;
    assert!((e1 / e0 - 1.0).abs() < 0.01, "{e1} vs {e0}");
}
