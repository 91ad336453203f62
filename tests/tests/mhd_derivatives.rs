//! SPMHD operators against analytic fields (PHANTOM's `test_derivs` set-up,
//! PHYSICS_REFERENCE §14) and the semi-discrete energy balance of ideal MHD
//! with resistivity (§13).

use phantom_rs_validation::analytic::{velocity, velocity_gradient};
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::{MagneticVariable, MhdParams, Resistivity, TensileCorrection};
use sph_setup::{LatticeKind, lattice, perturb};
use std::f64::consts::PI;

const TWO_PI: f64 = 2.0 * PI;

/// The analytic field: a constant part plus sinusoids in every component,
/// with non-zero divergence and curl.
fn field(x: Vec3) -> Vec3 {
    Vec3::new(
        0.2 + 0.1 * (TWO_PI * x.x).sin() + 0.05 * (TWO_PI * x.y).cos(),
        0.3 + 0.1 * (TWO_PI * x.z).cos() + 0.05 * (TWO_PI * x.x).sin(),
        0.5 + 0.1 * (TWO_PI * x.y).sin() + 0.05 * (TWO_PI * x.z).sin(),
    )
}

/// d B^j / d x^i of [`field`], as rows i.
fn gradient(x: Vec3) -> [Vec3; 3] {
    let (sy, sz) = ((TWO_PI * x.y).sin(), (TWO_PI * x.z).sin());
    let (cx, cy, cz) = (
        (TWO_PI * x.x).cos(),
        (TWO_PI * x.y).cos(),
        (TWO_PI * x.z).cos(),
    );
    let k = TWO_PI;
    [
        Vec3::new(0.1 * k * cx, 0.05 * k * cx, 0.0),
        Vec3::new(-0.05 * k * sy, 0.0, 0.1 * k * cy),
        Vec3::new(0.0, -0.1 * k * sz, 0.05 * k * cz),
    ]
}

/// A cubic lattice of `cells`^3 in the unit periodic box, rho0 = 5 (as
/// PHANTOM's test), uniform pressure, at rest, B from [`field`].
fn lattice_with_field(cells: usize) -> (Domain, Particles) {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let grid = lattice(&domain, LatticeKind::Cubic, cells).unwrap();
    let groups = FieldGroups {
        thermal: true,
        magnetic: true,
        ..FieldGroups::default()
    };
    let n = grid.positions.len();
    let mut p = Particles::new(n, groups);
    let rho0 = 5.0;
    p.mass.fill(rho0 / n as f64);
    p.smoothing_length.fill(1.2 * grid.spacing);
    p.thermal_mut().unwrap().internal_energy.fill(1.0);
    let evolved: Vec<Vec3> = grid.positions.iter().map(|&x| field(x) / rho0).collect();
    p.magnetic_mut().unwrap().evolved = evolved;
    p.position = grid.positions;
    (domain, p)
}

fn mhd_physics(tensile: TensileCorrection, resistivity: Resistivity) -> Physics {
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.h_tolerance = 1e-8;
    physics.mhd = Some(MhdParams {
        tensile,
        resistivity,
        ..MhdParams::default()
    });
    physics
}

/// max |numeric - exact| / max |exact| over the particles.
fn relative_error(pairs: impl Iterator<Item = (Vec3, Vec3)>) -> f64 {
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for (numeric, exact) in pairs {
        worst = worst.max((numeric - exact).abs().max_element());
        scale = scale.max(exact.abs().max_element());
    }
    worst / scale
}

/// The induction equation of ideal MHD in SPH form (Price 2012 Eq. 5:
/// d(B/rho)_a/dt = -(1/(Omega_a rho_a^2)) sum_b m_b v_ab (B_a . grad_a W))
/// against its continuum d(B/rho)/dt = ((B/rho) . grad) v on the lattice
/// (uniform rho): second order in h. Measured max error over max value
/// 2.0e-2 at 20^3 and 5.1e-3 at 40^3 (order 1.99); the bound at 40^3 is
/// twice that.
#[test]
fn the_induction_equation_matches_the_analytic_rate() {
    let mut previous: Option<f64> = None;
    for cells in [20, 40] {
        let (domain, mut p) = lattice_with_field(cells);
        p.velocity = p.position.iter().map(|&x| velocity(x)).collect();
        let sim = Simulation::new(
            domain,
            p,
            mhd_physics(TensileCorrection::Never, Resistivity::None),
        )
        .unwrap();
        let q = sim.particles();
        let m = q.magnetic().unwrap();
        let error = relative_error((0..q.len()).map(|i| {
            let (b, g) = (m.evolved[i], velocity_gradient(q.position[i]));
            (m.evolved_rate[i], g[0] * b.x + g[1] * b.y + g[2] * b.z)
        }));
        eprintln!("{cells}^3 cubic lattice, M4: d(B/rho)/dt {error:.2e} (max error / max value)");
        if let Some(coarse) = previous {
            let order = (coarse / error).log2();
            eprintln!("  order {order:.2}");
            assert!(order >= 1.8, "order {order} from 20^3 to 40^3");
            assert!(error < 1e-2, "error {error} at 40^3");
        }
        previous = Some(error);
    }
}

/// The cleaning's term in the induction equation (Tricco & Price 2012,
/// PHYSICS_REFERENCE §6: dB/dt = -grad psi) against an analytic psi on
/// the lattice at rest in a uniform field, where nothing else changes B:
/// d(B/rho)/dt = -grad psi / rho, psi = (psi/c_h) c_h with c_h the fast
/// speed sqrt(c_s^2 + B^2/rho). Second order in h: measured max error over
/// max value 4.06e-2 at 20^3 and 1.02e-2 at 40^3 (order 1.99); the bound
/// at 40^3 is twice that.
#[test]
fn the_cleaning_term_is_minus_grad_psi() {
    let psi =
        |x: Vec3| 0.1 * (TWO_PI * x.x).sin() * (TWO_PI * x.y).cos() + 0.05 * (TWO_PI * x.z).cos();
    let grad_psi = |x: Vec3| {
        Vec3::new(
            0.1 * TWO_PI * (TWO_PI * x.x).cos() * (TWO_PI * x.y).cos(),
            -0.1 * TWO_PI * (TWO_PI * x.x).sin() * (TWO_PI * x.y).sin(),
            -0.05 * TWO_PI * (TWO_PI * x.z).sin(),
        )
    };
    let b0 = Vec3::new(0.2, 0.3, 0.5);
    let mut previous: Option<f64> = None;
    for cells in [20, 40] {
        let (domain, p) = lattice_with_field(cells);
        let mut p = p.with_groups(FieldGroups {
            thermal: true,
            magnetic: true,
            cleaning: true,
            ..FieldGroups::default()
        });
        let rho0 = 5.0;
        let guess = (1.0 + b0.length_squared() / rho0).sqrt();
        p.magnetic_mut().unwrap().evolved.fill(b0 / rho0);
        let psi_over_ch: Vec<f64> = p.position.iter().map(|&x| psi(x) / guess).collect();
        p.cleaning_mut().unwrap().psi_over_ch = psi_over_ch;
        let mut physics = Physics::new(
            KernelChoice::CubicM4,
            EquationOfState::Isothermal { sound_speed: 1.0 },
        );
        physics.h_tolerance = 1e-8;
        physics.mhd = Some(MhdParams {
            tensile: TensileCorrection::Never,
            resistivity: Resistivity::None,
            ..MhdParams::default()
        });
        physics.cleaning = Some(sph_cleaning::CleaningParams::default());
        physics.loop_form = sph_engine::LoopForm::TwoPass;
        let sim = Simulation::new(domain, p, physics).unwrap();
        let q = sim.particles();
        let m = q.magnetic().unwrap();
        let error = relative_error((0..q.len()).map(|i| {
            let rho = q.density[i];
            let c_h = (1.0 + b0.length_squared() / rho).sqrt();
            // psi = (psi/c_h) c_h: the set psi scaled by c_h / guess.
            let exact = -grad_psi(q.position[i]) * (c_h / guess) / rho;
            (m.evolved_rate[i], exact)
        }));
        eprintln!(
            "{cells}^3 cubic lattice, M4: cleaning d(B/rho)/dt vs -grad psi/rho {error:.2e} (max error / max value)"
        );
        if let Some(coarse) = previous {
            let order = (coarse / error).log2();
            eprintln!("  order {order:.2}");
            assert!(order >= 1.8, "order {order} from 20^3 to 40^3");
            assert!(error < 2e-2, "error {error} at 40^3");
        }
        previous = Some(error);
    }
}

#[test]
fn div_b_curl_b_and_the_mhd_force_match_the_analytic_field() {
    let mut previous: Option<(f64, f64, f64)> = None;
    for cells in [40, 80] {
        let (domain, p) = lattice_with_field(cells);
        let rho0 = 5.0;
        for tensile in [TensileCorrection::Never, TensileCorrection::Always] {
            let sim = Simulation::new(domain, p.clone(), mhd_physics(tensile, Resistivity::None))
                .unwrap();
            let q = sim.particles();
            let m = q.magnetic().unwrap();
            let div = relative_error((0..q.len()).map(|i| {
                let g = gradient(q.position[i]);
                (
                    Vec3::splat(m.div_b[i]),
                    Vec3::splat(g[0].x + g[1].y + g[2].z),
                )
            }));
            let curl = relative_error((0..q.len()).map(|i| {
                let g = gradient(q.position[i]);
                let exact = Vec3::new(g[1].z - g[2].y, g[2].x - g[0].z, g[0].y - g[1].x);
                (m.curl_b[i], exact)
            }));
            // div M / rho = [(B.grad)B + B div B - grad(B^2/2)]/rho; the
            // Borve correction removes B div B / rho.
            let force = relative_error((0..q.len()).map(|i| {
                let x = q.position[i];
                let (b, g) = (field(x), gradient(x));
                let b_grad_b = g[0] * b.x + g[1] * b.y + g[2] * b.z;
                let grad_b2 = Vec3::new(g[0].dot(b), g[1].dot(b), g[2].dot(b));
                let div_b = g[0].x + g[1].y + g[2].z;
                let monopole = if tensile == TensileCorrection::Never {
                    b * div_b
                } else {
                    Vec3::ZERO
                };
                (q.acceleration[i], (b_grad_b + monopole - grad_b2) / rho0)
            }));
            eprintln!(
                "{cells}^3 cubic lattice, M4, tensile {tensile:?}: div B {div:.2e}, curl B {curl:.2e}, MHD force {force:.2e} (max error / max value)"
            );
            // Max error over max value at 80^3. PHANTOM's tolerances (at
            // 100^3, per particle) are div B and curl B 1e-3, force 2.5e-2;
            // measured here 4.6e-4, 4.6e-4 and 8.4e-4 (9.4e-4 with the
            // tensile correction), and at 40^3 6.1e-3 in the force, whose
            // second order predicts 1.5e-3 at 80^3: each bound is about
            // twice the measured value.
            if cells == 80 {
                assert!(div < 1e-3, "div B error {div}");
                assert!(curl < 1e-3, "curl B error {curl}");
                assert!(force < 2e-3, "MHD force error {force}");
            }
            if tensile == TensileCorrection::Never {
                // Second order in h: the errors fall by ~4 per doubling.
                if let Some((d0, c0, f0)) = previous {
                    for (name, before, after) in [
                        ("div B", d0, div),
                        ("curl B", c0, curl),
                        ("force", f0, force),
                    ] {
                        let order = (before / after).log2();
                        eprintln!("  {name}: observed order {order:.2}");
                        assert!(order > 1.8, "{name}: order {order}");
                    }
                }
                previous = Some((div, curl, force));
            }
        }
    }
}

/// Perturbed lattice with random velocities, energies and fields.
fn random_magnetised_state(seed: u64) -> (Domain, Particles) {
    let domain = Domain::periodic_cube(-0.5, 0.5).unwrap();
    let mut grid = lattice(&domain, LatticeKind::ClosePacked, 6).unwrap();
    perturb(&mut grid.positions, &domain, 0.3 * grid.spacing, seed);
    let groups = FieldGroups {
        thermal: true,
        magnetic: true,
        ..FieldGroups::default()
    };
    let n = grid.positions.len();
    let mut p = Particles::new(n, groups);
    p.mass.fill(1.0 / n as f64);
    p.smoothing_length.fill(1.2 * grid.spacing);
    p.position = grid.positions;
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed + 7);
    let mut random = || Vec3::new(rng.normal(), rng.normal(), rng.normal());
    for i in 0..n {
        p.velocity[i] = 0.5 * random();
        p.magnetic_mut().unwrap().evolved[i] = random();
    }
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed + 8);
    for u in &mut p.thermal_mut().unwrap().internal_energy {
        *u = rng.uniform(0.5, 2.0);
    }
    (domain, p)
}

#[test]
fn ideal_and_resistive_mhd_conserve_energy_semi_discretely() {
    for (seed, resistivity) in [
        (1u64, Resistivity::None),
        (2, Resistivity::Constant { alpha: 1.0 }),
        (3, Resistivity::Constant { alpha: 1.0 }),
        (4, Resistivity::TriccoPrice { alpha_max: 1.0 }),
        (
            5,
            Resistivity::SourceTerm {
                alpha_min: 0.5,
                alpha_max: 1.0,
                decay: 0.1,
            },
        ),
    ] {
        for variable in [MagneticVariable::BOverRho, MagneticVariable::Field] {
            let (domain, mut p) = random_magnetised_state(seed);
            // The random values are the variable itself (the state has no
            // density yet to convert with).
            p.magnetic_mut().unwrap().variable = variable;
            let mut physics = mhd_physics(TensileCorrection::Never, resistivity);
            physics.viscosity = ViscositySwitch::Constant { alpha: 1.0 };
            physics.mhd = physics.mhd.map(|m| MhdParams { variable, ..m });
            let sim = Simulation::new(domain, p, physics).unwrap();
            let p = sim.particles();
            let t = p.thermal().unwrap();
            let m = p.magnetic().unwrap();
            assert_eq!(m.variable, variable);
            let rates = sim.rates();
            let (mut rate, mut scale) = (0.0, 0.0);
            for i in 0..p.len() {
                let rho = p.density[i];
                let b = m.field(i, rho);
                let drho_dt = -rho * rates[i].div_v;
                // E_mag = sum m B^2/(2 rho) = sum m rho (B/rho)^2 / 2.
                let magnetic = match variable {
                    MagneticVariable::BOverRho => [
                        p.mass[i] * b.length_squared() / (2.0 * rho * rho) * drho_dt,
                        p.mass[i] * b.dot(m.evolved_rate[i]),
                    ],
                    MagneticVariable::Field => [
                        -p.mass[i] * b.length_squared() / (2.0 * rho * rho) * drho_dt,
                        p.mass[i] * b.dot(m.evolved_rate[i]) / rho,
                    ],
                };
                let terms = [
                    p.mass[i] * p.velocity[i].dot(p.acceleration[i]),
                    p.mass[i] * t.internal_energy_rate[i],
                    magnetic[0],
                    magnetic[1],
                ];
                rate += terms.iter().sum::<f64>();
                scale += terms.iter().map(|t| t.abs()).sum::<f64>();
            }
            eprintln!(
                "seed {seed}, {resistivity:?}, evolving {}: dE/dt = {rate:.3e} of {scale:.3e}",
                variable.name()
            );
            assert!(rate.abs() < 1e-12 * scale, "dE/dt = {rate} of {scale}");
            let resistive: Vec<f64> = rates.iter().map(|r| r.du_resistive).collect();
            assert!(
                resistive.iter().all(|&q| q >= 0.0),
                "negative resistive heating"
            );
            if resistivity != Resistivity::None {
                assert!(resistive.iter().any(|&q| q > 0.0));
            }
        }
    }
}
