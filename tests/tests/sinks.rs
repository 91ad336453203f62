//! Sink particles in the engine (issue 21; Bate, Bonnell & Price 1995):
//! accretion conserves mass, momentum and angular momentum to round-off;
//! a cold uniform cloud falls onto a central sink at the rate radial free
//! fall predicts; a cold dense cloud forms a sink where it is densest, a
//! hot one (thermally supported) none.

use sph_core::{FieldGroups, Sink, Vec3};
use sph_engine::{Diagnostics, Physics, Simulation, Timesteps};
use sph_gravity::{GravityParams, SinkParams};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::{RadialProfile, Sphere};

/// The sound speed of the isothermal clouds: cold (c_s^2 = 1e-4 G M/R).
const ISOTHERMAL_SOUND_SPEED: f64 = 0.01;

/// A gas sphere (M_gas, R = 1) with the sinks given, the timesteps given,
/// alpha = 1.
struct Cloud {
    particles: usize,
    gas_mass: f64,
    profile: RadialProfile,
    /// Adiabatic (gamma = 5/3) with this u, or isothermal at
    /// [`ISOTHERMAL_SOUND_SPEED`] (`None`).
    internal_energy: Option<f64>,
    /// Rigid rotation of the gas about z.
    rotation: f64,
    self_gravity: bool,
    sinks: SinkParams,
    timesteps: Timesteps,
    /// Pressureless and inviscid (u = 0, alpha = beta = 0, adiabatic):
    /// the sinks' pull is the only force, so the hydro's own momentum
    /// error under individual steps cannot hide the sinks'.
    dust: bool,
}

impl Cloud {
    fn build(&self, sinks: Vec<Sink>) -> Simulation {
        let mut ic = Sphere {
            particles: self.particles,
            mass: self.gas_mass,
            radius: 1.0,
            profile: self.profile,
            internal_energy: Some(self.internal_energy.unwrap_or(0.0)),
            hfact: 1.2,
        }
        .build()
        .unwrap();
        let p = &mut ic.particles;
        for i in 0..p.len() {
            p.velocity[i] = Vec3::Z.cross(p.position[i]) * self.rotation;
        }
        let eos = match self.internal_energy {
            Some(_) => EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
            None => {
                let groups = FieldGroups {
                    thermal: false,
                    ..ic.particles.groups()
                };
                ic.particles = ic.particles.with_groups(groups);
                EquationOfState::Isothermal {
                    sound_speed: ISOTHERMAL_SOUND_SPEED,
                }
            }
        };
        let mut physics = Physics::new(KernelChoice::CubicM4, eos);
        physics.gravity = self.self_gravity.then(GravityParams::default);
        if self.self_gravity {
            // Self-gravity's zeta comes from the two-pass density pass.
            physics.loop_form = sph_engine::LoopForm::TwoPass;
        }
        physics.sinks = Some(self.sinks);
        physics.timesteps = self.timesteps;
        if self.dust {
            physics.viscosity = ViscositySwitch::Constant { alpha: 0.0 };
            physics.force.beta = 0.0;
        }
        Simulation::with_sinks(ic.domain, ic.particles, physics, sinks).unwrap()
    }
}

/// Total mass, momentum and angular momentum (sinks' spins included) of
/// gas and sinks, and the scales their errors are measured against:
/// sum m|v| and sum m|x x v|.
fn totals(sim: &Simulation) -> (f64, Vec3, Vec3, f64, f64) {
    let p = sim.particles();
    let (mut mass, mut momentum, mut angular) = (0.0, Vec3::ZERO, Vec3::ZERO);
    let (mut p_scale, mut l_scale) = (0.0, 0.0);
    for i in 0..p.len() {
        let (m, x, v) = (p.mass[i], p.position[i], p.velocity[i]);
        mass += m;
        momentum += m * v;
        angular += m * x.cross(v);
        p_scale += m * v.length();
        l_scale += m * x.cross(v).length();
    }
    for s in sim.sinks() {
        mass += s.mass;
        momentum += s.mass * s.velocity;
        angular += s.angular_momentum();
        p_scale += s.mass * s.velocity.length();
        l_scale += (s.mass * s.position.cross(s.velocity)).length() + s.spin.length();
    }
    (mass, momentum, angular, p_scale, l_scale)
}

/// A uniform cloud (N ~ 1000, M_gas = 0.5, R = 1, no self-gravity)
/// rotating at `rotation` about z around a moving sink (M = 0.5, r_acc =
/// 0.1, no creation).
fn cloud_around_moving_sink(
    rotation: f64,
    timesteps: Timesteps,
    dust: bool,
    internal_energy: f64,
) -> Simulation {
    let cloud = Cloud {
        particles: 1000,
        gas_mass: 0.5,
        profile: RadialProfile::Uniform,
        internal_energy: Some(internal_energy),
        rotation,
        self_gravity: false,
        sinks: SinkParams {
            density_threshold: None,
            accretion_radius: 0.1,
            ..SinkParams::default()
        },
        timesteps,
        dust,
    };
    let sink = Sink {
        id: u64::MAX,
        position: Vec3::new(0.02, -0.01, 0.0),
        velocity: Vec3::new(0.05, 0.0, 0.01),
        mass: 0.5,
        spin: Vec3::ZERO,
        accretion_radius: 0.1,
    };
    cloud.build(vec![sink])
}

/// The worst relative errors in mass, momentum and angular momentum of
/// gas plus sinks (against the total mass, sum m|v| and sum m|x x v|)
/// over the (sub)steps to `t_end`; `each_step` sees every one.
fn worst_conservation_to(
    sim: &mut Simulation,
    t_end: f64,
    mut each_step: impl FnMut(&Simulation, &Diagnostics),
) -> (f64, f64, f64) {
    let (m0, p0, l0, _, _) = totals(sim);
    let (mut worst_m, mut worst_p, mut worst_l): (f64, f64, f64) = (0.0, 0.0, 0.0);
    while !sim.reached(t_end) {
        let d = sim.step_towards(t_end).unwrap();
        let (m, p, l, p_scale, l_scale) = totals(sim);
        worst_m = worst_m.max((m - m0).abs() / m0);
        worst_p = worst_p.max((p - p0).length() / p_scale);
        worst_l = worst_l.max((l - l0).length() / l_scale);
        each_step(sim, &d);
    }
    (worst_m, worst_p, worst_l)
}

/// A slowly rotating cold cloud (Omega = 0.1, u = 1e-4) around the
/// moving sink, every force pairwise (hydro and sink-gas, global steps),
/// to t = 0.8 while over a hundred particles are accreted: mass conserved
/// to 1e-14 (relative), momentum and angular momentum (orbital + spin) to
/// 1e-13 of sum m|v| and sum m|x x v| at every step (measured: see the
/// output). The spin the sink collects is far above that tolerance (so
/// dropping it fails), and the diagnostics' totals, which include the
/// sinks, agree.
#[test]
fn accretion_conserves_mass_momentum_and_angular_momentum() {
    let mut sim = cloud_around_moving_sink(0.1, Timesteps::Global, false, 1e-4);
    let (worst_m, worst_p, worst_l) = worst_conservation_to(&mut sim, 0.8, |sim, d| {
        let (_, p, l, p_scale, l_scale) = totals(sim);
        assert!((d.linear_momentum - p).length() <= 1e-12 * p_scale);
        assert!((d.angular_momentum - l).length() <= 1e-12 * l_scale);
        assert_eq!(d.sinks.unwrap().count, 1);
    });
    let (accreted, created) = sim.sink_events();
    let s = sim.sinks()[0];
    let (_, _, _, _, l_scale) = totals(&sim);
    println!(
        "accretion: {} steps, {accreted} particles accreted ({} left), sink mass {:.4}, |spin| {:.2e} \
         ({:.1e} of sum m|x x v|); worst mass {worst_m:.1e}, momentum {worst_p:.1e}, angular momentum {worst_l:.1e}",
        sim.steps(),
        sim.particles().len(),
        s.mass,
        s.spin.length(),
        s.spin.length() / l_scale
    );
    assert!(accreted >= 100, "only {accreted} accreted");
    assert_eq!(created, 0);
    assert!(worst_m <= 1e-14, "mass {worst_m:e}");
    assert!(worst_p <= 1e-13, "momentum {worst_p:e}");
    assert!(worst_l <= 1e-13, "angular momentum {worst_l:e}");
    assert!(
        s.spin.length() / l_scale > 1e-6,
        "the spin check would be vacuous"
    );
}

/// The cloud faster (Omega = 0.3) as pressureless, inviscid dust (the
/// sinks' pull is the only force) with individual timesteps, to t = 0.8
/// while gas is accreted: the gas close to the sink steps many times
/// within each step of the gas far out, yet mass, momentum and angular
/// momentum of gas plus sink stay within 1e-13 of sum m|v| and sum
/// m|x x v| at every substep (measured 6.1e-16 and 3.0e-15), because each
/// substep kicks every gas particle and the sink by the same pair forces
/// at the same positions (a leapfrog of the pairs on the substep). Kicking
/// the gas by the sink only on its own steps, the sink on every substep,
/// left 3.7e-3 and 5.4e-4 here. The control: the bins must spread over at
/// least three levels, or the test would be the global-step one again.
#[test]
fn sink_pull_stays_pairwise_with_individual_timesteps() {
    let mut sim = cloud_around_moving_sink(0.3, Timesteps::Individual, true, 0.0);
    sim.set_max_dt(0.1);
    let mut deepest = 0;
    let (worst_m, worst_p, worst_l) = worst_conservation_to(&mut sim, 0.8, |sim, _| {
        let (occupancy, _) = sim.bin_occupancy().unwrap();
        deepest = deepest.max(occupancy.iter().rposition(|&n| n > 0).unwrap_or(0));
    });
    let (accreted, _) = sim.sink_events();
    println!(
        "dust onto a sink, individual steps: {} substeps, bins 0..={deepest}, {accreted} accreted; \
         worst mass {worst_m:.1e}, momentum {worst_p:.1e}, angular momentum {worst_l:.1e}",
        sim.steps()
    );
    assert!(deepest >= 3, "the bins spread over only {deepest} levels");
    assert!(accreted >= 100, "only {accreted} accreted");
    assert!(worst_m <= 1e-14, "mass {worst_m:e}");
    assert!(worst_p <= 1e-13, "momentum {worst_p:e}");
    assert!(worst_l <= 1e-13, "angular momentum {worst_l:e}");
}

/// Radial free fall of a cold uniform sphere (R = G = 1, M_gas = 0.5,
/// isothermal with c_s^2 = 1e-4) onto a sink of M_s = 0.5 at its centre
/// (r_acc = 0.1), with self-gravity: each shell r0 keeps the mass inside
/// it, M(r0) = M_s + M_gas (r0/R)^3 (shells do not cross), and reaches
/// r_acc after t(r0) = sqrt(r0^3 / (2 G M(r0))) (arccos sqrt(x) +
/// sqrt(x (1 - x))), x = r_acc / r0. The times at which a quarter, half
/// and three quarters of the gas has been accreted (f = (r0/R)^3) against
/// that, at two resolutions: the worst within 4% with ~3600 particles
/// (measured 2.75%; the artificial viscosity of the converging flow,
/// which acts as a pressure of order alpha |v_ab|^2, delays the gas), and
/// falling at least as h^1.4 from ~1550 (measured h^2.2, 5.0% to 2.75%;
/// h^2 expected of the viscous pressure; `run(12_000)` in place of
/// `run(4000)` gives 1.2%). Adiabatic gas (`internal_energy: Some(1e-4)`)
/// is heated by that viscosity to u ~ 0.1 v^2 and falls 11% late at N ~
/// 3600: the test is isothermal.
#[test]
fn a_cold_cloud_falls_onto_a_sink_at_the_free_fall_rate() {
    let (m_gas, m_sink, r_acc) = (0.5, 0.5, 0.1);
    let free_fall = |fraction: f64| {
        let r0 = fraction.cbrt();
        let x = r_acc / r0;
        let enclosed = m_sink + m_gas * fraction;
        (r0.powi(3) / (2.0 * enclosed)).sqrt() * (x.sqrt().acos() + (x * (1.0 - x)).sqrt())
    };
    let fractions = [0.25, 0.5, 0.75];
    // The worst relative error of the three times, and the particles.
    let run = |particles: usize| -> (f64, usize) {
        let cloud = Cloud {
            particles,
            gas_mass: m_gas,
            profile: RadialProfile::Uniform,
            internal_energy: None,
            rotation: 0.0,
            self_gravity: true,
            sinks: SinkParams {
                accretion_radius: r_acc,
                ..SinkParams::default()
            },
            timesteps: Timesteps::Global,
            dust: false,
        };
        let sink = Sink {
            id: u64::MAX,
            position: Vec3::ZERO,
            velocity: Vec3::ZERO,
            mass: m_sink,
            spin: Vec3::ZERO,
            accretion_radius: r_acc,
        };
        let mut sim = cloud.build(vec![sink]);
        let n = sim.particles().len();
        let mut crossed = [f64::NAN; 3];
        let (mut t_before, mut f_before) = (0.0, 0.0);
        let end = 1.2 * free_fall(0.75);
        while !sim.reached(end) && crossed[2].is_nan() {
            sim.step_towards(end).unwrap();
            let f = (sim.sinks()[0].mass - m_sink) / m_gas;
            for (k, &target) in fractions.iter().enumerate() {
                if crossed[k].is_nan() && f >= target {
                    crossed[k] =
                        t_before + (sim.time() - t_before) * (target - f_before) / (f - f_before);
                }
            }
            (t_before, f_before) = (sim.time(), f);
        }
        let mut worst: f64 = 0.0;
        for (k, &f) in fractions.iter().enumerate() {
            let exact = free_fall(f);
            let error = crossed[k] / exact - 1.0;
            println!(
                "N = {n}: {:.0}% accreted at t = {:.4}, radial free fall {exact:.4} ({error:+.2e})",
                100.0 * f,
                crossed[k]
            );
            // NaN (never reached) fails the comparisons below.
            worst = if error.is_nan() {
                f64::NAN
            } else {
                worst.max(error.abs())
            };
        }
        (worst, n)
    };
    let (coarse, n_coarse) = run(1300);
    let (fine, n_fine) = run(4000);
    let order = (coarse / fine).ln() / (n_fine as f64 / n_coarse as f64).cbrt().ln();
    println!("free fall onto a sink: worst {coarse:.2e} -> {fine:.2e}, order in h {order:.2}");
    assert!(fine < 0.04, "accretion times off by {fine:e}");
    assert!(order > 1.4, "error falls as h^{order:.2}");
}

/// A cold cloud with Evrard's rho ~ 1/r profile (N ~ 3000, u = 1e-3, so
/// alpha = E_therm/|E_grav| ~ 1e-3) whose centre starts above the
/// threshold forms a sink there within the first steps (the first step
/// has div v = 0 and is refused: the flow is not yet converging), from
/// the densest gas, with the gas within r_acc of it, mass conserved to
/// round-off. Negative controls: the same cloud hot (u = 1) forms none
/// though its centre starts as dense (it expands: div v > 0, BBP95's
/// check 4; each check's own refusal is sph-gravity's unit test); and no
/// sink forms without a threshold.
#[test]
fn a_cold_dense_centre_forms_a_sink_and_a_hot_one_does_not() {
    let cloud = |u: f64, threshold: Option<f64>, r_acc: f64| Cloud {
        particles: 3000,
        gas_mass: 1.0,
        profile: RadialProfile::InverseR,
        internal_energy: Some(u),
        rotation: 0.0,
        self_gravity: true,
        sinks: SinkParams {
            density_threshold: threshold,
            accretion_radius: r_acc,
            ..SinkParams::default()
        },
        timesteps: Timesteps::Global,
        dust: false,
    };
    // Threshold and radius from the initial state: half the largest
    // density, and 3 h of the densest particle (check h < r_acc/2 holds).
    let probe = cloud(1e-3, None, 1.0).build(Vec::new());
    let p = probe.particles();
    let densest = (0..p.len())
        .max_by(|&a, &b| p.density[a].total_cmp(&p.density[b]))
        .unwrap();
    let (threshold, r_acc) = (0.5 * p.density[densest], 3.0 * p.smoothing_length[densest]);
    let above = p.density.iter().filter(|&&d| d > threshold).count();
    let n0 = p.len();
    println!(
        "dense centre: rho_max {:.3}, threshold {threshold:.3} ({above} particles above), r_acc {r_acc:.4}",
        p.density[densest]
    );
    assert!(above > 1);

    let mut cold = cloud(1e-3, Some(threshold), r_acc).build(Vec::new());
    let gas_mass = |sim: &Simulation| sim.particles().mass.iter().sum::<f64>();
    let m0 = gas_mass(&cold);
    let mut formed_at = None;
    for step in 1..=10 {
        cold.step_towards(1.0).unwrap();
        let sink_mass: f64 = cold.sinks().iter().map(|s| s.mass).sum();
        assert!(((gas_mass(&cold) + sink_mass) / m0 - 1.0).abs() < 1e-14);
        if formed_at.is_none() && !cold.sinks().is_empty() {
            formed_at = Some(step);
        }
    }
    let (accreted, created) = cold.sink_events();
    let s = cold.sinks().first().copied();
    println!(
        "cold: sink formed at step {formed_at:?}, {created} created, {accreted} gas accreted, first {s:?}"
    );
    let s = s.expect("no sink formed in the cold cloud");
    assert_eq!(
        formed_at,
        Some(2),
        "the first step has div v = 0 everywhere"
    );
    assert!(s.position.length() < r_acc, "formed at {:?}", s.position);
    assert!(
        n0 - cold.particles().len() > 10,
        "a sink of a few particles only"
    );

    let mut hot = cloud(1.0, Some(threshold), r_acc).build(Vec::new());
    let mut dense_steps = 0;
    for _ in 0..10 {
        hot.step_towards(1.0).unwrap();
        dense_steps += usize::from(hot.particles().density.iter().any(|&d| d > threshold));
    }
    println!("hot: {dense_steps} of 10 steps with gas above the threshold");
    assert!(dense_steps >= 2, "the control would be vacuous");
    assert!(
        hot.sinks().is_empty(),
        "a thermally supported centre formed a sink"
    );
    let mut no_threshold = cloud(1e-3, None, r_acc).build(Vec::new());
    for _ in 0..10 {
        no_threshold.step_towards(1.0).unwrap();
    }
    assert!(no_threshold.sinks().is_empty());
    assert_eq!(no_threshold.particles().len(), n0);
}

/// Sinks need open boundaries: a periodic box is refused, naming the
/// section.
#[test]
fn sinks_refuse_a_periodic_box() {
    let ic = Sphere::evrard(500, 1.2).build().unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.sinks = Some(SinkParams::default());
    let periodic = sph_core::Domain::periodic_cube(-2.0, 2.0).unwrap();
    let Err(err) = Simulation::new(periodic, ic.particles, physics) else {
        panic!("a periodic box with sinks was accepted");
    };
    let err = err.to_string();
    assert!(err.contains("sinks") && err.contains("periodic"), "{err}");
}
