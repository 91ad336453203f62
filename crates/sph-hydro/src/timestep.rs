//! Timestep limits (PHANTOM `timestep.f90`; Price 2012 §III.B).

use serde::{Deserialize, Serialize};
use sph_core::module::ParamError;

/// The two timestep factors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimestepFactors {
    /// C_cour in dt = C_cour h / v_sig (0.3).
    pub courant: f64,
    /// C_force in dt = C_force sqrt(h / |a|) (0.25).
    pub force: f64,
}

impl Default for TimestepFactors {
    fn default() -> Self {
        Self {
            courant: 0.3,
            force: 0.25,
        }
    }
}

impl TimestepFactors {
    /// The smaller of the Courant and force limits for one particle.
    ///
    /// `signal_speed` is the largest c_a + beta |v_ab . r_hat| over approaching
    /// neighbours (at least c_a).
    #[inline]
    pub fn limit(&self, h: f64, signal_speed: f64, acceleration: f64) -> f64 {
        let courant = if signal_speed > 0.0 {
            self.courant * h / signal_speed
        } else {
            f64::INFINITY
        };
        let force = if acceleration > 0.0 {
            self.force * (h / acceleration).sqrt()
        } else {
            f64::INFINITY
        };
        courant.min(force)
    }

    /// Check the factors; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, value) in [("courant", self.courant), ("force", self.force)] {
            if !(value > 0.0 && value <= 1.0) {
                return Err(ParamError::new(name, format!("{value} must be in (0, 1]")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits() {
        let f = TimestepFactors::default();
        assert!((f.limit(0.1, 2.0, 0.0) - 0.015).abs() < 1e-15);
        assert!((f.limit(0.1, 0.0, 10.0) - 0.025).abs() < 1e-15);
        assert_eq!(f.limit(0.1, 0.0, 0.0), f64::INFINITY);
        assert!(
            TimestepFactors {
                courant: 1.5,
                force: 0.25
            }
            .validate()
            .is_err_and(|e| e.key == "courant")
        );
    }
}
