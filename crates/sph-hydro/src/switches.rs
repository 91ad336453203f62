//! Artificial-viscosity switches: how alpha_a evolves.
//!
//! PHYSICS_REFERENCE §10 (PHANTOM `shock_capturing.f90`, `step_leapfrog.f90`).

use crate::density::VelocityDerivatives;
use serde::{Deserialize, Serialize};
use sph_core::module::{ParamError, require_non_negative, require_ordered};

/// The viscosity switch: a typed choice in the scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ViscositySwitch {
    /// alpha fixed and equal for every particle (no per-particle array).
    Constant {
        /// alpha (1 is the classic shock-capturing value).
        alpha: f64,
    },
    /// Morris & Monaghan (1997): d alpha/dt = max(-div v, 0) - (alpha - alpha_min)/tau,
    /// tau = h/(decay c_s), capped at alpha_max (PHANTOM omits the (alpha_max - alpha) factor).
    MorrisMonaghan {
        /// Floor alpha relaxes to.
        alpha_min: f64,
        /// Cap.
        alpha_max: f64,
    },
    /// Cullen & Dehnen (2010) as PHANTOM implements it: alpha_loc =
    /// clamp(10 h^2 xi max(-d(div v)/dt, 0)/c_s^2, alpha_min, alpha_max), with the
    /// Balsara-like limiter xi = (div v)_-^2 / ((div v)_-^2 + |curl v|^2); alpha jumps
    /// up to alpha_loc and relaxes down on tau = h/(0.1 c_s).
    CullenDehnen {
        /// Floor (PHANTOM default 0).
        alpha_min: f64,
        /// Cap (PHANTOM default 1).
        alpha_max: f64,
    },
}

impl Default for ViscositySwitch {
    fn default() -> Self {
        ViscositySwitch::Constant { alpha: 1.0 }
    }
}

/// The decay speed factor in tau = h / (0.1 c_s) (PHANTOM's `avdecayconst`).
pub const DECAY_FACTOR: f64 = 0.1;

impl ViscositySwitch {
    /// Whether alpha varies per particle (and so needs its own array).
    pub fn per_particle(&self) -> bool {
        !matches!(self, ViscositySwitch::Constant { .. })
    }

    /// alpha at the start of a run: the constant, or alpha_max for a switch
    /// (so a shock present in the initial conditions is captured at once).
    pub fn initial_alpha(&self) -> f64 {
        match *self {
            ViscositySwitch::Constant { alpha } => alpha,
            ViscositySwitch::MorrisMonaghan { alpha_max, .. }
            | ViscositySwitch::CullenDehnen { alpha_max, .. } => alpha_max,
        }
    }

    /// The bounds of alpha (min, max).
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            ViscositySwitch::Constant { alpha } => (alpha, alpha),
            ViscositySwitch::MorrisMonaghan {
                alpha_min,
                alpha_max,
            }
            | ViscositySwitch::CullenDehnen {
                alpha_min,
                alpha_max,
            } => (alpha_min, alpha_max),
        }
    }

    /// Check the parameters; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        let (lo, hi) = self.bounds();
        match self {
            ViscositySwitch::Constant { .. } => require_non_negative("alpha", lo),
            _ => require_ordered(("alpha_min", lo), ("alpha_max", hi)),
        }
    }

    /// alpha after a step of length `dt`, given the particle's velocity
    /// derivatives, smoothing length and sound speed (implicit in the decay
    /// term, so it is stable for any dt).
    #[inline]
    pub fn update(
        &self,
        alpha: f64,
        derivatives: &VelocityDerivatives,
        h: f64,
        sound_speed: f64,
        dt: f64,
    ) -> f64 {
        let decay_rate = if h > 0.0 {
            DECAY_FACTOR * sound_speed / h
        } else {
            0.0
        };
        match *self {
            ViscositySwitch::Constant { alpha } => alpha,
            ViscositySwitch::MorrisMonaghan {
                alpha_min,
                alpha_max,
            } => {
                let source = (-derivatives.div_v).max(0.0);
                let next =
                    (alpha + dt * (source + alpha_min * decay_rate)) / (1.0 + dt * decay_rate);
                next.clamp(alpha_min, alpha_max)
            }
            ViscositySwitch::CullenDehnen {
                alpha_min,
                alpha_max,
            } => {
                let local =
                    cullen_dehnen_local(derivatives, h, sound_speed).clamp(alpha_min, alpha_max);
                if alpha < local {
                    local
                } else {
                    (alpha + dt * decay_rate * local) / (1.0 + dt * decay_rate)
                }
            }
        }
    }
}

/// The unclamped Cullen & Dehnen (2010) target 10 h^2 xi max(-d(div v)/dt, 0) / c_s^2.
#[inline]
pub fn cullen_dehnen_local(d: &VelocityDerivatives, h: f64, sound_speed: f64) -> f64 {
    let compression = (-d.div_v).max(0.0);
    let c2 = compression * compression;
    let denominator = c2 + d.curl_v.length_squared();
    let xi = if denominator > 0.0 {
        c2 / denominator
    } else {
        0.0
    };
    let c_s2 = sound_speed * sound_speed;
    if c_s2 > 0.0 {
        10.0 * h * h * xi * (-d.ddiv_v_dt).max(0.0) / c_s2
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::Vec3;

    #[test]
    fn cullen_dehnen_rises_in_converging_flow_and_decays_otherwise() {
        let s = ViscositySwitch::CullenDehnen {
            alpha_min: 0.0,
            alpha_max: 1.0,
        };
        let shock = VelocityDerivatives {
            div_v: -10.0,
            curl_v: Vec3::ZERO,
            ddiv_v_dt: -1e4,
        };
        assert_eq!(s.update(0.0, &shock, 0.01, 1.0, 1e-3), 1.0);
        let calm = VelocityDerivatives::default();
        let (h, c, dt) = (0.01, 1.0, 1e-3);
        let a = s.update(1.0, &calm, h, c, dt);
        // Implicit decay: 1 / (1 + dt * 0.1 c / h).
        assert!((a - 1.0 / (1.0 + dt * 0.1 * c / h)).abs() < 1e-15);
        // Shear only: xi = 0, no rise.
        let shear = VelocityDerivatives {
            div_v: -1.0,
            curl_v: Vec3::new(0.0, 0.0, 1e3),
            ddiv_v_dt: -1.0,
        };
        assert!(s.update(0.0, &shear, h, c, dt) < 1e-5);
    }

    #[test]
    fn morris_monaghan_source_and_decay() {
        let s = ViscositySwitch::MorrisMonaghan {
            alpha_min: 0.1,
            alpha_max: 1.5,
        };
        let calm = VelocityDerivatives::default();
        let mut a = 1.0;
        for _ in 0..10_000 {
            a = s.update(a, &calm, 0.01, 1.0, 1e-2);
        }
        assert!((a - 0.1).abs() < 1e-9);
        let shock = VelocityDerivatives {
            div_v: -1e6,
            ..calm
        };
        assert_eq!(s.update(0.1, &shock, 0.01, 1.0, 1e-2), 1.5);
        assert!(
            ViscositySwitch::MorrisMonaghan {
                alpha_min: 2.0,
                alpha_max: 1.0
            }
            .validate()
            .is_err_and(|e| e.key == "alpha_min")
        );
    }
}
