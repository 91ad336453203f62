//! Constrained hyperbolic/parabolic divergence cleaning for SPMHD.
//!
//! Price (2012) §II.E, Eqs. 27-29, in the form of Tricco & Price (2012) with
//! the psi/c_h variable of Tricco, Price & Bate (2016)
//! (`../shared/PHYSICS_REFERENCE.md` §6):
//!
//! * d(B/rho)_a/dt gains the *symmetric* gradient of psi ([`gradient_pair`]),
//!   -sum_b m_b [psi_a/(Omega_a rho_a^2) grad_a W_ab(h_a) +
//!   psi_b/(Omega_b rho_b^2) grad_a W_ab(h_b)];
//! * d(psi/c_h)_a/dt uses the *difference* divergence of B ([`psi_rate`]):
//!   -c_h,a (div B)_a - (psi/c_h)_a sigma c_h,a/h_a - (psi/c_h)_a (div v)_a/2.
//!
//! The two operators are conjugate, so the hyperbolic part only exchanges
//! magnetic and psi energy, E_psi = sum m (psi/c_h)^2 / (2 rho), and the
//! parabolic part can only remove it: cleaning is safe. The difference form
//! of the gradient in place of the symmetric one ([`Conjugacy::Difference`])
//! is kept to show what breaks without conjugacy.
//!
//! The Euler-potential formulation (Price 2012 Eqs. 21-22), which needs no
//! cleaning, is in [`euler`].
//!
//! ```
//! use sph_cleaning::{CleaningParams, psi_rate};
//! let params = CleaningParams::default();
//! // A particle with a positive div B: psi/c_h is driven negative, which
//! // through -grad psi pushes B out of the monopole.
//! let rate = psi_rate(0.0, 2.0, 0.0, 1.0, 0.1, &params);
//! assert_eq!(rate, -2.0);
//! ```

pub mod euler;

pub use euler::EulerPotentialParams;
use serde::{Deserialize, Serialize};
use sph_core::Vec3;
use sph_core::module::ParamError;
use sph_hydro::force::PairGeometry;

/// Which gradient of psi enters the induction equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Conjugacy {
    /// The symmetric gradient, conjugate to the difference divergence
    /// (Tricco & Price 2012): energy-conserving exchange.
    #[default]
    Symmetric,
    /// The difference gradient (not conjugate): not conservative at a
    /// density jump; a negative control only.
    Difference,
}

/// Parameters of the cleaning (PHANTOM's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CleaningParams {
    /// sigma of the decay time tau = h/(sigma c_h) (PHANTOM's psidecayfac;
    /// 0.8-1.2 is optimal in 3D, Tricco & Price 2012).
    #[serde(default = "default_sigma")]
    pub sigma: f64,
    /// c_h = overclean x the fast speed (PHANTOM's overcleanfac).
    #[serde(default = "one")]
    pub overclean: f64,
    /// The psi gradient in the induction equation (not a scene key: the
    /// scene's `divergence` mode chooses it).
    #[serde(skip)]
    pub conjugacy: Conjugacy,
}

fn default_sigma() -> f64 {
    1.0
}
fn one() -> f64 {
    1.0
}

impl Default for CleaningParams {
    fn default() -> Self {
        Self {
            sigma: default_sigma(),
            overclean: 1.0,
            conjugacy: Conjugacy::Symmetric,
        }
    }
}

impl CleaningParams {
    /// Check the parameters; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.sigma.is_finite() && (0.0..=2.0).contains(&self.sigma)) {
            return Err(ParamError::new(
                "sigma",
                format!("{} must be in [0, 2]", self.sigma),
            ));
        }
        if !(self.overclean.is_finite() && self.overclean >= 1.0) {
            return Err(ParamError::new(
                "overclean",
                format!("{} must be >= 1", self.overclean),
            ));
        }
        Ok(())
    }

    /// The cleaning speed c_h for a fast magnetosonic speed.
    #[inline]
    pub fn cleaning_speed(&self, fast_speed: f64) -> f64 {
        self.overclean * fast_speed
    }
}

/// What the cleaning pair terms need from one particle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CleaningParticle {
    /// psi itself, (psi/c_h) c_h.
    pub psi: f64,
    /// 1 / (Omega rho^2).
    pub inv_omega_rho2: f64,
}

impl CleaningParticle {
    /// From psi/c_h, c_h, rho and Omega.
    pub fn new(psi_over_ch: f64, cleaning_speed: f64, density: f64, omega: f64) -> Self {
        Self {
            psi: psi_over_ch * cleaning_speed,
            inv_omega_rho2: 1.0 / (omega * density * density),
        }
    }
}

/// The cleaning part of d(B_a/rho_a)/dt from neighbour b, per unit m_b:
/// -[psi_a f_a/(Omega_a rho_a^2) + psi_b f_b/(Omega_b rho_b^2)] r_hat
/// (symmetric), or -(1/rho_a) x the difference gradient
/// -(psi_a - psi_b) f_a r_hat/(Omega_a rho_a) ([`Conjugacy::Difference`]).
#[inline]
pub fn gradient_pair(
    a: &CleaningParticle,
    b: &CleaningParticle,
    geometry: &PairGeometry,
    conjugacy: Conjugacy,
) -> Vec3 {
    match conjugacy {
        Conjugacy::Symmetric => {
            -(a.psi * a.inv_omega_rho2 * geometry.f_a + b.psi * b.inv_omega_rho2 * geometry.f_b)
                * geometry.r_hat
        }
        Conjugacy::Difference => {
            // grad psi = -(1/(Omega rho)) sum m_b (psi_a - psi_b) grad W_a;
            // d(B/rho)/dt = -grad psi / rho.
            ((a.psi - b.psi) * a.inv_omega_rho2 * geometry.f_a) * geometry.r_hat
        }
    }
}

/// a's half of the symmetric [`gradient_pair`] (the term that carries a's
/// kernel gradient `f_a` over Omega_a rho_a^2): -psi_a f_a r_hat /
/// (Omega_a rho_a^2) for a's d(B_a/rho_a)/dt per unit m_b; b's reaction, per
/// unit m_a, is its negative. For the single loop, which forms it before
/// b's density (and so b's cleaning speed) is known.
#[inline]
pub fn gradient_half(a: &CleaningParticle, f_a: f64, r_hat: Vec3) -> Vec3 {
    -(a.psi * a.inv_omega_rho2 * f_a) * r_hat
}

/// d(psi/c_h)/dt of a particle (Tricco, Price & Bate 2016):
/// -c_h div B - (psi/c_h) sigma c_h/h - 1/2 (psi/c_h) div v, with `div_b`
/// the difference divergence.
#[inline]
pub fn psi_rate(
    psi_over_ch: f64,
    div_b: f64,
    div_v: f64,
    cleaning_speed: f64,
    smoothing_length: f64,
    params: &CleaningParams,
) -> f64 {
    -cleaning_speed * div_b
        - psi_over_ch * params.sigma * cleaning_speed / smoothing_length
        - 0.5 * psi_over_ch * div_v
}

/// The psi energy of a particle, m (psi/c_h)^2 / (2 rho) (mu0 = 1).
#[inline]
pub fn psi_energy(mass: f64, psi_over_ch: f64, density: f64) -> f64 {
    0.5 * mass * psi_over_ch * psi_over_ch / density
}

/// The cleaning module's diagnostic: the psi energy
/// sum m (psi/c_h)^2 / (2 rho), summed in particle order (the `.ev` column
/// `epsi`; not part of the total energy, as in PHANTOM).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CleaningDiagnostics {
    /// sum m (psi/c_h)^2 / (2 rho) (mu0 = 1).
    pub psi_energy: f64,
}

impl CleaningDiagnostics {
    /// The diagnostic of particles with masses `mass`, densities `density`
    /// and the evolved `psi_over_ch`.
    pub fn measure(mass: &[f64], density: &[f64], psi_over_ch: &[f64]) -> Self {
        Self {
            psi_energy: (0..mass.len())
                .map(|i| psi_energy(mass[i], psi_over_ch[i], density[i]))
                .sum(),
        }
    }
}

impl sph_core::module::EvColumns for CleaningDiagnostics {
    fn ev_columns(&self) -> Vec<(&'static str, f64)> {
        vec![("epsi", self.psi_energy)]
    }
}

/// The rate at which the parabolic term removes psi energy from a particle,
/// -m (psi/c_h)^2 sigma c_h / (h rho) (<= 0).
#[inline]
pub fn parabolic_loss(
    mass: f64,
    psi_over_ch: f64,
    density: f64,
    cleaning_speed: f64,
    smoothing_length: f64,
    sigma: f64,
) -> f64 {
    -mass * psi_over_ch * psi_over_ch * sigma * cleaning_speed / (smoothing_length * density)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The symmetric gradient is antisymmetric pair by pair (SWIFT's
        /// testSymmetry): m_a (term of a) + m_b (term of b) = 0 times B.
        #[test]
        fn symmetric_gradient_is_antisymmetric(pa in -2.0..2.0f64, pb in -2.0..2.0f64,
                                               ra in 0.5..4.0f64, rb in 0.5..4.0f64,
                                               fa in -3.0..0.0f64, fb in -3.0..0.0f64,
                                               x in -1.0..1.0f64, y in -1.0..1.0f64) {
            prop_assume!(x.abs() + y.abs() > 1e-3);
            let a = CleaningParticle::new(pa, 1.0, ra, 1.0);
            let b = CleaningParticle::new(pb, 1.0, rb, 1.0);
            let sep = Vec3::new(x, y, 0.3);
            let ab = gradient_pair(&a, &b, &PairGeometry::new(sep, fa, fb), Conjugacy::Symmetric);
            let ba = gradient_pair(&b, &a, &PairGeometry::new(-sep, fb, fa), Conjugacy::Symmetric);
            prop_assert!((ab + ba).length() <= 1e-12 * (1.0 + ab.length()));
            // a's half of (a, b) and the reaction of b's half of (b, a).
            let geometry = PairGeometry::new(sep, fa, fb);
            let halves = gradient_half(&a, fa, geometry.r_hat) - gradient_half(&b, fb, -geometry.r_hat);
            prop_assert!((halves - ab).length() <= 1e-12 * (1.0 + ab.length()));
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let bad = CleaningParams {
            sigma: 3.0,
            ..CleaningParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "sigma");
        let bad = CleaningParams {
            overclean: 0.5,
            ..CleaningParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "overclean");
    }
}
