//! Core types shared by every phantom-rs crate.
//!
//! * [`Vec3`]: double-precision 3-vectors (`glam::DVec3`); phantom-rs is 3D only,
//!   and 1D/2D problems run in thin periodic boxes, as PHANTOM does.
//! * [`Domain`]: a cuboid whose axes are each periodic or open, with
//!   minimum-image separations and wrapping.
//! * [`Particles`]: structure-of-arrays particle storage. Field groups that a
//!   scene does not need ([`FieldGroups`]) are never allocated.
//! * [`rng`]: a portable, seedable generator (xoshiro256**) whose state fits in a restart.
//! * [`units`]: code units (mu0 = 1, so magnetic pressure is B^2/2) and their
//!   conversion to cgs.
//! * [`divergence`]: the divergence error h|div B|/|B| and the particles it
//!   is averaged over, shared by the engine's diagnostics and the analysis.
//! * [`module`]: the interface a physics module implements (a body force,
//!   a scene section owning its parameters) and its typed [`module::ParamError`].
//! * [`wire`]: values as 64-bit words for messages between ranks
//!   ([`Particles::pack`] and [`Particles::append_packed`]).
//! * [`CoreError`]: typed errors for everything above.
//!
//! ```
//! use sph_core::{Domain, FieldGroups, Particles, Vec3};
//!
//! // A unit periodic box centred on the origin, as PHANTOM's turbulence setup uses.
//! let domain = Domain::periodic_cube(-0.5, 0.5).unwrap();
//! let a = Vec3::new(0.45, 0.0, 0.0);
//! let b = Vec3::new(-0.45, 0.0, 0.0);
//! // The nearest periodic image of b lies just across the +x face.
//! let dx = domain.separation(a, b);
//! assert!((dx.x + 0.1).abs() < 1e-15);
//!
//! // Hydro-only, isothermal particles: no thermal-energy or magnetic arrays exist.
//! let particles = Particles::new(8, FieldGroups::default());
//! assert!(particles.thermal().is_none());
//! assert!(particles.magnetic().is_none());
//! ```

pub mod divergence;
mod domain;
mod error;
pub mod module;
mod particles;
pub mod permutation;
pub mod rng;
mod sink;
pub mod units;
pub mod wire;

pub use domain::{Axis, Boundary, Domain};
pub use error::CoreError;
pub use particles::{
    BoundaryFields, CleaningFields, EulerPotentialFields, EvolvedField, FieldGroups,
    MagneticFields, MagneticVariable, Particles, ThermalFields, ViscositySwitchFields,
    retain_marked,
};
pub use sink::Sink;

/// The vector type of phantom-rs: three `f64` components.
pub type Vec3 = glam::DVec3;
/// 3x3 matrices in double precision (column-major), e.g. velocity and field gradients.
pub type Mat3 = glam::DMat3;
