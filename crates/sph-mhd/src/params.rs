//! The runtime choices of the MHD terms, with PHANTOM's defaults.

use serde::{Deserialize, Serialize};
use sph_core::MagneticVariable;
use sph_core::module::{ParamError, require_non_negative, require_ordered};

/// How the tensile instability of the conservative MHD force is removed
/// (Price 2012 §II.C; PHYSICS_REFERENCE §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TensileCorrection {
    /// Subtract f(beta) B (div B)_sym/rho (Eqs. 10-11) with PHANTOM's factor:
    /// f = 1 for beta < 2, (10 - beta)/8 for 2 <= beta < 10, 0 above
    /// (`force.F90`, Feb 2018).
    #[default]
    Phantom,
    /// Subtract B (div B)_sym/rho everywhere (f = 1).
    Always,
    /// No correction: the conservative force, tensile-unstable for beta < 1
    /// (kept to show the instability).
    Never,
    /// Morris's anisotropic force, Eq. 12 as printed in Price (2012): the
    /// tension term of the pair becomes (B_a B_a - B_b B_b) . grad W(h_b) /
    /// (Omega_b rho_b^2).
    Morris,
}

impl TensileCorrection {
    /// The factor f multiplying B (div B)_sym/rho for plasma beta
    /// `beta = 2 P / B^2`.
    pub fn factor(self, beta: f64) -> f64 {
        match self {
            TensileCorrection::Phantom => {
                if beta < 2.0 {
                    1.0
                } else if beta < 10.0 {
                    (10.0 - beta) / 8.0
                } else {
                    0.0
                }
            }
            TensileCorrection::Always => 1.0,
            TensileCorrection::Never | TensileCorrection::Morris => 0.0,
        }
    }
}

/// The signal speed of the artificial resistivity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResistiveSignalSpeed {
    /// |v_ab x r_hat| (PHANTOM; Price et al. 2018): vanishes for motion along
    /// the line of centres, so compression alone does not diffuse B.
    #[default]
    VCrossR,
    /// 1/2 sqrt(v_A,a^2 + v_A,b^2) (Price 2012 Eq. 14).
    Alfven,
}

/// alpha_B of the artificial resistivity (Price 2012 Eq. 13).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Resistivity {
    /// No artificial resistivity (ideal MHD).
    None,
    /// One alpha_B for every particle (PHANTOM: 1).
    Constant {
        /// alpha_B.
        alpha: f64,
    },
    /// Tricco & Price (2013): alpha_B,a = min(h_a |grad B|_a / |B|_a,
    /// alpha_max), with grad B from the previous force evaluation.
    TriccoPrice {
        /// Upper limit of alpha_B.
        alpha_max: f64,
    },
    /// An evolved alpha_B with the source of Price (2012) Eq. 15,
    /// S = max(|curl B|, |div B|)/sqrt(rho), decaying to alpha_min on
    /// tau = h/(C v_sig) as in Morris & Monaghan's viscosity switch:
    /// d alpha_B/dt = -(alpha_B - alpha_min)/tau + S, limited to alpha_max.
    SourceTerm {
        /// Floor of alpha_B.
        alpha_min: f64,
        /// Upper limit of alpha_B.
        alpha_max: f64,
        /// C of the decay time (0.1 in Price & Monaghan 2005).
        decay: f64,
    },
}

/// What an alpha_B switch reads of one particle (from the last evaluation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AlphaBInputs {
    /// alpha_B before the update.
    pub alpha: f64,
    /// Smoothing length.
    pub smoothing_length: f64,
    /// Density.
    pub density: f64,
    /// |B|.
    pub field: f64,
    /// |grad B| (Frobenius norm).
    pub grad_b: f64,
    /// |curl B|.
    pub curl_b: f64,
    /// |div B|.
    pub div_b: f64,
    /// Signal speed (the fast speed).
    pub signal_speed: f64,
    /// The step over which alpha_B evolves.
    pub dt: f64,
}

impl Default for Resistivity {
    fn default() -> Self {
        Resistivity::Constant { alpha: 1.0 }
    }
}

impl Resistivity {
    /// Check the parameters; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        match *self {
            Resistivity::None => Ok(()),
            Resistivity::Constant { alpha } => require_non_negative("alpha", alpha),
            Resistivity::TriccoPrice { alpha_max } => require_non_negative("alpha_max", alpha_max),
            Resistivity::SourceTerm {
                alpha_min,
                alpha_max,
                decay,
            } => {
                require_non_negative("decay", decay)?;
                require_ordered(("alpha_min", alpha_min), ("alpha_max", alpha_max))
            }
        }
    }

    /// alpha_B before any evaluation.
    pub fn initial_alpha(&self) -> f64 {
        match *self {
            Resistivity::None | Resistivity::TriccoPrice { .. } => 0.0,
            Resistivity::Constant { alpha } => alpha,
            Resistivity::SourceTerm { alpha_min, .. } => alpha_min,
        }
    }

    /// alpha_B of one particle for the next evaluation. The evolved switch
    /// is integrated implicitly in the decay (stable for any dt).
    pub fn next_alpha(&self, q: &AlphaBInputs) -> f64 {
        match *self {
            Resistivity::None => 0.0,
            Resistivity::Constant { alpha } => alpha,
            Resistivity::TriccoPrice { alpha_max } => {
                if q.field > 0.0 {
                    (q.smoothing_length * q.grad_b / q.field).min(alpha_max)
                } else {
                    0.0
                }
            }
            Resistivity::SourceTerm {
                alpha_min,
                alpha_max,
                decay,
            } => {
                let source = q.curl_b.max(q.div_b) / q.density.sqrt();
                let rate = decay * q.signal_speed / q.smoothing_length;
                let next = (q.alpha + q.dt * (alpha_min * rate + source)) / (1.0 + q.dt * rate);
                next.clamp(alpha_min, alpha_max)
            }
        }
    }
}

/// Everything that decides the MHD terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MhdParams {
    /// The variable the induction equation evolves (B/rho by default,
    /// PHANTOM's).
    pub variable: MagneticVariable,
    /// Tensile-instability correction.
    pub tensile: TensileCorrection,
    /// Artificial resistivity.
    pub resistivity: Resistivity,
    /// Its signal speed.
    pub resistive_signal_speed: ResistiveSignalSpeed,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phantom_factor_is_continuous_and_matches_its_definition() {
        let f = |beta| TensileCorrection::Phantom.factor(beta);
        assert_eq!(f(0.1), 1.0);
        assert_eq!(f(2.0), 1.0);
        assert_eq!(f(6.0), 0.5);
        assert!((f(10.0 - 1e-12)).abs() < 1e-12);
        assert_eq!(f(10.0), 0.0);
        assert_eq!(TensileCorrection::Never.factor(0.1), 0.0);
        assert_eq!(TensileCorrection::Always.factor(100.0), 1.0);
    }

    #[test]
    fn tricco_price_switch_is_limited() {
        let r = Resistivity::TriccoPrice { alpha_max: 1.0 };
        let q = |field, grad_b| AlphaBInputs {
            smoothing_length: 0.1,
            field,
            grad_b,
            ..AlphaBInputs::default()
        };
        assert_eq!(r.next_alpha(&q(1.0, 2.0)), 0.2);
        assert_eq!(r.next_alpha(&q(1.0, 200.0)), 1.0);
        assert_eq!(r.next_alpha(&q(0.0, 2.0)), 0.0);
    }

    #[test]
    fn source_switch_rises_at_a_current_sheet_and_decays_in_smooth_field() {
        let r = Resistivity::SourceTerm {
            alpha_min: 0.0,
            alpha_max: 1.0,
            decay: 0.1,
        };
        let base = AlphaBInputs {
            alpha: 0.5,
            smoothing_length: 0.1,
            density: 1.0,
            signal_speed: 1.0,
            dt: 0.01,
            ..AlphaBInputs::default()
        };
        // No source: exponential decay to alpha_min (implicit step).
        let decayed = r.next_alpha(&base);
        assert!((decayed - 0.5 / 1.01).abs() < 1e-15);
        // A strong current: driven up, and limited to alpha_max.
        let driven = r.next_alpha(&AlphaBInputs {
            curl_b: 1e4,
            ..base
        });
        assert_eq!(driven, 1.0);
        assert!(
            r.next_alpha(&AlphaBInputs {
                curl_b: 10.0,
                ..base
            }) > 0.5
        );
    }
}
