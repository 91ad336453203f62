//! Self-gravity in the engine (issue 21): a uniform sphere's potential
//! against the analytic one, Evrard's (1988) collapse conserving energy
//! through the bounce, and the n = 1 polytrope staying in equilibrium;
//! plus the refusal of a periodic box.

use sph_core::{Domain, Vec3};
use sph_engine::TimestepChoice;
use sph_engine::{Diagnostics, Simulation};
use sph_gravity::{GravityInput, GravityParams, SelfGravity, SofteningChoice};
use sph_io::scene::Scene;
use sph_kernels::KernelChoice;
use sph_setup::{RadialProfile, Sphere};

/// A preset scene's simulation with global timesteps.
fn preset(name: &str, particles: usize) -> Simulation {
    let mut scene = Scene::preset(name, Some(particles)).unwrap();
    scene.run.timesteps = TimestepChoice::Global;
    let physics = scene.physics();
    let ic = scene.problem.build(&scene.setup_physics()).unwrap();
    Simulation::new(ic.domain, ic.particles, physics).unwrap()
}

/// Phi(r) = -G M (3 R^2 - r^2) / (2 R^3) inside a uniform sphere; at the
/// particles, with h from the SPH density: within 0.5% of it inside 0.8 R
/// (the softened sum of a lattice; measured 2.6e-3), and the potential
/// energy within 1% of -3/5 G M^2 / R (measured 1.9e-3: the kernel
/// self-energies and the surface smoothed over h).
#[test]
fn a_uniform_sphere_has_the_analytic_potential() {
    let ic = Sphere {
        particles: 20_000,
        mass: 1.0,
        radius: 1.0,
        profile: RadialProfile::Uniform,
        internal_energy: Some(0.0),
        hfact: 1.2,
    }
    .build()
    .unwrap();
    let mut physics = sph_engine::Physics::new(
        KernelChoice::CubicM4,
        sph_hydro::eos::EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.gravity = Some(GravityParams::default());
    let sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    let d = sim.diagnostics();
    let w = d.gravitational_energy.unwrap();
    let p = sim.particles();
    let gravity = SelfGravity::new(GravityParams::default(), KernelChoice::CubicM4);
    let omega = vec![1.0; p.len()];
    let field = gravity.evaluate(
        &GravityInput {
            position: &p.position,
            mass: &p.mass,
            smoothing_length: &p.smoothing_length,
            density: &p.density,
            omega: &omega,
            previous_acceleration: None,
        },
        None,
    );
    let mut worst: f64 = 0.0;
    for (x, phi) in p.position.iter().zip(&field.potential) {
        let r = x.length();
        if r < 0.8 {
            let exact = -(3.0 - r * r) / 2.0;
            worst = worst.max((phi / exact - 1.0).abs());
        }
    }
    let w_error = (w / -0.6 - 1.0).abs();
    println!(
        "uniform sphere, N = {}: largest |Phi/Phi_exact - 1| inside 0.8 R {worst:.2e}; W = {w:.5} ({w_error:.2e} from -3/5)",
        p.len()
    );
    assert!(worst < 5e-3, "potential off by {worst:e}");
    assert!(w_error < 1e-2, "W = {w}");
}

/// Evrard's collapse (M = R = G = 1, rho ~ 1/r, u = 0.05, gamma = 5/3) with
/// about 5000 particles and global timesteps, the preset's physics (alpha =
/// 1, conductivity with the |v . r_hat| signal), to t = 3 through the
/// bounce (thermal energy peaks near t = 1.1): the issue's |dE|/|E| <= 1e-3
/// at every step (measured 2.9e-4); the largest |sum m v| below 1e-3 of the
/// largest sum m|v| (the tree's force error; measured 1.7e-4); the initial
/// W within 2% of -2/3 G M^2/R (the unsoftened 1/r sphere; measured
/// -0.6635).
///
/// Against PHANTOM on the same particles (`tests/reference/`, PHANTOM's
/// run with individual timesteps): kinetic, thermal and potential energy
/// at each of PHANTOM's 306 output times within 6e-3 of |E_0| (measured
/// 1.2e-3, 1.7e-3 and 3.0e-3; see the note at the bound).
#[test]
fn evrard_collapse_conserves_energy_through_the_bounce() {
    let mut sim = preset("evrard", 5000);
    let initial: Diagnostics = sim.diagnostics();
    let w0 = initial.gravitational_energy.unwrap();
    let mut worst: f64 = 0.0;
    let mut peak = (0.0, 0.0);
    // |sum m v| against the largest sum m|v| of the run (at t = 0 both vanish).
    let (mut net, mut scale): (f64, f64) = (0.0, 0.0);
    // (t, kinetic, thermal, potential) after every step.
    let mut history = vec![(0.0, initial.kinetic_energy, initial.thermal_energy, w0)];
    while !sim.reached(3.0) {
        let d = sim.step_towards(3.0).unwrap();
        history.push((
            d.time,
            d.kinetic_energy,
            d.thermal_energy,
            d.gravitational_energy.unwrap(),
        ));
        worst =
            worst.max((d.total_energy - initial.total_energy).abs() / initial.total_energy.abs());
        if d.thermal_energy > peak.1 {
            peak = (d.time, d.thermal_energy);
        }
        net = net.max(d.linear_momentum.length());
        let p = sim.particles();
        scale = scale.max(
            p.mass
                .iter()
                .zip(&p.velocity)
                .map(|(m, v)| m * v.length())
                .sum(),
        );
    }
    let momentum = net / scale;
    println!(
        "Evrard, N = {}: {} steps, max |dE|/|E| {worst:.2e}, W0 {w0:.4}, thermal peak {:.3} at t = {:.3}, max |p| / max sum m|v| {momentum:.1e}",
        sim.particles().len(),
        sim.steps(),
        peak.1,
        peak.0
    );
    assert!(worst <= 1e-3, "energy error {worst:e}");
    assert!((w0 / (-2.0 / 3.0) - 1.0).abs() < 0.02, "W0 = {w0}");
    assert!(momentum < 1e-3, "momentum {momentum:e}");
    // The bounce happened: the thermal energy rose from 0.05 past 1.
    assert!(
        peak.1 > 1.0 && (0.8..1.5).contains(&peak.0),
        "thermal peak {peak:?}"
    );
    // PHANTOM's curves: ours interpolated linearly to each of its times.
    let reference = phantom_evrard_energies();
    let at = |t: f64, value: fn(&(f64, f64, f64, f64)) -> f64| {
        let k = history
            .partition_point(|h| h.0 < t)
            .clamp(1, history.len() - 1);
        let (a, b) = (&history[k - 1], &history[k]);
        let w = (t - a.0) / (b.0 - a.0);
        value(a) * (1.0 - w) + value(b) * w
    };
    let scale = initial.total_energy.abs();
    let mut differences = [0.0f64; 3];
    for &(t, kinetic, thermal, potential) in &reference {
        let ours = [at(t, |h| h.1), at(t, |h| h.2), at(t, |h| h.3)];
        for (d, (o, p)) in differences
            .iter_mut()
            .zip(ours.iter().zip([kinetic, thermal, potential]))
        {
            *d = d.max((o - p).abs() / scale);
        }
    }
    println!(
        "Evrard against PHANTOM ({} times to t = 3): max |ours - PHANTOM| / |E0|: kinetic {:.1e}, thermal {:.1e}, potential {:.1e}",
        reference.len(),
        differences[0],
        differences[1],
        differences[2]
    );
    // Two codes of the same equations differ by their time stepping and
    // tree errors: PHANTOM conserves the energy to 2.2e-3 of |E0| on this
    // run, phantom-rs to 2.9e-4 here, and the curves agree to that order
    // (measured 1.2e-3 / 1.7e-3 / 3.0e-3; with individual steps in both
    // codes 2.1e-3 / 4.2e-3 / 3.7e-3, tests/reference/phantom-evrard.sh).
    // Bound 6e-3: twice the largest measured here.
    assert!(
        differences.iter().all(|&d| d < 6e-3),
        "energies differ from PHANTOM's by {differences:?} of |E0|"
    );
}

/// PHANTOM's (time, kinetic, thermal, potential energy) of Evrard's
/// collapse on these particles to t = 3 (`tests/reference/phantom-evrard-4664.ev`).
fn phantom_evrard_energies() -> Vec<(f64, f64, f64, f64)> {
    let text = include_str!("../reference/phantom-evrard-4664.ev");
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().expect("a number"))
                .collect();
            // time, ekin, etherm, emag, epot, ...
            (v[0], v[1], v[2], v[4])
        })
        .filter(|r| r.0 <= 3.0)
        .collect()
}

/// The n = 1 polytrope (M = R = G = 1, gamma = 2) stays in equilibrium
/// for 10 dynamical times sqrt(R^3/GM): the mass-weighted SPH density in
/// five radial shells inside the half-mass radius within 2% of rho_c
/// sin(x)/x (the criterion). Measured with ~1e4 particles: 0.83% at
/// t = 0 (the kernel's O(h^2) smoothing of the concave profile: 1.32% with
/// 5e3) and 0.71% at t = 10 (1.42% without conductivity; with 5e3 and
/// without it 1.95%).
#[test]
fn the_polytrope_stays_in_equilibrium() {
    // The star's entropy is set in SPH's own density: u = K rho_SPH (K =
    // 2/pi), so P = K rho^2 holds at the particles from the start.
    let mut scene = Scene::preset("polytrope", Some(10_000)).unwrap();
    scene.run.timesteps = TimestepChoice::Global;
    let mut ic = scene.problem.build(&scene.setup_physics()).unwrap();
    let first = Simulation::new(ic.domain, ic.particles.clone(), scene.physics()).unwrap();
    let by_id: std::collections::HashMap<u64, f64> = first
        .particles()
        .id
        .iter()
        .copied()
        .zip(first.particles().density.iter().copied())
        .collect();
    let ids = ic.particles.id.clone();
    if let Some(t) = ic.particles.thermal_mut() {
        for (u, id) in t.internal_energy.iter_mut().zip(&ids) {
            *u = 2.0 / std::f64::consts::PI * by_id[id];
        }
    }
    let mut sim = Simulation::new(ic.domain, ic.particles, scene.physics()).unwrap();
    let profile = RadialProfile::PolytropeN1;
    let half_mass = {
        // M(r)/M = 1/2 at x = pi r / R where sin x - x cos x = pi / 2.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if profile.enclosed_fraction(mid, 1.0) < 0.5 {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo
    };
    let profile_error = |sim: &Simulation| {
        let p = sim.particles();
        let centre: Vec3 = p
            .position
            .iter()
            .zip(&p.mass)
            .map(|(x, m)| *x * *m)
            .sum::<Vec3>()
            / p.mass.iter().sum::<f64>();
        let shells = 5;
        let mut worst: f64 = 0.0;
        for s in 0..shells {
            let (lo, hi) = (
                half_mass * s as f64 / shells as f64,
                half_mass * (s + 1) as f64 / shells as f64,
            );
            let (mut rho_sph, mut rho_exact) = (0.0, 0.0);
            for i in 0..p.len() {
                let r = (p.position[i] - centre).length();
                if r >= lo && r < hi {
                    rho_sph += p.mass[i] * p.density[i];
                    rho_exact += p.mass[i] * profile.density(r, 1.0, 1.0);
                }
            }
            worst = worst.max((rho_sph / rho_exact - 1.0).abs());
        }
        worst
    };
    let start = profile_error(&sim);
    sim.advance_to(10.0, |_| {}).unwrap();
    let end = profile_error(&sim);
    println!(
        "polytrope, N = {}: shell density error inside r_half = {half_mass:.3}: {start:.2e} at t = 0, {end:.2e} at t = 10 ({} steps)",
        sim.particles().len(),
        sim.steps()
    );
    assert!(end < 0.02, "density profile off by {end:e} at t = 10");
}

/// A periodic box with self-gravity is refused (no Ewald sums), naming
/// the section, unless asked for without images (`periodic = "isolated"`).
#[test]
fn self_gravity_refuses_a_periodic_box() {
    let ic = Sphere::evrard(500, 1.2).build().unwrap();
    let mut physics = sph_engine::Physics::new(
        KernelChoice::CubicM4,
        sph_hydro::eos::EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.gravity = Some(GravityParams {
        softening: SofteningChoice::Adaptive,
        ..GravityParams::default()
    });
    let periodic = Domain::periodic_cube(-2.0, 2.0).unwrap();
    let error = Simulation::new(periodic, ic.particles.clone(), physics.clone())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("gravity") && error.contains("periodic"),
        "{error}"
    );
    // Asked for by name, gravity without images: the same energy as in the
    // open domain while every particle is far from the faces (to round-off:
    // the periodic neighbour grid sums the densities in another order).
    let mut isolated = physics.clone();
    isolated.gravity = physics.gravity.map(|g| GravityParams {
        periodic: sph_gravity::PeriodicGravity::Isolated,
        ..g
    });
    let boxed = Simulation::new(periodic, ic.particles.clone(), isolated.clone()).unwrap();
    let open = Simulation::new(Domain::open(), ic.particles, isolated).unwrap();
    let energy = |s: &Simulation| s.diagnostics().gravitational_energy.unwrap();
    let (a, b) = (energy(&boxed), energy(&open));
    assert!((a / b - 1.0).abs() < 1e-12, "{a} in the box, {b} open");
}
