//! Smoothed particle hydrodynamics as pure functions.
//!
//! Nothing here loops over particles: each function takes one particle, or
//! one pair, and returns its contribution. The loops live once, in
//! `sph-engine`. The physics is that of PHANTOM (Price et al. 2018) as
//! summarised in Price (2012), Eqs. 5-7 and 30-32, and
//! `../shared/PHYSICS_REFERENCE.md` §§1, 2, 10, 13, 15:
//!
//! * [`density`]: the density sum (Eq. 5), h = hfact (m/rho)^(1/3) solved
//!   together with it by Newton-Raphson with a bisection safeguard, the grad-h
//!   term Omega, and the velocity derivatives the switches need.
//! * [`eos`]: isothermal and adiabatic equations of state.
//! * [`force`]: the momentum equation in PHANTOM's form (Eq. 30) with the
//!   artificial viscosity q_a of Eqs. 31-32, the energy equation (Eq. 7) with
//!   viscous heating, and artificial conductivity.
//! * [`switches`]: constant alpha, Morris & Monaghan (1997) and Cullen &
//!   Dehnen (2010) viscosity switches.
//! * [`timestep`]: Courant and force timestep limits.
//!
//! ```
//! use sph_hydro::eos::EquationOfState;
//! use sph_hydro::force::{ForceParams, ForceParticle, PairGeometry, pair_acceleration};
//! use sph_core::Vec3;
//!
//! let eos = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 };
//! let (rho, u) = (1.0, 1.5);
//! let state = eos.state(rho, u);
//! let a = ForceParticle::new(Vec3::ZERO, 0.1, rho, 1.0, state, 1.0, u);
//! let b = ForceParticle { velocity: Vec3::new(-0.5, 0.0, 0.0), ..a };
//! // b approaches a along x: a is pushed away (+x) by pressure and viscosity.
//! let geometry = PairGeometry::new(Vec3::new(0.1, 0.0, 0.0), -2.0, -2.0);
//! let acc = pair_acceleration(&a, &b, &geometry, &ForceParams::default());
//! assert!(acc.x > 0.0);
//! ```

pub mod density;
pub mod eos;
pub mod force;
pub mod switches;
pub mod timestep;
