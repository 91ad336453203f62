//! The interface between the engine and a physics module: what a module
//! declares, so that the engine's loops, the scene reader and the output
//! writers need no code of their own for it.
//!
//! Two kinds of module exist (docs/architecture.md, "How to add a physics
//! module"):
//!
//! * a **body force** ([`BodyForce`]) acts on each particle alone, from its
//!   position, its mass and the time: turbulence driving (sph-driving), a
//!   fixed external potential (sph-external). The engine adds every body
//!   force's acceleration to the hydrodynamic one after the force pass, in
//!   the order the modules were composed, at the time of the evaluation
//!   (PHANTOM's `externalforces`, called after `force`); the force timestep
//!   `C_force sqrt(h/|a|)` then sees the total acceleration, as in PHANTOM.
//! * a **pair module** (hydro, MHD, cleaning, Euler potentials) adds terms to
//!   the neighbour sums: its formulas are pure functions in its crate, and
//!   an adapter in the engine implements the passes' traits (sph-engine's
//!   `DensityTerms` and `ForceTerms`; docs/architecture.md).
//!
//! A module's `.ev` columns come from its diagnostics type through
//! [`EvColumns`]; a body force's potential energy through
//! [`BodyForce::potential_energy`], and its own timestep criterion through
//! [`BodyForce::timescale`].
//!
//! Every module owns its parameters: a typed struct that deserialises its
//! scene section, with its defaults, the one-line doc of each key
//! ([`SceneSection::key_docs`], from which `phantom-rs setup` writes the
//! commented section) and its validation ([`SceneSection::validate`], the
//! one place each rule is checked; `Physics::validate` calls it, and the
//! scene reader calls that). A rule that is broken is a [`ParamError`]
//! naming the key.
//!
//! ```
//! use sph_core::module::{BodyForce, ParamError, SceneSection};
//! use sph_core::Vec3;
//!
//! /// A constant acceleration along x (a toy module).
//! #[derive(Debug, Clone)]
//! struct Push { strength: f64 }
//!
//! impl SceneSection for Push {
//!     const SECTION: &'static str = "push";
//!     fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
//!         &[("strength", "acceleration along x")]
//!     }
//!     fn validate(&self) -> Result<(), ParamError> {
//!         if self.strength.is_finite() { Ok(()) }
//!         else { Err(ParamError::new("strength", "must be finite")) }
//!     }
//! }
//!
//! impl BodyForce for Push {
//!     fn name(&self) -> &'static str { "push" }
//!     fn add_accelerations(&mut self, _time: f64, _x: &[Vec3], _m: &[f64], a: &mut [Vec3]) {
//!         for a in a { a.x += self.strength; }
//!     }
//!     fn boxed_clone(&self) -> Box<dyn BodyForce> { Box::new(self.clone()) }
//! }
//!
//! let mut push = Push { strength: 2.0 };
//! let mut a = vec![Vec3::ZERO; 3];
//! push.add_accelerations(0.0, &[Vec3::ZERO; 3], &[1.0; 3], &mut a);
//! assert_eq!(a[2], Vec3::new(2.0, 0.0, 0.0));
//! let bad = Push { strength: f64::NAN }.validate().unwrap_err();
//! assert_eq!(bad.to_string(), "`strength`: must be finite");
//! ```

use crate::Vec3;
use std::fmt;

/// A parameter that breaks a rule: the key (within its section, or dotted
/// below it) and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamError {
    /// The key, e.g. `mass`, or `position.z` below a section.
    pub key: String,
    /// What is wrong with its value, naming the value.
    pub reason: String,
}

impl ParamError {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with its key prefixed by `section` (`external.mass`).
    pub fn in_section(self, section: &str) -> Self {
        Self {
            key: format!("{section}.{}", self.key),
            reason: self.reason,
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.key, self.reason)
    }
}

impl std::error::Error for ParamError {}

/// `Ok` when `value` is finite and > 0, else the error for `key`.
pub fn require_positive(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("{value} must be finite and positive"),
        ))
    }
}

/// `Ok` when `value` is finite and >= 0, else the error for `key`.
pub fn require_non_negative(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("{value} must be finite and non-negative"),
        ))
    }
}

/// `Ok` when both bounds are finite and >= 0 and the lower one does not
/// exceed the upper; the error names the bound at fault.
pub fn require_ordered(
    (min_key, min): (&str, f64),
    (max_key, max): (&str, f64),
) -> Result<(), ParamError> {
    require_non_negative(min_key, min)?;
    require_non_negative(max_key, max)?;
    if min > max {
        return Err(ParamError::new(
            min_key,
            format!("{min} exceeds {max_key} = {max}"),
        ));
    }
    Ok(())
}

/// A module's parameters as a scene section: its name, its keys' one-line
/// docs and its rules. The struct itself deserialises the section (serde,
/// with the defaults as `#[serde(default)]`), so a key's name, type, default,
/// doc and rule all live with the module.
pub trait SceneSection {
    /// The section's name in a scene file (`[external]`).
    const SECTION: &'static str;

    /// The one-line doc of each key this value serialises, in the order it
    /// writes them (for a tagged variant, the keys of that variant; `type`
    /// is documented too). `phantom-rs setup` writes them as comments.
    fn key_docs(&self) -> &'static [(&'static str, &'static str)];

    /// Check every value; the error names the key within the section.
    fn validate(&self) -> Result<(), ParamError>;
}

/// A module's columns of the `.ev` time series (one row per output step,
/// as PHANTOM's `.ev` file): each column's name and its value, in the
/// order they are written. The engine appends each module's columns after
/// the hydrodynamic ones, in composition order (external potential, MHD,
/// cleaning), so a run's columns follow from its physics alone.
pub trait EvColumns {
    /// (name, value) of each column, in writing order.
    fn ev_columns(&self) -> Vec<(&'static str, f64)>;
}

/// A force on each particle alone: from its position and mass at a time, no
/// neighbour sum (turbulence driving, a fixed external potential).
///
/// The engine calls [`BodyForce::add_accelerations`] once per evaluation,
/// after the force pass, for every particle (fixed boundary particles
/// included; the engine zeroes their acceleration afterwards), in particle
/// order of the engine's cell ordering. A module must give the same result
/// for the same state and time on any thread count.
pub trait BodyForce: Send + Sync + fmt::Debug {
    /// The module's name (its scene section): for timings and errors.
    fn name(&self) -> &'static str;

    /// Add the acceleration at `time` of every particle (positions `x`,
    /// masses `mass`) to `acceleration`, which holds the other forces'.
    /// `&mut self`: a module may advance an internal state to `time` (the
    /// driving's random process) or reuse a scratch buffer.
    fn add_accelerations(&mut self, time: f64, x: &[Vec3], mass: &[f64], acceleration: &mut [Vec3]);

    /// [`BodyForce::add_accelerations`] when the particles are one rank's
    /// share of the system: a force that depends on a sum over every
    /// particle (the driving's removal of the mean acceleration) takes it
    /// across the ranks with `sums`. The default, for a force of each
    /// particle alone, ignores `sums`.
    fn add_accelerations_across(
        &mut self,
        time: f64,
        x: &[Vec3],
        mass: &[f64],
        acceleration: &mut [Vec3],
        sums: &dyn GlobalSum,
    ) {
        let _ = sums;
        self.add_accelerations(time, x, mass, acceleration);
    }

    /// sum m Phi(x) over the particles when the force has a potential (it
    /// then joins the total energy and the `.ev` column `epot`); `None` for
    /// a force without one (driving).
    fn potential_energy(&self, _x: &[Vec3], _mass: &[f64]) -> Option<f64> {
        None
    }

    /// The force's own time scale at `x`, which the engine multiplies by
    /// `C_force` and takes as a further limit on the particle's step; the
    /// default, infinity, adds none beyond the force criterion
    /// `C_force sqrt(h/|a|)` that the engine applies to the total
    /// acceleration. PHANTOM's external forces (`externalforce`'s `dtf`)
    /// add `sqrt(|Phi|)/|a|`, the orbital time scale of a point mass; a
    /// force whose potential has no natural zero (a uniform field) must not
    /// use that criterion.
    fn timescale(&self, _x: Vec3) -> f64 {
        f64::INFINITY
    }

    /// A boxed copy (a simulation is `Clone`).
    fn boxed_clone(&self) -> Box<dyn BodyForce>;
}

/// Sums over every particle of a system whose particles are spread over
/// ranks (processes of an MPI run): each rank holds a partial sum, and
/// [`GlobalSum::sum`] replaces it by the total, the same on every rank
/// and made in a fixed order (so the result does not depend on timing).
pub trait GlobalSum {
    /// Replace each of `values` (this rank's partial sums) by its total
    /// over the ranks. Collective: every rank calls it with as many values.
    fn sum(&self, values: &mut [f64]);
}

/// The one process holding every particle: its sums are the totals.
#[derive(Debug, Clone, Copy, Default)]
pub struct OneProcess;

impl GlobalSum for OneProcess {
    fn sum(&self, _values: &mut [f64]) {}
}

impl Clone for Box<dyn BodyForce> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}
