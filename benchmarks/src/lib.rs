//! Shared fixtures for the phantom-rs benchmarks (criterion benches live in
//! `benches/`, one file per area; `cargo xtask bench` runs them and prints a
//! table).

use sph_core::{Domain, Vec3};
use sph_setup::{LatticeKind, lattice, perturb};

/// A glass-like particle set: an `n^3` cubic lattice in the unit periodic box
/// `[-0.5, 0.5]^3`, each particle displaced uniformly by up to 0.2 of the
/// spacing per axis (seeded, so every run benchmarks the same positions).
/// Returns the domain, the positions and the lattice spacing.
pub fn perturbed_lattice(n: usize) -> (Domain, Vec<Vec3>, f64) {
    let domain = Domain::periodic_cube(-0.5, 0.5).expect("unit box is valid");
    let mut grid =
        lattice(&domain, LatticeKind::Cubic, n).expect("cubic lattice fits the unit box");
    perturb(&mut grid.positions, &domain, 0.2 * grid.spacing, 2012);
    (domain, grid.positions, grid.spacing)
}

use sph_core::rng::Xoshiro256StarStar;
use sph_core::{FieldGroups, Particles};
use sph_engine::{LoopForm, Physics, Simulation};
use sph_hydro::eos::EquationOfState;
use sph_hydro::switches::ViscositySwitch;
use sph_kernels::KernelChoice;

/// A stirred isothermal box like the turbulence problem's: the glass-like
/// `n^3` set of [`perturbed_lattice`], unit density, c_s = 1, random
/// velocities of rms Mach `mach` (seeded), Cullen-Dehnen viscosity switch,
/// M4 kernel; built with the given loop form.
pub fn stirred_box(n: usize, mach: f64, loop_form: LoopForm) -> Simulation {
    let (domain, particles) = stirred_box_particles(n, mach);
    Simulation::new(domain, particles, turbulence_physics(loop_form)).expect("a valid stirred box")
}

/// The particles of [`stirred_box`], before a simulation is built from them.
pub fn stirred_box_particles(n: usize, mach: f64) -> (Domain, Particles) {
    let (domain, positions, spacing) = perturbed_lattice(n);
    let mut particles = Particles::new(positions.len(), FieldGroups::default());
    let count = positions.len() as f64;
    particles.position = positions;
    particles.mass.fill(1.0 / count);
    particles.smoothing_length.fill(1.2 * spacing);
    let mut rng = Xoshiro256StarStar::seed_from_u64(10);
    let sigma = mach / 3f64.sqrt();
    for v in &mut particles.velocity {
        *v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
    }
    (domain, particles)
}

/// PHANTOM's developed Mach-7 turbulence state
/// (`../shared/fixtures/phantom/turb32_developed.dump`, 32^3 particles), the
/// state PHANTOM's throughput was measured from, set up with PHANTOM's
/// parameters (isothermal c_s = 1, M4, hfact 1.2, Cullen-Dehnen alpha in
/// [0, 1], beta 2). `None` when the fixture is not beside the checkout
/// (a panic under CI: [`phantom_rs_validation::shared_fixture`]).
pub fn phantom_turb32(loop_form: LoopForm) -> Option<Simulation> {
    let (domain, particles) = phantom_turb32_particles()?;
    Some(
        Simulation::new(domain, particles, turbulence_physics(loop_form))
            .expect("PHANTOM's turbulence dump sets up"),
    )
}

/// PHANTOM's `test_sedov` set-up at `cells`^3 (issue 20's time-to-solution
/// case): E = 1 in a uniform cold box, adiabatic gamma = 5/3, M4, the
/// conductivity on (so the two-pass form), C_cour = 0.15.
pub fn sedov_blast(cells: usize) -> Result<(Domain, Particles, Physics), String> {
    let ic = sph_setup::Sedov::new(cells, KernelChoice::CubicM4)
        .build()
        .map_err(|e| e.to_string())?;
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
    );
    physics.timestep.courant = 0.15;
    Ok((ic.domain, ic.particles, physics))
}

/// The particles of [`phantom_turb32`] as read from the dump.
pub fn phantom_turb32_particles() -> Option<(Domain, Particles)> {
    let path = phantom_rs_validation::shared_fixture("phantom/turb32_developed.dump")?;
    // Present but unreadable is a bug, not a skip.
    let dump =
        sph_io::phantom::read(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    Some(
        dump.gas_particles()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
}

/// PHANTOM's turbulence parameters: isothermal c_s = 1, M4, hfact 1.2,
/// Cullen-Dehnen alpha in [0, 1], beta 2.
pub fn turbulence_physics(loop_form: LoopForm) -> Physics {
    let mut physics = Physics::new(
        KernelChoice::CubicM4,
        EquationOfState::Isothermal { sound_speed: 1.0 },
    );
    physics.viscosity = ViscositySwitch::CullenDehnen {
        alpha_min: 0.0,
        alpha_max: 1.0,
    };
    physics.loop_form = loop_form;
    physics
}

/// The physics set on top of PHANTOM's turbulence parameters and the
/// Mach-10 driving: `hydro`, `mhd` (a uniform B_x = 1, beta = 2, PHANTOM's
/// MHD defaults, no cleaning) or `cleaning` (the same with constrained
/// cleaning); `loop_form` is `auto` (the preferred form for the physics),
/// `two-pass` or `single-loop`. Returns the physics and the particles with
/// the fields it needs.
pub fn physics_set(
    name: &str,
    loop_form: &str,
    mut particles: Particles,
) -> Result<(Physics, Particles), String> {
    let mhd = matches!(name, "mhd" | "cleaning");
    if !mhd && name != "hydro" {
        return Err(format!(
            "unknown physics set `{name}` (hydro, mhd, cleaning)"
        ));
    }
    let form = match loop_form {
        "auto" => LoopForm::preferred(mhd),
        "two-pass" => LoopForm::TwoPass,
        "single-loop" => LoopForm::SingleLoop,
        other => return Err(format!("unknown loop form `{other}`")),
    };
    let mut physics = turbulence_physics(form);
    physics.driving = Some(sph_driving::DrivingParams::default());
    if mhd {
        physics.mhd = Some(sph_mhd::MhdParams::default());
        if name == "cleaning" {
            physics.cleaning = Some(sph_cleaning::CleaningParams::default());
        }
        let groups = FieldGroups {
            magnetic: true,
            ..particles.groups()
        };
        particles = particles.with_groups(groups);
        let density = particles.density.clone();
        if let Some(m) = particles.magnetic_mut() {
            for (b, rho) in m.evolved.iter_mut().zip(density) {
                // B = (1, 0, 0) where the state has a density (the engine
                // re-derives B/rho from the SPH density), B/rho = x_hat where not.
                *b = if rho > 0.0 { Vec3::X / rho } else { Vec3::X };
            }
        }
    }
    Ok((physics, particles))
}
