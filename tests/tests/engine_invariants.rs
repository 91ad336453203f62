//! Engine-level invariants: the lattice h and grad-h values, Galilean
//! invariance across periodic boundaries, semi-discrete conservation,
//! the two loop forms against each other, and determinism across threads.

use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use sph_engine::{LoopForm, Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_setup::{LatticeKind, lattice, perturb};

const ADIABATIC: EquationOfState = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };

/// Equal-mass particles on a lattice in the unit periodic box, rho0 = 1, h = hfact dx.
fn lattice_particles(
    kind: LatticeKind,
    cells: usize,
    hfact: f64,
    groups: FieldGroups,
) -> (Domain, Particles, f64) {
    let domain = Domain::periodic_cube(-0.5, 0.5).unwrap();
    let grid = lattice(&domain, kind, cells).unwrap();
    let mut p = Particles::new(grid.positions.len(), groups);
    let n = grid.positions.len() as f64;
    p.position = grid.positions;
    p.mass.fill(1.0 / n);
    p.smoothing_length.fill(hfact * grid.spacing);
    (domain, p, grid.spacing)
}

/// A random, strongly non-uniform state: perturbed lattice, random velocities
/// and internal energies.
fn random_state(seed: u64) -> (Domain, Particles) {
    let groups = FieldGroups {
        thermal: true,
        ..FieldGroups::default()
    };
    let (domain, mut p, dx) = lattice_particles(LatticeKind::ClosePacked, 8, 1.2, groups);
    perturb(&mut p.position, &domain, 0.3 * dx, seed);
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed + 1);
    for v in &mut p.velocity {
        *v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.5;
    }
    for u in &mut p.thermal_mut().unwrap().internal_energy {
        *u = rng.uniform(0.5, 2.0);
    }
    (domain, p)
}

#[test]
fn cubic_lattice_h_and_grad_h_match_phantom() {
    // PHANTOM's test_derivs: cubic lattice, M4, hfact 1.2; h within 3.6e-4 of
    // h0 and gradh = 1/Omega = 1.01948 +- 1e-5.
    let (domain, p, dx) = lattice_particles(LatticeKind::Cubic, 12, 1.2, FieldGroups::default());
    let h0 = 1.2 * dx;
    let physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Isothermal { sound_speed: 1.0 },
    );
    let sim = Simulation::new(domain, p, physics).unwrap();
    for (h, rates) in sim.particles().smoothing_length.iter().zip(sim.rates()) {
        assert!((h / h0 - 1.0).abs() < 3.6e-4, "h/h0 = {}", h / h0);
        assert!(
            (rates.inverse_omega - 1.01948).abs() < 1e-5,
            "1/Omega = {}",
            rates.inverse_omega
        );
    }
    let d = sim.diagnostics();
    assert!(
        d.h_evaluations_mean <= 3.0,
        "{} evaluations per particle",
        d.h_evaluations_mean
    );
}

#[test]
fn uniform_motion_through_periodic_boundaries_is_invariant() {
    // PHANTOM's test_step: a uniform lattice moving at v = (1,1,1) crosses the
    // periodic faces. Every pair has v_ab = 0 exactly, so the viscous, PdV and
    // conductive terms vanish exactly; the pressure force cancels between
    // mirror-image neighbours up to the round-off in the drifted positions.
    let groups = FieldGroups {
        thermal: true,
        ..FieldGroups::default()
    };
    let (domain, mut p, dx) = lattice_particles(LatticeKind::Cubic, 12, 1.2, groups);
    p.velocity.fill(Vec3::ONE);
    p.thermal_mut().unwrap().internal_energy.fill(1.5);
    let h0 = 1.2 * dx;
    let mut physics = Physics::new(KernelChoice::CubicM4, ADIABATIC);
    // Converge h to round-off, so that what remains is round-off: with the
    // default 1e-4 the particles' h differ at the 1e-9 level and so do the forces.
    physics.h_tolerance = 1e-10;
    let mut sim = Simulation::new(domain, p, physics).unwrap();
    // Scales of a single neighbour's pressure term: m P/(rho^2 h) per unit
    // length for the acceleration, times c_s for du/dt.
    let (mass, pressure, c_s) = (sim.particles().mass[0], 1.0, (5.0f64 / 3.0).sqrt());
    let acceleration_scale = mass * pressure / h0.powi(4);
    let heating_scale = acceleration_scale * c_s * h0;
    // At the start every v_ab is exactly zero, and so is every du/dt.
    assert!(
        sim.particles()
            .thermal()
            .unwrap()
            .internal_energy_rate
            .iter()
            .all(|&du| du == 0.0)
    );
    for _ in 0..10 {
        sim.step_with_dt(0.2 * dx).unwrap();
        let p = sim.particles();

        let t = p.thermal().unwrap();
        for i in 0..p.len() {
            // The pressure gradient of the drifted lattice is round-off; it
            // feeds v_ab through the predictor, so du/dt is round-off too.
            assert!(
                p.acceleration[i].length() < 1e-12 * acceleration_scale,
                "a = {:?}",
                p.acceleration[i]
            );
            assert!(
                t.internal_energy_rate[i].abs() < 1e-12 * heating_scale,
                "du/dt of {}",
                p.id[i]
            );
            assert!((p.smoothing_length[i] / h0 - 1.0).abs() < 3e-4);
            assert!((p.velocity[i] - Vec3::ONE).length() < 1e-12);
        }
    }
    // Everything crossed at least one periodic face.
    assert!(sim.time() > 1.5 * dx);
}

#[test]
fn semi_discrete_energy_and_momentum_conservation() {
    for seed in [1u64, 2, 3] {
        let (domain, p) = random_state(seed);
        let mut physics = Physics::new(KernelChoice::CubicM4, ADIABATIC);
        physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        let mut sim = Simulation::new(domain, p, physics).unwrap();
        let p = sim.particles();
        let t = p.thermal().unwrap();
        let (mut rate, mut scale, mut force, mut force_scale) = (0.0, 0.0, Vec3::ZERO, 0.0);
        for i in 0..p.len() {
            let work = p.mass[i] * p.velocity[i].dot(p.acceleration[i]);
            let heat = p.mass[i] * t.internal_energy_rate[i];
            rate += work + heat;
            scale += work.abs() + heat.abs();
            force += p.mass[i] * p.acceleration[i];
            force_scale += p.mass[i] * p.acceleration[i].length();
        }
        assert!(
            rate.abs() < 1e-12 * scale,
            "seed {seed}: dE/dt = {rate} of {scale}"
        );
        assert!(
            force.length() < 1e-14 * force_scale,
            "seed {seed}: net force {force:?}"
        );
        let rates = sim.rates();
        assert!(
            rates.iter().all(|r| r.du_viscous >= 0.0),
            "viscous heating must be positive"
        );
        let conductive: f64 = rates
            .iter()
            .zip(&p.mass)
            .map(|(r, m)| m * r.du_conductive)
            .sum();
        let conductive_scale: f64 = rates
            .iter()
            .zip(&p.mass)
            .map(|(r, m)| (m * r.du_conductive).abs())
            .sum();
        assert!(conductive.abs() < 1e-12 * conductive_scale);

        // Momentum change over a step.
        let momentum = |s: &Simulation| -> (Vec3, f64) {
            let p = s.particles();
            let total = p
                .mass
                .iter()
                .zip(&p.velocity)
                .map(|(m, v)| *m * *v)
                .fold(Vec3::ZERO, |a, b| a + b);
            let scale = p
                .mass
                .iter()
                .zip(&p.velocity)
                .map(|(m, v)| m * v.length())
                .sum::<f64>();
            (total, scale)
        };
        let (before, scale) = momentum(&sim);
        sim.step().unwrap();
        let (after, _) = momentum(&sim);
        assert!(
            (after - before).length() <= 1e-14 * scale,
            "seed {seed}: dp = {:?}",
            after - before
        );
    }
}

fn by_id<T: Copy>(p: &Particles, values: &[T]) -> Vec<T> {
    let mut pairs: Vec<(u64, T)> = p.id.iter().copied().zip(values.iter().copied()).collect();
    pairs.sort_by_key(|(id, _)| *id);
    pairs.into_iter().map(|(_, v)| v).collect()
}

#[test]
fn single_loop_and_two_pass_agree() {
    // The single-loop form cannot evaluate conductivity, so compare on an
    // isothermal and on an adiabatic state without it.
    for eos in [EquationOfState::Isothermal { sound_speed: 1.0 }, ADIABATIC] {
        let (domain, mut p) = random_state(7);
        if !eos.evolves_energy() {
            p = p.with_groups(FieldGroups::default());
        }
        let mut physics = Physics::new(KernelChoice::CubicM4, eos);
        physics.force.conductivity = None;
        physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        let mut two = Simulation::new(domain, p.clone(), physics.clone()).unwrap();
        physics.loop_form = LoopForm::SingleLoop;
        let mut one = Simulation::new(domain, p, physics).unwrap();
        for step in 0..3 {
            let a_two = by_id(two.particles(), &two.particles().acceleration);
            let a_one = by_id(one.particles(), &one.particles().acceleration);
            let scale = a_two.iter().map(|a| a.length()).fold(0.0, f64::max);
            for (x, y) in a_two.iter().zip(&a_one) {
                assert!(
                    (*x - *y).length() <= 1e-12 * scale,
                    "step {step}: {x:?} vs {y:?}"
                );
            }
            // Identical density code on identical positions at the start;
            // afterwards the positions differ by the force round-off.
            let (h_two, h_one) = (
                by_id(two.particles(), &two.particles().smoothing_length),
                by_id(one.particles(), &one.particles().smoothing_length),
            );
            let worst = h_two
                .iter()
                .zip(&h_one)
                .map(|(x, y)| (x / y - 1.0).abs())
                .fold(0.0, f64::max);
            if step == 0 {
                assert_eq!(worst, 0.0);
            }
            assert!(worst < 1e-12, "step {step}: h differs by {worst:e}");
            if let (Some(t2), Some(t1)) = (two.particles().thermal(), one.particles().thermal()) {
                let (d2, d1) = (
                    by_id(two.particles(), &t2.internal_energy_rate),
                    by_id(one.particles(), &t1.internal_energy_rate),
                );
                let scale = d2.iter().map(|d| d.abs()).fold(0.0, f64::max);
                for (x, y) in d2.iter().zip(&d1) {
                    assert!((x - y).abs() <= 1e-12 * scale);
                }
            }
            let dt = two.dt_next().min(one.dt_next());
            two.step_with_dt(dt).unwrap();
            one.step_with_dt(dt).unwrap();
        }
    }
}

fn run_with_threads(threads: usize, form: LoopForm, steps: usize) -> Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let (domain, p) = random_state(11);
        let mut physics = Physics::new(KernelChoice::CubicM4, ADIABATIC);
        physics.viscosity = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        if form == LoopForm::SingleLoop {
            physics.force.conductivity = None;
        }
        physics.loop_form = form;
        let mut sim = Simulation::new(domain, p, physics).unwrap();
        for _ in 0..steps {
            sim.step().unwrap();
        }
        sim.particles().clone()
    })
}

#[test]
fn two_pass_is_bit_identical_for_any_thread_count() {
    let one = run_with_threads(1, LoopForm::TwoPass, 5);
    let two = run_with_threads(2, LoopForm::TwoPass, 5);
    let three = run_with_threads(3, LoopForm::TwoPass, 5);
    assert_eq!(one, two);
    assert_eq!(one, three);
}

#[test]
fn single_loop_is_bit_identical_up_to_four_threads() {
    let one = run_with_threads(1, LoopForm::SingleLoop, 5);
    let two = run_with_threads(2, LoopForm::SingleLoop, 5);
    let four = run_with_threads(4, LoopForm::SingleLoop, 5);
    assert_eq!(one, two);
    assert_eq!(one, four);
    // With 8 threads the reactions are summed in 8 groups: round-off differs.
    let eight = run_with_threads(8, LoopForm::SingleLoop, 5);
    let (x1, x8) = (by_id(&one, &one.position), by_id(&eight, &eight.position));
    let spread = x1
        .iter()
        .zip(&x8)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max);
    eprintln!("single loop: max position difference 4 vs 8 groups after 5 steps = {spread:e}");
    assert!(spread < 1e-12, "{spread}");
}

/// The SPH force is the exact gradient of the potential energy: for an
/// isothermal gas E = sum_b m_b c_s^2 ln rho_b, so m_a a_a = -dE/dx_a with the
/// densities (and h) re-solved at each displaced position (Price 2012, Eq. 6
/// follows from the variational principle; PHYSICS_REFERENCE §15).
#[test]
fn force_is_the_gradient_of_the_energy() {
    let (domain, p) = random_state(21);
    let mut p = p.with_groups(FieldGroups::default());
    p.velocity.fill(Vec3::ZERO);
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Isothermal { sound_speed: 1.0 },
    );
    physics.viscosity = ViscositySwitch::Constant { alpha: 0.0 };
    physics.force.beta = 0.0;
    physics.h_tolerance = 1e-12;
    let energy = |p: &Particles| -> (f64, Simulation) {
        let sim = Simulation::new(domain, p.clone(), physics.clone()).unwrap();
        let q = sim.particles();
        let e = q
            .mass
            .iter()
            .zip(&q.density)
            .map(|(m, rho)| m * rho.ln())
            .sum();
        (e, sim)
    };
    let (_, sim) = energy(&p);
    let q = sim.particles();
    for target in [0u64, 17, 99] {
        let a = q.id.iter().position(|&id| id == target).unwrap();
        for axis in 0..3 {
            let delta = 1e-6 * q.smoothing_length[a];
            let mut plus = p.clone();
            plus.position[target as usize][axis] += delta;
            let mut minus = p.clone();
            minus.position[target as usize][axis] -= delta;
            let gradient = (energy(&plus).0 - energy(&minus).0) / (2.0 * delta);
            let force = q.mass[a] * q.acceleration[a][axis];
            assert!(
                (force + gradient).abs() < 1e-5 * force.abs().max(1e-8),
                "particle {target} axis {axis}: m a = {force:e}, -dE/dx = {:e}",
                -gradient
            );
        }
    }
}

#[test]
fn non_finite_input_names_the_particle() {
    let (domain, mut p) = random_state(3);
    p.velocity[42].y = f64::NAN;
    let physics = Physics::new(KernelChoice::CubicM4, ADIABATIC);
    let err = Simulation::new(domain, p, physics).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("particle 42") && text.contains("velocity"),
        "{text}"
    );
}
