use thiserror::Error;

/// Why a neighbour search could not be done. Each variant names the culprit.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NeighbourError {
    /// A position that is NaN or infinite.
    #[error("particle {index}: position ({x}, {y}, {z}) is not finite")]
    NonFinitePosition {
        /// Particle index.
        index: usize,
        /// x component.
        x: f64,
        /// y component.
        y: f64,
        /// z component.
        z: f64,
    },
    /// A search radius that is NaN, infinite or negative.
    #[error("particle {index}: search radius {radius} must be finite and non-negative")]
    InvalidRadius {
        /// Particle index.
        index: usize,
        /// The radius given.
        radius: f64,
    },
    /// The largest search radius for which a grid is built must be positive and finite.
    #[error("the grid's search radius {radius} must be finite and positive")]
    InvalidGridRadius {
        /// The radius given.
        radius: f64,
    },
    /// A search radius of half a periodic box or more: a particle would see
    /// two images of the same neighbour.
    #[error(
        "search radius {radius} is not below half the periodic box along {axis} ({half_length}): \
         the kernel support (R h) is too large for the box; use more particles or a smaller hfact"
    )]
    RadiusTooLargeForBox {
        /// The radius asked for.
        radius: f64,
        /// The periodic axis.
        axis: char,
        /// Half the box length along it.
        half_length: f64,
    },
    /// A query radius larger than the radius the grid was built for.
    #[error(
        "search radius {radius} exceeds the {grid_radius} the grid was built for; rebuild the grid"
    )]
    RadiusExceedsGrid {
        /// The radius asked for.
        radius: f64,
        /// The radius the grid was built for.
        grid_radius: f64,
    },
    /// More particles than a 32-bit index can name.
    #[error("{count} particles exceed the 2^32 - 1 that the neighbour grid can index")]
    TooManyParticles {
        /// Particle count.
        count: usize,
    },
    /// An input array of the wrong length.
    #[error("`{what}` has {found} entries but there are {expected} particles")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Particle count.
        expected: usize,
        /// Length given.
        found: usize,
    },
}
