//! Scene presets through `Scene::physics` and `initial_conditions` into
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
    let physics = scene.physics();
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
        let b = (m.field(i, p.density[i])).length();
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

/// `[external]` in a scene: the module's own section reaches the engine
/// (`epot` in the diagnostics, in the total energy), its rules name the
/// dotted key and its line, and the commented scene `setup` writes holds
/// it with each key's doc and reads back the same.
#[test]
fn an_external_potential_section_reaches_the_run() {
    let mut scene = Scene::preset("uniform", Some(8)).unwrap();
    scene.run.end_time = 1e-3;
    scene.external = Some(sph_external::ExternalPotential::PointMass {
        mass: 0.5,
        softening: 0.1,
        position: [0.0; 3],
    });
    let text = scene.to_commented_toml();
    assert!(
        text.contains("[external]\ntype = \"point-mass\"  # point-mass"),
        "{text}"
    );
    assert!(
        text.contains("softening = 0.1  # Plummer softening"),
        "{text}"
    );
    // (The writer spells out the defaults, so compare the section.)
    assert_eq!(Scene::parse(&text).unwrap().external, scene.external);
    let bad = text.replace("mass = 0.5", "mass = -0.5");
    let error = Scene::parse(&bad).unwrap_err();
    assert_eq!(error.key, "external.mass");
    let line = bad
        .lines()
        .position(|l| l.starts_with("mass = -0.5"))
        .unwrap()
        + 1;
    assert_eq!(error.line, Some(line), "{error}");
    let physics = scene.physics();
    let ic = phantom_rs::initial_conditions(&scene).unwrap();
    let sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let d = sim.diagnostics();
    let w = d.potential_energy.expect("epot with an external potential");
    assert!(w < 0.0, "a point mass binds: {w}");
    assert!((d.total_energy - (d.kinetic_energy + d.thermal_energy + w)).abs() < 1e-12);
    assert!(d.column_names().contains(&"epot"));
}

/// `[run] timesteps = "individual"` reaches the engine (auto picks the
/// two-pass form it needs), the `.ev` file gains the bins' columns and has
/// rows only where every particle is at the same time (one per block of
/// max_dt here), and the single loop with it is refused at `physics.loop`.
#[test]
fn individual_timesteps_run_from_a_scene() {
    let dir = std::env::temp_dir().join(format!("phantom-rs-individual-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut scene = Scene::preset("sedov", Some(12)).unwrap();
    scene.run.end_time = 0.02;
    scene.run.max_dt = Some(0.01);
    scene.run.timesteps = sph_engine::TimestepChoice::Individual;
    assert_eq!(scene.physics().loop_form, sph_engine::LoopForm::TwoPass);
    let summary = phantom_rs::run_scene(&scene, &phantom_rs::RunOptions::quiet(&dir)).unwrap();
    assert!((summary.time - 0.02).abs() < 1e-12);
    let ev = std::fs::read_to_string(&summary.ev_path).unwrap();
    let header = ev.lines().next().unwrap();
    assert!(
        header.contains("updates") && header.contains("bin_max"),
        "{header}"
    );
    let rows: Vec<&str> = ev.lines().filter(|l| !l.starts_with('#')).collect();
    // t = 0 and the two block ends, though the blast took more substeps.
    assert_eq!(rows.len(), 3, "{ev}");
    assert!(summary.steps > 2, "{}", summary.steps);
    std::fs::remove_dir_all(&dir).unwrap();

    let text = scene
        .to_commented_toml()
        .replace("loop = \"auto\"", "loop = \"single-loop\"");
    let err = Scene::parse(&text).unwrap_err();
    assert!(err.to_string().contains("physics.loop"), "{err}");
}

/// `[run] timesteps` defaults to `auto`: individual steps (with the pair
/// Courant signal speed, PHANTOM's limits) wherever the physics supports
/// them (Euler potentials too), global ones with a single loop asked for
/// by name; asked for by name there, individual steps are refused at the
/// key at fault.
#[test]
fn timesteps_are_individual_by_default_where_the_physics_supports_them() {
    use sph_engine::Timesteps;
    use sph_hydro::timestep::CourantSignal;
    for scene in [
        Scene::preset("sedov", Some(8)).unwrap(),
        Scene::preset("orszag-tang", Some(16)).unwrap(),
        Scene::turbulence(16),
    ] {
        assert_eq!(scene.run.timesteps, sph_engine::TimestepChoice::Auto);
        let physics = scene.physics();
        assert_eq!(
            physics.timesteps,
            Timesteps::Individual,
            "{:?}",
            scene.problem
        );
        assert_eq!(physics.courant_signal(), CourantSignal::Pair);
        assert_eq!(physics.loop_form, sph_engine::LoopForm::TwoPass);
    }
    let field_loop = Scene::preset("field-loop", Some(8))
        .unwrap()
        .to_commented_toml();
    let euler = field_loop.replace(
        "divergence = \"cleaning\"",
        "divergence = \"euler-potentials\"",
    );
    assert_ne!(euler, field_loop, "the preset cleans its field");
    let single = Scene::preset("sedov", Some(8))
        .unwrap()
        .to_commented_toml()
        .replace("conductivity = 1.0", "conductivity = 0.0")
        .replace("loop = \"auto\"", "loop = \"single-loop\"");
    let physics = Scene::parse(&euler).unwrap().physics();
    assert!(physics.euler_potentials.is_some());
    assert_eq!(physics.timesteps, Timesteps::Individual);
    let physics = Scene::parse(&single).unwrap().physics();
    assert_eq!(physics.timesteps, Timesteps::Global);
    assert_eq!(physics.courant_signal(), CourantSignal::Own);
    let asked = single.replace("timesteps = \"auto\"", "timesteps = \"individual\"");
    assert_ne!(asked, single);
    let err = Scene::parse(&asked).unwrap_err();
    assert!(err.to_string().contains("physics.loop"), "{err}");
}
