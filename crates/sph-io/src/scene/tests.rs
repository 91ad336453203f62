use super::*;
use sph_mhd::Resistivity;

#[test]
fn presets_round_trip_through_the_commented_file() {
    for name in Scene::PRESETS {
        let scene = Scene::preset(name, None).unwrap();
        let text = scene.to_commented_toml();
        let back = Scene::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        // hfact and conductivity are written resolved.
        let mut expected = scene.clone();
        expected.physics.hfact = Some(scene.physics.hfact());
        expected.physics.conductivity = Some(scene.physics.conductivity().unwrap_or(0.0));
        assert_eq!(back, expected, "{name}");
    }
}

fn error_of(text: &str) -> SceneError {
    Scene::parse(text).unwrap_err()
}

const SOD: &str = "name = \"sod\"\n[problem]\ntype = \"sod\"\nresolution = 64\n[physics]\neos = { type = \"adiabatic\", gamma = 1.4 }\n[run]\nend_time = 0.2\n";

#[test]
fn bad_scenes_name_the_key_and_line() {
    Scene::parse(SOD).unwrap();
    // Unknown key.
    let e = error_of(&SOD.replace("end_time", "end_tme"));
    assert!(
        e.to_string().contains("end_tme") && e.line == Some(8),
        "{e}"
    );
    // Wrong type.
    let e = error_of(&SOD.replace("resolution = 64", "resolution = \"many\""));
    assert_eq!(e.line, Some(4), "{e}");
    assert!(e.to_string().contains("resolution"), "{e}");
    // Impossible values.
    let e = error_of(&SOD.replace("gamma = 1.4", "gamma = -1.0"));
    assert_eq!(
        (e.key.as_str(), e.line),
        ("physics.eos.gamma", Some(6)),
        "{e}"
    );
    let e = error_of(&SOD.replace("[physics]\n", "[physics]\nhfact = 7.0\n"));
    assert_eq!((e.key.as_str(), e.line), ("physics.hfact", Some(6)), "{e}");
    let e = error_of(&SOD.replace("[run]\n", "[physics.timestep]\ncourant = 1.5\n[run]\n"));
    assert_eq!(e.key, "physics.timestep.courant", "{e}");
    assert_eq!(e.line, Some(8), "{e}");
    // Incompatible combinations.
    let e = error_of(&SOD.replace(
        "{ type = \"adiabatic\", gamma = 1.4 }",
        "{ type = \"isothermal\", sound_speed = 1.0 }",
    ));
    assert_eq!(e.key, "physics.eos", "{e}");
    let e = error_of(&SOD.replace("[physics]\n", "[physics]\nloop = \"single-loop\"\n"));
    assert_eq!((e.key.as_str(), e.line), ("physics.loop", Some(6)), "{e}");
    let e = error_of(&SOD.replace("[problem]", "[problem]\nunknown_option = 3"));
    assert!(e.to_string().contains("unknown_option"), "{e}");
    let e = error_of(&SOD.replace("type = \"sod\"", "type = \"sodd\""));
    assert!(e.to_string().contains("sodd"), "{e}");
}

#[test]
fn euler_potentials_need_a_vector_potential_and_a_constant_alpha() {
    let with_mode = |scene: &Scene, extra: &str| {
        let text = scene.to_commented_toml().replace(
            "divergence = \"cleaning\"",
            "divergence = \"euler-potentials\"",
        );
        Scene::parse(&format!("{text}{extra}"))
    };
    let field_loop = Scene::preset("field-loop", Some(8)).unwrap();
    let parsed = with_mode(&field_loop, "").unwrap();
    let params = parsed.mhd.unwrap().euler_potentials().unwrap();
    assert_eq!(params.dissipation, 1.0);
    assert_eq!(
        parsed.mhd.unwrap().params().0.resistivity,
        Resistivity::None
    );
    let tube = Scene::preset("brio-wu", Some(16)).unwrap();
    let e = with_mode(&tube, "").unwrap_err();
    assert_eq!(e.key, "mhd.divergence", "{e}");
    let switched = field_loop
        .to_commented_toml()
        .replace(
            "divergence = \"cleaning\"",
            "divergence = \"euler-potentials\"",
        )
        .replace(
            "resistivity = { type = \"constant\", alpha = 1.0 }",
            "resistivity = { type = \"tricco-price\", alpha_max = 1.0 }",
        );
    let e = Scene::parse(&switched).unwrap_err();
    assert_eq!(e.key, "mhd.resistivity", "{e}");
}

#[test]
fn a_rule_is_the_builders_and_the_scene_reports_it_at_its_line() {
    // Orszag-Tang's cells: one rule, in sph_setup::OrszagTang::validate,
    // met by the scene at the key's line.
    let scene = Scene::preset("orszag-tang", Some(6)).unwrap();
    let text = scene.to_commented_toml();
    let e = Scene::parse(&text).unwrap_err();
    let line = text
        .lines()
        .position(|l| l.starts_with("cells = 6"))
        .map(|i| i + 1);
    assert_eq!((e.key.as_str(), e.line), ("problem.cells", line), "{e}");
    let builder = sph_setup::OrszagTang {
        cells: 6,
        layers: 16,
        gamma: 5.0 / 3.0,
        hfact: 1.0,
    };
    assert!(builder.validate().is_err() && builder.build().is_err());
    assert!(
        Scene::parse(
            &Scene::preset("orszag-tang", Some(8))
                .unwrap()
                .to_commented_toml()
        )
        .is_ok()
    );
    // A side of a shock tube names its own key.
    let tube = Scene::preset("shock-tube", Some(16))
        .unwrap()
        .to_commented_toml()
        .replace("pressure = 0.1,", "pressure = -0.1,");
    let e = Scene::parse(&tube).unwrap_err();
    assert_eq!(e.key, "problem.right.pressure", "{e}");
    // A physics rule met through the builder names the physics key.
    let e = error_of(&SOD.replace("[physics]\n", "[physics]\nhfact = -1.0\n"));
    assert_eq!(e.key, "physics.hfact", "{e}");
    // A negative conductivity is refused, not read as "off".
    let e = error_of(&SOD.replace("[physics]\n", "[physics]\nconductivity = -1.0\n"));
    assert_eq!(
        (e.key.as_str(), e.line),
        ("physics.conductivity", Some(6)),
        "{e}"
    );
}

#[test]
fn every_key_written_is_documented_by_its_owner() {
    for name in Scene::PRESETS {
        let text = Scene::preset(name, None).unwrap().to_commented_toml();
        for line in text.lines() {
            let is_key = !line.starts_with('#') && !line.starts_with('[') && line.contains(" = ");
            assert!(
                !is_key || line.contains("  # "),
                "{name}: `{line}` has no doc"
            );
        }
    }
}

#[test]
fn every_key_is_checked_whether_or_not_the_physics_uses_it() {
    let orszag_tang = Scene::preset("orszag-tang", Some(16))
        .unwrap()
        .to_commented_toml();
    let bad_alpha = |text: &str| {
        text.replace(
            "resistivity = { type = \"constant\", alpha = 1.0 }",
            "resistivity = { type = \"constant\", alpha = -1.0 }",
        )
    };
    // A resistivity the mode turns off, and one the potentials take over.
    for mode in ["source-term", "euler-potentials"] {
        let text = bad_alpha(&orszag_tang).replace(
            "divergence = \"cleaning\"",
            &format!("divergence = \"{mode}\""),
        );
        let e = Scene::parse(&text).unwrap_err();
        let line = text
            .lines()
            .position(|l| l.starts_with("resistivity"))
            .map(|i| i + 1);
        assert_eq!(
            (e.key.as_str(), e.line),
            ("mhd.resistivity.alpha", line),
            "{mode}: {e}"
        );
    }
    // Cleaning parameters with cleaning off.
    let text = orszag_tang
        .replace("divergence = \"cleaning\"", "divergence = \"resistivity\"")
        .replace("sigma = 1.0", "sigma = 5.0");
    assert_eq!(Scene::parse(&text).unwrap_err().key, "mhd.cleaning.sigma");
    // A uniform gas's internal energy with an isothermal gas.
    let uniform = Scene::preset("uniform", Some(8))
        .unwrap()
        .to_commented_toml();
    let e = Scene::parse(&uniform.replace("internal_energy = 1.0", "internal_energy = -1.0"))
        .unwrap_err();
    assert_eq!(e.key, "problem.internal_energy", "{e}");
    // A lattice that cannot tile the box, refused by the builder's check.
    let e = Scene::parse(&uniform.replace("lattice = \"cubic\"", "lattice = \"hexagonal\""))
        .unwrap_err();
    assert_eq!(e.key, "problem.lattice", "{e}");
    // The run's own rule is the one reported for the end time.
    let e = error_of(&SOD.replace("end_time = 0.2", "end_time = -1.0"));
    assert_eq!(e.key, "run.end_time", "{e}");
    assert!(e.message.contains("finite and positive"), "{e}");
}

/// `[mhd] variable = "auto"` evolves B exactly where the single loop then
/// runs (an isothermal box on global steps), and B/rho where two passes run
/// anyway (individual steps, the scenes' default; or B/rho asked for); an
/// explicit single loop with B/rho is refused at the variable's key.
#[test]
fn the_magnetic_variable_follows_the_loop_form() {
    use sph_core::MagneticVariable;
    use sph_engine::{LoopForm, MagneticVariableChoice, TimestepChoice};
    let mut scene = Scene::preset("turbulence", Some(8)).unwrap();
    scene.mhd = Some(MhdSection::default());
    let resolved = |scene: &Scene| {
        let physics = scene.physics();
        (physics.mhd.unwrap().variable, physics.loop_form)
    };
    assert_eq!(
        resolved(&scene),
        (MagneticVariable::BOverRho, LoopForm::TwoPass),
        "individual steps (auto) run two passes"
    );
    scene.run.timesteps = TimestepChoice::Global;
    assert_eq!(
        resolved(&scene),
        (MagneticVariable::Field, LoopForm::SingleLoop)
    );
    scene.mhd.as_mut().unwrap().variable = MagneticVariableChoice::BOverRho;
    assert_eq!(
        resolved(&scene),
        (MagneticVariable::BOverRho, LoopForm::TwoPass)
    );
    // B asked for with two passes is B with two passes.
    scene.mhd.as_mut().unwrap().variable = MagneticVariableChoice::B;
    scene.physics.loop_form = sph_engine::LoopChoice::TwoPass;
    assert_eq!(
        resolved(&scene),
        (MagneticVariable::Field, LoopForm::TwoPass)
    );
    // The single loop with B/rho, named: refused at mhd.variable's line.
    scene.mhd.as_mut().unwrap().variable = MagneticVariableChoice::BOverRho;
    scene.physics.loop_form = sph_engine::LoopChoice::SingleLoop;
    let text = scene.to_commented_toml();
    let e = Scene::parse(&text).unwrap_err();
    let line = text
        .lines()
        .position(|l| l.starts_with("variable = \"b-over-rho\""))
        .map(|i| i + 1);
    assert_eq!((e.key.as_str(), e.line), ("mhd.variable", line), "{e}");
}

#[test]
fn units_convert_once_and_a_bad_unit_is_named_at_its_line() {
    use sph_core::units::{GRAVITATIONAL_CONSTANT_CGS, SOLAR_MASS_G};
    let text = format!("{SOD}[units]\nlength = \"4e16 cm\"\nmass = \"1 msun\"\n");
    let scene = Scene::parse(&text).unwrap();
    let u = scene.code_units();
    assert_eq!((u.length_cm, u.mass_g), (4e16, SOLAR_MASS_G));
    // G = 1 in code units: t^2 = L^3 / (G M).
    let g_code = GRAVITATIONAL_CONSTANT_CGS * u.mass_g * u.time_s.powi(2) / u.length_cm.powi(3);
    assert!((g_code - 1.0).abs() < 1e-12, "{g_code}");
    let numbers = Scene::parse(&format!("{SOD}[units]\nlength = 3.0e18\nmass = 2e33\n")).unwrap();
    assert_eq!(numbers.code_units().length_cm, 3.0e18);
    let e = error_of(&text.replace("4e16 cm", "4e16 furlongs"));
    assert_eq!((e.key.as_str(), e.line), ("units.length", Some(10)), "{e}");
    assert!(e.to_string().contains("furlongs"), "{e}");
    let back = Scene::parse(&scene.to_commented_toml()).unwrap();
    assert_eq!(back.units, scene.units);
    // No [units]: every unit 1.
    assert_eq!(
        Scene::parse(SOD).unwrap().code_units(),
        sph_core::units::CodeUnits::default()
    );
}

#[test]
fn a_barotropic_gas_is_read_and_its_rules_named() {
    let uniform = "name = \"u\"\n[problem]\ntype = \"uniform\"\ncells = 8\n[physics]\neos = { type = \"barotropic\", sound_speed = 1.0, critical_densities = [1.0, 10.0, 100.0], gammas = [1.4, 1.1, 1.6666666666666667] }\n[run]\nend_time = 0.1\n";
    let scene = Scene::parse(uniform).unwrap();
    assert!(!scene.physics.eos.evolves_energy());
    let e = error_of(&uniform.replace("gammas = [1.4", "gammas = [0.4"));
    assert_eq!(
        (e.key.as_str(), e.line),
        ("physics.eos.gammas", Some(6)),
        "{e}"
    );
    let e = error_of(&uniform.replace("[1.0, 10.0, 100.0]", "[1.0, 0.5, 100.0]"));
    assert_eq!(e.key, "physics.eos.critical_densities", "{e}");
}

/// `[sinks]` is read into the physics, written back with every key by the
/// commented file, and a bad value is named with its key and line.
#[test]
fn a_sinks_section_is_read_written_and_checked() {
    let text = Scene::preset("evrard", Some(500))
        .unwrap()
        .to_commented_toml()
        + "\n[sinks]\ndensity_threshold = 100.0\naccretion_radius = 0.02\n";
    let scene = Scene::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let sinks = scene.physics().sinks.expect("[sinks] read");
    assert_eq!(sinks.density_threshold, Some(100.0));
    assert_eq!(sinks.accretion_radius, 0.02);
    assert_eq!(sinks.unconditional_fraction, 0.8);
    let written = scene.to_commented_toml();
    assert!(written.contains("unconditional_fraction"), "{written}");
    assert_eq!(Scene::parse(&written).unwrap(), scene);
    let bad = text.replace(
        "accretion_radius = 0.02\n",
        "accretion_radius = 0.02\nunconditional_fraction = 2.0\n",
    );
    let e = error_of(&bad);
    let line = bad
        .lines()
        .position(|l| l.starts_with("unconditional_fraction"))
        .unwrap()
        + 1;
    assert_eq!(
        (e.key.as_str(), e.line),
        ("sinks.unconditional_fraction", Some(line)),
        "{e}"
    );
}
