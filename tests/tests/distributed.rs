//! One simulation over several ranks equals the same simulation in one
//! process (docs/parallel.md): ranks here are threads of this process
//! (`sph_engine::parallel::run_in_process`), exchanging the same messages
//! an MPI run exchanges (the MPI runs of the binary are
//! `crates/phantom-rs/tests/mpi.rs`).
//!
//! Measured (`cargo test --release -p phantom-rs-validation --test
//! distributed -- --nocapture` prints every field's largest difference):
//! one rank is bit-identical to the serial run, and 2 and 4 ranks differ
//! from it by round-off only (the neighbour sums are added in another
//! order).

use sph_core::{Particles, Vec3};
use sph_engine::parallel::{Communicator, run_in_process};
use sph_engine::{Diagnostics, LoopChoice, Simulation, TimestepChoice};
use sph_io::Scene;
use std::sync::Arc;

/// `scene` with the choices a distributed run makes: global steps and
/// the two-pass loop.
fn distributable(mut scene: Scene) -> Scene {
    scene.run.timesteps = TimestepChoice::Global;
    scene.physics.loop_form = LoopChoice::TwoPass;
    scene
}

/// The state after `steps` steps, in id order, and the last diagnostics:
/// in one process (`ranks` = None) or over `ranks` in-process ranks (rank
/// 0's gathered particles), re-cutting the box at every imbalance when
/// `recut_always` (so that re-cutting and the migration it causes happen
/// at every step).
fn run(
    scene: &Scene,
    ranks: Option<usize>,
    steps: usize,
    recut_always: bool,
) -> (Particles, Diagnostics, u64) {
    let ic = scene.problem.build(&scene.setup_physics()).unwrap();
    let physics = scene.physics();
    match ranks {
        None => {
            let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
            let mut last = sim.diagnostics();
            for _ in 0..steps {
                last = sim.step().unwrap();
            }
            (sim.gather_particles().unwrap().unwrap(), last, 0)
        }
        Some(size) => {
            let mut results = run_in_process(size, |comm| {
                let rank = comm.rank();
                // Rank 0 brings every particle; the others none.
                let mut particles = ic.particles.clone();
                if rank != 0 {
                    particles.retain(&vec![false; particles.len()]);
                }
                let comm: Arc<dyn Communicator> = Arc::new(comm);
                let mut sim =
                    Simulation::new_distributed(ic.domain, particles, physics.clone(), comm)
                        .unwrap();
                if recut_always {
                    sim.set_rebalance_threshold(0.0);
                }
                let mut last = sim.diagnostics();
                for _ in 0..steps {
                    last = sim.step().unwrap();
                }
                let recuts = sim.parallel_stats().unwrap().rebalances;
                (sim.gather_particles().unwrap(), last, recuts)
            });
            let (particles, last, recuts) = results.remove(0);
            (particles.unwrap(), last, recuts)
        }
    }
}

/// The largest difference of each field between two states in id order,
/// relative to the field's largest magnitude in `a`.
fn differences(
    a: &Particles,
    b: &Particles,
    domain: &sph_core::Domain,
) -> Vec<(&'static str, f64)> {
    assert_eq!(a.id, b.id, "the same particles");
    fn vector(x: &[Vec3], y: &[Vec3], gap: impl Fn(Vec3, Vec3) -> Vec3) -> f64 {
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.length())).max(1e-300);
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max(gap(*p, *q).length()))
            / scale
    }
    fn scalar(x: &[f64], y: &[f64]) -> f64 {
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale
    }
    let mut out = vec![
        (
            "position",
            vector(&a.position, &b.position, |p, q| domain.separation(p, q)),
        ),
        ("velocity", vector(&a.velocity, &b.velocity, |p, q| p - q)),
        ("h", scalar(&a.smoothing_length, &b.smoothing_length)),
        ("density", scalar(&a.density, &b.density)),
        (
            "acceleration",
            vector(&a.acceleration, &b.acceleration, |p, q| p - q),
        ),
    ];
    if let (Some(x), Some(y)) = (a.thermal(), b.thermal()) {
        out.push(("u", scalar(&x.internal_energy, &y.internal_energy)));
    }
    if let (Some(x), Some(y)) = (a.viscosity_switch(), b.viscosity_switch()) {
        out.push(("alpha", scalar(&x.alpha, &y.alpha)));
    }
    if let (Some(x), Some(y)) = (a.magnetic(), b.magnetic()) {
        out.push(("B", vector(&x.evolved, &y.evolved, |p, q| p - q)));
        out.push(("div B", scalar(&x.div_b, &y.div_b)));
    }
    if let (Some(x), Some(y)) = (a.cleaning(), b.cleaning()) {
        out.push(("psi/c_h", scalar(&x.psi_over_ch, &y.psi_over_ch)));
    }
    out
}

/// `scene` for `steps` steps on 1, 2 and 4 ranks against one process: one
/// rank bit-identical, more ranks within `round_off` in every field (and
/// the energies likewise); 4 ranks twice, bit-identical.
fn equal_to_serial(scene: Scene, steps: usize, round_off: f64, recut_always: bool) {
    let scene = distributable(scene);
    let (serial, serial_last, _) = run(&scene, None, steps, false);
    let domain = scene.problem.build(&scene.setup_physics()).unwrap().domain;
    for ranks in [1, 2, 4] {
        let (state, last, recuts) = run(&scene, Some(ranks), steps, recut_always);
        if recut_always && ranks > 1 {
            assert!(
                recuts >= steps as u64 / 2,
                "{ranks} ranks: only {recuts} re-cuts"
            );
        }
        if ranks == 4 {
            let (again, _, _) = run(&scene, Some(ranks), steps, recut_always);
            assert_eq!(state, again, "{ranks} ranks twice: bit-identical");
        }
        let worst = differences(&serial, &state, &domain);
        let energy = ((last.total_energy - serial_last.total_energy)
            / serial_last.total_energy.abs().max(1e-300))
        .abs();
        println!(
            "{} {steps} steps, {ranks} ranks ({recuts} re-cuts): {}; energy {energy:.1e}",
            scene.name,
            worst
                .iter()
                .map(|(f, d)| format!("{f} {d:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        assert_eq!(last.step, serial_last.step);
        if ranks == 1 {
            assert_eq!(state, serial, "one rank is the serial run, bit for bit");
            continue;
        }
        for (field, d) in worst {
            assert!(
                d <= round_off,
                "{ranks} ranks: {field} differs by {d:e} (bound {round_off:e})"
            );
        }
        assert!(
            energy <= round_off,
            "{ranks} ranks: total energy differs by {energy:e}"
        );
    }
}

/// Sod's shock tube (an open-ended tube of fixed walls, adiabatic):
/// the walls, the shock and the contact over ranks, the box re-cut at
/// every step (every imbalance) so that re-cutting and migration run.
#[test]
fn sod_over_ranks_equals_one_process_recut_every_step() {
    let scene = Scene::preset("sod", Some(32)).unwrap();
    equal_to_serial(scene, 50, 1e-11, true);
}

/// Driven isothermal turbulence on a 16^3 box (the driving's mean removed
/// over every rank, the Cullen-Dehnen switch).
#[test]
fn driven_turbulence_over_ranks_equals_one_process() {
    let scene = Scene::turbulence(16);
    equal_to_serial(scene, 50, 1e-11, false);
}

/// Orszag-Tang (MHD with cleaning and the resistivity switch): the MHD
/// records and psi/c_h of ghosts.
#[test]
fn orszag_tang_over_ranks_equals_one_process() {
    let scene = Scene::preset("orszag-tang", Some(32)).unwrap();
    equal_to_serial(scene, 30, 1e-11, false);
}

/// Load balance on a clumped state: PHANTOM's developed Mach-7 turbulence
/// (`../shared/fixtures/phantom/turb32_developed.dump`, 32^3 particles,
/// density contrast ~1e3; the developed Mach-10 box is the same kind
/// of state) on 4 ranks. The first cut is by particle count; after one
/// measurement of the work (neighbours times h iterations), the re-cut
/// keeps every rank within 10% of the mean work (the cut's granularity is
/// one of 4096 top cells). Measured: printed by this test.
#[test]
fn a_clumped_state_is_balanced_within_ten_per_cent_after_recutting() {
    let Some(path) = phantom_rs_validation::shared_fixture("phantom/turb32_developed.dump") else {
        return;
    };
    let dump = sph_io::phantom::read(&path).unwrap();
    let (domain, particles) = dump.gas_particles().unwrap();
    let mut physics = sph_engine::Physics::new(
        sph_kernels::KernelChoice::CubicM4,
        sph_hydro::eos::EquationOfState::Isothermal { sound_speed: 1.0 },
    );
    physics.viscosity = sph_hydro::switches::ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    physics.loop_form = sph_engine::LoopForm::TwoPass;
    let per_rank = run_in_process(4, |comm| {
        let mut mine = particles.clone();
        if comm.rank() != 0 {
            mine.retain(&vec![false; mine.len()]);
        }
        let comm: Arc<dyn Communicator> = Arc::new(comm);
        let mut sim = Simulation::new_distributed(domain, mine, physics.clone(), comm).unwrap();
        // Each step measures the work of the evaluation before it (then
        // re-cuts if the busiest rank is 5% over the mean).
        let mut measured = Vec::new();
        for _ in 0..3 {
            sim.step().unwrap();
            let stats = sim.parallel_stats().unwrap();
            measured.push((stats.work, stats.own, stats.ghosts, stats.rebalances));
        }
        measured
    });
    // The negative control: the same box cut into equal volumes (the top
    // cells shared by count, not by work) leaves the ranks far apart, so
    // the 10% bound is not met by any cut.
    let cells = 1usize << (3 * sph_engine::parallel::decomposition::bits_for(4));
    let extent = particles.position.iter().fold(
        (
            sph_core::Vec3::splat(f64::INFINITY),
            sph_core::Vec3::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), x| (lo.min(*x), hi.max(*x)),
    );
    let by_volume = sph_engine::parallel::decomposition::Decomposition::new(
        &domain,
        extent,
        sph_engine::parallel::decomposition::bits_for(4),
        &vec![0; cells],
        4,
    );
    let mut counts = [0f64; 4];
    for x in &particles.position {
        counts[by_volume.owner_of(*x)] += 1.0;
    }
    let volume_imbalance =
        counts.iter().fold(0.0f64, |m, c| m.max(*c)) / (counts.iter().sum::<f64>() / 4.0);
    println!(
        "equal volumes: particles per rank {counts:?}, busiest {volume_imbalance:.3} of the mean"
    );
    assert!(
        volume_imbalance > 1.10,
        "the control: an equal-volume cut is within 10% ({volume_imbalance:.3})"
    );
    for step in 0..3 {
        let work: Vec<f64> = per_rank.iter().map(|m| m[step].0 as f64).collect();
        let mean = work.iter().sum::<f64>() / 4.0;
        let imbalance = work.iter().fold(0.0f64, |m, w| m.max(*w)) / mean;
        println!(
            "step {}: work/mean per rank {:?}, own {:?}, ghosts {:?}, re-cuts {}; busiest {imbalance:.3}",
            step + 1,
            work.iter()
                .map(|w| format!("{:.3}", w / mean))
                .collect::<Vec<_>>(),
            per_rank.iter().map(|m| m[step].1).collect::<Vec<_>>(),
            per_rank.iter().map(|m| m[step].2).collect::<Vec<_>>(),
            per_rank[0][step].3
        );
        if step > 0 {
            assert!(
                imbalance <= 1.10,
                "step {}: the busiest rank carries {imbalance:.3} of the mean work",
                step + 1
            );
        }
    }
}
