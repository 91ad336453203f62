//! The runtime choices of the MHD terms, with PHANTOM's defaults.

use serde::{Deserialize, Serialize};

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
}

impl Default for Resistivity {
    fn default() -> Self {
        Resistivity::Constant { alpha: 1.0 }
    }
}

impl Resistivity {
    /// Why the parameters are impossible, if they are.
    pub fn invalid_reason(&self) -> Option<String> {
        let bad = |name: &str, v: f64| {
            (!(v.is_finite() && v >= 0.0))
                .then(|| format!("{name} = {v} must be finite and non-negative"))
        };
        match *self {
            Resistivity::None => None,
            Resistivity::Constant { alpha } => bad("alpha", alpha),
            Resistivity::TriccoPrice { alpha_max } => bad("alpha_max", alpha_max),
        }
    }

    /// alpha_B of one particle with smoothing length `h`, field strength
    /// `b` and Frobenius norm `grad_b` of grad B (from the last evaluation).
    pub fn alpha(&self, h: f64, b: f64, grad_b: f64) -> f64 {
        match *self {
            Resistivity::None => 0.0,
            Resistivity::Constant { alpha } => alpha,
            Resistivity::TriccoPrice { alpha_max } => {
                if b > 0.0 {
                    (h * grad_b / b).min(alpha_max)
                } else {
                    0.0
                }
            }
        }
    }
}

/// Everything that decides the MHD terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MhdParams {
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
        assert_eq!(r.alpha(0.1, 1.0, 2.0), 0.2);
        assert_eq!(r.alpha(0.1, 1.0, 200.0), 1.0);
        assert_eq!(r.alpha(0.1, 0.0, 2.0), 0.0);
    }
}
