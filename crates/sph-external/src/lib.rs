//! Fixed external gravitational potentials: a body-force module of the
//! phantom-rs engine (`sph_core::module::BodyForce`), and the worked example
//! of docs/architecture.md's "How to add a physics module".
//!
//! * [`ExternalPotential::PointMass`]: a point mass M at `position` with
//!   Plummer softening epsilon,
//!   `Phi = -G M / sqrt(r^2 + eps^2)`, `a = -G M r_vec / (r^2 + eps^2)^(3/2)`
//!   (Plummer 1911; Binney & Tremaine 2008, *Galactic Dynamics*, Eq. 2.44a);
//!   PHANTOM's central point mass (`externalforces`: `mass1`, Plummer
//!   softening `eps_soft`).
//! * [`ExternalPotential::Uniform`]: a uniform field g, `Phi = -g . x`,
//!   `a = g` (a plane-parallel atmosphere; sphNG's vertical gravitational
//!   field, `externf` option 1).
//!
//! Code units have G = 1 (so the time unit is sqrt(L^3 / (G M)) for the
//! length and mass units, `sph_core::units`). The potential energy
//! sum m Phi joins the total energy and the `.ev` column `epot`, so that
//! E = K + U + W_ext is the conserved quantity a run reports. The force
//! timestep `C_force sqrt(h/|a|)` of the engine sees the external
//! acceleration with the hydrodynamic one, as in PHANTOM. The point mass
//! adds PHANTOM's external-force limit `C_force sqrt(|Phi|)/|a|`, which is
//! `C_force r^(3/2)/sqrt(G M)` = C_force P/(2 pi) for an orbit of period P
//! unsoftened (`BodyForce::timescale`): a particle on an orbit takes
//! 2 pi/C_force ~ 25 steps or more per orbit whatever its h. The uniform
//! field adds none (its potential's zero is arbitrary).
//!
//! In a scene:
//!
//! ```toml
//! [external]
//! type = "point-mass"   # or "uniform", with g = [0.0, 0.0, -1.0]
//! mass = 1.0
//! softening = 0.01
//! ```
//!
//! A circular orbit, integrated with the kick-drift-kick leapfrog the engine
//! uses, keeps its energy:
//!
//! ```
//! use sph_core::Vec3;
//! use sph_external::ExternalPotential;
//! let star = ExternalPotential::PointMass { mass: 1.0, softening: 0.0, position: [0.0; 3] };
//! let (mut x, mut v) = (Vec3::X, Vec3::Y * star.circular_speed(1.0));
//! let energy = |x: Vec3, v: Vec3| 0.5 * v.length_squared() + star.potential(x);
//! let e0 = energy(x, v);
//! let dt = 2.0 * std::f64::consts::PI / 1000.0;
//! for _ in 0..1000 {
//!     v += 0.5 * dt * star.acceleration(x);
//!     x += dt * v;
//!     v += 0.5 * dt * star.acceleration(x);
//! }
//! assert!(((energy(x, v) - e0) / e0).abs() < 1e-9);
//! assert!((x - Vec3::X).length() < 1e-3); // one orbit: back where it started
//! ```

use serde::{Deserialize, Serialize};
use sph_core::Vec3;
use sph_core::module::{
    BodyForce, ParamError, SceneSection, require_non_negative, require_positive,
};

/// A fixed external gravitational potential (G = 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ExternalPotential {
    /// A point mass with Plummer softening (Binney & Tremaine 2008,
    /// Eq. 2.44a).
    PointMass {
        /// Its mass M (G M in code units).
        mass: f64,
        /// Plummer softening length epsilon (0: the bare 1/r potential).
        #[serde(default)]
        softening: f64,
        /// Where it sits.
        #[serde(default)]
        position: [f64; 3],
    },
    /// A uniform gravitational field.
    Uniform {
        /// The acceleration g every particle feels.
        g: [f64; 3],
    },
}

impl ExternalPotential {
    /// The acceleration at `x`: `-G M (x - x_0) / (|x - x_0|^2 + eps^2)^(3/2)`
    /// or `g`.
    #[inline]
    pub fn acceleration(&self, x: Vec3) -> Vec3 {
        match self.softened_offset(x) {
            Some((mass, r, s2)) => -(mass / (s2 * s2.sqrt())) * r,
            None => self.uniform_field(),
        }
    }

    /// The potential at `x`: `-G M / sqrt(|x - x_0|^2 + eps^2)` or `-g . x`
    /// (zero at the origin).
    #[inline]
    pub fn potential(&self, x: Vec3) -> f64 {
        match self.softened_offset(x) {
            Some((mass, _, s2)) => -mass / s2.sqrt(),
            None => -self.uniform_field().dot(x),
        }
    }

    /// For the point mass: M, x - x_0 and |x - x_0|^2 + eps^2 (`None` for a
    /// uniform field).
    #[inline]
    fn softened_offset(&self, x: Vec3) -> Option<(f64, Vec3, f64)> {
        match *self {
            ExternalPotential::PointMass {
                mass,
                softening,
                position,
            } => {
                let r = x - Vec3::from_array(position);
                Some((mass, r, r.length_squared() + softening * softening))
            }
            ExternalPotential::Uniform { .. } => None,
        }
    }

    /// g of a uniform field (zero for the point mass).
    #[inline]
    fn uniform_field(&self) -> Vec3 {
        match *self {
            ExternalPotential::Uniform { g } => Vec3::from_array(g),
            ExternalPotential::PointMass { .. } => Vec3::ZERO,
        }
    }

    /// The speed of a circular orbit of radius `r` about the point mass,
    /// `v_c^2 = r |a(r)| = G M r^2 / (r^2 + eps^2)^(3/2)`; 0 for a uniform
    /// field (which has no circular orbits).
    pub fn circular_speed(&self, r: f64) -> f64 {
        match *self {
            ExternalPotential::PointMass {
                mass, softening, ..
            } => {
                let s2 = r * r + softening * softening;
                (mass * r * r / (s2 * s2.sqrt())).sqrt()
            }
            ExternalPotential::Uniform { .. } => 0.0,
        }
    }
}

impl SceneSection for ExternalPotential {
    const SECTION: &'static str = "external";

    fn key_docs(&self) -> &'static [(&'static str, &'static str)] {
        match self {
            ExternalPotential::PointMass { .. } => &[
                (
                    "type",
                    "point-mass (Phi = -GM/sqrt(r^2+eps^2), G = 1) | uniform (Phi = -g.x)",
                ),
                ("mass", "M of the point mass (code units, G = 1)"),
                ("softening", "Plummer softening length eps (0: bare 1/r)"),
                ("position", "where the point mass sits"),
            ],
            ExternalPotential::Uniform { .. } => &[
                (
                    "type",
                    "uniform (Phi = -g.x) | point-mass (Phi = -GM/sqrt(r^2+eps^2), G = 1)",
                ),
                ("g", "the uniform gravitational acceleration"),
            ],
        }
    }

    fn validate(&self) -> Result<(), ParamError> {
        let finite = |key: &str, v: [f64; 3]| {
            if v.iter().all(|c| c.is_finite()) {
                Ok(())
            } else {
                Err(ParamError::new(key, format!("{v:?} must be finite")))
            }
        };
        match *self {
            ExternalPotential::PointMass {
                mass,
                softening,
                position,
            } => {
                require_positive("mass", mass)?;
                require_non_negative("softening", softening)?;
                finite("position", position)
            }
            ExternalPotential::Uniform { g } => finite("g", g),
        }
    }
}

impl BodyForce for ExternalPotential {
    fn name(&self) -> &'static str {
        Self::SECTION
    }

    fn add_accelerations(
        &mut self,
        _time: f64,
        x: &[Vec3],
        _mass: &[f64],
        acceleration: &mut [Vec3],
    ) {
        for (a, x) in acceleration.iter_mut().zip(x) {
            *a += self.acceleration(*x);
        }
    }

    fn potential_energy(&self, x: &[Vec3], mass: &[f64]) -> Option<f64> {
        Some(
            x.iter()
                .zip(mass)
                .map(|(x, m)| m * self.potential(*x))
                .sum(),
        )
    }

    /// `sqrt(|Phi|)/|a|` for the point mass (PHANTOM's `externalforce`,
    /// `dtf2`): `s^(5/2) / (sqrt(G M) r)` with `s^2 = r^2 + eps^2`, infinite
    /// at the centre, where the force vanishes.
    fn timescale(&self, x: Vec3) -> f64 {
        match self.softened_offset(x) {
            Some((mass, r, s2)) => {
                let r = r.length();
                if r > 0.0 {
                    s2 * s2.sqrt().sqrt() / (mass.sqrt() * r)
                } else {
                    f64::INFINITY
                }
            }
            None => f64::INFINITY,
        }
    }

    fn boxed_clone(&self) -> Box<dyn BodyForce> {
        Box::new(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point mass's time scale is PHANTOM's sqrt(|Phi|)/|a| at every
    /// point, r^(3/2)/sqrt(M) (an orbit's period over 2 pi) unsoftened; a
    /// uniform field sets none.
    #[test]
    fn the_point_mass_time_scale_is_the_orbital_one() {
        let star = ExternalPotential::PointMass {
            mass: 2.0,
            softening: 0.3,
            position: [0.5, 0.0, 0.0],
        };
        for x in [Vec3::new(1.5, 0.2, -0.4), Vec3::new(-3.0, 2.0, 1.0)] {
            let direct = star.potential(x).abs().sqrt() / star.acceleration(x).length();
            let t = star.timescale(x);
            assert!((t - direct).abs() < 1e-14 * direct, "{t} vs {direct}");
        }
        assert_eq!(star.timescale(Vec3::new(0.5, 0.0, 0.0)), f64::INFINITY);
        let bare = ExternalPotential::PointMass {
            mass: 4.0,
            softening: 0.0,
            position: [0.0; 3],
        };
        let r: f64 = 9.0;
        let orbital = r.powf(1.5) / 2.0;
        assert!((bare.timescale(Vec3::new(0.0, r, 0.0)) - orbital).abs() < 1e-13 * orbital);
        let field = ExternalPotential::Uniform {
            g: [0.0, 0.0, -1.0],
        };
        assert_eq!(field.timescale(Vec3::new(0.0, 0.0, 5.0)), f64::INFINITY);
    }

    /// a = -grad Phi, by central differences at points off the axes (the
    /// pair an energy-conserving orbit needs).
    #[test]
    fn acceleration_is_minus_the_gradient_of_the_potential() {
        let potentials = [
            ExternalPotential::PointMass {
                mass: 2.5,
                softening: 0.1,
                position: [0.1, -0.2, 0.3],
            },
            ExternalPotential::PointMass {
                mass: 1.0,
                softening: 0.0,
                position: [0.0; 3],
            },
            ExternalPotential::Uniform {
                g: [0.3, -0.1, -1.0],
            },
        ];
        let step = 1e-5;
        for phi in potentials {
            for x in [Vec3::new(0.7, 0.4, -0.5), Vec3::new(-1.3, 2.0, 0.25)] {
                let gradient = Vec3::from_array(std::array::from_fn(|k| {
                    let e = Vec3::from_array(std::array::from_fn(|j| f64::from(j == k)));
                    (phi.potential(x + step * e) - phi.potential(x - step * e)) / (2.0 * step)
                }));
                let a = phi.acceleration(x);
                // Central differences err by step^2 Phi'''/6 ~ 1e-10 here.
                assert!(
                    (a + gradient).length() < 1e-8 * a.length().max(1.0),
                    "{phi:?} at {x}: a = {a}, -grad Phi = {}",
                    -gradient
                );
            }
        }
    }

    #[test]
    fn impossible_parameters_name_their_key() {
        let bad = [
            (
                ExternalPotential::PointMass {
                    mass: 0.0,
                    softening: 0.0,
                    position: [0.0; 3],
                },
                "mass",
            ),
            (
                ExternalPotential::PointMass {
                    mass: 1.0,
                    softening: -1.0,
                    position: [0.0; 3],
                },
                "softening",
            ),
            (
                ExternalPotential::PointMass {
                    mass: 1.0,
                    softening: 0.0,
                    position: [0.0, f64::NAN, 0.0],
                },
                "position",
            ),
            (
                ExternalPotential::Uniform {
                    g: [0.0, 0.0, f64::INFINITY],
                },
                "g",
            ),
        ];
        for (phi, key) in bad {
            assert_eq!(phi.validate().unwrap_err().key, key, "{phi:?}");
        }
    }

    /// Every key a section writes has a doc, and the docs name no key it
    /// does not write.
    #[test]
    fn every_written_key_is_documented() {
        for phi in [
            ExternalPotential::PointMass {
                mass: 1.0,
                softening: 0.1,
                position: [0.0; 3],
            },
            ExternalPotential::Uniform {
                g: [0.0, 0.0, -1.0],
            },
        ] {
            let written: toml::Table = toml::from_str(&toml::to_string(&phi).unwrap()).unwrap();
            let documented: Vec<&str> = phi.key_docs().iter().map(|(k, _)| *k).collect();
            let mut keys: Vec<&str> = written.keys().map(String::as_str).collect();
            keys.sort_unstable();
            let mut sorted = documented.clone();
            sorted.sort_unstable();
            assert_eq!(keys, sorted, "{phi:?}");
        }
    }

    #[test]
    fn a_scene_section_reads_with_its_defaults() {
        let phi: ExternalPotential = toml::from_str("type = \"point-mass\"\nmass = 3.0").unwrap();
        assert_eq!(
            phi,
            ExternalPotential::PointMass {
                mass: 3.0,
                softening: 0.0,
                position: [0.0; 3]
            }
        );
        let unknown =
            toml::from_str::<ExternalPotential>("type = \"uniform\"\ng = [0, 0, -1]\nh = 1");
        assert!(unknown.is_err(), "an unknown key must be refused");
    }
}
