//! The composition: which modules a [`Physics`] runs. Adding a body-force
//! module is one line here (and its field in [`Physics`]); the integrator,
//! the timestep, the diagnostics and the `.ev` file take it from the
//! [`BodyForce`] interface (docs/architecture.md, "How to add a physics
//! module").

use crate::{EngineError, Physics};
use sph_core::Domain;
use sph_core::module::{BodyForce, SceneSection};
use sph_driving::{Driving, DrivingParams};

/// The body forces of `physics` in `domain` as they are at `time` (a
/// restart rebuilds a module's state at its time), in the order their
/// accelerations are added.
pub(crate) fn body_forces(
    physics: &Physics,
    domain: &Domain,
    time: f64,
) -> Result<Vec<Box<dyn BodyForce>>, EngineError> {
    let mut forces: Vec<Box<dyn BodyForce>> = Vec::new();
    if let Some(params) = physics.driving {
        let driving = Driving::for_domain(params, domain, time)
            .map_err(|e| EngineError::module(DrivingParams::SECTION, e))?;
        forces.push(Box::new(driving));
    }
    if let Some(external) = physics.external {
        forces.push(Box::new(external));
    }
    Ok(forces)
}
