//! Orszag-Tang (t = 1) and the MHD rotor (t = 0.15) run to completion at
//! low resolution with no NaN; the divergence error and the momentum error
//! are printed for the record (the cleaning issue lowers them).

use sph_engine::{Diagnostics, Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_kernels::KernelChoice;
use sph_mhd::MhdParams;
use sph_setup::{InitialConditions, MhdRotor, OrszagTang};

fn run(label: &str, ic: InitialConditions, gamma: f64, t_end: f64) -> Vec<Diagnostics> {
    let mut physics = Physics::new(KernelChoice::CubicM4, EquationOfState::Adiabatic { gamma });
    physics.mhd = Some(MhdParams::default());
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
    let magnetic: Vec<_> = history.iter().filter_map(|d| d.magnetic).collect();
    let mean_of_means = magnetic.iter().map(|m| m.div_b_mean).sum::<f64>() / magnetic.len() as f64;
    let worst_mean = magnetic.iter().map(|m| m.div_b_mean).fold(0.0, f64::max);
    let worst_max = magnetic.iter().map(|m| m.div_b_max).fold(0.0, f64::max);
    let momentum = (last.linear_momentum - history[0].linear_momentum).length() / scale;
    let energy = (last.total_energy - history[0].total_energy) / history[0].total_energy;
    eprintln!(
        "{label}: {} particles, {} steps to t = {t_end}; h|div B|/|B|: time-mean of the mean {mean_of_means:.3e}, largest mean {worst_mean:.3e}, largest max {worst_max:.3e}; |dp|/sum m|v| = {momentum:.2e}; dE/E = {energy:.2e}",
        sim.particles().len(),
        sim.steps()
    );
    assert!(last.magnetic.is_some_and(|m| m.energy.is_finite()));
    // PHANTOM's abort thresholds (checkconserved.f90).
    assert!(
        worst_mean < 0.1 && worst_max < 100.0,
        "{label}: divergence blew up"
    );
    history
}

#[test]
fn orszag_tang_runs_to_t_1() {
    let ic = OrszagTang {
        cells: 48,
        layers: 16,
        gamma: 5.0 / 3.0,
        hfact: 1.2,
    }
    .build()
    .unwrap();
    let history = run("Orszag-Tang 48^2 x 16", ic, 5.0 / 3.0, 1.0);
    let first = history.first().unwrap().magnetic.unwrap().energy;
    let last = history.last().unwrap().magnetic.unwrap().energy;
    eprintln!("Orszag-Tang magnetic energy {first:.4e} -> {last:.4e}");
}

#[test]
fn mhd_rotor_runs_to_t_0_15() {
    let ic = MhdRotor {
        cells: 48,
        layers: 6,
        gamma: 1.4,
        hfact: 1.2,
    }
    .build()
    .unwrap();
    run("MHD rotor 48^2 x 6", ic, 1.4, 0.15);
}
