//! Individual (hierarchical block) timesteps against global ones (issue
//! 20; `sph_engine::time_bins`, `Simulation::set_timesteps`): the same
//! problems and physics, each particle on its own power-of-two step.
//!
//! Measured on this machine kind (2 vCPU), release build, with
//! `cargo test --release -p phantom-rs-validation --test individual_timesteps -- --nocapture`:
//!
//! | Sedov, PHANTOM's `test_sedov` set-up (C_cour 0.15, dtmax = t_end) | global | individual |
//! |---|---|---|
//! | 16^3: shock radius | 0.45253 | 0.45253 |
//! | 16^3: abs(dE)/E | 3.79e-4 | 1.26e-6 |
//! | 16^3: particle updates | 212 992 | 162 136 |
//! | 32^3 (by hand, `CELLS=32` below): abs(dE)/E | 4.64e-4 | 1.46e-4 |
//! | 32^3: particle updates | 4.65e6 | 1.94e6 |
//!
//! The individual form takes the Courant signal speed from both particles
//! of a pair (`CourantSignal::Pair`, PHANTOM's; `auto` picks it with
//! individual steps). With each particle's own (`own`, the global default)
//! its abs(dE)/E is 6.25e-4 at 16^3: a cold particle beside the hot blast
//! stepped longer than its neighbour's signal allows. PHANTOM's own
//! `test_sedov` (16^3) requires abs(dE)/E <= 4.7e-4, the issue 2e-4: met
//! at 16^3 and 32^3, where the global form is at 4.64e-4 itself; the
//! limiter off (the negative control) gives 0.15. The timesteps are set
//! before each simulation is built, so its first evaluation already takes
//! the signal speed `auto` picks for them (until 2026-12-20 they were
//! switched after it, and the first block's limits came from the global
//! form's `own`: 1.08e-4 at 16^3 and 3.09e-4 at 32^3 then).
//! Sod, the Alfven wave and Orszag-Tang (with cleaning, and on Euler
//! potentials) agree with the global form to 1% or better (the tests
//! below); the 16^3 driven box is in
//! `crates/phantom-rs/tests/turbulence.rs`.

use phantom_rs_validation::atlas;
use sph_engine::{Physics, Simulation, Timesteps};
use sph_hydro::eos::EquationOfState;
use sph_hydro::timestep::CourantSignal;
use sph_kernels::KernelChoice;
use sph_setup::{Sedov, ShockTube};

/// What a run to its end time measured.
#[derive(Debug)]
struct Run {
    energy_error: f64,
    updates: u64,
    deepest_bin: usize,
}

/// Advance `sim` to `t_end` counting the particle updates (every particle
/// per step with global steps; the active ones with individual steps).
fn run_to(sim: &mut Simulation, t_end: f64) -> Run {
    let e0 = sim.diagnostics().total_energy;
    let n = sim.particles().len() as u64;
    let (mut updates, mut deepest_bin) = (0u64, 0usize);
    let mut last = sim.diagnostics();
    while !sim.reached(t_end) {
        last = sim.step_towards(t_end).unwrap();
        match sim.bin_occupancy() {
            Some((bins, active)) => {
                updates += active;
                deepest_bin = deepest_bin.max(bins.len() - 1);
            }
            None => updates += n,
        }
    }
    assert!(sim.synchronised(), "a run ends on a synchronisation point");
    assert_eq!(sim.particle_updates(), updates);
    eprintln!("{} steps", sim.steps());
    Run {
        energy_error: ((last.total_energy - e0) / e0).abs(),
        updates,
        deepest_bin,
    }
}

/// PHANTOM's `test_sedov`: E = 1 in a uniform cold box, C_cour = 0.15,
/// t_end = dtmax = 0.1; `cells`^3 particles.
fn sedov(cells: usize, timesteps: Timesteps, limiter: bool, signal: CourantSignal) -> (Run, f64) {
    let setup = Sedov::new(cells, KernelChoice::CubicM4);
    let ic = setup.build().unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.timestep.courant = 0.15;
    physics.timestep.signal = signal;
    // Before the simulation is built, so that its first evaluation (the
    // first block's limits) takes the signal speed `auto` picks for these
    // timesteps, as a scene's run does (`Simulation::set_timesteps`).
    physics.timesteps = timesteps;
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    sim.set_neighbour_limiter(limiter);
    sim.set_max_dt(0.1);
    let started = std::time::Instant::now();
    let run = run_to(&mut sim, 0.1);
    eprintln!("wall {:.2} s", started.elapsed().as_secs_f64());
    let (radius, _) = atlas::blast_radius(&sim, 100);
    eprintln!(
        "sedov {cells}^3 {timesteps:?} (limiter {limiter}): shock radius {radius:.5}, {run:?}"
    );
    (run, radius)
}

/// With every particle in bin 0 (max_dt below every limit) the individual
/// form is the global leapfrog with dt = max_dt, bit for bit: the same
/// predictions, kicks and evaluations.
#[test]
fn individual_steps_in_one_bin_are_the_global_leapfrog() {
    let ic = Sedov::new(8, KernelChoice::CubicM4).build().unwrap();
    let physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    let mut global = Simulation::new(ic.domain, ic.particles.clone(), physics.clone()).unwrap();
    let mut individual = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    individual.set_timesteps(Timesteps::Individual).unwrap();
    let dt = 1e-5;
    individual.set_max_dt(dt);
    for _ in 0..5 {
        let a = global.step_with_dt(dt).unwrap();
        let b = individual.step().unwrap();
        assert_eq!(a.total_energy, b.total_energy);
        assert_eq!(individual.bin_occupancy().unwrap().0, vec![512]);
    }
    let (p, q) = (global.particles(), individual.particles());
    assert_eq!(p.position, q.position);
    assert_eq!(p.velocity, q.velocity);
    assert_eq!(
        p.thermal().unwrap().internal_energy,
        q.thermal().unwrap().internal_energy
    );
    assert_eq!(global.time(), individual.time());
}

/// Sedov at 16^3 in PHANTOM's configuration: the shock where the global
/// form puts it (within 1%, the bound; measured 0.0%), in 0.76 of
/// the particle updates, with abs(dE)/E within PHANTOM's `test_sedov` bound
/// 4.7e-4 and the 2e-4 (measured 1.26e-6; the global form's
/// 3.79e-4). Two negative controls: with each particle's own sound speed
/// in the Courant limit (`CourantSignal::Own`, the global form's default)
/// a cold particle beside the hot blast takes steps its neighbour's signal
/// outruns, and the energy error exceeds PHANTOM's bound (measured
/// 6.25e-4); without the neighbour limiter the blast runs into particles
/// that sleep through its arrival: the shock lags by 4.2% and 15% of the
/// energy is lost (bounds 2% and 0.1; with the first block's limits from
/// the `own` signal, before 2026-12-20, it lagged 14% and lost 26%).
#[test]
fn sedov_with_individual_steps_matches_the_global_run() {
    let (global, r_global) = sedov(16, Timesteps::Global, true, CourantSignal::Auto);
    let (individual, r_individual) = sedov(16, Timesteps::Individual, true, CourantSignal::Auto);
    assert!((r_individual - r_global).abs() <= 0.01 * r_global);
    assert!(individual.energy_error <= 2e-4, "{individual:?}");
    assert!(
        individual.deepest_bin >= 5,
        "the blast spans the bins: {individual:?}"
    );
    let share = individual.updates as f64 / global.updates as f64;
    assert!(share < 0.8, "updates {share:.2} of the global form's");

    let (own, _) = sedov(16, Timesteps::Individual, true, CourantSignal::Own);
    assert!(own.energy_error > 4.7e-4, "{own:?}");
    let (unlimited, r_unlimited) = sedov(16, Timesteps::Individual, false, CourantSignal::Auto);
    assert!(
        (r_unlimited - r_global).abs() > 0.02 * r_global,
        "without the limiter the shock is at {r_unlimited} against {r_global}"
    );
    assert!(unlimited.energy_error > 0.1, "{unlimited:?}");
}

/// Sod (gamma 5/3, N_L = 32, `atlas::sod`'s set-up: PHANTOM's slab and
/// walls, alpha = 1, alpha_u = 1), blocks of max_dt = 0.01: L1(rho) within
/// 10% of the global form's (the bound; measured 1.4156e-2 against
/// 1.4201e-2).
#[test]
fn sod_with_individual_steps_matches_the_global_run() {
    let gamma = 5.0 / 3.0;
    let kernel = KernelChoice::CubicM4;
    let l1 = |timesteps: Timesteps| {
        let ic = ShockTube::sod(32, gamma, kernel).build().unwrap();
        let mut physics = Physics::new(kernel, EquationOfState::Adiabatic { gamma });
        physics.timesteps = timesteps;
        let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
        sim.set_max_dt(0.01);
        let run = run_to(&mut sim, 0.2);
        let [rho, _, _] = atlas::sod_errors(&sim, gamma, 0.2);
        eprintln!("sod N_L = 32 {timesteps:?}: L1(rho) {rho:.4e}, {run:?}");
        (rho, run)
    };
    let (global, _) = l1(Timesteps::Global);
    let (individual, run) = l1(Timesteps::Individual);
    assert!(
        (individual - global).abs() <= 0.1 * global,
        "L1(rho) {individual:.3e} against the global form's {global:.3e}"
    );
    assert!(run.deepest_bin >= 1, "{run:?}");
}

/// By hand: Sedov at `CELLS`^3 (e.g. 32), both forms.
#[test]
#[ignore = "about 30 s at 32^3; run by hand for the table above"]
fn sedov_at_chosen_resolution() {
    let cells = std::env::var("CELLS").map_or(32, |c| c.parse().unwrap());
    sedov(cells, Timesteps::Global, true, CourantSignal::Auto);
    sedov(cells, Timesteps::Global, true, CourantSignal::Pair);
    sedov(cells, Timesteps::Individual, true, CourantSignal::Auto);
}

/// The circularly polarised Alfven wave (`atlas::alfven`, M6, ideal MHD,
/// one period) with individual timesteps (blocks of the largest limit, each
/// particle in the bin below its own): second-order convergence as the
/// global form's test asserts (>= 1.8; measured 1.95 from 16 to 32 per
/// wavelength) and L2(B_perp) within 10% of the global form's (measured
/// 5.161e-3 against 5.106e-3 at 32).
#[test]
fn alfven_wave_with_individual_steps_converges_at_second_order() {
    let ideal = sph_mhd::MhdParams {
        resistivity: sph_mhd::Resistivity::None,
        ..sph_mhd::MhdParams::default()
    };
    let error = |cells: usize, knob: atlas::Knob| {
        let config = atlas::Config {
            kernel: KernelChoice::QuinticM6,
            resolution: cells,
            knob,
        };
        let (outcome, _) = atlas::alfven(config, ideal, 1.0).unwrap();
        eprintln!(
            "Alfven wave {cells}/wavelength, {}: L2(B_perp) {:.4e}, {} steps",
            knob.label(),
            outcome.error,
            outcome.steps
        );
        outcome.error
    };
    let (coarse, fine) = (
        error(16, atlas::Knob::IndividualTimesteps),
        error(32, atlas::Knob::IndividualTimesteps),
    );
    let order = (coarse / fine).log2();
    eprintln!("order 16 -> 32 with individual timesteps: {order:.2}");
    assert!(order >= 1.8, "order {order}");
    let global = error(32, atlas::Knob::Default);
    assert!(
        (fine - global).abs() <= 0.1 * global,
        "{fine:e} vs {global:e}"
    );
}

/// Orszag-Tang (32^2 x 16 layers, cleaning, M4) sampled at t = 0.01, 0.02,
/// ..., 0.1 (blocks of max_dt = 0.01, so the individual form is
/// synchronised there): the mean of the mean h|div B|/|B| over the samples
/// and the final magnetic energy within 10% and 1% of the global form's
/// (the "div B statistics"; measured 2.5191e-3 against 2.5139e-3
/// and 1.94328e-2 against 1.94340e-2, in 0.79 of the particle updates).
#[test]
fn orszag_tang_div_b_with_individual_steps_matches_the_global_run() {
    let run = |timesteps: Timesteps| {
        let ic = sph_setup::OrszagTang {
            cells: 32,
            layers: 16,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        }
        .build()
        .unwrap();
        let section = sph_io::scene::MhdSection::default();
        let mut physics = Physics::new(
            KernelChoice::CubicM4,
            EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
        );
        let (mhd, cleaning) = section.params();
        (physics.mhd, physics.cleaning) = (Some(mhd), cleaning);
        assert!(physics.cleaning.is_some());
        physics.timesteps = timesteps;
        let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
        sim.set_max_dt(0.01);
        let mut div_b = 0.0;
        for k in 1..=10 {
            sim.advance_to(0.01 * k as f64, |_| {}).unwrap();
            div_b += sim.diagnostics().magnetic.unwrap().div_b_mean / 10.0;
        }
        let energy = sim.diagnostics().magnetic.unwrap().energy;
        eprintln!(
            "Orszag-Tang 32^2 {timesteps:?}: mean h|div B|/|B| {div_b:.4e}, E_mag {energy:.5e}, \
             {} steps, {} particle updates",
            sim.steps(),
            sim.particle_updates()
        );
        (div_b, energy)
    };
    let (div_global, energy_global) = run(Timesteps::Global);
    let (div_individual, energy_individual) = run(Timesteps::Individual);
    assert!(
        (div_individual - div_global).abs() <= 0.1 * div_global,
        "{div_individual:e} vs {div_global:e}"
    );
    assert!((energy_individual - energy_global).abs() <= 0.01 * energy_global);
}

/// Orszag-Tang with B = grad alpha_E x grad beta_E from the Euler
/// potentials (Price 2012 Eqs. 21-22; no cleaning, no resistivity) and
/// individual timesteps: an inactive neighbour's B is its last
/// evaluation's, its potentials are predicted like every evolved field.
/// Against the global form at t = 0.1 (32^2 x 8, blocks of 0.01) the
/// magnetic energy agrees to 9e-6 and the kinetic to 1.0e-4 (9.113278e-3
/// against 9.113193e-3, 2.430476e-2 against 2.430726e-2), in 0.78 of the
/// updates with three bins; asserted within 1e-3, ten times the larger.
#[test]
fn orszag_tang_on_euler_potentials_with_individual_steps_matches_the_global_run() {
    let run = |timesteps: Timesteps| {
        let mut sim = atlas::orszag_tang_on_euler_potentials(32, 8, timesteps);
        sim.set_max_dt(0.01);
        let mut deepest = 0;
        for k in 1..=10 {
            sim.advance_to(0.01 * k as f64, |_| {}).unwrap();
            if let Some((bins, _)) = sim.bin_occupancy() {
                deepest = deepest.max(bins.len() - 1);
            }
        }
        let d = sim.diagnostics();
        let (magnetic, kinetic) = (d.magnetic.unwrap().energy, d.kinetic_energy);
        eprintln!(
            "Orszag-Tang on Euler potentials {timesteps:?}: E_mag {magnetic:.6e}, E_kin \
             {kinetic:.6e}, {} steps, {} particle updates, deepest bin {deepest}",
            sim.steps(),
            sim.particle_updates()
        );
        (magnetic, kinetic, sim.particle_updates(), deepest)
    };
    let global = run(Timesteps::Global);
    let individual = run(Timesteps::Individual);
    assert!(individual.3 >= 1, "more than one bin: {individual:?}");
    assert!(individual.2 < global.2, "{individual:?} vs {global:?}");
    for (a, b) in [(individual.0, global.0), (individual.1, global.1)] {
        assert!((a - b).abs() <= 1e-3 * b, "{individual:?} vs {global:?}");
    }
}

/// The SPH impulse (`Simulation::sph_impulse`, the `.ev`'s `dpx_sph` ...:
/// sum m dt a_SPH over the kicks) accounts for the whole momentum error
/// where the SPH forces are the only ones: Orszag-Tang's flow (periodic, no
/// gravity, no body force), its lattice jittered by a tenth of the spacing
/// (on the lattice the mismatches cancel by symmetry), to t = 0.05.
/// Measured (of sum m|v|), the diagnostic equal to the error to 4.3e-16 in
/// every case:
///
/// | abs(dp) | global steps | individual steps |
/// |---|---|---|
/// | hydro alone | 4.2e-16 (round-off) | 6.4e-7 (the pairs' halves at different times) |
/// | MHD with cleaning | 8.08e-6 (the tensile correction) | 8.11e-6 |
///
/// Asserted: hydro with individual steps above 1e-8 and 1e4 times the
/// global steps' (the negative control: a real error to account for, and
/// it is the individual steps'); MHD with global steps above 1e-6 (the
/// tensile correction, Price 2012 Sec. II-C Eqs. 10-11, is not pairwise);
/// and
/// abs(dp - impulse) below 1e-14 in all four.
#[test]
fn the_sph_impulse_is_the_whole_momentum_error_without_gravity() {
    let run = |timesteps: Timesteps, mhd: bool| {
        let ic = sph_setup::OrszagTang {
            cells: 32,
            layers: 8,
            gamma: 5.0 / 3.0,
            hfact: 1.2,
        }
        .build()
        .unwrap();
        let mut particles = ic.particles;
        let spacing = 1.0 / 32.0;
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1 * spacing
        };
        for x in &mut particles.position {
            *x += sph_core::Vec3::new(jitter(), jitter(), 0.0);
        }
        let mut physics = Physics::new(
            KernelChoice::CubicM4,
            EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
        );
        if mhd {
            let (mhd, cleaning) = sph_io::scene::MhdSection::default().params();
            (physics.mhd, physics.cleaning) = (Some(mhd), cleaning);
        } else {
            let groups = sph_core::FieldGroups {
                magnetic: false,
                cleaning: false,
                ..particles.groups()
            };
            particles = particles.with_groups(groups);
        }
        physics.timesteps = timesteps;
        let mut sim = Simulation::new(ic.domain, particles, physics).unwrap();
        sim.set_max_dt(0.01);
        let scale: f64 = (sim.particles().mass.iter())
            .zip(&sim.particles().velocity)
            .map(|(m, v)| m * v.length())
            .sum();
        let start = sim.diagnostics().linear_momentum;
        sim.advance_to(0.05, |_| {}).unwrap();
        let d = sim.diagnostics();
        let error = (d.linear_momentum - start) / scale;
        let impulse = sim.sph_impulse() / scale;
        // The .ev's columns, in both forms.
        assert_eq!(d.impulse.map(|i| i.sph_impulse), Some(sim.sph_impulse()));
        eprintln!(
            "{timesteps:?}, MHD {mhd}: |dp| {:.3e}, |dp - SPH impulse| {:.3e} of sum m|v|",
            error.length(),
            (error - impulse).length()
        );
        assert!((error - impulse).length() <= 1e-14, "{error} vs {impulse}");
        error.length()
    };
    let hydro_global = run(Timesteps::Global, false);
    let hydro_individual = run(Timesteps::Individual, false);
    assert!(hydro_individual > 1e-8, "no error to account for");
    assert!(
        hydro_individual > 1e4 * hydro_global,
        "{hydro_individual} vs {hydro_global}"
    );
    assert!(
        run(Timesteps::Global, true) > 1e-6,
        "the tensile correction's"
    );
    run(Timesteps::Individual, true);
}
