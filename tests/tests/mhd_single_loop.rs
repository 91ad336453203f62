//! The single loop with MHD (Price 2012 §III.B, evolving B): each particle
//! forms its half of every pair as its density converges and gives the
//! reaction to the neighbour, where the two-pass form sums both halves
//! from each side once every density is known. The same sums in another
//! order, so the two agree to round-off in every output (acceleration,
//! dB/dt, du/dt, div B, curl B, d(psi/c_h)/dt, the signal speed), and the
//! single loop is bit-identical for any thread count up to its group count.

use sph_cleaning::CleaningParams;
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Domain, FieldGroups, MagneticVariable, Particles, Vec3};
use sph_engine::{LoopForm, Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::{MhdParams, Resistivity, TensileCorrection};
use sph_setup::{LatticeKind, lattice, perturb};

/// A perturbed fcc lattice in the unit periodic box with random
/// velocities, energies, fields (B, the evolved variable) and psi/c_h, and
/// a density contrast of 3 (heavier particles at x > 0).
fn random_state(seed: u64, eos: EquationOfState) -> (Domain, Particles) {
    let domain = Domain::periodic_cube(-0.5, 0.5).unwrap();
    let mut grid = lattice(&domain, LatticeKind::ClosePacked, 8).unwrap();
    perturb(&mut grid.positions, &domain, 0.3 * grid.spacing, seed);
    let groups = FieldGroups {
        thermal: eos.evolves_energy(),
        magnetic: true,
        cleaning: true,
        ..FieldGroups::default()
    };
    let n = grid.positions.len();
    let mut p = Particles::new(n, groups);
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed + 1);
    let mut random = || Vec3::new(rng.normal(), rng.normal(), rng.normal());
    for i in 0..n {
        let heavy = grid.positions[i].x > 0.0;
        p.mass[i] = if heavy { 3.0 } else { 1.0 } / n as f64;
        p.smoothing_length[i] = 1.2 * grid.spacing;
        p.velocity[i] = 0.5 * random();
        p.magnetic_mut().unwrap().evolved[i] = random();
        p.cleaning_mut().unwrap().psi_over_ch[i] = 0.3 * random().x;
    }
    p.magnetic_mut().unwrap().variable = MagneticVariable::Field;
    if let Some(t) = p.thermal_mut() {
        let mut rng = Xoshiro256StarStar::seed_from_u64(seed + 2);
        for u in &mut t.internal_energy {
            *u = rng.uniform(0.5, 2.0);
        }
    }
    p.position = grid.positions;
    (domain, p)
}

fn physics(eos: EquationOfState, loop_form: LoopForm, resistivity: Resistivity) -> Physics {
    let mut physics = Physics::new(KernelChoice::CubicM4, eos);
    // The single loop evaluates no conductivity.
    physics.force.conductivity = None;
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    physics.mhd = Some(MhdParams {
        variable: MagneticVariable::Field,
        tensile: TensileCorrection::Phantom,
        resistivity,
        ..MhdParams::default()
    });
    physics.cleaning = Some(CleaningParams::default());
    physics.loop_form = loop_form;
    physics
}

fn by_id<T: Copy>(p: &Particles, values: &[T]) -> Vec<T> {
    let mut pairs: Vec<(u64, T)> = p.id.iter().copied().zip(values.iter().copied()).collect();
    pairs.sort_by_key(|(id, _)| *id);
    pairs.into_iter().map(|(_, v)| v).collect()
}

/// The largest difference of two per-particle vector fields over the
/// largest magnitude of the first.
fn worst_vec(x: &[Vec3], y: &[Vec3]) -> f64 {
    let scale = x.iter().map(|v| v.length()).fold(0.0, f64::max);
    x.iter()
        .zip(y)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max)
        / scale
}

/// As [`worst_vec`]; a field that is zero everywhere (no resistive heating
/// in an isothermal gas) must be zero in both.
fn worst(x: &[f64], y: &[f64]) -> f64 {
    let scale = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let difference = x
        .iter()
        .zip(y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    if scale > 0.0 {
        difference / scale
    } else {
        difference
    }
}

/// Named per-particle fields, by particle id.
type Named<T> = Vec<(&'static str, Vec<T>)>;

/// Every output of one evaluation, by particle id: the vector fields and
/// the scalar ones.
fn outputs(sim: &Simulation) -> (Named<Vec3>, Named<f64>) {
    let p = sim.particles();
    let m = p.magnetic().unwrap();
    let c = p.cleaning().unwrap();
    let rates = sim.rates();
    let mut scalars = vec![
        ("div B", by_id(p, &m.div_b)),
        ("d(psi/c_h)/dt", by_id(p, &c.psi_over_ch_rate)),
        ("alpha_B", by_id(p, &m.alpha_b)),
        (
            "resistive heating",
            by_id(p, &rates.iter().map(|r| r.du_resistive).collect::<Vec<_>>()),
        ),
        (
            "resistive diffusion rate",
            by_id(
                p,
                &rates.iter().map(|r| r.diffusion_rate).collect::<Vec<_>>(),
            ),
        ),
    ];
    if let Some(t) = p.thermal() {
        scalars.push(("du/dt", by_id(p, &t.internal_energy_rate)));
    }
    let vectors = vec![
        ("acceleration", by_id(p, &p.acceleration)),
        ("dB/dt", by_id(p, &m.evolved_rate)),
        ("curl B", by_id(p, &m.curl_b)),
    ];
    (vectors, scalars)
}

/// Round-off: the same terms summed in another order. Measured at most
/// 2.0e-15 of each field's largest value over three steps (d(psi/c_h)/dt,
/// adiabatic, step 2); 1e-12 leaves over two decades for other states.
const ROUND_OFF: f64 = 1e-12;

#[test]
fn single_loop_and_two_pass_agree_with_mhd() {
    let adiabatic = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
    let isothermal = EquationOfState::Isothermal { sound_speed: 1.0 };
    for (eos, resistivity) in [
        (isothermal, Resistivity::Constant { alpha: 1.0 }),
        (adiabatic, Resistivity::TriccoPrice { alpha_max: 1.0 }),
    ] {
        let (domain, p) = random_state(3, eos);
        let mut two = Simulation::new(
            domain,
            p.clone(),
            physics(eos, LoopForm::TwoPass, resistivity),
        )
        .unwrap();
        let mut one =
            Simulation::new(domain, p, physics(eos, LoopForm::SingleLoop, resistivity)).unwrap();
        for step in 0..3 {
            let ((v2, s2), (v1, s1)) = (outputs(&two), outputs(&one));
            for ((name, x), (_, y)) in v2.iter().zip(&v1) {
                let w = worst_vec(x, y);
                eprintln!("{eos:?}, step {step}: {name} differs by {w:.1e} of its largest");
                assert!(
                    w <= ROUND_OFF,
                    "{eos:?}, step {step}: {name} differs by {w:e}"
                );
            }
            for ((name, x), (_, y)) in s2.iter().zip(&s1) {
                let w = worst(x, y);
                eprintln!("{eos:?}, step {step}: {name} differs by {w:.1e} of its largest");
                assert!(
                    w <= ROUND_OFF,
                    "{eos:?}, step {step}: {name} differs by {w:e}"
                );
            }
            let dt = two.dt_next().min(one.dt_next());
            assert!(
                (two.dt_next() / one.dt_next() - 1.0).abs() < ROUND_OFF,
                "the signal speeds differ"
            );
            two.step_with_dt(dt).unwrap();
            one.step_with_dt(dt).unwrap();
        }
    }
}

/// Negative control: the comparison above is not vacuous. The MHD terms
/// move the acceleration and the reactions carry a measurable part of it:
/// without the field the accelerations differ by far more than round-off.
#[test]
fn the_field_is_felt_in_the_single_loop() {
    let eos = EquationOfState::Isothermal { sound_speed: 1.0 };
    let resistivity = Resistivity::Constant { alpha: 1.0 };
    let (domain, p) = random_state(3, eos);
    let mut weak = p.clone();
    for b in &mut weak.magnetic_mut().unwrap().evolved {
        *b *= 1e-3;
    }
    let strong =
        Simulation::new(domain, p, physics(eos, LoopForm::SingleLoop, resistivity)).unwrap();
    let weak = Simulation::new(
        domain,
        weak,
        physics(eos, LoopForm::SingleLoop, resistivity),
    )
    .unwrap();
    let (a, b) = (
        by_id(strong.particles(), &strong.particles().acceleration),
        by_id(weak.particles(), &weak.particles().acceleration),
    );
    let w = worst_vec(&a, &b);
    eprintln!("the field moves the acceleration by {w:.2} of its largest");
    assert!(w > 0.1, "{w}");
}

fn run_with_threads(threads: usize) -> Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let eos = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
        let (domain, p) = random_state(5, eos);
        let physics = physics(
            eos,
            LoopForm::SingleLoop,
            Resistivity::TriccoPrice { alpha_max: 1.0 },
        );
        let mut sim = Simulation::new(domain, p, physics).unwrap();
        for _ in 0..4 {
            sim.step().unwrap();
        }
        sim.particles().clone()
    })
}

#[test]
fn single_loop_with_mhd_is_bit_identical_up_to_four_threads() {
    let one = run_with_threads(1);
    assert_eq!(one, run_with_threads(2));
    assert_eq!(one, run_with_threads(4));
}

/// Initial conditions that give B/rho without a density (a state read
/// from elsewhere, the benchmarks' stirred box) mean B = (B/rho) x the SPH
/// density: evolving B starts from the same B as evolving B/rho does, and a
/// field given with its density is B exactly either way.
#[test]
fn initial_b_over_rho_means_the_same_field_in_either_variable() {
    let eos = EquationOfState::Isothermal { sound_speed: 1.0 };
    for with_density in [false, true] {
        let (domain, mut p) = random_state(9, eos);
        let m = p.magnetic_mut().unwrap();
        m.variable = MagneticVariable::BOverRho;
        if with_density {
            p.density.fill(2.0);
        }
        let given: Vec<Vec3> = p.magnetic().unwrap().evolved.clone();
        let fields: Vec<Vec<Vec3>> = [MagneticVariable::BOverRho, MagneticVariable::Field]
            .into_iter()
            .map(|variable| {
                let mut physics = physics(eos, LoopForm::TwoPass, Resistivity::None);
                physics.mhd = physics.mhd.map(|m| MhdParams { variable, ..m });
                let sim = Simulation::new(domain, p.clone(), physics).unwrap();
                let q = sim.particles();
                let m = q.magnetic().unwrap();
                assert_eq!(m.variable, variable);
                let b: Vec<Vec3> = (0..q.len()).map(|i| m.field(i, q.density[i])).collect();
                by_id(q, &b)
            })
            .collect();
        let w = worst_vec(&fields[0], &fields[1]);
        eprintln!("initial B, density given {with_density}: the variables differ by {w:.1e}");
        if with_density {
            // Evolving B: B/rho x the given density, exactly as set up.
            // Evolving B/rho: re-derived from the first evaluation's SPH
            // density, then read with the second's, which the h iteration
            // places within its tolerance (1e-4 in h, 3e-4 in rho; measured
            // 3.7e-8).
            for (b, q) in fields[1].iter().zip(&given) {
                assert!((*b - *q * 2.0).length() <= 1e-15 * b.length());
            }
            assert!(w <= 3e-4, "{w}");
        } else {
            // Both B = (B/rho) x the same SPH density.
            assert!(w <= ROUND_OFF, "{w}");
        }
    }
}
