//! Driven isothermal turbulence at 16^3 (about a minute): the rms Mach number
//! rises into the driven regime and holds the target the driving is
//! calibrated for, the density PDF widens as the b = 1/3 relation says it
//! should at this resolution, and the net momentum stays at round-off
//! (issues 8 and 18).

use phantom_rs::analyse::{PdfSource, Snapshot, density_pdfs};
use sph_analysis::pdf::{Bins, Weighting};
use sph_engine::{Simulation, TimestepChoice, Timesteps};
use sph_io::Scene;

#[test]
fn a_small_driven_box_holds_mach_10_with_no_net_momentum() {
    driven_box(Timesteps::Global, 1e-12);
}

/// The same box with individual timesteps (blocks of the half crossing
/// time between outputs): the same statistics within the same bounds, in
/// fewer particle updates (measured 0.70 of the global form's, with the
/// `pair` Courant signal speed `auto` picks; Mach 9.78 against 9.80,
/// sigma_s 0.931 against 0.943). The momentum at the synchronisation
/// points is round-off again because the bulk motion is removed there
/// (`remove_bulk_motion`, as PHANTOM's `correct_bulk_motion`; without it
/// 3.3e-1 here, from the driving's impulses weighted by different steps).
#[test]
fn a_small_driven_box_with_individual_steps_holds_the_same_statistics() {
    driven_box(Timesteps::Individual, 1e-12);
}

fn driven_box(timesteps: Timesteps, momentum_bound: f64) {
    let mut scene = Scene::turbulence(16);
    scene.run.timesteps = match timesteps {
        Timesteps::Global => TimestepChoice::Global,
        Timesteps::Individual => TimestepChoice::Individual,
    };
    let physics = scene.physics();
    assert_eq!(physics.timesteps, timesteps);
    let ic = phantom_rs::initial_conditions(&scene).unwrap();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let target_mach = 10.0;
    let crossing = 1.0 / (2.0 * target_mach); // T = L / (2 M c_s)
    let mut worst_momentum: f64 = 0.0;
    let mut steady = Vec::new();
    // Every half crossing time to 4 T; the steady state is t >= 2 T, as in
    // the turb-mach10 report.
    for half_crossings in 1..=8 {
        sim.advance_to(half_crossings as f64 * 0.5 * crossing, |d| {
            // Relative to the momentum scale sum m|v| ~ M (unit mass, c_s =
            // 1); every step with global steps (between the bins'
            // synchronisation points the velocities are half-kicked).
            if timesteps == Timesteps::Global {
                worst_momentum = worst_momentum.max(d.linear_momentum.length());
            }
        })
        .unwrap();
        worst_momentum = worst_momentum.max(sim.diagnostics().linear_momentum.length());
        if half_crossings >= 4 {
            steady.push(Snapshot {
                path: format!("t = {:.3} T", sim.time() / crossing).into(),
                time: sim.time(),
                domain: *sim.domain(),
                kernel: scene.physics.kernel,
                particles: sim.particles().clone(),
                sound_speed: Some(1.0),
                units: scene.code_units(),
                sinks: Vec::new(),
            });
        }
    }
    let report = density_pdfs(
        &steady,
        Weighting::Volume,
        Bins::default(),
        PdfSource::Grid(16),
    )
    .unwrap();
    let sigma = report.pdf.sigma;
    let predicted = sph_analysis::pdf::predicted_sigma(1.0 / 3.0, report.mach);
    eprintln!(
        "16^3 driven box, {timesteps:?} steps, t = 2-4 T ({} snapshots): rms Mach {:.3}; \
         sigma_s {sigma:.3} +- {:.3} (16^3 grid; b = 1/3 predicts {predicted:.3}), b = {:.3}; \
         largest |sum m v| {worst_momentum:.2e}; {} steps, {} particle updates",
        steady.len(),
        report.mach,
        report.pdf.sigma_spread,
        report.b,
        sim.steps(),
        sim.particle_updates()
    );
    // The driving's energy is a calibration (docs/turbulence.md): energy 20
    // gives Mach 10 in the steady state. Within 15% of the target.
    assert!(
        (report.mach / target_mach - 1.0).abs() <= 0.15,
        "steady rms Mach {}",
        report.mach
    );
    // The PDF: narrower than b = 1/3 predicts, because the kernel smooths
    // the dense tail away, and the more so the coarser the run: b = 0.206
    // at 32^3 (docs/turbulence.md) bounds it from above; measured here
    // sigma_s = 0.943 with a spread of 0.073 over the five snapshots
    // (b = 0.122), asserted within three spreads of that.
    assert!(
        sigma < predicted && report.b < 0.206 && (sigma - 0.943).abs() <= 3.0 * 0.073,
        "sigma_s {sigma}, b {}",
        report.b
    );
    assert!(
        worst_momentum < momentum_bound * target_mach,
        "{worst_momentum}"
    );
}
