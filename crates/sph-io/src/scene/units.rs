//! `[units]`: the physical size of a scene's code units. Length and mass
//! are given, each a number in cgs or a string `"<value> <unit>"` (`"4e16
//! cm"`, `"1 au"`, `"1 msun"`); time follows from G = 1 (the unit gravity
//! of sph-gravity and sph-external), `sph_core::units::CodeUnits::with_unit_gravity`.
//! Converted once, when the scene is read; the snapshots record the result
//! (`/Units`, GADGET's names: yt's GADGET-HDF5 frontend takes them as its
//! `unit_base`).

use serde::{Deserialize, Serialize};
use sph_core::units::{CodeUnits, LENGTH_UNITS, MASS_UNITS, parse_quantity};

/// A physical quantity as a scene writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Measure {
    /// A number in cgs (cm, g).
    Cgs(f64),
    /// `"<value> <unit>"`.
    Written(String),
}

impl Measure {
    fn cgs(&self, units: &[(&str, f64)]) -> Result<f64, String> {
        match self {
            Measure::Cgs(v) if v.is_finite() && *v > 0.0 => Ok(*v),
            Measure::Cgs(v) => Err(format!("{v} must be finite and positive")),
            Measure::Written(text) => parse_quantity(text, units),
        }
    }
}

/// The scene's `[units]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitsSection {
    /// One code length.
    pub length: Measure,
    /// One code mass.
    pub mass: Measure,
}

impl UnitsSection {
    /// The one-line doc of each key.
    pub const KEY_DOCS: &'static [(&'static str, &'static str)] = &[
        (
            "length",
            "one code length: cm as a number, or \"<value> <unit>\" with cm, m, km, rsun, au, pc, kpc",
        ),
        (
            "mass",
            "one code mass: g as a number, or \"<value> <unit>\" with g, kg, msun (time: G = 1)",
        ),
    ];

    /// The code units, or the key at fault and why.
    pub fn code_units(&self) -> Result<CodeUnits, (String, String)> {
        let length = self
            .length
            .cgs(&LENGTH_UNITS)
            .map_err(|e| ("units.length".to_string(), e))?;
        let mass = self
            .mass
            .cgs(&MASS_UNITS)
            .map_err(|e| ("units.mass".to_string(), e))?;
        Ok(CodeUnits::with_unit_gravity(length, mass))
    }
}
