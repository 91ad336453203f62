use sph_core::CoreError;
use sph_core::module::ParamError;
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
    /// A parameter that breaks a rule of its module or of the physics
    /// (`Physics::validate`), its key as a scene spells it
    /// (`external.mass`, `physics.hfact`, `mhd.divergence`).
    #[error("invalid {0}")]
    Module(ParamError),
    /// Inconsistent particle arrays.
    #[error("particles: {0}")]
    Particles(CoreError),
    /// The neighbour search refused the configuration.
    #[error("neighbour search: {0}")]
    Neighbours(NeighbourError),
    /// A smoothing length grew until the kernel support reaches past half
    /// the periodic box: the box is too small for the flow.
    #[error(
        "step {step}: particle {id} has h = {h:.5}, and its neighbour search radius {radius:.5} \
         reaches past half the periodic box along {axis} ({half_length:.5}): the box is too \
         small along {axis} for the smoothing lengths this flow reaches"
    )]
    BoxTooSmall {
        /// Step number.
        step: u64,
        /// Persistent id of the particle with the largest h.
        id: u64,
        /// Its smoothing length.
        h: f64,
        /// The search radius the grid needs.
        radius: f64,
        /// The periodic axis.
        axis: char,
        /// Half the box length along it.
        half_length: f64,
    },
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
    /// With individual timesteps, a particle's limit is below the deepest
    /// bin's step.
    #[error(
        "step {step}: particle {id} needs a timestep of {limit:e}, below the shortest bin's \
         {shortest:e} (max_dt / 2^40): the flow has collapsed or the state is broken"
    )]
    TimestepTooShort {
        /// Step number.
        step: u64,
        /// Persistent particle id.
        id: u64,
        /// Its timestep limit.
        limit: f64,
        /// The shortest step the bins hold.
        shortest: f64,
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
    /// Another rank of a distributed run failed (its own error names the
    /// particle); this rank stops with it.
    #[error("step {step}: rank {rank} failed (its error names the particle); stopping here too")]
    OnAnotherRank {
        /// The first rank that failed.
        rank: usize,
        /// Step number.
        step: u64,
    },
}

impl EngineError {
    /// A module's parameter error, its key dotted below the module's scene
    /// `section` (`external.mass`).
    pub fn module(section: &str, error: ParamError) -> Self {
        Self::Module(error.in_section(section))
    }
}

// The inner errors are printed as part of the message, not as a `source`:
// a chain printer (`{:#}`) would repeat them.
impl From<CoreError> for EngineError {
    fn from(e: CoreError) -> Self {
        Self::Particles(e)
    }
}

impl From<NeighbourError> for EngineError {
    fn from(e: NeighbourError) -> Self {
        Self::Neighbours(e)
    }
}
