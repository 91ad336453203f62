use sph_core::CoreError;
use sph_neighbours::NeighbourError;
use thiserror::Error;

/// Why a simulation could not be built or advanced. Each names the culprit:
/// the parameter, or the particle (by its persistent id), the step and the
/// quantity.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EngineError {
    /// A physics parameter outside its valid range, or an incompatible combination.
    #[error("invalid `{parameter}`: {reason}")]
    InvalidParameter {
        /// Parameter name, as in the scene file.
        parameter: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Inconsistent particle arrays.
    #[error("particles: {0}")]
    Particles(#[from] CoreError),
    /// The neighbour search refused the configuration.
    #[error("neighbour search: {0}")]
    Neighbours(#[from] NeighbourError),
    /// A NaN or infinity appeared.
    #[error("step {step}: particle {id} has non-finite {quantity} = {value}")]
    NonFinite {
        /// Persistent particle id.
        id: u64,
        /// Step number.
        step: u64,
        /// Which quantity.
        quantity: &'static str,
        /// The value found.
        value: f64,
    },
    /// The smoothing-length iteration failed.
    #[error("step {step}: particle {id}: smoothing length iteration {reason} (last h = {h})")]
    SmoothingLength {
        /// Persistent particle id.
        id: u64,
        /// Step number.
        step: u64,
        /// Last h.
        h: f64,
        /// What happened.
        reason: &'static str,
    },
}
