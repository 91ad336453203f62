//! Smoothed particle magnetohydrodynamics (SPMHD) as pure functions.
//!
//! The physics is that of Price (2012), *Modelling magnetic fields and
//! turbulence with SPH*, §II.A-D, in PHANTOM's form
//! (`../shared/PHYSICS_REFERENCE.md` §§7, 13, 15). Code units have mu0 = 1,
//! so the magnetic pressure is B^2/2 and the Alfven speed sqrt(B^2/rho).
//!
//! * The force is the divergence of the Maxwell stress (Eqs. 6, 8) with the
//!   grad-h terms; the tensile instability is removed by subtracting
//!   f(beta) B (div B)_sym / rho (Borve et al.; Eqs. 10-11), with PHANTOM's
//!   beta-dependent f by default, or by Morris's anisotropic force (Eq. 12).
//! * B is evolved as B/rho, d(B/rho)/dt = (B/rho . grad) v (PHANTOM's), or
//!   as B itself (Eq. 4), [`MagneticVariable`]: the same semi-discrete
//!   equations.
//! * Artificial resistivity (Eq. 13) with its heating, so the total energy
//!   is conserved exactly; alpha_B constant or switched.
//! * div B (difference form, as PHANTOM reports it), curl B and the full
//!   gradient of B, from the same pair sums.
//!
//! Nothing here loops over particles: [`pair::mhd_pair`] is the contribution
//! of one neighbour ([`pair::mhd_half_pair`] its half that carries the
//! particle's own kernel gradient, for the single loop), and `sph-engine` owns the loop, as for the hydro terms
//! of `sph-hydro`. Notation as there: `f_a = dW/dr(r_ab, h_a) <= 0`, r_hat
//! points from b to a, and `inv_omega_rho2 = 1/(Omega rho^2)`.
//!
//! ```
//! use sph_core::Vec3;
//! use sph_hydro::force::PairGeometry;
//! use sph_mhd::{MhdParams, MhdParticle, MhdSide, pair::mhd_pair};
//!
//! // Two particles on the x axis, field along x: the tension B B outweighs
//! // the magnetic pressure B^2/2, so the conservative stress force along a
//! // field line is attractive: the root of the tensile instability.
//! let params = MhdParams::default();
//! let record = MhdParticle::new(Vec3::new(1.0, 0.0, 0.0), &params);
//! let a = MhdSide::new(&record, 1.0, 1.0); // rho = 1, Omega = 1
//! let geometry = PairGeometry::new(Vec3::new(0.1, 0.0, 0.0), -2.0, -2.0);
//! let terms = mhd_pair(&a, &a, Vec3::ZERO, &geometry, &params);
//! assert!(terms.acceleration.x < 0.0);
//! // The Borve correction the engine applies, -f(beta) B (div B)_sym/rho,
//! // removes the tension of a uniform field and leaves the repulsive pressure.
//! let gas_pressure = 1.0;
//! let f = record.tensile_factor(gas_pressure, &params);
//! let corrected = terms.acceleration - f * record.b * terms.div_b_symmetric;
//! assert!(corrected.x > 0.0);
//! ```

pub mod diagnostics;
pub mod pair;
pub mod params;

pub use pair::{
    MhdHalfTerms, MhdPairTerms, MhdParticle, MhdSide, field_derivatives, mhd_half_pair, mhd_pair,
};
pub use params::{AlphaBInputs, MhdParams, ResistiveSignalSpeed, Resistivity, TensileCorrection};
pub use sph_core::MagneticVariable;
