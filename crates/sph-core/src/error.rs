use thiserror::Error;

/// Errors raised by the core types. Each names the culprit (axis, field, particle).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A domain axis whose bounds are not finite or not increasing.
    #[error("domain axis {axis}: bounds [{min}, {max}] must be finite with min < max")]
    InvalidBounds {
        /// Axis name (`x`, `y` or `z`).
        axis: char,
        /// Lower bound given.
        min: f64,
        /// Upper bound given.
        max: f64,
    },
    /// A per-particle array whose length differs from the particle count.
    #[error("field `{field}` has {found} entries but there are {expected} particles")]
    LengthMismatch {
        /// Name of the field.
        field: &'static str,
        /// Number of particles.
        expected: usize,
        /// Length of the array given.
        found: usize,
    },
    /// A message of packed particles shorter than the count it announced.
    #[error("a packed-particle message holds {found} words where {expected} were announced")]
    ShortMessage {
        /// The words the announced count needs.
        expected: usize,
        /// The words the message holds.
        found: usize,
    },
    /// A particle position that is NaN or infinite.
    #[error("particle {index}: position {value} is not finite")]
    NonFinitePosition {
        /// Index of the offending particle.
        index: usize,
        /// The position found.
        value: String,
    },
}
