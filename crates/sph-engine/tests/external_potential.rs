//! The external-potential module through the engine: a cold cloud orbits a
//! point mass as the module's own leapfrog says and keeps E = K + W_ext,
//! and an isothermal atmosphere in a uniform field stays in hydrostatic
//! balance for ten sound crossings.

use sph_core::{Boundary, Domain, FieldGroups, Particles, Vec3};
use sph_engine::{Physics, Simulation};
use sph_external::ExternalPotential;
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;
use std::f64::consts::PI;

const STAR: ExternalPotential = ExternalPotential::PointMass {
    mass: 1.0,
    softening: 0.0,
    position: [0.0; 3],
};

/// A cube of `side`^3 particles of mass 1e-6, `spacing` apart, centred on
/// `centre` and moving at `velocity`, in a pressureless (c_s = 1e-6, so
/// P/rho = 1e-12), inviscid gas around [`STAR`].
fn cold_cloud(side: usize, spacing: f64, centre: Vec3, velocity: Vec3) -> Simulation {
    let n = side.pow(3);
    let mut particles = Particles::new(n, FieldGroups::default());
    let half = 0.5 * (side as f64 - 1.0);
    for i in 0..n {
        let (a, b, c) = (i % side, (i / side) % side, i / (side * side));
        let offset = Vec3::new(a as f64 - half, b as f64 - half, c as f64 - half) * spacing;
        particles.position[i] = centre + offset;
        particles.velocity[i] = velocity;
        particles.id[i] = i as u64;
    }
    particles.mass.fill(1e-6);
    particles.smoothing_length.fill(1.2 * spacing);
    let domain = Domain::new(Vec3::splat(-2.0), Vec3::splat(2.0), [Boundary::Open; 3]).unwrap();
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Isothermal { sound_speed: 1e-6 },
    );
    physics.viscosity = ViscositySwitch::Constant { alpha: 0.0 };
    physics.force.beta = 0.0;
    physics.external = Some(STAR);
    Simulation::new(domain, particles, physics).unwrap()
}

/// A cloud of `side`^3 particles (`cold_cloud`) centred on (1, 0, 0)
/// and moving at the circular speed: with no pressure (c_s = 1e-6, so
/// P/rho = 1e-12) and no viscosity each particle is a test particle, and
/// the engine's kick-drift-kick must move it exactly as the leapfrog of
/// the module alone does.
#[test]
fn a_cold_cloud_orbits_the_point_mass_and_keeps_its_energy() {
    let (side, spacing) = (5usize, 0.004);
    let n = side.pow(3);
    let mut sim = cold_cloud(side, spacing, Vec3::X, Vec3::Y * STAR.circular_speed(1.0));
    // The initial state by particle id (the engine orders particles by cell).
    let p = sim.particles();
    let mut initial = vec![(Vec3::ZERO, Vec3::ZERO); n];
    for i in 0..n {
        initial[p.id[i] as usize] = (p.position[i], p.velocity[i]);
    }
    let steps = 2000;
    let period = 2.0 * PI;
    let dt = period / steps as f64;
    sim.set_max_dt(dt);
    let first = sim.diagnostics();
    let w0 = first.potential_energy.expect("a potential gives epot");
    assert!(first.column_names().contains(&"epot"));
    // W = sum m Phi = -sum m / r over the cloud.
    assert!((w0 + 1e-6 * n as f64).abs() < 1e-3 * w0.abs(), "epot {w0}");
    let e0 = first.total_energy;
    let mut largest = 0.0f64;
    for _ in 0..steps {
        let d = sim.step_with_dt(dt).unwrap();
        largest = largest.max(((d.total_energy - e0) / e0).abs());
    }
    // Measured: see the message; the bound is the orbit test's (the
    // leapfrog's error on these near-circular orbits is far below it).
    assert!(largest < 1e-6, "energy error {largest:e} over one orbit");
    // Each particle where the module's own leapfrog puts it.
    let p = sim.particles();
    let mut worst = 0.0f64;
    for k in 0..p.len() {
        let (mut x, mut v) = initial[p.id[k] as usize];
        for _ in 0..steps {
            v += 0.5 * dt * STAR.acceleration(x);
            x += dt * v;
            v += 0.5 * dt * STAR.acceleration(x);
        }
        worst = worst.max((p.position[k] - x).length());
    }
    eprintln!("energy error {largest:e}; largest distance from the leapfrog {worst:e}");
    // The pressure force, ~ c_s^2 / spacing = 2.5e-10, moves a particle
    // by ~ a t^2 / 2 = 5e-9 over the orbit.
    assert!(
        worst < 1e-7,
        "a particle is {worst:e} from its test-particle orbit"
    );
}

/// The point mass limits a particle's step to C_force sqrt(|Phi|)/|a|
/// (its orbital time scale, PHANTOM's external-force limit) where that is
/// below the force criterion C_force sqrt(h/|a|), i.e. for r < h: a cold
/// cloud around the star takes the orbital limit of its innermost particle.
#[test]
fn the_point_mass_limits_the_step_to_its_orbital_time() {
    use sph_core::module::BodyForce;
    let (side, spacing) = (5usize, 0.02);
    let n = side.pow(3);
    let sim = cold_cloud(side, spacing, Vec3::new(0.013, 0.007, 0.004), Vec3::ZERO);
    let c_force = sim.physics().timestep.force;
    let p = sim.particles();
    let orbital = (0..n)
        .map(|i| c_force * STAR.timescale(p.position[i]))
        .fold(f64::INFINITY, f64::min);
    let force = (0..n)
        .map(|i| c_force * (p.smoothing_length[i] / p.acceleration[i].length()).sqrt())
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "orbital limit {orbital:e}, force limit {force:e}, dt_next {:e}",
        sim.dt_next()
    );
    // Not vacuous: the orbital limit is the one that binds here.
    assert!(
        orbital < 0.9 * force,
        "orbital {orbital:e} vs force {force:e}"
    );
    assert_eq!(sim.dt_next(), orbital);
}

/// The isothermal atmosphere rho = rho_0 exp(-z/H), H = c_s^2/g (both 1
/// here), on a layered face-centred-cubic lattice: periodic in x and y,
/// between walls of fixed particles below z = 0 and above z = `height`.
/// The fcc lattice is a stack of square layers, alternately offset (A:
/// (0, 0) and (1/2, 1/2) of each transverse cell, B: (1/2, 0) and
/// (0, 1/2)); layer k holds the same mass per area dSigma, so it sits at
/// the mass coordinate (k + 1/2) dSigma,
/// z_k = -H ln(1 - (k + 1/2) dSigma / (rho_0 H)), and the transverse cell
/// is that of the isotropic lattice at mid-height (layer spacing half the
/// cell). Fixed particles keep the exact density and h of their height.
struct Atmosphere {
    /// Transverse cells across x and y.
    across: usize,
    /// Fluid layers.
    layers: usize,
    height: f64,
}

impl Atmosphere {
    /// Wall layers on each side: two kernel supports and more.
    const WALL_LAYERS: usize = 10;

    fn density(z: f64) -> f64 {
        (-z).exp()
    }

    fn build(&self, hfact: f64) -> (Domain, Particles) {
        let column = 1.0 - (-self.height).exp();
        let d_sigma = column / self.layers as f64;
        let cell = 2.0 * d_sigma / Self::density(0.5 * self.height);
        let width = self.across as f64 * cell;
        let z_of = |k: f64| -(1.0 - (k + 0.5) * d_sigma).ln();
        let wall = Self::WALL_LAYERS as i64;
        let mass = 0.5 * d_sigma * cell * cell;
        let mut points = Vec::new();
        for k in -wall..self.layers as i64 + wall {
            let (z, fixed) = (z_of(k as f64), k < 0 || k >= self.layers as i64);
            let offsets: [[f64; 2]; 2] = if k.rem_euclid(2) == 0 {
                [[0.0, 0.0], [0.5, 0.5]]
            } else {
                [[0.5, 0.0], [0.0, 0.5]]
            };
            for b in 0..self.across {
                for a in 0..self.across {
                    for o in offsets {
                        let x = (a as f64 + o[0] + 0.25) * cell;
                        let y = (b as f64 + o[1] + 0.25) * cell;
                        points.push((Vec3::new(x, y, z), fixed));
                    }
                }
            }
        }
        let groups = FieldGroups {
            boundary: true,
            ..FieldGroups::default()
        };
        let mut particles = Particles::new(points.len(), groups);
        for (i, (x, fixed)) in points.into_iter().enumerate() {
            particles.position[i] = x;
            particles.mass[i] = mass;
            particles.density[i] = Self::density(x.z);
            particles.smoothing_length[i] = hfact * (mass / Self::density(x.z)).cbrt();
            particles.id[i] = i as u64;
            if let Some(boundary) = particles.boundary_mut() {
                boundary.fixed[i] = fixed;
            }
        }
        let domain = Domain::new(
            Vec3::new(0.0, 0.0, z_of(-(wall as f64) - 1.0)),
            Vec3::new(width, width, z_of((self.layers + Self::WALL_LAYERS) as f64)),
            [Boundary::Periodic, Boundary::Periodic, Boundary::Open],
        )
        .unwrap();
        (domain, particles)
    }
}

/// Density of the fluid particles binned by layer (the initial layers'
/// mid-planes as bin edges), over the whole width.
fn layer_profile(sim: &Simulation, edges: &[f64]) -> Vec<f64> {
    let p = sim.particles();
    let mut sums = vec![(0.0, 0usize); edges.len() - 1];
    for i in 0..p.len() {
        if p.is_fixed(i) {
            continue;
        }
        let z = p.position[i].z;
        if let Some(bin) = edges.windows(2).position(|w| z >= w[0] && z < w[1]) {
            sums[bin].0 += p.density[i];
            sums[bin].1 += 1;
        }
    }
    sums.iter().map(|(s, c)| s / (*c).max(1) as f64).collect()
}

/// What an atmosphere run measured: the largest |rho / rho_exact - 1| of
/// the layer-binned profile at the start and the end, the largest change
/// of the binned profile, and the largest mass-weighted v_rms / c_s.
#[derive(Debug)]
struct Balance {
    start_error: f64,
    end_error: f64,
    drift: f64,
    mach_rms_max: f64,
}

/// The atmosphere of one scale height (density ratio e) between walls, in
/// the field `g` (the balanced one is g = -1: H = c_s^2/|g| = 1), run for
/// `crossings` sound-crossing times of its height. The M6 quintic kernel:
/// with the M4 cubic spline the stretched lattice rearranges (binned
/// density noise ~1e-2 within a crossing time, measured), which is the
/// kernel's error, not the balance's.
fn atmosphere_run(g: f64, crossings: f64) -> Balance {
    let atmosphere = Atmosphere {
        across: 8,
        layers: 32,
        height: 1.0,
    };
    let kernel = KernelChoice::QuinticM6;
    let (domain, particles) = atmosphere.build(kernel.default_hfact());
    let mut physics = Physics::new(kernel, EquationOfState::Isothermal { sound_speed: 1.0 });
    physics.external = Some(ExternalPotential::Uniform { g: [0.0, 0.0, g] });
    let mut sim = Simulation::new(domain, particles, physics).unwrap();
    // Bin edges halfway between the fluid layers.
    let p = sim.particles();
    let mut z: Vec<f64> = (0..p.len())
        .filter(|&i| !p.is_fixed(i))
        .map(|i| p.position[i].z)
        .collect();
    z.sort_by(f64::total_cmp);
    z.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut edges = vec![0.0];
    edges.extend(z.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    edges.push(atmosphere.height);
    let exact: Vec<f64> = z.iter().map(|&z| Atmosphere::density(z)).collect();
    let largest_change = |profile: &[f64], reference: &[f64]| {
        profile
            .iter()
            .zip(reference)
            .map(|(s, e)| (s / e - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let fluid_mass: f64 = (0..p.len())
        .filter(|&i| !p.is_fixed(i))
        .map(|i| p.mass[i])
        .sum();
    let start = layer_profile(&sim, &edges);
    let mut mach_rms_max = 0.0f64;
    let end = crossings * atmosphere.height / 1.0;
    sim.advance_to(end, |d| {
        // Fixed particles are at rest: K is the fluid's alone.
        mach_rms_max = mach_rms_max.max((2.0 * d.kinetic_energy / fluid_mass).sqrt());
    })
    .unwrap();
    let end_profile = layer_profile(&sim, &edges);
    Balance {
        start_error: largest_change(&start, &exact),
        end_error: largest_change(&end_profile, &exact),
        drift: largest_change(&end_profile, &start),
        mach_rms_max,
    }
}

/// Ten sound crossings from the exact profile, no relaxation: the binned
/// density stays within 1e-3 of the exponential and the gas at rest to
/// v_rms < 1e-3 c_s.
#[test]
fn an_isothermal_atmosphere_stays_in_hydrostatic_balance() {
    let balance = atmosphere_run(-1.0, 10.0);
    eprintln!("balanced: {balance:?}");
    // Measured (M6, 32 layers per scale height, h/H ~ 0.05, 957 steps):
    // start 5.0e-4 (the SPH sums' O(h^2) error on the exponential), end
    // 8.0e-4, drift 6.8e-4 over the ten crossings, v_rms at most 3.8e-4
    // c_s. The bounds are the 1e-3.
    assert!(balance.start_error < 1e-3, "{balance:?}");
    assert!(balance.end_error < 1e-3, "{balance:?}");
    assert!(balance.drift < 1e-3, "{balance:?}");
    assert!(balance.mach_rms_max < 1e-3, "{balance:?}");
}

/// The negative control: in a field 10% too strong the same atmosphere is
/// out of balance by 10% of its weight, and within one sound crossing the
/// profile moves by far more than the bound above.
#[test]
fn an_atmosphere_in_the_wrong_field_leaves_balance() {
    let balance = atmosphere_run(-1.1, 1.0);
    eprintln!("unbalanced: {balance:?}");
    // Measured: v_rms 2.8e-2 c_s, and the top layer's bin emptied (drift 1).
    assert!(balance.drift > 1e-2, "{balance:?}");
    assert!(balance.mach_rms_max > 1e-2, "{balance:?}");
}
