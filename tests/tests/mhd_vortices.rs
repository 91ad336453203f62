//! Orszag-Tang (t = 1) and the MHD rotor (t = 0.15) at low resolution, with
//! the source term and resistivity alone (Burzle et al.) and with
//! constrained cleaning added (Tricco & Price 2012): both run to completion
//! with no NaN, below PHANTOM's abort thresholds, and cleaning lowers the
//! mean h|div B|/|B| (PHYSICS_REFERENCE §5).

use sph_cleaning::CleaningParams;
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_mhd::MhdParams;
use sph_setup::{InitialConditions, MhdRotor, OrszagTang};

/// (time-mean of the mean h|div B|/|B|, its largest value, largest max,
/// |dp|/sum m|v|, dE/E).
fn run(
    label: &str,
    ic: InitialConditions,
    gamma: f64,
    t_end: f64,
    cleaning: Option<CleaningParams>,
) -> (f64, f64, f64, f64, f64) {
    let mut physics = Physics::new(KernelChoice::CubicM4, EquationOfState::Adiabatic { gamma });
    physics.mhd = Some(MhdParams::default());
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
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    let last = history.last().unwrap();
    let magnetic: Vec<_> = history.iter().skip(1).filter_map(|d| d.magnetic).collect();
    let mean = magnetic.iter().map(|m| m.div_b_mean).sum::<f64>() / magnetic.len() as f64;
    let worst_mean = magnetic.iter().map(|m| m.div_b_mean).fold(0.0, f64::max);
    let worst_max = magnetic.iter().map(|m| m.div_b_max).fold(0.0, f64::max);
    let momentum = (last.linear_momentum - history[0].linear_momentum).length() / scale;
    let energy = (last.total_energy - history[0].total_energy) / history[0].total_energy;
    eprintln!(
        "{label}: {} particles, {} steps, {:.1} s; h|div B|/|B|: time-mean {mean:.3e}, largest mean {worst_mean:.3e}, largest max {worst_max:.3e}; |dp|/sum m|v| = {momentum:.2e}; dE/E = {energy:.2e}",
        sim.particles().len(),
        sim.steps(),
        start.elapsed().as_secs_f64()
    );
    assert!(last.magnetic.is_some_and(|m| m.energy.is_finite()));
    // PHANTOM's abort thresholds (checkconserved.f90).
    assert!(
        worst_mean < 0.1 && worst_max < 100.0,
        "{label}: divergence blew up"
    );
    (mean, worst_mean, worst_max, momentum, energy)
}

fn compare(label: &str, build: impl Fn() -> InitialConditions, gamma: f64, t_end: f64) {
    let resistive = run(
        &format!("{label}, resistivity"),
        build(),
        gamma,
        t_end,
        None,
    );
    let cleaned = run(
        &format!("{label}, cleaning"),
        build(),
        gamma,
        t_end,
        Some(CleaningParams::default()),
    );
    eprintln!(
        "{label}: cleaning lowers the time-mean divergence error {:.1}x and the momentum error {:.1}x",
        resistive.0 / cleaned.0,
        resistive.3 / cleaned.3.max(1e-300)
    );
    // Cleaning lowers the error. At these resolutions it does so by 1.3-2x,
    // not the 5x and the 1e-2 ceiling of Tricco & Price (2012) at 512^2:
    // see docs/validation.md (open in the cleaning issue).
    assert!(
        cleaned.0 < resistive.0,
        "{label}: cleaning did not lower the error"
    );
}

#[test]
fn orszag_tang_with_and_without_cleaning() {
    let build = || {
        OrszagTang {
            cells: 32,
            layers: 16,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        }
        .build()
        .unwrap()
    };
    compare("Orszag-Tang 32^2 x 16, t = 1", build, 5.0 / 3.0, 1.0);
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
