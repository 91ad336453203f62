//! The phantom-rs engine: the only place with loops over particles and
//! neighbours.
//!
//! A [`Simulation`] owns the particles (kept in neighbour-grid cell order),
//! the domain and the [`Physics`], and advances them with the kick-drift-kick
//! leapfrog and a global timestep. Each evaluation of the derivatives runs
//! either the two-pass gather form (a density pass, then a force pass) or
//! the seed paper's single global loop (Price 2012, §III.B), chosen by
//! [`LoopForm`]. The pair physics comes from the physics crates (`sph-hydro`,
//! `sph-mhd`, `sph-cleaning`) through the force pass's modules
//! (`force_terms.rs`: one pair loop, generic over a composition of them,
//! chosen once per evaluation), and the body forces (driving, an external
//! potential) through `sph_core::module::BodyForce` (`modules.rs`). The
//! kernel is likewise matched once per evaluation into a concrete type, so
//! the hot loops are monomorphised. Parallelism is over cells with rayon; every reduction has a
//! fixed order, so the same state, scene and thread count give bit-identical
//! results (and the two-pass form is identical for any thread count).
//!
//! ```
//! use sph_core::{Domain, FieldGroups, Particles, Vec3};
//! use sph_engine::{Physics, Simulation};
//! use sph_hydro::eos::EquationOfState;
//! use sph_kernels::KernelChoice;
//! use sph_setup::{LatticeKind, lattice};
//!
//! // A uniform isothermal gas at rest on an 8^3 lattice.
//! let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
//! let grid = lattice(&domain, LatticeKind::Cubic, 8).unwrap();
//! let mut particles = Particles::new(grid.positions.len(), FieldGroups::default());
//! particles.position = grid.positions;
//! particles.mass.fill(1.0 / 512.0);
//! particles.smoothing_length.fill(1.2 / 8.0);
//! let physics = Physics::new(KernelChoice::CubicM4, EquationOfState::Isothermal { sound_speed: 1.0 });
//! let mut sim = Simulation::new(domain, particles, physics).unwrap();
//! let d = sim.step().unwrap();
//! assert!((sim.particles().density[0] - 1.0).abs() < 2e-3);
//! assert!(d.kinetic_energy < 1e-20);
//! ```

mod density_terms;
mod diagnostics;
mod error;
mod force_terms;
mod half_terms;
mod modules;
pub mod parallel;
mod passes;
mod physics;
mod simulation;
pub mod time_bins;

pub use diagnostics::{
    Diagnostics, ImpulseDiagnostics, SinkDiagnostics, StepTimings, TimestepDiagnostics,
};
pub use error::EngineError;
pub use physics::{
    LoopChoice, LoopForm, MagneticVariableChoice, Physics, TimestepChoice, Timesteps,
};
pub use simulation::{
    CANDIDATES_PER_STEP, IntegratorState, MIN_SINGLE_LOOP_GROUPS, ParticleRates, ScheduleState,
    Simulation,
};
pub use sph_cleaning::CleaningDiagnostics;
pub use sph_mhd::diagnostics::MagneticDiagnostics;
