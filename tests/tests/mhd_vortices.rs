//! Orszag-Tang (t = 1) and the MHD rotor (t = 0.15) at low resolution, with
//! the source term and resistivity alone (Burzle et al.) and with
//! constrained cleaning added (Tricco & Price 2012): both run to completion
//! with no NaN, below PHANTOM's abort thresholds, and cleaning lowers the
//! mean h|div B|/|B| (PHYSICS_REFERENCE §5), and, with the lattice's point
//! symmetry broken by a jitter, the momentum error of the source term.

use sph_cleaning::CleaningParams;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_io::scene::{DivergenceControl, MhdSection};
use sph_kernels::KernelChoice;
use sph_setup::{InitialConditions, MhdRotor, OrszagTang};

/// What one run measured.
#[derive(Debug, Clone, Copy)]
struct Measured {
    /// Time-mean of the mean h|div B|/|B|.
    mean: f64,
    /// Its largest value.
    worst_mean: f64,
    /// The largest max h|div B|/|B|.
    worst_max: f64,
    /// |p(t_end) - p(0)| / sum m|v(0)|.
    momentum: f64,
    /// The largest |p(t) - p(0)| / sum m|v(0)| over the run.
    worst_momentum: f64,
    /// (E(t_end) - E(0)) / E(0), E without the psi energy.
    energy: f64,
    steps: u64,
    wall_seconds: f64,
}

/// One run to `t_end`; an engine error (a run the mode cannot carry to the
/// end) comes back as its message.
fn run(
    label: &str,
    ic: InitialConditions,
    gamma: f64,
    t_end: f64,
    mhd: MhdSection,
) -> Result<Measured, String> {
    let rotor = label.starts_with("MHD rotor");
    let mut physics = Physics::new(KernelChoice::CubicM4, EquationOfState::Adiabatic { gamma });
    physics.euler_potentials = mhd.euler_potentials().map(|mut e| {
        if rotor {
            e.background[0] = MhdRotor::potential_background();
        }
        e
    });
    let (mhd, cleaning) = mhd.params();
    physics.mhd = Some(mhd);
    physics.cleaning = cleaning;
    let start = std::time::Instant::now();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let scale: f64 = sim
        .particles()
        .mass
        .iter()
        .zip(&sim.particles().velocity)
        .map(|(m, v)| m * v.length())
        .sum();
    let mut history = vec![sim.diagnostics()];
    sim.advance_to(t_end, |d| history.push(*d))
        .map_err(|e| format!("stopped at t = {:.3}: {e}", sim.time()))?;
    let last = history.last().unwrap();
    let magnetic: Vec<_> = history.iter().skip(1).filter_map(|d| d.magnetic).collect();
    let mean = magnetic.iter().map(|m| m.div_b_mean).sum::<f64>() / magnetic.len() as f64;
    let worst_mean = magnetic.iter().map(|m| m.div_b_mean).fold(0.0, f64::max);
    let worst_max = magnetic.iter().map(|m| m.div_b_max).fold(0.0, f64::max);
    let drift = |d: &sph_engine::Diagnostics| {
        (d.linear_momentum - history[0].linear_momentum).length() / scale
    };
    let momentum = drift(last);
    let worst_momentum = history.iter().map(drift).fold(0.0, f64::max);
    let energy = (last.total_energy - history[0].total_energy) / history[0].total_energy;
    let wall_seconds = start.elapsed().as_secs_f64();
    eprintln!(
        "{label}: {} particles, {} steps, {:.1} s; h|div B|/|B|: time-mean {mean:.3e}, largest mean {worst_mean:.3e}, largest max {worst_max:.3e}; |dp|/sum m|v| = {momentum:.2e} (largest {worst_momentum:.2e}); dE/E = {energy:.2e}",
        sim.particles().len(),
        sim.steps(),
        wall_seconds
    );
    assert!(last.magnetic.is_some_and(|m| m.energy.is_finite()));
    Ok(Measured {
        mean,
        worst_mean,
        worst_max,
        momentum,
        worst_momentum,
        energy,
        steps: sim.steps(),
        wall_seconds,
    })
}

fn mode(divergence: DivergenceControl) -> MhdSection {
    MhdSection {
        divergence,
        ..MhdSection::default()
    }
}

fn compare(label: &str, build: impl Fn() -> InitialConditions, gamma: f64, t_end: f64) {
    let resistive = run(
        &format!("{label}, resistivity"),
        build(),
        gamma,
        t_end,
        mode(DivergenceControl::Resistivity),
    )
    .unwrap_or_else(|e| panic!("{label}, resistivity: {e}"));
    let cleaned = run(
        &format!("{label}, cleaning"),
        build(),
        gamma,
        t_end,
        mode(DivergenceControl::Cleaning),
    )
    .unwrap_or_else(|e| panic!("{label}, cleaning: {e}"));
    // PHANTOM's abort thresholds (checkconserved.f90).
    for (m, mode) in [(&resistive, "resistivity"), (&cleaned, "cleaning")] {
        assert!(
            m.worst_mean < 0.1 && m.worst_max < 100.0,
            "{label}, {mode}: divergence blew up"
        );
    }
    eprintln!(
        "{label}: cleaning lowers the time-mean divergence error {:.1}x and the momentum error {:.1}x",
        resistive.mean / cleaned.mean,
        resistive.momentum / cleaned.momentum.max(1e-300)
    );
    // Cleaning lowers the error. At these resolutions it does so by 1.3-2x,
    // not the 5x and the 1e-2 ceiling of Tricco & Price (2012) at 512^2:
    // see docs/validation.md (open in the cleaning issue).
    assert!(
        cleaned.mean < resistive.mean,
        "{label}: cleaning did not lower the error"
    );
}

/// Orszag-Tang at 32^2 x 16 (16384 particles), M4 at hfact 1.2.
const ORSZAG_TANG_32: OrszagTang = OrszagTang {
    cells: 32,
    layers: 16,
    gamma: 5.0 / 3.0,
    hfact: 1.2,
};

/// Orszag-Tang on the lattice itself is a row of `divergence_mode_table`
/// below (ignored, with its ordering asserted): on the lattice the
/// problem's point symmetry cancels the source term's momentum error, so
/// the jittered run here checks strictly more (the divergence error and
/// the momentum error both lower with cleaning) for the same cost.
///
/// The momentum error, the price of the Borve source term (Price 2012
/// Eq. 10: its net force is -sum_a m_a f(beta_a) B_a (div B)_a / rho_a, not
/// zero unless div B is), is lower with cleaning. On the lattice both
/// problems are point-symmetric and that net force cancels to round-off in
/// every mode; a jitter of 0.1 spacings breaks the symmetry. Measured
/// (32^2 x 16, t = 1): time-mean h|div B|/|B| 3.65e-2 (resistivity) vs
/// 1.76e-2 (cleaning); |dp|/sum m|v| at t = 1 4.3e-4 vs 1.9e-4, largest
/// over the run 4.3e-4 vs 3.5e-4.
#[test]
fn jittered_orszag_tang_momentum_error_is_lower_with_cleaning() {
    let build = || ORSZAG_TANG_32.build_jittered(0.1, 11).unwrap();
    let label = "Orszag-Tang 32^2 x 16 jittered 0.1, t = 1";
    let [resistive, cleaned] = [DivergenceControl::Resistivity, DivergenceControl::Cleaning]
        .map(|d| run(&format!("{label}, {d:?}"), build(), 5.0 / 3.0, 1.0, mode(d)).unwrap());
    eprintln!(
        "{label}: cleaning lowers the divergence error {:.1}x, the momentum error at t = 1 {:.1}x and its largest value {:.2}x",
        resistive.mean / cleaned.mean,
        resistive.momentum / cleaned.momentum,
        resistive.worst_momentum / cleaned.worst_momentum
    );
    // PHANTOM's abort thresholds (checkconserved.f90).
    for m in [&resistive, &cleaned] {
        assert!(
            m.worst_mean < 0.1 && m.worst_max < 100.0,
            "{label}: divergence blew up"
        );
    }
    // Far above round-off (the lattice runs give 1e-15 to 1e-14): the
    // source term's error is what is measured.
    assert!(resistive.momentum > 1e-5 && cleaned.worst_momentum > 1e-5);
    assert!(cleaned.mean < resistive.mean);
    assert!(cleaned.momentum < resistive.momentum);
    assert!(cleaned.worst_momentum < resistive.worst_momentum);
}

#[test]
fn mhd_rotor_with_and_without_cleaning() {
    let build = || {
        MhdRotor {
            cells: 48,
            layers: 6,
            gamma: 1.4,
            hfact: 1.2,
        }
        .build()
        .unwrap()
    };
    compare("MHD rotor 48^2 x 6, t = 0.15", build, 1.4, 0.15);
}

/// The tables of docs/validation.md: every `divergence` mode (and cleaning
/// with overclean 2) on the three problems. About 7 minutes on 2 cores, so not
/// part of `cargo xtask test`:
/// `cargo test --profile test -p phantom-rs-validation --test mhd_vortices -- --ignored --nocapture`.
/// It asserts the tables' key ordering in the time-mean divergence error
/// on every problem: each mechanism lowers it (none > source term >
/// resistivity > cleaning) and overcleaning lowers it further.
#[test]
#[ignore = "about 7 minutes; prints and checks the divergence-mode tables of docs/validation.md"]
fn divergence_mode_table() {
    use DivergenceControl as D;
    let modes = [
        ("none", mode(D::None)),
        ("source-term", mode(D::SourceTerm)),
        ("resistivity", mode(D::Resistivity)),
        (
            "cleaning, no resistivity",
            MhdSection {
                resistivity: sph_mhd::Resistivity::None,
                ..mode(D::Cleaning)
            },
        ),
        ("cleaning", mode(D::Cleaning)),
        (
            "cleaning, overclean 2",
            MhdSection {
                cleaning: CleaningParams {
                    overclean: 2.0,
                    ..CleaningParams::default()
                },
                ..mode(D::Cleaning)
            },
        ),
        ("cleaning-nonconjugate", mode(D::CleaningNonconjugate)),
        ("euler-potentials", mode(D::EulerPotentials)),
    ];
    type Problem = (&'static str, Box<dyn Fn() -> InitialConditions>, f64, f64);
    let orszag_tang = ORSZAG_TANG_32;
    let problems: [Problem; 3] = [
        (
            "Orszag-Tang 32^2 x 16, t = 1",
            Box::new(move || orszag_tang.build().unwrap()),
            5.0 / 3.0,
            1.0,
        ),
        (
            "Orszag-Tang 32^2 x 16, lattice jittered by 0.1 spacings, t = 1",
            Box::new(move || orszag_tang.build_jittered(0.1, 11).unwrap()),
            5.0 / 3.0,
            1.0,
        ),
        (
            "MHD rotor 48^2 x 6, t = 0.15",
            Box::new(|| {
                MhdRotor {
                    cells: 48,
                    layers: 6,
                    gamma: 1.4,
                    hfact: 1.2,
                }
                .build()
                .unwrap()
            }),
            1.4,
            0.15,
        ),
    ];
    let mut table = String::new();
    let mut disordered = Vec::new();
    for (problem, build, gamma, t_end) in &problems {
        let mut means: Vec<(&str, f64)> = Vec::new();
        table += &format!(
            "\n{problem}\n\n| mode | time-mean <h|div B|/|B|> | largest mean | largest max | momentum error (largest) | energy error | steps | wall s |\n|---|---|---|---|---|---|---|---|\n"
        );
        for (name, section) in &modes {
            let euler = section.divergence == D::EulerPotentials;
            let ic = match (euler, problem.starts_with("Orszag")) {
                (true, true) => {
                    sph_setup::with_planar_potentials(build(), OrszagTang::vector_potential)
                }
                (true, false) => sph_setup::with_planar_potentials(build(), |_| 0.0),
                _ => build(),
            };
            table += &match run(&format!("{problem}, {name}"), ic, *gamma, *t_end, *section) {
                Ok(m) => {
                    means.push((name, m.mean));
                    format!(
                        "| {name} | {:.2e} | {:.2e} | {:.2e} | {:.1e} ({:.1e}) | {:.1e} | {} | {:.1} |\n",
                        m.mean,
                        m.worst_mean,
                        m.worst_max,
                        m.momentum,
                        m.worst_momentum,
                        m.energy,
                        m.steps,
                        m.wall_seconds
                    )
                }
                Err(e) => format!("| {name} | {e} | | | | | | |\n"),
            };
        }
        // A mode that stopped (the rotor without control) has no entry.
        let mean = |name: &str| means.iter().find(|(n, _)| *n == name).map(|(_, m)| *m);
        let ladder = [
            "none",
            "source-term",
            "resistivity",
            "cleaning",
            "cleaning, overclean 2",
        ];
        for pair in ladder.windows(2) {
            if let (Some(worse), Some(better)) = (mean(pair[0]), mean(pair[1]))
                && better >= worse
            {
                disordered.push(format!(
                    "{problem}: {} {better:.2e} >= {} {worse:.2e}",
                    pair[1], pair[0]
                ));
            }
        }
    }
    println!("{table}");
    assert!(disordered.is_empty(), "{disordered:#?}");
}
