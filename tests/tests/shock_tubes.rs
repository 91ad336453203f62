//! Shock tubes beyond Sod: states that move (the walls travel with them),
//! and the set-up's densities for any ratio.

use phantom_rs_validation::riemann::{ExactRiemann, Primitive};
use sph_core::{Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use sph_mhd::MhdParams;
use sph_setup::{FluidState, ShockTube};

/// The shock-tube defaults of the scene presets: quintic at hfact 1.0, the
/// Cullen-Dehnen switch, alpha_u = 1.
fn physics(gamma: f64) -> Physics {
    let kernel = KernelChoice::QuinticM6;
    let mut physics = Physics::new(kernel, EquationOfState::Adiabatic { gamma });
    physics.hfact = 1.0;
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    physics
}

fn hydro_state(density: f64, pressure: f64, v_x: f64) -> FluidState {
    FluidState {
        density,
        pressure,
        velocity: Vec3::new(v_x, 0.0, 0.0),
        magnetic_field: Vec3::ZERO,
    }
}

/// The median of `value` over the fluid particles with x in (x0, x1).
fn median(p: &Particles, (x0, x1): (f64, f64), value: impl Fn(usize) -> f64) -> f64 {
    let mut values: Vec<f64> = (0..p.len())
        .filter(|&i| !p.is_fixed(i) && p.position[i].x > x0 && p.position[i].x < x1)
        .map(value)
        .collect();
    assert!(!values.is_empty(), "no particles in ({x0}, {x1})");
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// A strong shock driven into gas at rest: v_L = 1 hits v_R = 0 (rho 1 | 0.25,
/// P 1 | 0.1, gamma 5/3): a rarefaction back into the left state, a shock
/// into the right one. Before the fix the left wall
/// stood still while its state moved off it, opening a gap the fluid's h
/// grew into. Plateaus against the exact solution within 5%, and the left
/// state intact up to its moving wall.
#[test]
fn moving_states_keep_their_walls_and_match_the_exact_solution() {
    let gamma = 5.0 / 3.0;
    let (left, right) = (hydro_state(1.0, 1.0, 1.0), hydro_state(0.25, 0.1, 0.0));
    let tube = ShockTube {
        left,
        right,
        transverse_spacings: 10,
        hfact: 1.0,
        duration: 0.2,
        ..ShockTube::sod(64, gamma, KernelChoice::QuinticM6)
    };
    let ic = tube.build().unwrap();
    let mut sim = Simulation::new(ic.domain, ic.particles, physics(gamma)).unwrap();
    let t = 0.2;
    sim.advance_to(t, |_| {}).unwrap();
    let p = sim.particles();
    let primitive = |s: &FluidState| Primitive {
        density: s.density,
        velocity: s.velocity.x,
        pressure: s.pressure,
    };
    let exact = ExactRiemann::solve(primitive(&left), primitive(&right), gamma).unwrap();
    let (rho_left, rho_right) = exact.star_densities();
    let u = &p.thermal().unwrap().internal_energy;
    let pressure = |i: usize| (gamma - 1.0) * p.density[i] * u[i];
    // The waves at t = 0.2: left rarefaction, contact, right shock (x = xi t).
    let contact = exact.velocity_star * t;
    let shock = exact.right_shock_speed().unwrap() * t;
    // The left wave is a rarefaction (P* = 0.721 < 1): its head moves at
    // v_L - c_L.
    let left_head = (left.velocity.x - (gamma * left.pressure / left.density).sqrt()) * t;
    // Two windows of this width keep clear of each wave: about three
    // smoothing lengths at 64 per left half.
    let h = 0.02;
    let regions = [
        ("left state", (-0.45, left_head - 2.0 * h), primitive(&left)),
        (
            "left star",
            (left_head + 2.0 * h, contact - 2.0 * h),
            Primitive {
                density: rho_left,
                velocity: exact.velocity_star,
                pressure: exact.pressure_star,
            },
        ),
        (
            "right star",
            (contact + 2.0 * h, shock - 2.0 * h),
            Primitive {
                density: rho_right,
                velocity: exact.velocity_star,
                pressure: exact.pressure_star,
            },
        ),
        ("right state", (shock + 2.0 * h, 0.45), primitive(&right)),
    ];
    for (label, window, expected) in regions {
        let rho = median(p, window, |i| p.density[i]);
        let v = median(p, window, |i| p.velocity[i].x);
        let pr = median(p, window, pressure);
        let deviation = [
            (rho / expected.density - 1.0).abs(),
            (v - expected.velocity).abs() / expected.velocity.abs().max(0.1),
            (pr / expected.pressure - 1.0).abs(),
        ];
        eprintln!(
            "moving tube {label} {window:.3?}: rho {rho:.4} ({:.4}), v {v:.4} ({:.4}), P {pr:.4} ({:.4}); worst {:.3}",
            expected.density,
            expected.velocity,
            expected.pressure,
            deviation.iter().fold(0.0f64, |a, &b| a.max(b))
        );
        assert!(
            deviation.iter().all(|&d| d < 0.05),
            "{label}: {deviation:?}"
        );
    }
    // The left wall moved with its state, 0.2 to the right, from where the
    // set-up laid it (0.2 further back): it ends the run at x = -0.5.
    let wall = (0..p.len())
        .filter(|&i| p.is_fixed(i) && p.position[i].x < 0.0)
        .map(|i| p.position[i].x)
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("moving tube: the left wall's inner face at x = {wall:.4}");
    assert!((wall + 0.5).abs() < 0.01, "left wall at {wall}");
}

/// The magnetised tube of Ryu & Jones (1995, ApJ 442, 228) test 2a, seven
/// waves, from the states that made the old set-up abort at t = 0.033
/// (left v = (1.2, 0.01, 0.5)): it runs to t = 0.2, and the outer states
/// stay their initial values up to the walls (the wall moves with the
/// left state, which starts 1.2 t further back as PHANTOM lays it out; a
/// wall standing still opened a gap). Not against the full solution: this
/// code has no exact solver for 7-wave MHD tubes yet.
#[test]
fn a_magnetised_tube_with_moving_states_runs_with_quiet_walls() {
    let gamma = 5.0 / 3.0;
    let b = 1.0 / (4.0 * std::f64::consts::PI).sqrt();
    let left = FluidState {
        density: 1.08,
        pressure: 0.95,
        velocity: Vec3::new(1.2, 0.01, 0.5),
        magnetic_field: Vec3::new(2.0 * b, 3.6 * b, 2.0 * b),
    };
    let right = FluidState {
        density: 1.0,
        pressure: 1.0,
        velocity: Vec3::ZERO,
        magnetic_field: Vec3::new(2.0 * b, 4.0 * b, 2.0 * b),
    };
    let tube = ShockTube {
        left,
        right,
        transverse_spacings: 10,
        hfact: 1.0,
        smoothing: 1.0,
        duration: 0.2,
        ..ShockTube::sod(64, gamma, KernelChoice::QuinticM6)
    };
    let ic = tube.build().unwrap();
    let mut physics = physics(gamma);
    physics.mhd = Some(MhdParams::default());
    physics.cleaning = Some(sph_cleaning::CleaningParams::default());
    let mut sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
    sim.advance_to(0.2, |_| {}).unwrap();
    let p = sim.particles();
    // The left state was laid out 1.2 t further back, so at t = 0.2 its
    // wall is back at x = -0.5; the left fast shock has moved left to about
    // -0.37, the right one to x = 0.445 (its width reaches 0.47).
    let field = |i: usize| p.magnetic().unwrap().field(i, p.density[i]);
    for (label, window, state) in [
        ("left", (-0.49, -0.42), left),
        ("right", (0.48, 0.495), right),
    ] {
        let rho = median(p, window, |i| p.density[i]);
        let v = Vec3::from_array(std::array::from_fn(|k| {
            median(p, window, |i| p.velocity[i][k])
        }));
        let b_y = median(p, window, |i| field(i).y);
        eprintln!(
            "Ryu-Jones 2a {label} state: rho {rho:.4} ({:.4}), v {v:.4?} ({:.4?}), B_y {b_y:.4} ({:.4})",
            state.density, state.velocity, state.magnetic_field.y
        );
        assert!(
            (rho / state.density - 1.0).abs() < 0.01,
            "{label} rho {rho}"
        );
        assert!((v - state.velocity).length() < 0.01, "{label} v {v}");
        assert!(
            (b_y / state.magnetic_field.y - 1.0).abs() < 0.01,
            "{label} B_y {b_y}"
        );
    }
    // The right fast shock against the exact jump conditions: the plateau
    // behind it (x in 0.30-0.40) and the right state must satisfy the
    // Rankine-Hugoniot conditions of ideal MHD with the speed that mass
    // conservation gives (2.264). Measured residuals, as fractions of their
    // fluxes' scale: x-momentum 3.1e-4, y-momentum 1.6e-2, z-momentum
    // 1.0e-3, B_y 1.2e-3, B_z 6.1e-5, energy 4.8e-4; asserted below 2.5e-2
    // (the largest with half again to spare).
    let u = &p.thermal().unwrap().internal_energy;
    let window = (0.30, 0.40);
    let behind = MhdState {
        density: median(p, window, |i| p.density[i]),
        velocity: Vec3::from_array(std::array::from_fn(|k| {
            median(p, window, |i| p.velocity[i][k])
        })),
        field: Vec3::from_array(std::array::from_fn(|k| median(p, window, |i| field(i)[k]))),
        pressure: median(p, window, |i| (gamma - 1.0) * p.density[i] * u[i]),
    };
    let ahead = MhdState {
        density: right.density,
        velocity: right.velocity,
        field: right.magnetic_field,
        pressure: right.pressure,
    };
    let speed = (behind.density * behind.velocity.x - ahead.density * ahead.velocity.x)
        / (behind.density - ahead.density);
    let (flux_behind, flux_ahead) = (behind.flux(gamma), ahead.flux(gamma));
    let (cons_behind, cons_ahead) = (behind.conserved(gamma), ahead.conserved(gamma));
    let names = [
        "x-momentum",
        "y-momentum",
        "z-momentum",
        "B_y",
        "B_z",
        "energy",
    ];
    for k in 0..6 {
        let residual = (flux_behind[k] - flux_ahead[k]) - speed * (cons_behind[k] - cons_ahead[k]);
        let scale = flux_behind[k]
            .abs()
            .max(flux_ahead[k].abs())
            .max(speed * cons_behind[k].abs());
        eprintln!(
            "Ryu-Jones 2a right fast shock (speed {speed:.4}): {} jump residual {:.2e} of {scale:.3}",
            names[k],
            residual / scale
        );
        assert!(
            (residual / scale).abs() < 0.025,
            "{}: {}",
            names[k],
            residual / scale
        );
    }
}

/// An ideal-MHD state (mu0 = 1) for the jump conditions.
struct MhdState {
    density: f64,
    velocity: Vec3,
    field: Vec3,
    pressure: f64,
}

impl MhdState {
    /// x-, y-, z-momentum, B_y, B_z, total energy per volume.
    fn conserved(&self, gamma: f64) -> [f64; 6] {
        let m = self.density * self.velocity;
        let energy = 0.5 * self.density * self.velocity.length_squared()
            + self.pressure / (gamma - 1.0)
            + 0.5 * self.field.length_squared();
        [m.x, m.y, m.z, self.field.y, self.field.z, energy]
    }

    /// Their fluxes along x (B_x is continuous).
    fn flux(&self, gamma: f64) -> [f64; 6] {
        let (v, b, rho) = (self.velocity, self.field, self.density);
        let total_pressure = self.pressure + 0.5 * b.length_squared();
        let energy = self.conserved(gamma)[5];
        [
            rho * v.x * v.x + total_pressure - b.x * b.x,
            rho * v.x * v.y - b.x * b.y,
            rho * v.x * v.z - b.x * b.z,
            v.x * b.y - b.x * v.y,
            v.x * b.z - b.x * v.z,
            (energy + total_pressure) * v.x - b.x * v.dot(b),
        ]
    }
}

/// Equal masses give the requested densities for any ratio (the x spacing
/// is set per side, not the cell count alone): 1.08 | 1.0 came out 1.075 |
/// 0.993 before. Summation densities in the interior of each side, two
/// supports clear of the interface and the walls, within 1e-3.
#[test]
fn the_set_up_gives_the_requested_densities() {
    for (rho_left, rho_right) in [(1.08, 1.0), (1.0, 0.125), (1.0, 0.3), (0.7, 1.0)] {
        let tube = ShockTube {
            left: hydro_state(rho_left, 1.0, 0.0),
            right: hydro_state(rho_right, 1.0, 0.0),
            transverse_spacings: 10,
            hfact: 1.0,
            ..ShockTube::sod(48, 5.0 / 3.0, KernelChoice::QuinticM6)
        };
        let ic = tube.build().unwrap();
        let sim = Simulation::new(ic.domain, ic.particles, physics(5.0 / 3.0)).unwrap();
        let p = sim.particles();
        let left = median(p, (-0.4, -0.15), |i| p.density[i]);
        let right = median(p, (0.15, 0.4), |i| p.density[i]);
        eprintln!("set-up {rho_left} | {rho_right}: summation density {left:.5} | {right:.5}");
        assert!(
            (left / rho_left - 1.0).abs() < 1e-3,
            "left {left} for {rho_left}"
        );
        assert!(
            (right / rho_right - 1.0).abs() < 1e-3,
            "right {right} for {rho_right}"
        );
    }
}

/// When h outgrows the slab the engine stops with the step, the particle
/// and the axis, said once (the neighbour error used to be printed twice:
/// once in the message, once as its source).
#[test]
fn a_slab_too_thin_for_the_smoothing_lengths_is_named() {
    let ic = ShockTube {
        transverse_spacings: 10,
        ..ShockTube::sod(16, 5.0 / 3.0, KernelChoice::CubicM4)
    }
    .build()
    .unwrap();
    let mut particles = ic.particles;
    // Smoothing lengths three times the set-up's: the search radius now
    // exceeds half the slab.
    for h in &mut particles.smoothing_length {
        *h *= 3.0;
    }
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.hfact = 2.5;
    let error = Simulation::new(ic.domain, particles, physics).unwrap_err();
    let text = error.to_string();
    eprintln!("{text}");
    assert!(
        matches!(error, sph_engine::EngineError::BoxTooSmall { step: 0, .. }),
        "{error:?}"
    );
    assert!(
        text.contains("particle") && text.contains("half the periodic box along"),
        "{text}"
    );
    assert!(std::error::Error::source(&error).is_none());
}
