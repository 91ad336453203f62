//! The MHD module's diagnostics: the magnetic energy and the divergence
//! error h |div B| / |B| (PHANTOM's `.ev` measures; Price 2012 §II.E;
//! `../shared/PHYSICS_REFERENCE.md` §5), summed in particle order so that
//! they are the same for any thread count.
//!
//! ```
//! use sph_core::{MagneticVariable, Vec3};
//! use sph_core::module::EvColumns;
//! use sph_mhd::diagnostics::{FieldState, MagneticDiagnostics};
//!
//! let state = FieldState {
//!     mass: &[1.0, 1.0],
//!     density: &[2.0, 2.0],
//!     smoothing_length: &[0.1, 0.1],
//!     variable: MagneticVariable::BOverRho,
//!     evolved: &[Vec3::X, Vec3::X],
//!     div_b: &[0.2, -0.4],
//! };
//! let d = MagneticDiagnostics::measure(&state);
//! assert_eq!(d.energy, 2.0); // 2 x m B^2 / (2 rho) with B = 2
//! assert!((d.div_b_max - 0.02).abs() < 1e-15); // h |div B| / |B| = 0.1 x 0.4 / 2
//! assert_eq!(d.ev_columns()[0].0, "emag");
//! ```

use sph_core::divergence::divergence_error;
use sph_core::module::EvColumns;
use sph_core::{MagneticVariable, Vec3};

/// What the magnetic diagnostics read of the particles (slices in particle
/// order).
#[derive(Debug, Clone, Copy)]
pub struct FieldState<'a> {
    /// Masses.
    pub mass: &'a [f64],
    /// Densities.
    pub density: &'a [f64],
    /// Smoothing lengths.
    pub smoothing_length: &'a [f64],
    /// Which variable `evolved` holds.
    pub variable: MagneticVariable,
    /// The evolved B/rho or B.
    pub evolved: &'a [Vec3],
    /// div B (difference form) of the last evaluation.
    pub div_b: &'a [f64],
}

/// Magnetic energy and the divergence error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MagneticDiagnostics {
    /// sum m B^2 / (2 rho) (mu0 = 1).
    pub energy: f64,
    /// Mean of h |div B| / |B| over the particles whose field counts
    /// (`sph_core::divergence::FIELD_FLOOR`).
    pub div_b_mean: f64,
    /// Its maximum.
    pub div_b_max: f64,
}

impl MagneticDiagnostics {
    /// The `.ev` column names, in [`EvColumns::ev_columns`] order.
    pub const COLUMN_NAMES: [&'static str; 3] = ["emag", "hdivB_mean", "hdivB_max"];

    /// The diagnostics of `state`, summed in particle order.
    pub fn measure(state: &FieldState<'_>) -> Self {
        MagneticSums::measure(state, MagneticSums::largest_field(state)).finish()
    }
}

/// The parts of [`MagneticDiagnostics`] that add up over the ranks of a
/// distributed run (each rank's particles, then the totals in rank order):
/// sums, counts and a maximum, with the divergence error's floor taken
/// from the largest |B| of the whole system.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MagneticSums {
    /// sum m B^2 / (2 rho).
    pub energy: f64,
    /// The sum of h |div B| / |B| over the particles whose field counts.
    pub div_b_sum: f64,
    /// Its maximum.
    pub div_b_max: f64,
    /// How many particles' fields count.
    pub counted: u64,
}

impl MagneticSums {
    /// The largest |B| of `state` (over a system: the largest of each
    /// rank's).
    pub fn largest_field(state: &FieldState<'_>) -> f64 {
        (0..state.mass.len())
            .map(|i| {
                state
                    .variable
                    .field(state.evolved[i], state.density[i])
                    .length()
            })
            .fold(0.0, f64::max)
    }

    /// The sums of `state` with the system's largest field `largest`, in
    /// particle order.
    pub fn measure(state: &FieldState<'_>, largest: f64) -> Self {
        let mut d = Self::default();
        for i in 0..state.mass.len() {
            let b = state.variable.field(state.evolved[i], state.density[i]);
            d.energy += 0.5 * state.mass[i] * b.length_squared() / state.density[i];
            let error = divergence_error(
                state.smoothing_length[i],
                state.div_b[i],
                b.length(),
                largest,
            );
            if let Some(error) = error {
                d.div_b_sum += error;
                d.div_b_max = d.div_b_max.max(error);
                d.counted += 1;
            }
        }
        d
    }

    /// The diagnostics these sums make (the mean over the counted
    /// particles).
    pub fn finish(self) -> MagneticDiagnostics {
        MagneticDiagnostics {
            energy: self.energy,
            div_b_mean: self.div_b_sum / self.counted.max(1) as f64,
            div_b_max: self.div_b_max,
        }
    }
}

impl EvColumns for MagneticDiagnostics {
    fn ev_columns(&self) -> Vec<(&'static str, f64)> {
        Self::COLUMN_NAMES
            .into_iter()
            .zip([self.energy, self.div_b_mean, self.div_b_max])
            .collect()
    }
}
