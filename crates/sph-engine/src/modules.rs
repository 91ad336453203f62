//! The composition: which modules a [`Physics`] runs. Adding a body-force
//! module is one line here (and its field in [`Physics`]); self-gravity,
//! which reads every particle's h and the density pass's Omega, is built
//! here too and called by the engine after the body forces; the integrator,
//! the timestep, the diagnostics and the `.ev` file take it from the
//! [`BodyForce`] interface (docs/architecture.md, "How to add a physics
//! module").

use crate::simulation::SinkSystem;
use crate::{EngineError, Physics};
use sph_core::Domain;
use sph_core::module::{BodyForce, ParamError, SceneSection};
use sph_driving::{Driving, DrivingParams};
use sph_gravity::{GravityParams, PeriodicGravity, SelfGravity, SinkParams};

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

/// The self-gravity module of `physics` in `domain` (`None` without
/// `[gravity]`). Gravity is summed over the particles alone, with open
/// boundaries: a periodic axis would need Ewald sums (not implemented),
/// so it is refused rather than silently ignored, unless the scene asks
/// for gravity without images (`periodic = "isolated"`).
pub(crate) fn self_gravity(
    physics: &Physics,
    domain: &Domain,
) -> Result<Option<SelfGravity>, EngineError> {
    let Some(params) = physics.gravity else {
        return Ok(None);
    };
    if domain.any_periodic() && params.periodic == PeriodicGravity::Refuse {
        return Err(EngineError::module(
            GravityParams::SECTION,
            ParamError::new(
                "periodic",
                "self-gravity is for isolated systems (open boundaries on every axis): \
                 periodic gravity (Ewald summation) is not implemented; `periodic = \
                 \"isolated\"` sums a cloud in a periodic gas without images",
            ),
        ));
    }
    Ok(Some(SelfGravity::new(params, physics.kernel)))
}

/// The sink particles of `physics` with the initial `sinks` (`None`
/// without `[sinks]`; initial sinks without it are refused, as is a
/// periodic domain unless gravity is isolated there: sink-gas distances
/// are not taken across a period).
pub(crate) fn sink_system(
    physics: &Physics,
    domain: &Domain,
    sinks: Vec<sph_core::Sink>,
) -> Result<Option<SinkSystem>, EngineError> {
    let Some(params) = physics.sinks else {
        if sinks.is_empty() {
            return Ok(None);
        }
        return Err(EngineError::module(
            SinkParams::SECTION,
            ParamError::new(
                "sinks",
                format!("{} initial sinks but no [sinks] section", sinks.len()),
            ),
        ));
    };
    let isolated = physics
        .gravity
        .is_some_and(|g| g.periodic == PeriodicGravity::Isolated);
    if domain.any_periodic() && !isolated {
        return Err(EngineError::module(
            SinkParams::SECTION,
            ParamError::new(
                "periodic",
                "sink particles need open boundaries on every axis (sink-gas gravity and \
                 accretion are not taken across a periodic box), or [gravity] periodic = \
                 \"isolated\" (no images for either)",
            ),
        ));
    }
    check_sinks(&sinks)?;
    Ok(Some(SinkSystem::new(params, physics, sinks)))
}

/// Sinks given to a run (initial ones, a restart's) must have a positive
/// mass and accretion radius and a finite state.
pub(crate) fn check_sinks(sinks: &[sph_core::Sink]) -> Result<(), EngineError> {
    let Some(bad) = sinks.iter().find(|s| {
        !(s.mass > 0.0
            && s.accretion_radius > 0.0
            && s.position.is_finite()
            && s.velocity.is_finite()
            && s.spin.is_finite())
    }) else {
        return Ok(());
    };
    Err(EngineError::module(
        SinkParams::SECTION,
        ParamError::new(
            "sinks",
            format!(
                "sink {} needs a positive mass and accretion radius and a finite position, \
                 velocity and spin (mass {:e}, r_acc {:e})",
                bad.id, bad.mass, bad.accretion_radius
            ),
        ),
    ))
}
