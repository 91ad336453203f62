//! The Brio & Wu (1988) MHD shock tube against its exact regular solution
//! (`phantom_rs_validation::mhd_riemann`, which agrees with the plateaus
//! tabulated in PHYSICS_REFERENCE §3 to 2.5%): the plateau states, the
//! positions of the contact and the slow shock, and the tensile instability
//! in the low-beta (0.13) right state.

use phantom_rs_validation::mhd_riemann::{State, brio_wu};
use sph_core::Particles;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::{MagneticVariable, MhdParams, TensileCorrection};
use sph_setup::{LatticeKind, ShockTube};

/// Largest deviation allowed from the exact states, per plateau. The two
/// either side of the slow shock carry 15%: there the Borve term's momentum
/// error (proportional to the symmetric div B, Price 2012 §II.C) holds a
/// jump in total pressure at the contact (`docs/validation.md`), 5-8% at 256
/// and barely smaller than at 128; the same run with the conservative force
/// gives them within 3% but clumps.
fn tolerance(plateau: &str) -> f64 {
    match plateau {
        "contact to slow shock" | "after the slow shock" => 0.15,
        _ => 0.05,
    }
}

/// How a Brio-Wu run is configured.
#[derive(Debug, Clone, Copy)]
struct Config {
    resolution: usize,
    kernel: KernelChoice,
    hfact: f64,
    /// The Cullen-Dehnen switch (alpha in [0, 1]) instead of alpha = 1.
    switch: bool,
    tensile: TensileCorrection,
    lattice: LatticeKind,
    /// The evolved magnetic variable.
    variable: MagneticVariable,
}

impl Config {
    /// The former defaults: M4 at hfact 1.2, constant alpha, the fcc
    /// lattice. (On the hexagonal lattice M4's lattice noise grows in the
    /// low-beta right state: median |v_y| 0.029 at 256, docs/validation.md.)
    fn default_at(resolution: usize) -> Self {
        Self {
            resolution,
            kernel: KernelChoice::CubicM4,
            hfact: 1.2,
            switch: false,
            tensile: TensileCorrection::Phantom,
            lattice: LatticeKind::ClosePacked,
            variable: MagneticVariable::BOverRho,
        }
    }

    /// PHANTOM's Brio-Wu (`setup_shock`, as run side by side on this
    /// machine kind): quintic at hfact 1.0, the Cullen-Dehnen switch.
    fn phantom_at(resolution: usize) -> Self {
        Self {
            kernel: KernelChoice::QuinticM6,
            hfact: 1.0,
            switch: true,
            lattice: LatticeKind::Hexagonal,
            ..Self::default_at(resolution)
        }
    }
}

fn run(config: Config) -> Result<Particles, sph_engine::EngineError> {
    // The jump smoothed over one left-side spacing: a sharp one launches a
    // fast compressive pulse (v_x = +0.12 at the fast front) that the exact
    // solution does not have.
    let tube = ShockTube {
        smoothing: 1.0,
        hfact: config.hfact,
        lattice: config.lattice,
        transverse_spacings: if config.kernel == KernelChoice::QuinticM6 {
            10
        } else {
            8
        },
        ..ShockTube::brio_wu(config.resolution, config.kernel)
    };
    let ic = tube.build().unwrap();
    let mut physics = Physics::new(config.kernel, EquationOfState::Adiabatic { gamma: 2.0 });
    physics.hfact = config.hfact;
    if config.switch {
        physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
    }
    physics.mhd = Some(MhdParams {
        tensile: config.tensile,
        variable: config.variable,
        ..MhdParams::default()
    });
    // PHANTOM's default divergence control: the source term, resistivity
    // and constrained cleaning.
    physics.cleaning = Some(sph_cleaning::CleaningParams::default());
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    sim.advance_to(0.1, |_| {})?;
    Ok(sim.particles().clone())
}

/// The median state on each plateau of the exact solution, one h clear of
/// the waves bounding it, with its label and the exact state.
fn plateau_medians(p: &Particles) -> Vec<(&'static str, State, State)> {
    let fluid: Vec<usize> = (0..p.len()).filter(|&i| !p.is_fixed(i)).collect();
    let exact = brio_wu().unwrap();
    exact
        .plateaus(0.1)
        .into_iter()
        .map(|(label, (x0, x1), reference)| {
            // The outer states: up to the boundary particles.
            let (x0, x1) = (x0.max(-0.5), x1.min(0.5));
            let inside: Vec<usize> = fluid
                .iter()
                .copied()
                .filter(|&i| {
                    let margin = p.smoothing_length[i];
                    p.position[i].x > x0 + margin && p.position[i].x < x1 - margin
                })
                .collect();
            assert!(!inside.is_empty(), "no particles {label}");
            let median: State = std::array::from_fn(|k| {
                let mut values: Vec<f64> = inside.iter().map(|&i| state(p, i)[k]).collect();
                values.sort_by(f64::total_cmp);
                values[values.len() / 2]
            });
            (label, median, reference)
        })
        .collect()
}

/// rho, v_x, v_y, B_y, P of a particle (the order of the exact states).
fn state(p: &Particles, i: usize) -> State {
    let rho = p.density[i];
    let b = p.magnetic().unwrap().field(i, rho);
    let u = p.thermal().unwrap().internal_energy[i];
    [
        rho,
        p.velocity[i].x,
        p.velocity[i].y,
        b.y,
        (2.0 - 1.0) * rho * u,
    ]
}

/// Where the binned density first falls through `level` in [x0, x1].
fn crossing(p: &Particles, level: f64, x0: f64, x1: f64) -> Option<f64> {
    // Bins of about a smoothing length, so each holds hundreds of particles.
    let bins = ((x1 - x0) / 0.004).round() as usize;
    let width = (x1 - x0) / bins as f64;
    let mut sums = vec![(0.0, 0usize); bins];
    for i in (0..p.len()).filter(|&i| !p.is_fixed(i)) {
        let x = p.position[i].x;
        if x >= x0 && x < x1 {
            let k = ((x - x0) / width) as usize;
            sums[k.min(bins - 1)].0 += p.density[i];
            sums[k.min(bins - 1)].1 += 1;
        }
    }
    let profile: Vec<f64> = sums.iter().map(|(s, n)| s / (*n).max(1) as f64).collect();
    profile.windows(2).enumerate().find_map(|(k, w)| {
        (w[0] >= level && w[1] < level)
            .then(|| x0 + (k as f64 + 0.5 + (w[0] - level) / (w[0] - w[1])) * width)
    })
}

/// The former default configuration (M4 at hfact 1.2, constant alpha, fcc)
/// at 256 per left half: the table in docs/validation.md. Ignored since
/// the scenes default to PHANTOM's configuration (the next tests) and
/// this one costs about 5 minutes on 2 threads: `cargo test --profile test
/// -p phantom-rs-validation --test brio_wu -- --ignored --nocapture`.
#[test]
#[ignore = "the former default configuration, about 5 minutes; run by hand"]
fn brio_wu_matches_the_reference_and_stays_free_of_clumps() {
    // PHANTOM's resolution: 256 particles across the left half.
    let p = run(Config::default_at(256)).unwrap();
    let fluid: Vec<usize> = (0..p.len()).filter(|&i| !p.is_fixed(i)).collect();
    let names = ["rho", "v_x", "v_y", "B_y", "P"];
    let exact = brio_wu().unwrap();
    for (label, median, reference) in plateau_medians(&p) {
        let tolerance = tolerance(label);
        // Relative to the value, or to 0.1 where it is ~0 (the jumps are O(1)).
        let deviation = (0..5)
            .map(|k| (median[k] - reference[k]).abs() / reference[k].abs().max(0.1))
            .fold(0.0, f64::max);
        let line: Vec<String> = (0..5)
            .map(|k| format!("{} {:.4} ({:.4})", names[k], median[k], reference[k]))
            .collect();
        eprintln!(
            "Brio-Wu {label}: {}; worst deviation from the exact state {deviation:.3} (limit {tolerance})",
            line.join(", ")
        );
        assert!(deviation < tolerance, "{label}: deviation {deviation}");
    }
    // Wave positions (density midpoints) within 2 h of the reference.
    let (contact, shock) = (exact.left_of_contact[0], exact.right_of_contact[0]);
    for (label, level, (x0, x1), expected) in [
        (
            "contact",
            0.5 * (contact + shock),
            (0.0, 0.12),
            0.1 * exact.contact_speed(),
        ),
        (
            "slow shock",
            0.5 * (shock + exact.after_slow_shock[0]),
            (0.1, 0.25),
            0.1 * exact.slow_shock_speed,
        ),
    ] {
        let x = crossing(&p, level, x0, x1).expect("the wave is there");
        let h = fluid
            .iter()
            .filter(|&&i| (p.position[i].x - x).abs() < 0.01)
            .map(|&i| p.smoothing_length[i])
            .fold(0.0, f64::max);
        eprintln!(
            "Brio-Wu {label} at x = {x:.4} (exact {expected:.4}, 2h = {:.4})",
            2.0 * h
        );
        assert!((x - expected).abs() < 2.0 * h, "{label} at {x}");
    }
    // The low-beta right state stays a smooth, quiet gas.
    let right: Vec<usize> = fluid
        .iter()
        .copied()
        .filter(|&i| p.position[i].x > 0.36 && p.position[i].x < 0.48)
        .collect();
    let n = right.len() as f64;
    let mean = right.iter().map(|&i| p.density[i]).sum::<f64>() / n;
    let spread = (right
        .iter()
        .map(|&i| (p.density[i] - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let v_y = right
        .iter()
        .map(|&i| p.velocity[i].y.abs())
        .fold(0.0, f64::max);
    eprintln!(
        "Brio-Wu right state: density spread {:.2e}, max |v_y| {v_y:.3}",
        spread / mean
    );
    assert!(spread / mean < 0.02 && v_y < 0.1);
}

/// Negative control of the tensile correction (M4, fcc, 64 per left half):
/// the conservative force clumps in the low-beta right state (max |v_y|
/// 1.03 measured; 1.9 at 128), or the run fails outright, while the same
/// run with PHANTOM's correction stays below the threshold.
#[test]
fn brio_wu_without_the_tensile_correction_clumps() {
    let right_state_v_y = |tensile: TensileCorrection| {
        let config = Config {
            tensile,
            ..Config::default_at(64)
        };
        run(config).map(|q| {
            (0..q.len())
                .filter(|&i| !q.is_fixed(i) && q.position[i].x > 0.36 && q.position[i].x < 0.48)
                .map(|i| q.velocity[i].y.abs())
                .fold(0.0, f64::max)
        })
    };
    let corrected = right_state_v_y(TensileCorrection::Phantom).unwrap();
    eprintln!("Brio-Wu with the tensile correction: max |v_y| in the right state {corrected:.3}");
    assert!(
        corrected < 0.3,
        "the corrected run clumps too (max |v_y| {corrected})"
    );
    match right_state_v_y(TensileCorrection::Never) {
        Ok(v_y) => {
            eprintln!(
                "Brio-Wu without the tensile correction: max |v_y| in the right state {v_y:.3}"
            );
            assert!(
                v_y > 0.3,
                "the uncorrected force should go unstable (max |v_y| {v_y})"
            );
        }
        Err(e) => eprintln!("Brio-Wu without the tensile correction failed: {e}"),
    }
}

/// PHANTOM's configuration at PHANTOM's 128 particles per left half, against
/// PHANTOM itself run side by side (issue 17): its contact-to-slow-shock
/// density is 5.8% below the exact state (the Borve term's momentum error,
/// Price 2012 §II.C), its v_x after the slow shock within 1.8%, its total
/// pressure P + B^2/2 jumps by +1.8% at the contact. Measured here: -2.30%,
/// +0.34% and +1.24%, and every plateau within 3.8% of the exact state
/// (the largest: v_y after the fast rarefaction). Asserted: the density no
/// worse than PHANTOM's, v_x and the total-pressure jump within 2.5%, every
/// plateau within 5% (PHYSICS_REFERENCE §3's criterion).
#[test]
fn brio_wu_in_phantoms_configuration_matches_phantom() {
    phantoms_configuration_matches_phantom(MagneticVariable::BOverRho);
}

/// The same run evolving B (Price 2012 Eq. 4) instead of PHANTOM's B/rho:
/// the same semi-discrete equations, so the same criteria hold through the
/// shocks, where d rho/dt is largest and the two time integrations differ
/// most.
#[test]
fn brio_wu_evolving_b_matches_phantom_too() {
    phantoms_configuration_matches_phantom(MagneticVariable::Field);
}

fn phantoms_configuration_matches_phantom(variable: MagneticVariable) {
    let p = run(Config {
        variable,
        ..Config::phantom_at(128)
    })
    .unwrap();
    let name = variable.name();
    let plateaus = plateau_medians(&p);
    let find = |name: &str| {
        plateaus
            .iter()
            .find(|(label, _, _)| *label == name)
            .map(|(_, median, exact)| (*median, *exact))
            .unwrap()
    };
    for (label, median, exact) in &plateaus {
        let deviation = (0..5)
            .map(|k| (median[k] - exact[k]).abs() / exact[k].abs().max(0.1))
            .fold(0.0, f64::max);
        eprintln!(
            "Brio-Wu (PHANTOM's configuration, evolving {name}) {label}: {median:.4?} (exact {exact:.4?}), worst {deviation:.3}"
        );
        assert!(deviation < 0.05, "{label}: deviation {deviation}");
    }
    let (between, exact_between) = find("contact to slow shock");
    let deficit = between[0] / exact_between[0] - 1.0;
    let (after, exact_after) = find("after the slow shock");
    let v_x = after[1] / exact_after[1] - 1.0;
    let (left, _) = find("left of the contact");
    let total = |s: &State| s[4] + 0.5 * (s[3] * s[3] + 0.75 * 0.75);
    let jump = total(&between) / total(&left) - 1.0;
    eprintln!(
        "Brio-Wu (PHANTOM's configuration, evolving {name}): density between contact and slow shock {:+.2}% \
         (PHANTOM -5.8%), v_x after the slow shock {:+.2}% (PHANTOM within 1.8%), \
         total-pressure jump at the contact {:+.2}% (PHANTOM +1.8%)",
        100.0 * deficit,
        100.0 * v_x,
        100.0 * jump
    );
    assert!(deficit.abs() <= 0.058, "density {deficit}");
    assert!(v_x.abs() < 0.025, "v_x {v_x}");
    assert!(jump.abs() < 0.025, "total pressure {jump}");
}
