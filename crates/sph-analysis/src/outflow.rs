//! The bipolar outflow of a collapsing, magnetised core (Price, Tricco &
//! Bate 2012, MNRAS 423, L45: jets of 2-7 km/s with opening angles of 10
//! degrees or less; the seed's Fig. 1; PHYSICS_REFERENCE.md §11).
//!
//! Outflowing gas is gas moving away from the disc plane: relative to a
//! centre (the first core's sink or density maximum) and its velocity,
//! with height z' = (x - x_c) . z-hat and v_z' = (v - v_c) . z-hat, a
//! particle within `max_radius` of the centre is in the outflow above the
//! disc when z' > `min_height` and v_z' > `min_speed`, below it when z' <
//! -`min_height` and v_z' < -`min_speed`. Infall onto the disc has v_z' of
//! the other sign and rotation none, so neither enters; `max_radius` keeps
//! out gas leaving for other reasons far from the core (an open cloud's
//! expanding surface). For each side: the largest |v_z'|,
//! the mass-weighted mean |v_z'|, the mass, the momentum sum m |v_z'|, and
//! the opening angle: the half-angle about the axis of the cone from the
//! centre that holds `angle_fraction` of the outflow's mass (the
//! mass-weighted quantile of atan(R/|z'|), R the cylindrical radius).
//!
//! ```
//! use sph_analysis::outflow::{OutflowCriteria, measure_outflow};
//! use sph_core::Vec3;
//!
//! // Two particles leaving the disc along the axis, one falling in.
//! let position = [Vec3::new(0.0, 0.0, 2.0), Vec3::new(0.1, 0.0, -2.0), Vec3::new(0.0, 0.0, 3.0)];
//! let velocity = [Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, -3.0), Vec3::new(0.0, 0.0, -4.0)];
//! let mass = [1.0, 2.0, 1.0];
//! let criteria = OutflowCriteria { min_height: 1.0, max_radius: 10.0, min_speed: 1.0, angle_fraction: 0.9 };
//! let flow = measure_outflow(&position, &velocity, &mass, Vec3::ZERO, Vec3::ZERO, &criteria);
//! assert_eq!(flow.above.max_speed, 5.0);
//! assert_eq!(flow.below.mass, 2.0);
//! assert_eq!(flow.momentum(), 5.0 + 6.0);
//! assert!(flow.above.opening_angle_degrees == 0.0);
//! ```

use sph_core::Vec3;

/// Which gas counts as outflow (module doc), in the snapshot's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutflowCriteria {
    /// |z'| above which gas is off the disc.
    pub min_height: f64,
    /// |x - x_c| below which gas is counted.
    pub max_radius: f64,
    /// |v_z'| above which gas moving away from the disc is outflow.
    pub min_speed: f64,
    /// The mass fraction inside the opening angle's cone, in (0, 1].
    pub angle_fraction: f64,
}

/// The outflow on one side of the disc (module doc). Zero mass: no
/// outflow, every other field 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OutflowSide {
    /// The number of outflowing particles.
    pub particles: usize,
    /// Their total mass.
    pub mass: f64,
    /// The largest |v_z'|.
    pub max_speed: f64,
    /// sum m |v_z'| / sum m.
    pub mean_speed: f64,
    /// sum m |v_z'|.
    pub momentum: f64,
    /// The cone's half-angle holding `angle_fraction` of the mass, degrees.
    pub opening_angle_degrees: f64,
}

/// The outflow above (z' > 0) and below the disc.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outflow {
    /// z' > 0.
    pub above: OutflowSide,
    /// z' < 0.
    pub below: OutflowSide,
}

impl Outflow {
    /// The outflow's momentum, both sides: sum m |v_z'|.
    pub fn momentum(&self) -> f64 {
        self.above.momentum + self.below.momentum
    }

    /// Its mass, both sides.
    pub fn mass(&self) -> f64 {
        self.above.mass + self.below.mass
    }

    /// Whether both sides carry gas: a bipolar outflow.
    pub fn is_bipolar(&self) -> bool {
        self.above.particles > 0 && self.below.particles > 0
    }
}

/// The outflow of the particles about `centre` moving at
/// `centre_velocity` (module doc). Slices of equal length.
pub fn measure_outflow(
    position: &[Vec3],
    velocity: &[Vec3],
    mass: &[f64],
    centre: Vec3,
    centre_velocity: Vec3,
    criteria: &OutflowCriteria,
) -> Outflow {
    assert!(
        position.len() == velocity.len() && position.len() == mass.len(),
        "measure_outflow: slices of unequal length"
    );
    // (mass, |v_z'|, angle) of each side's outflowing particles.
    let mut sides: [Vec<(f64, f64, f64)>; 2] = [Vec::new(), Vec::new()];
    for i in 0..position.len() {
        let x = position[i] - centre;
        if x.length_squared() > criteria.max_radius * criteria.max_radius {
            continue;
        }
        let vz = (velocity[i] - centre_velocity).z;
        let side = if x.z > criteria.min_height && vz > criteria.min_speed {
            0
        } else if x.z < -criteria.min_height && vz < -criteria.min_speed {
            1
        } else {
            continue;
        };
        let radius = x.x.hypot(x.y);
        sides[side].push((mass[i], vz.abs(), radius.atan2(x.z.abs())));
    }
    let [above, below] = sides.map(|gas| summarise(gas, criteria.angle_fraction));
    Outflow { above, below }
}

/// One side's numbers from its (mass, speed, angle) triples.
fn summarise(mut gas: Vec<(f64, f64, f64)>, angle_fraction: f64) -> OutflowSide {
    let mass: f64 = gas.iter().map(|g| g.0).sum();
    if gas.is_empty() || mass <= 0.0 {
        return OutflowSide::default();
    }
    let momentum: f64 = gas.iter().map(|g| g.0 * g.1).sum();
    let max_speed = gas.iter().map(|g| g.1).fold(0.0, f64::max);
    gas.sort_by(|a, b| a.2.total_cmp(&b.2));
    let target = angle_fraction * mass;
    let mut enclosed = 0.0;
    let mut angle = gas.last().map_or(0.0, |g| g.2);
    for g in &gas {
        enclosed += g.0;
        if enclosed >= target * (1.0 - 1e-12) {
            angle = g.2;
            break;
        }
    }
    OutflowSide {
        particles: gas.len(),
        mass,
        max_speed,
        mean_speed: momentum / mass,
        momentum,
        opening_angle_degrees: angle.to_degrees(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic jet: a cone of half-angle 8 degrees along +-z moving
    /// out at 3 (above) and 5 (below) on top of a rotating, infalling disc
    /// envelope, all carried at a bulk velocity. The measurement finds the
    /// cone's angle (90% of its mass inside: within one of its 100 rings),
    /// the speeds exactly, the disc and infall in neither side; the control
    /// without the jet finds nothing, nor does a max_radius short of it.
    #[test]
    fn a_synthetic_cone_is_measured_and_infall_is_not() {
        let bulk = Vec3::new(0.3, -0.2, 0.1);
        let centre = Vec3::new(1.0, 2.0, 3.0);
        let mut position = Vec::new();
        let mut velocity = Vec::new();
        // Disc and envelope: rotation about z and infall towards the centre.
        for k in 0..2000 {
            let phi = k as f64 * 0.61;
            let r = 0.5 + (k % 37) as f64 * 0.1;
            let z = ((k % 11) as f64 - 5.0) * 0.4;
            let x = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            position.push(centre + x);
            velocity.push(bulk + Vec3::Z.cross(x) * 0.7 - x.normalize() * 2.0);
        }
        let envelope = position.len();
        // The jet: rings at angles up to 8 degrees, equal mass per ring.
        let rings = 100;
        for ring in 0..rings {
            let theta = (8.0f64).to_radians() * (ring as f64 + 0.5) / rings as f64;
            for (sign, speed) in [(1.0, 3.0), (-1.0, 5.0)] {
                let d = Vec3::new(theta.sin(), 0.0, sign * theta.cos());
                position.push(centre + d * 4.0);
                velocity.push(bulk + Vec3::new(0.0, 0.0, sign * speed));
            }
        }
        let mass = vec![0.5; position.len()];
        let criteria = OutflowCriteria {
            min_height: 1.0,
            max_radius: 10.0,
            min_speed: 1.0,
            angle_fraction: 0.9,
        };
        let flow = measure_outflow(&position, &velocity, &mass, centre, bulk, &criteria);
        println!("{flow:?}");
        assert!(flow.is_bipolar());
        assert_eq!(flow.above.particles, rings);
        assert_eq!(flow.below.particles, rings);
        assert!((flow.above.max_speed - 3.0).abs() < 1e-12);
        assert!((flow.below.mean_speed - 5.0).abs() < 1e-12);
        assert!((flow.mass() - rings as f64).abs() < 1e-12);
        assert!((flow.momentum() - 0.5 * rings as f64 * 8.0).abs() < 1e-9);
        for side in [flow.above, flow.below] {
            assert!(
                (side.opening_angle_degrees - 0.9 * 8.0).abs() < 8.0 / rings as f64,
                "angle {}",
                side.opening_angle_degrees
            );
        }
        // Negative control: the envelope alone has no outflow.
        let alone = measure_outflow(
            &position[..envelope],
            &velocity[..envelope],
            &mass[..envelope],
            centre,
            bulk,
            &criteria,
        );
        assert_eq!(alone, Outflow::default());
        // Beyond max_radius nothing counts (the jet sits at 4).
        let near = OutflowCriteria {
            max_radius: 3.9,
            ..criteria
        };
        let cut = measure_outflow(&position, &velocity, &mass, centre, bulk, &near);
        assert_eq!(cut, Outflow::default());
    }
}
