//! Timestep limits (PHANTOM `timestep.f90`; Price 2012 §III.B).

use serde::{Deserialize, Serialize};
use sph_core::module::ParamError;

/// Which neighbours' signals the Courant limit C_cour h / v_sig takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CourantSignal {
    /// `pair` with individual timesteps, `own` with global ones.
    #[default]
    Auto,
    /// v_sig = c_a + beta |v_ab . r_hat| over the approaching neighbours
    /// inside a's own support: a's own sound speed only.
    Own,
    /// v_sig = max(c_a, c_b) + beta |v_ab . r_hat| over every neighbour
    /// within either support (PHANTOM's `vsigmax`, which takes both
    /// particles' signal speeds): a cold particle beside a hot one steps
    /// with the hot one's sound crossing. On PHANTOM's Mach-7 state it
    /// gives PHANTOM's steps (17 against its 16 over dt = 0.0025; `own`:
    /// 11); with individual timesteps it keeps the Sedov blast's energy
    /// (abs(dE)/E 1.3e-6 against 6.2e-4 with `own`).
    Pair,
}

/// The two timestep factors and the Courant signal speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimestepFactors {
    /// C_cour in dt = C_cour h / v_sig (0.3).
    pub courant: f64,
    /// C_force in dt = C_force sqrt(h / |a|) (0.25).
    pub force: f64,
    /// Which signal speeds v_sig takes.
    pub signal: CourantSignal,
}

impl Default for TimestepFactors {
    fn default() -> Self {
        Self {
            courant: 0.3,
            force: 0.25,
            signal: CourantSignal::Auto,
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
                ..TimestepFactors::default()
            }
            .validate()
            .is_err_and(|e| e.key == "courant")
        );
    }
}
