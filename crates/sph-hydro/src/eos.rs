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
    /// PHANTOM's barotropic EOS for collapse (`ieos = 8`,
    /// `eos_barotropic.f90`; PHYSICS_REFERENCE.md §11): isothermal at
    /// `sound_speed` below the first critical density (and above the
    /// [`WarmMedium`]'s, when there is one), then P ~ rho^gamma_i
    /// above the i-th, continuous at each:
    /// P = c0^2 rho (rho/rho_1)^(g1-1) ... for rho_1 <= rho < rho_2, and so
    /// on; c_s^2 = gamma_i P/rho (gamma_0 = 1). No energy equation. In code
    /// units: [`EquationOfState::phantom_barotropic`] gives PHANTOM's
    /// defaults (1e-14, 1e-10, 1e-3 g/cm^3 with gamma 1.4, 1.1, 5/3) for a
    /// unit system.
    Barotropic {
        /// c0, the isothermal sound speed at low density.
        sound_speed: f64,
        /// rho_1 < rho_2 < rho_3, where the index changes.
        critical_densities: [f64; 3],
        /// gamma_1, gamma_2, gamma_3 above each (each >= 1).
        gammas: [f64; 3],
        /// A warmer, thinner medium below rho_0 (`None`: isothermal at
        /// `sound_speed` down to rho = 0).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        warm_medium: Option<WarmMedium>,
    },
}

/// The warm branch of PHANTOM's barotropic EOS (`eos_barotropic.f90`:
/// `polyk2`, `rhocrit0`, `drhocrit`), which lets a cold cloud sit in
/// pressure balance inside a thin medium (the sphere-in-box set-up):
/// P/rho = c_w^2 below rho_T = rho_0 (1 - transition), the cold c0^2 from
/// rho_0 up, and between them log(P/rho) linear in log rho. The sound
/// speed there is sqrt(P/rho), as PHANTOM's (gamma = 1): dP/drho is
/// negative across the transition (P falls as rho rises), so no true sound
/// speed exists; the signal speed keeps the isothermal form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmMedium {
    /// c_w, the medium's isothermal sound speed.
    pub sound_speed: f64,
    /// rho_0, where the cold branch begins (below rho_1).
    pub density: f64,
    /// (rho_0 - rho_T)/rho_0 in [0, 1): the width of the transition (0: a
    /// jump at rho_0). PHANTOM's default is 0.5.
    #[serde(default = "half")]
    pub transition: f64,
}

fn half() -> f64 {
    0.5
}

impl WarmMedium {
    /// P/rho at `rho` below rho_0 (`None` from rho_0 up, the cold branches'
    /// range).
    fn p_over_rho(&self, cold: f64, rho: f64) -> Option<f64> {
        let warm = self.sound_speed * self.sound_speed;
        let start = self.density * (1.0 - self.transition);
        if rho < start {
            Some(warm)
        } else if rho < self.density {
            // log(P/rho) from log c_w^2 at rho_T to log c0^2 at rho_0.
            let fraction = (rho / start).ln() / (self.density / start).ln();
            Some(warm * (cold / warm).powf(fraction))
        } else {
            None
        }
    }

    /// The medium of the sphere-in-box set-up (PHANTOM's
    /// `setup_sphereinbox.f90`): pressure balance with a cloud of sound
    /// speed `cold_sound_speed` across a density contrast `contrast`
    /// (c_w = c0 sqrt(contrast)), rho_0 = 4 rho_medium and the transition
    /// from 2 rho_medium (PHANTOM's rho_0 = rho_medium contrast/7.5 for
    /// contrast 30, with drhocrit = 0.5).
    pub fn pressure_balance(cold_sound_speed: f64, contrast: f64, medium_density: f64) -> Self {
        Self {
            sound_speed: cold_sound_speed * contrast.sqrt(),
            density: 4.0 * medium_density,
            transition: 0.5,
        }
    }
}

impl EquationOfState {
    /// Whether the specific internal energy is evolved (and so allocated).
    pub fn evolves_energy(&self) -> bool {
        matches!(self, EquationOfState::Adiabatic { .. })
    }

    /// PHANTOM's barotropic defaults (`eos_barotropic.f90`: rhocrit1 =
    /// 1e-14, rhocrit2 = 1e-10, rhocrit3 = 1e-3 g/cm^3; gamma1 = 1.4,
    /// gamma2 = 1.1, gamma3 = 5/3) for an isothermal sound speed
    /// `sound_speed_cgs` (cm/s), in the code units `units`.
    pub fn phantom_barotropic(units: &sph_core::units::CodeUnits, sound_speed_cgs: f64) -> Self {
        let rho = units.density_cgs();
        EquationOfState::Barotropic {
            sound_speed: sound_speed_cgs / units.velocity_cgs(),
            critical_densities: [1e-14 / rho, 1e-10 / rho, 1e-3 / rho],
            gammas: [1.4, 1.1, 5.0 / 3.0],
            warm_medium: None,
        }
    }

    /// The barotropic P/rho and the local index gamma_i at `rho` (the
    /// isothermal c0^2 and 1 below rho_1).
    fn barotropic(
        sound_speed: f64,
        densities: &[f64; 3],
        gammas: &[f64; 3],
        warm_medium: Option<&WarmMedium>,
        rho: f64,
    ) -> (f64, f64) {
        let mut p_over_rho = sound_speed * sound_speed;
        if let Some(warm) = warm_medium.and_then(|w| w.p_over_rho(p_over_rho, rho)) {
            return (warm, 1.0);
        }
        let mut gamma = 1.0;
        for i in 0..3 {
            if rho < densities[i] {
                break;
            }
            // Continuous at rho_i: P/rho carries (rho_{i+1}/rho_i)^(g_i - 1)
            // for every completed range, then (rho/rho_i)^(g_i - 1).
            let upper = if i + 1 < 3 {
                rho.min(densities[i + 1])
            } else {
                rho
            };
            p_over_rho *= (upper / densities[i]).powf(gammas[i] - 1.0);
            gamma = gammas[i];
        }
        (p_over_rho, gamma)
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
            EquationOfState::Barotropic {
                sound_speed,
                critical_densities,
                gammas,
                ref warm_medium,
            } => {
                let (p_over_rho, gamma) = Self::barotropic(
                    sound_speed,
                    &critical_densities,
                    &gammas,
                    warm_medium.as_ref(),
                    rho,
                );
                ThermoState {
                    pressure: p_over_rho * rho,
                    sound_speed: (gamma * p_over_rho).sqrt(),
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
            EquationOfState::Barotropic {
                sound_speed,
                critical_densities,
                gammas,
                warm_medium,
            } => {
                require_positive("sound_speed", sound_speed)?;
                if let Some(warm) = warm_medium {
                    require_positive("warm_medium.sound_speed", warm.sound_speed)?;
                    require_positive("warm_medium.density", warm.density)?;
                    if warm.density >= critical_densities[0] {
                        return Err(ParamError::new(
                            "warm_medium.density",
                            format!(
                                "{} must lie below the first critical density {}",
                                warm.density, critical_densities[0]
                            ),
                        ));
                    }
                    if !(0.0..1.0).contains(&warm.transition) {
                        return Err(ParamError::new(
                            "warm_medium.transition",
                            format!("{} must lie in [0, 1)", warm.transition),
                        ));
                    }
                }
                for (i, &rho) in critical_densities.iter().enumerate() {
                    require_positive("critical_densities", rho)?;
                    if i > 0 && rho <= critical_densities[i - 1] {
                        return Err(ParamError::new(
                            "critical_densities",
                            format!("{critical_densities:?} must increase"),
                        ));
                    }
                }
                match gammas.iter().find(|g| !(g.is_finite() && **g >= 1.0)) {
                    Some(g) => Err(ParamError::new(
                        "gammas",
                        format!("{g} in {gammas:?} must be finite and at least 1"),
                    )),
                    None => Ok(()),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::units::{CodeUnits, SOLAR_MASS_G};

    #[test]
    fn the_barotropic_pressure_is_continuous_with_phantoms_indices() {
        let eos = EquationOfState::Barotropic {
            sound_speed: 2.0,
            critical_densities: [1.0, 10.0, 1e4],
            gammas: [1.4, 1.1, 5.0 / 3.0],
            warm_medium: None,
        };
        eos.validate().unwrap();
        let p = |rho: f64| eos.state(rho, 0.0).pressure;
        // Isothermal below rho_1: P = c0^2 rho, c_s = c0.
        assert_eq!(p(0.5), 2.0);
        assert_eq!(eos.state(0.5, 0.0).sound_speed, 2.0);
        for (rho_c, below, above) in [(1.0, 1.0, 1.4), (10.0, 1.4, 1.1), (1e4, 1.1, 5.0 / 3.0)] {
            // Continuous at each critical density, with the slope d ln P / d ln rho changing there.
            let (lo, hi) = (p(rho_c * (1.0 - 1e-12)), p(rho_c));
            assert!((hi / lo - 1.0).abs() < 1e-11, "jump at {rho_c}");
            let slope = |a: f64, b: f64| (p(b) / p(a)).ln() / (b / a).ln();
            assert!(
                (slope(rho_c * 0.9, rho_c * 0.99) - below).abs() < 1e-9,
                "{rho_c}"
            );
            assert!(
                (slope(rho_c * 1.01, rho_c * 1.1) - above).abs() < 1e-9,
                "{rho_c}"
            );
            // c_s^2 = gamma_i P / rho just above.
            let s = eos.state(rho_c * 1.05, 0.0);
            assert!(
                (s.sound_speed.powi(2) - above * s.pressure / (rho_c * 1.05)).abs()
                    < 1e-9 * s.pressure
            );
        }
        // P = c0^2 rho_1 (rho_2/rho_1)^0.4 (rho/rho_2)^1.1 in the second range.
        let expected = 4.0 * 10f64.powf(0.4) * 100f64.powf(1.1) * 10.0;
        assert!((p(1000.0) / expected - 1.0).abs() < 1e-12);
        assert!(!eos.evolves_energy());
    }

    #[test]
    fn phantoms_defaults_convert_to_code_units_once() {
        // Code units of the collapse: 1 Msun, the sphere's radius 4e16 cm, G = 1.
        let units = CodeUnits::with_unit_gravity(4e16, SOLAR_MASS_G);
        let EquationOfState::Barotropic {
            sound_speed,
            critical_densities,
            gammas,
            ..
        } = EquationOfState::phantom_barotropic(&units, 2.19e4)
        else {
            unreachable!()
        };
        assert!((critical_densities[0] * units.density_cgs() / 1e-14 - 1.0).abs() < 1e-12);
        assert!((critical_densities[2] * units.density_cgs() / 1e-3 - 1.0).abs() < 1e-12);
        assert!((sound_speed * units.velocity_cgs() / 2.19e4 - 1.0).abs() < 1e-12);
        assert_eq!(gammas, [1.4, 1.1, 5.0 / 3.0]);
        let bad = EquationOfState::Barotropic {
            sound_speed,
            critical_densities: [1.0, 0.5, 2.0],
            gammas,
            warm_medium: None,
        };
        assert_eq!(bad.validate().unwrap_err().key, "critical_densities");
    }

    /// The warm branch: the medium of a cloud at contrast 30 has 30 times
    /// its P/rho, so the two are in pressure balance (P equal to 1e-12);
    /// P/rho is continuous at rho_T and rho_0 and log-linear between;
    /// above rho_0 the cold branches are untouched; bad keys are named.
    #[test]
    fn the_warm_medium_balances_the_cloud_and_joins_the_cold_branch() {
        let (cold, contrast, rho_cloud) = (0.3, 30.0, 1.0);
        let rho_medium = rho_cloud / contrast;
        let warm = WarmMedium::pressure_balance(cold, contrast, rho_medium);
        let with = |warm_medium| EquationOfState::Barotropic {
            sound_speed: cold,
            critical_densities: [1e3, 1e7, 1e14],
            gammas: [1.4, 1.1, 5.0 / 3.0],
            warm_medium,
        };
        let eos = with(Some(warm));
        eos.validate().unwrap();
        let p = |rho: f64| eos.state(rho, 0.0).pressure;
        assert!((p(rho_medium) / p(rho_cloud) - 1.0).abs() < 1e-12);
        let p_over_rho = |rho: f64| p(rho) / rho;
        let start = warm.density * (1.0 - warm.transition);
        for edge in [start, warm.density] {
            let (lo, hi) = (p_over_rho(edge * (1.0 - 1e-12)), p_over_rho(edge));
            assert!((hi / lo - 1.0).abs() < 1e-9, "jump at {edge}");
        }
        let mid = (start * warm.density).sqrt();
        let expected = (cold * cold * warm.sound_speed * warm.sound_speed).sqrt();
        assert!((p_over_rho(mid) / expected - 1.0).abs() < 1e-12);
        // The signal speed is sqrt(P/rho) in the transition.
        assert!((eos.state(mid, 0.0).sound_speed.powi(2) / p_over_rho(mid) - 1.0).abs() < 1e-12);
        let without = with(None);
        for rho in [warm.density, 10.0, 1e4, 1e9] {
            assert_eq!(eos.state(rho, 0.0), without.state(rho, 0.0), "rho = {rho}");
        }
        let key = |w| with(Some(w)).validate().unwrap_err().key;
        assert_eq!(
            key(WarmMedium {
                density: 2e3,
                ..warm
            }),
            "warm_medium.density"
        );
        assert_eq!(
            key(WarmMedium {
                transition: 1.0,
                ..warm
            }),
            "warm_medium.transition"
        );
        assert_eq!(
            key(WarmMedium {
                sound_speed: 0.0,
                ..warm
            }),
            "warm_medium.sound_speed"
        );
    }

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
