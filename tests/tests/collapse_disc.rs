//! The magnetised collapse past its first core (issue 23): the dense,
//! rotating gas about the sink stays numerically stable under the
//! artificial resistivity.
//!
//! The state (`tests/reference/magnetised-collapse-disc-1.14tff.h5`) is the
//! 4000-particle `magnetised-collapse` preset at 1.14 t_ff: a 0.73 Msun sink
//! with ~600 particles within 100 au of it at up to 6e4 times the medium's
//! density, orbiting at ~4 km/s, inside the kernels of diffuse particles
//! (h ~ 100 times theirs) that stream past. There the resistivity's
//! explicit rate lambda = rho_a sum_b m_b |K_ab| (`sph_mhd::MhdPairTerms::
//! resistive_rate`; 3e4 per code time, most of it from the diffuse
//! neighbours, whose K_ab carries 1/rho_b^2) is six times the inverse of
//! the Courant step: without the diffusion limit (`diffusion = 0`, as
//! PHANTOM) d(B/rho)/dt flips sign and grows 2.6-fold every 2.5e-4 t_ff,
//! and the largest h |div B| / |B| jumps from 0.49 to 21 within 0.011
//! t_ff (the control below; in a run of the driver on one thread, by
//! 0.006 t_ff). With the limit dt <= C_diff / lambda (C_diff = 0.3) it
//! stays at 0.44-0.69 over 0.02 t_ff and the mean falls from 0.049 to
//! 0.040, at 2.7 times the steps.

use sph_engine::Simulation;
use sph_io::scene::Scene;
use std::path::Path;

/// The free-fall time of the preset's sphere in code units,
/// pi/2 sqrt(R^3 / (2 G M)) with R = M = G = 1.
const FREE_FALL_TIME: f64 = 1.110_720_734_539_591_5;

/// The stored state evolved for `span` free-fall times with the preset's
/// physics, C_diff = `diffusion`: the largest mean and the largest
/// maximum of h |div B| / |B| over the (sub)steps, and the steps taken.
fn evolve_disc(diffusion: f64, span: f64) -> (f64, f64, u64) {
    let mut scene = Scene::preset("magnetised-collapse", Some(4000)).unwrap();
    scene.physics.timestep.diffusion = diffusion;
    let physics = scene.physics();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join("magnetised-collapse-disc-1.14tff.h5");
    let (meta, particles) = sph_io::snapshot::read(&path).unwrap();
    assert_eq!(meta.sinks.len(), 1, "the stored state has its sink");
    let mut sim = Simulation::with_sinks(meta.domain, particles, physics, meta.sinks).unwrap();
    sim.set_max_dt(scene.run.max_dt.unwrap());
    let end = sim.time() + span * FREE_FALL_TIME;
    let (mut mean, mut max): (f64, f64) = (0.0, 0.0);
    while !sim.reached(end) {
        let d = sim.step_towards(end).unwrap();
        let m = d.magnetic.expect("MHD diagnostics");
        mean = mean.max(m.div_b_mean);
        max = max.max(m.div_b_max);
    }
    (mean, max, sim.steps())
}

/// To 0.0115 t_ff past the stored state, on two threads (an unstable
/// mode grows from round-off, so its onset depends on the summation
/// order): with the diffusion limit the largest h |div B| / |B| stays
/// below 1 (a divergence error the size of the field's own gradient;
/// measured 0.49 at the start, 0.56 at the end) and the mean below 0.06
/// (measured at most 0.049, +20%); without it (the control) the largest
/// passes 5 (measured 1.2 at 0.0102 t_ff, 21 at 0.0109, 176 at 0.0146).
#[test]
fn the_disc_about_the_sink_stays_stable_under_the_resistivity() {
    let span = 0.0115;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (mean, max, steps) = pool.install(|| evolve_disc(0.3, span));
    let (control_mean, control_max, control_steps) = pool.install(|| evolve_disc(0.0, span));
    println!(
        "disc about the sink, {span} t_ff: with the diffusion limit mean {mean:.3e}, max \
         {max:.3e} ({steps} steps); without it mean {control_mean:.3e}, max {control_max:.3e} \
         ({control_steps} steps)"
    );
    assert!(max < 1.0, "largest h|div B|/|B| {max:e}");
    assert!(mean < 0.06, "mean h|div B|/|B| {mean:e}");
    assert!(
        control_max > 5.0,
        "without the diffusion limit the disc stayed stable (largest {control_max:e}): \
         the test would not see the instability"
    );
}
