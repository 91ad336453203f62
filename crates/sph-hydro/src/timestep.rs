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

/// The timestep factors and the Courant signal speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimestepFactors {
    /// C_cour in dt = C_cour h / v_sig (0.3).
    pub courant: f64,
    /// C_force in dt = C_force sqrt(h / |a|) (0.25).
    pub force: f64,
    /// Which signal speeds v_sig takes.
    pub signal: CourantSignal,
    /// C_diff in dt = C_diff / lambda, lambda the rate of the explicit
    /// diffusion terms (the artificial resistivity's, `sph_mhd::
    /// MhdPairTerms::resistive_rate` summed over the neighbours): a
    /// forward step of a diffusion is stable for dt lambda below about 1
    /// (0.3, C_cour's margin; 0 turns the limit off, as PHANTOM, which
    /// has none for its artificial resistivity). It binds where a dense
    /// particle sits inside the kernels of diffuse neighbours that shear
    /// past it: in the magnetised collapse, a disc about the sink, where
    /// without it B/rho's rate flips sign and grows every step until
    /// div B is wrong by 100 h^-1 |B| (docs/collapse.md).
    pub diffusion: f64,
}

impl Default for TimestepFactors {
    fn default() -> Self {
        Self {
            courant: 0.3,
            force: 0.25,
            signal: CourantSignal::Auto,
            diffusion: 0.3,
        }
    }
}

/// What one particle's timestep limit reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimestepInputs {
    /// The smoothing length h.
    pub h: f64,
    /// The largest c + beta |v_ab . r_hat| over the approaching neighbours
    /// (at least the particle's own c).
    pub signal_speed: f64,
    /// |a|.
    pub acceleration: f64,
    /// lambda of the explicit diffusion terms (1/time; 0 without them).
    pub diffusion_rate: f64,
}

impl TimestepFactors {
    /// The smallest of the Courant, force and diffusion limits of one
    /// particle.
    #[inline]
    pub fn limit(&self, inputs: &TimestepInputs) -> f64 {
        let TimestepInputs {
            h,
            signal_speed,
            acceleration,
            diffusion_rate,
        } = *inputs;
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
        let diffusion = if self.diffusion > 0.0 && diffusion_rate > 0.0 {
            self.diffusion / diffusion_rate
        } else {
            f64::INFINITY
        };
        courant.min(force).min(diffusion)
    }

    /// Check the factors; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, value) in [("courant", self.courant), ("force", self.force)] {
            if !(value > 0.0 && value <= 1.0) {
                return Err(ParamError::new(name, format!("{value} must be in (0, 1]")));
            }
        }
        if !(0.0..=1.0).contains(&self.diffusion) {
            return Err(ParamError::new(
                "diffusion",
                format!(
                    "{} must be in [0, 1] (0: no diffusion limit)",
                    self.diffusion
                ),
            ));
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
        let at = |signal_speed, acceleration, diffusion_rate| TimestepInputs {
            h: 0.1,
            signal_speed,
            acceleration,
            diffusion_rate,
        };
        assert!((f.limit(&at(2.0, 0.0, 0.0)) - 0.015).abs() < 1e-15);
        assert!((f.limit(&at(0.0, 10.0, 0.0)) - 0.025).abs() < 1e-15);
        assert!((f.limit(&at(2.0, 0.0, 100.0)) - 0.003).abs() < 1e-15);
        assert_eq!(f.limit(&at(0.0, 0.0, 0.0)), f64::INFINITY);
        let off = TimestepFactors {
            diffusion: 0.0,
            ..f
        };
        assert!((off.limit(&at(2.0, 0.0, 100.0)) - 0.015).abs() < 1e-15);
        assert!(
            TimestepFactors {
                diffusion: -0.1,
                ..f
            }
            .validate()
            .is_err_and(|e| e.key == "diffusion")
        );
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
