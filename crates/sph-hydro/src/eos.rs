//! Equations of state.

use serde::{Deserialize, Serialize};
use sph_core::module::{ParamError, require_positive};

/// Pressure and sound speed of one particle, evaluated once per step and
/// stored, so the force loop never re-evaluates the EOS per neighbour.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThermoState {
    /// Pressure P.
    pub pressure: f64,
    /// Sound speed c_s.
    pub sound_speed: f64,
}

/// The equation of state: a typed choice in the scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum EquationOfState {
    /// P = c_s^2 rho with a fixed sound speed; no energy equation is evolved.
    Isothermal {
        /// The sound speed c_s.
        sound_speed: f64,
    },
    /// P = (gamma - 1) rho u (ideal gas); u is evolved with Price (2012) Eq. 7.
    Adiabatic {
        /// Adiabatic index gamma > 1.
        gamma: f64,
    },
}

impl EquationOfState {
    /// Whether the specific internal energy is evolved (and so allocated).
    pub fn evolves_energy(&self) -> bool {
        matches!(self, EquationOfState::Adiabatic { .. })
    }

    /// Pressure and sound speed at density `rho` and specific internal energy
    /// `u` (`u` is ignored when isothermal).
    #[inline]
    pub fn state(&self, rho: f64, u: f64) -> ThermoState {
        match *self {
            EquationOfState::Isothermal { sound_speed } => ThermoState {
                pressure: sound_speed * sound_speed * rho,
                sound_speed,
            },
            EquationOfState::Adiabatic { gamma } => {
                let pressure = (gamma - 1.0) * rho * u;
                ThermoState {
                    pressure,
                    sound_speed: (gamma * pressure / rho).max(0.0).sqrt(),
                }
            }
        }
    }

    /// Check the parameters; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        match *self {
            EquationOfState::Isothermal { sound_speed } => {
                require_positive("sound_speed", sound_speed)
            }
            EquationOfState::Adiabatic { gamma } if !(gamma.is_finite() && gamma > 1.0) => {
                Err(ParamError::new(
                    "gamma",
                    format!("{gamma} must be finite and greater than 1"),
                ))
            }
            EquationOfState::Adiabatic { .. } => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_gas_and_isothermal() {
        let s = EquationOfState::Adiabatic { gamma: 5.0 / 3.0 }.state(2.0, 1.5);
        assert!((s.pressure - 2.0).abs() < 1e-15);
        assert!((s.sound_speed - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let s = EquationOfState::Isothermal { sound_speed: 2.0 }.state(3.0, 99.0);
        assert_eq!((s.pressure, s.sound_speed), (12.0, 2.0));
        assert!(
            EquationOfState::Adiabatic { gamma: -1.0 }
                .validate()
                .is_err_and(|e| e.key == "gamma")
        );
        assert!(
            EquationOfState::Isothermal { sound_speed: 0.0 }
                .validate()
                .is_err_and(|e| e.key == "sound_speed")
        );
    }
}
