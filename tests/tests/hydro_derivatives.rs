//! The hydrodynamic operators against analytic fields (PHANTOM's
//! `test_derivs`, PHYSICS_REFERENCE §14): div v, the pressure force and the
//! PdV heating on a lattice carrying smooth sinusoidal fields, converging at
//! second order; and the conservation a full step must keep (angular
//! momentum with open boundaries; momentum with MHD).

use phantom_rs_validation::analytic::{div_velocity, velocity, velocity_gradient};
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Domain, FieldGroups, Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::{MhdParams, Resistivity, TensileCorrection};
use sph_setup::{LatticeKind, lattice};
use std::f64::consts::TAU;

const GAMMA: f64 = 5.0 / 3.0;
const RHO0: f64 = 5.0;

/// A smooth specific internal energy.
fn internal_energy(x: Vec3) -> f64 {
    1.0 + 0.2 * (TAU * x.x).sin() * (TAU * x.y).cos() + 0.1 * (TAU * x.z).sin()
}

/// grad u of [`internal_energy`].
fn grad_internal_energy(x: Vec3) -> Vec3 {
    Vec3::new(
        0.2 * TAU * (TAU * x.x).cos() * (TAU * x.y).cos(),
        -0.2 * TAU * (TAU * x.x).sin() * (TAU * x.y).sin(),
        0.1 * TAU * (TAU * x.z).cos(),
    )
}

/// A cubic lattice of `cells`^3 in the unit periodic box at rho0 = 5, with
/// the given velocity and internal energy fields, evaluated once.
fn evaluated(cells: usize, v: impl Fn(Vec3) -> Vec3, u: impl Fn(Vec3) -> f64) -> Simulation {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let grid = lattice(&domain, LatticeKind::Cubic, cells).unwrap();
    let n = grid.positions.len();
    let mut p = Particles::new(
        n,
        FieldGroups {
            thermal: true,
            ..FieldGroups::default()
        },
    );
    p.mass.fill(RHO0 / n as f64);
    p.smoothing_length.fill(1.2 * grid.spacing);
    p.velocity = grid.positions.iter().map(|&x| v(x)).collect();
    p.thermal_mut().unwrap().internal_energy = grid.positions.iter().map(|&x| u(x)).collect();
    p.position = grid.positions;
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: GAMMA },
    );
    physics.h_tolerance = 1e-8;
    Simulation::new(domain, p, physics).unwrap()
}

/// max |numeric - exact| / max |exact| over the particles.
fn relative_error(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for (numeric, exact) in pairs {
        worst = worst.max((numeric - exact).abs());
        scale = scale.max(exact.abs());
    }
    worst / scale
}

/// The errors at 40^3, max over max: measured 5.1e-3 (div v and PdV, the
/// same sum) and 1.0e-2 (pressure force), order 1.99 and 1.98 from 20^3;
/// bounds twice the measured values.
const BOUND_AT_40: [f64; 3] = [1e-2, 1e-2, 2e-2];

/// div v and the PdV heating -(P/rho) div v from a flow at uniform u; the
/// pressure force -grad P / rho from a gas at rest with u varying (at rest
/// no pair approaches, so the viscosity is off and the force is the
/// pressure's alone). Second order in h on the lattice.
#[test]
fn div_v_pressure_force_and_pdv_heating_match_the_analytic_fields() {
    let mut errors = Vec::new();
    for cells in [20, 40] {
        let flow = evaluated(cells, velocity, |_| 1.0);
        let p = flow.particles();
        let rates = flow.rates();
        let div_v =
            relative_error((0..p.len()).map(|i| (rates[i].div_v, div_velocity(p.position[i]))));
        // P/rho = (gamma - 1) u, u = 1.
        let pdv = relative_error((0..p.len()).map(|i| {
            (
                rates[i].du_pdv,
                -(GAMMA - 1.0) * div_velocity(p.position[i]),
            )
        }));
        let at_rest = evaluated(cells, |_| Vec3::ZERO, internal_energy);
        let q = at_rest.particles();
        // a = -grad P / rho = -(gamma - 1) grad u at uniform rho.
        let force = (0..3)
            .map(|k| {
                relative_error((0..q.len()).map(|i| {
                    (
                        q.acceleration[i][k],
                        -(GAMMA - 1.0) * grad_internal_energy(q.position[i])[k],
                    )
                }))
            })
            .fold(0.0, f64::max);
        eprintln!(
            "{cells}^3 cubic lattice, M4: div v {div_v:.2e}, PdV du/dt {pdv:.2e}, pressure force {force:.2e} (max error / max value)"
        );
        errors.push((cells, [div_v, pdv, force]));
    }
    let (coarse, fine) = (errors[0].1, errors[1].1);
    for (k, name) in ["div v", "du/dt PdV", "pressure force"].iter().enumerate() {
        let order = (coarse[k] / fine[k]).log2();
        eprintln!("  {name}: order {order:.2}");
        assert!(order >= 1.8, "{name}: order {order} from 20^3 to 40^3");
        assert!(
            fine[k] < BOUND_AT_40[k],
            "{name}: error {} at 40^3",
            fine[k]
        );
    }
}

/// An isolated ball of gas (open boundaries) with random velocities and
/// internal energies: every hydro pair force is central, so a full step
/// (kick, drift, kick) keeps the angular momentum to round-off, viscosity
/// and its switch included.
#[test]
fn a_full_step_conserves_angular_momentum() {
    let mut rng = Xoshiro256StarStar::seed_from_u64(7);
    let n = 2000;
    let mut p = Particles::new(
        n,
        FieldGroups {
            thermal: true,
            ..FieldGroups::default()
        },
    );
    let mut placed = 0;
    while placed < n {
        let x = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 2.0 - Vec3::ONE;
        if x.length() < 1.0 {
            p.position[placed] = x;
            placed += 1;
        }
    }
    let spacing = (4.0 / 3.0 * std::f64::consts::PI / n as f64).cbrt();
    for i in 0..n {
        p.mass[i] = 1.0 / n as f64;
        p.smoothing_length[i] = 1.2 * spacing;
        p.velocity[i] = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - 0.5;
    }
    p.thermal_mut().unwrap().internal_energy = (0..n).map(|_| 0.5 + rng.next_f64()).collect();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: GAMMA },
    );
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.1,
        alpha_max: 1.0,
    };
    let mut sim = Simulation::new(Domain::open(), p, physics).unwrap();
    let before = sim.diagnostics().angular_momentum;
    let p = sim.particles();
    let scale: f64 = (0..p.len())
        .map(|i| p.mass[i] * p.position[i].cross(p.velocity[i]).length())
        .sum();
    for _ in 0..3 {
        sim.step().unwrap();
    }
    let after = sim.diagnostics().angular_momentum;
    let change = (after - before).length() / scale;
    eprintln!("open ball, 3 steps: |dL| / sum m |x x v| = {change:.2e}");
    assert!(change < 1e-14, "{change}");
}

/// MHD in a full step: the conservative force (no tensile correction)
/// keeps the momentum to round-off with resistivity and cleaning on; the
/// Borve correction (`always`) does not, by the amount its source term
/// predicts to leading order (the negative control).
#[test]
fn a_full_mhd_step_conserves_momentum_without_the_borve_term() {
    let change = |tensile: TensileCorrection| {
        let mut rng = Xoshiro256StarStar::seed_from_u64(11);
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let mut grid = lattice(&domain, LatticeKind::ClosePacked, 8).unwrap();
        sph_setup::perturb(&mut grid.positions, &domain, 0.2 * grid.spacing, 3);
        let n = grid.positions.len();
        let mut p = Particles::new(
            n,
            FieldGroups {
                thermal: true,
                magnetic: true,
                ..FieldGroups::default()
            },
        );
        p.mass.fill(1.0 / n as f64);
        p.smoothing_length.fill(1.2 * grid.spacing);
        for i in 0..n {
            p.velocity[i] = (Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - 0.5) * 0.3;
        }
        p.thermal_mut().unwrap().internal_energy = (0..n).map(|_| 0.5 + rng.next_f64()).collect();
        p.magnetic_mut().unwrap().evolved = (0..n)
            .map(|_| Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) - 0.5)
            .collect();
        p.position = grid.positions;
        let mut physics = Physics::new(
            KernelChoice::CubicM4,
            EquationOfState::Adiabatic { gamma: GAMMA },
        );
        physics.mhd = Some(MhdParams {
            tensile,
            resistivity: Resistivity::Constant { alpha: 1.0 },
            ..MhdParams::default()
        });
        physics.cleaning = Some(sph_cleaning::CleaningParams::default());
        let mut sim = Simulation::new(domain, p, physics).unwrap();
        let before = sim.diagnostics().linear_momentum;
        let p = sim.particles();
        let scale: f64 = (0..p.len())
            .map(|i| p.mass[i] * p.velocity[i].length())
            .sum();
        for _ in 0..3 {
            sim.step().unwrap();
        }
        (sim.diagnostics().linear_momentum - before).length() / scale
    };
    let conservative = change(TensileCorrection::Never);
    let borve = change(TensileCorrection::Always);
    eprintln!(
        "random magnetised state, 3 steps: |dp| / sum m|v| = {conservative:.2e} conservative, {borve:.2e} with the Borve term"
    );
    assert!(conservative < 1e-14, "{conservative}");
    assert!(
        borve > 1e3 * conservative.max(1e-17),
        "{borve}: the control does not bite"
    );
}

/// An acceleration field for d(div v)/dt, with its divergence.
fn acceleration(x: Vec3) -> Vec3 {
    Vec3::new(
        0.3 * (TAU * x.y).sin() + 0.2 * (TAU * x.x).cos(),
        0.4 * (TAU * x.y).cos(),
        0.1 * (TAU * x.z).sin() * (TAU * x.x).cos(),
    )
}

fn div_acceleration(x: Vec3) -> f64 {
    -0.2 * TAU * (TAU * x.x).sin() - 0.4 * TAU * (TAU * x.y).sin()
        + 0.1 * TAU * (TAU * x.z).cos() * (TAU * x.x).cos()
}

/// The velocity derivatives the switches use (`sph_hydro::density::
/// VelocityGradientSums`, the engine's density-pass estimator) against the
/// analytic fields: curl v, and d(div v)/dt = div a - tr[(grad v)(grad v)]
/// (Cullen & Dehnen 2010, Eq. 5); then the Cullen-Dehnen target
/// alpha_loc = 10 h^2 xi max(-d(div v)/dt, 0)/c_s^2 from the SPH estimates
/// against the same formula from the exact derivatives, at c_s chosen so
/// that alpha_loc stays below its cap (the comparison is of the unclamped
/// target). Second order on the lattice: measured max error over max value
/// 1.96e-2, 2.47e-2, 2.50e-2 at 20^3 and 4.31e-3, 5.54e-3, 5.67e-3 at
/// 40^3 (orders 2.14-2.18); asserted order >= 1.8 and at 40^3 below twice the
/// measured values.
#[test]
fn curl_v_ddivv_dt_and_the_cullen_dehnen_target_match_the_analytic_fields() {
    use sph_hydro::density::{DensitySums, VelocityGradientSums, density_from_h, omega};
    let kernel = KernelChoice::CubicM4;
    let mut errors = Vec::new();
    for cells in [20, 40] {
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let grid = lattice(&domain, LatticeKind::Cubic, cells).unwrap();
        let x = &grid.positions;
        let n = x.len();
        let mass = RHO0 / n as f64;
        let h = 1.2 * grid.spacing;
        let support = kernel.radius() * h;
        let lists = sph_neighbours::NeighbourGrid::build(&domain, x, support)
            .unwrap()
            .neighbour_lists(&vec![support; n], sph_neighbours::Criterion::Gather)
            .unwrap();
        let (mut curl, mut ddivv, mut target) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..n {
            let (mut sums, mut gradients) =
                (DensitySums::default(), VelocityGradientSums::default());
            for nb in &lists[a] {
                let b = nb.index as usize;
                let r = nb.separation.length();
                let kv = kernel.evaluate(r, h);
                sums.add(mass, kv);
                if r > 0.0 {
                    gradients.add(
                        mass,
                        velocity(x[a]) - velocity(x[b]),
                        acceleration(x[a]) - acceleration(x[b]),
                        nb.separation * (kv.dw_dr / r),
                    );
                }
            }
            let rho = density_from_h(mass, h, 1.2);
            let d = gradients.finish(omega(h, rho, sums.drho_dh), rho);
            let g = velocity_gradient(x[a]);
            // g[i][j] = d v^j / d x^i here; tr(GG) is the same either way.
            let trace: f64 = (0..3)
                .map(|i| (0..3).map(|j| g[i][j] * g[j][i]).sum::<f64>())
                .sum();
            let exact_curl = Vec3::new(g[1].z - g[2].y, g[2].x - g[0].z, g[0].y - g[1].x);
            let exact = sph_hydro::density::VelocityDerivatives {
                div_v: div_velocity(x[a]),
                curl_v: exact_curl,
                ddiv_v_dt: div_acceleration(x[a]) - trace,
            };
            curl.push((d.curl_v, exact_curl));
            ddivv.push((d.ddiv_v_dt, exact.ddiv_v_dt));
            // c_s scales with h, so that the target (h^2 / c_s^2) is the
            // same at both resolutions and well below its cap.
            let sound_speed = 20.0 / cells as f64;
            target.push((
                sph_hydro::switches::cullen_dehnen_local(&d, h, sound_speed),
                sph_hydro::switches::cullen_dehnen_local(&exact, h, sound_speed),
            ));
        }
        // Over all components at once (one of them is zero everywhere).
        let curl_error = relative_error(
            curl.iter()
                .flat_map(|(s, e)| (0..3).map(move |k| (s[k], e[k]))),
        );
        let ddivv_error = relative_error(ddivv.into_iter());
        let largest = target.iter().map(|(_, e)| *e).fold(0.0, f64::max);
        let target_error = relative_error(target.into_iter());
        eprintln!(
            "{cells}^3 cubic lattice, M4: curl v {curl_error:.2e}, d(div v)/dt {ddivv_error:.2e}, \
             Cullen-Dehnen target {target_error:.2e} (largest target {largest:.3}) (max error / max value)"
        );
        assert!(
            largest > 0.05 && largest < 1.0,
            "the target {largest} is not exercised unclamped"
        );
        errors.push([curl_error, ddivv_error, target_error]);
    }
    for (k, name) in ["curl v", "d(div v)/dt", "Cullen-Dehnen target"]
        .iter()
        .enumerate()
    {
        let order = (errors[0][k] / errors[1][k]).log2();
        eprintln!("  {name}: order {order:.2}");
        assert!(order >= 1.8, "{name}: order {order} from 20^3 to 40^3");
        assert!(
            errors[1][k] < [9e-3, 1.1e-2, 1.2e-2][k],
            "{name}: {} at 40^3",
            errors[1][k]
        );
    }
}
