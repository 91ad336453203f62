//! One neighbour's contribution to the MHD terms of a particle.

use crate::params::{MhdParams, ResistiveSignalSpeed, TensileCorrection};

impl ResistiveSignalSpeed {
    /// The signal speed of pair (a, b) for the pair velocity v_a - v_b and
    /// the unit vector from b to a.
    #[inline]
    pub fn speed(self, a: &MhdSide<'_>, b: &MhdSide<'_>, v_ab: Vec3, r_hat: Vec3) -> f64 {
        match self {
            ResistiveSignalSpeed::VCrossR => v_ab.cross(r_hat).length(),
            ResistiveSignalSpeed::Alfven => 0.5 * (a.alfven_speed2() + b.alfven_speed2()).sqrt(),
        }
    }
}
use sph_core::{Mat3, Vec3};
use sph_hydro::force::PairGeometry;

/// What the MHD terms need from one particle beyond its hydrodynamics,
/// assembled once per step (32 bytes: what a neighbour's side of the pair
/// reads; B^2/2, f(beta) and v_A^2 are formed where they are used, and rho
/// and 1/(Omega rho^2), which the hydrodynamic record holds already, come
/// in with [`MhdSide`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MhdParticle {
    /// The magnetic field B = rho (B/rho).
    pub b: Vec3,
    /// alpha_B of the artificial resistivity.
    pub alpha_b: f64,
}

/// An MHD record travels between ranks bit for bit.
impl sph_core::wire::Words for MhdParticle {
    const WORDS: usize = 4;
    fn write(self, out: &mut Vec<u64>) {
        self.b.write(out);
        self.alpha_b.write(out);
    }
    fn read(w: &[u64]) -> Self {
        Self {
            b: Vec3::read(&w[0..3]),
            alpha_b: f64::from_bits(w[3]),
        }
    }
}

impl MhdParticle {
    /// From the field; alpha_B is that of a constant resistivity (a switch
    /// sets it afterwards).
    pub fn new(b: Vec3, params: &MhdParams) -> Self {
        Self {
            b,
            alpha_b: params.resistivity.initial_alpha(),
        }
    }

    /// Magnetic pressure B^2/2 (mu0 = 1).
    #[inline]
    pub fn magnetic_pressure(&self) -> f64 {
        0.5 * self.b.length_squared()
    }

    /// f(beta) of the Borve correction for this particle's gas `pressure`
    /// (beta = 2 P / B^2; infinite without a field).
    #[inline]
    pub fn tensile_factor(&self, pressure: f64, params: &MhdParams) -> f64 {
        let b2 = self.b.length_squared();
        let beta = if b2 > 0.0 {
            2.0 * pressure / b2
        } else {
            f64::INFINITY
        };
        params.tensile.factor(beta)
    }

    /// The fast magnetosonic speed for a sound speed `c` at `density`, taken
    /// across the field where it is largest: sqrt(c^2 + v_A^2).
    #[inline]
    pub fn fast_speed(&self, sound_speed: f64, density: f64) -> f64 {
        (sound_speed * sound_speed + self.b.length_squared() / density).sqrt()
    }
}

/// One side of a pair for the MHD terms: the particle's MHD record with its
/// density and 1/(Omega rho^2) (a caller with a hydrodynamic record, such as
/// `sph_hydro::force::ForceParticle`, passes the values it holds).
#[derive(Debug, Clone, Copy)]
pub struct MhdSide<'a> {
    /// The MHD record.
    pub mhd: &'a MhdParticle,
    /// rho.
    pub density: f64,
    /// 1 / (Omega rho^2).
    pub inv_omega_rho2: f64,
}

impl<'a> MhdSide<'a> {
    /// From the record, the density and Omega.
    pub fn new(mhd: &'a MhdParticle, density: f64, omega: f64) -> Self {
        Self {
            mhd,
            density,
            inv_omega_rho2: 1.0 / (omega * density * density),
        }
    }

    /// Alfven speed squared, B^2/rho.
    #[inline]
    pub fn alfven_speed2(&self) -> f64 {
        self.mhd.b.length_squared() / self.density
    }
}

/// What neighbour b contributes to particle a, per unit m_b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MhdPairTerms {
    /// The Maxwell-stress acceleration of a (Eqs. 6, 8; Morris's Eq. 12 with
    /// [`TensileCorrection::Morris`]), without the Borve correction.
    pub acceleration: Vec3,
    /// The pair's part of (div B)_sym / rho_a (Eq. 11): the engine subtracts
    /// f(beta_a) B_a times the sum from the acceleration (Eq. 10).
    pub div_b_symmetric: f64,
    /// grad_a W_ab(h_a) (outer) (B_a - B_b): times -1/(Omega_a rho_a) the
    /// sum is the difference estimate of d B^j / d x^i (entry row i, column j).
    pub grad_b: Mat3,
    /// d(B_a/rho_a)/dt: induction (Eq. 4) plus artificial resistivity (Eq. 13).
    pub d_b_over_rho: Vec3,
    /// Resistive heating of a (>= 0): the magnetic energy the resistivity
    /// removes, so the total energy is conserved.
    pub du_resistive: f64,
    /// -K_ab rho_a >= 0 (per unit m_b): the pair's part of the rate at
    /// which the resistivity relaxes B_a towards its neighbours, since
    /// d(B_a/rho_a)/dt = sum_b m_b K_ab (rho_a (B_a/rho_a) - B_b). Summed
    /// over b (times m_b) it is the explicit diffusion's rate lambda_a,
    /// and a step is stable only for dt lambda_a below about 1
    /// (Gershgorin's bound on the operator's eigenvalues, 2 lambda_a, for
    /// a forward step), which the engine's timestep keeps
    /// (`sph_hydro::timestep::TimestepFactors::diffusion`). lambda_a grows
    /// with rho_a / rho_b^2: a dense particle inside the kernels of
    /// diffuse neighbours (a disc in a thin envelope) takes most of it
    /// from them.
    pub resistive_rate: f64,
}

/// The MHD terms of pair (a, b) from a's side, for the pair velocity
/// `v_ab = v_a - v_b`.
///
/// With K_ab = 1/2 alpha_B,ab v_sig,B [f_a/(Omega_a rho_a^2) + f_b/(Omega_b rho_b^2)]
/// (alpha_B,ab the pair mean, so K_ab = K_ba), the resistive terms are
/// d(B_a/rho_a)/dt = sum_b m_b K_ab (B_a - B_b) and
/// du_a/dt = -1/2 sum_b m_b K_ab |B_a - B_b|^2: Price (2012) Eq. 13 with the
/// mean kernel gradient over Omega rho^2 in place of F_ab / rho_ab^2
/// (PHANTOM's form), whose magnetic-energy loss is exactly the heating.
#[inline]
pub fn mhd_pair(
    side_a: &MhdSide<'_>,
    side_b: &MhdSide<'_>,
    v_ab: Vec3,
    geometry: &PairGeometry,
    params: &MhdParams,
) -> MhdPairTerms {
    let (a, b) = (side_a.mhd, side_b.mhd);
    let r_hat = geometry.r_hat;
    let wa = geometry.f_a * side_a.inv_omega_rho2;
    let wb = geometry.f_b * side_b.inv_omega_rho2;
    let (ba_r, bb_r) = (a.b.dot(r_hat), b.b.dot(r_hat));
    // Isotropic magnetic pressure and the anisotropic tension.
    let pressure = -(a.magnetic_pressure() * wa + b.magnetic_pressure() * wb) * r_hat;
    let tension = match params.tensile {
        TensileCorrection::Morris => (a.b * ba_r - b.b * bb_r) * wb,
        _ => a.b * (ba_r * wa) + b.b * (bb_r * wb),
    };
    let delta_b = a.b - b.b;
    let grad_w = r_hat * geometry.f_a;
    let mut d_b_over_rho = -v_ab * (ba_r * wa);
    let mut du_resistive = 0.0;
    let mut resistive_rate = 0.0;
    let alpha = 0.5 * (a.alpha_b + b.alpha_b);
    if alpha > 0.0 {
        let v_sig = params
            .resistive_signal_speed
            .speed(side_a, side_b, v_ab, r_hat);
        let k = 0.5 * alpha * v_sig * (wa + wb);
        d_b_over_rho += k * delta_b;
        du_resistive = -0.5 * k * delta_b.length_squared();
        resistive_rate = -k * side_a.density;
    }
    MhdPairTerms {
        acceleration: pressure + tension,
        div_b_symmetric: ba_r * wa + bb_r * wb,
        grad_b: Mat3::from_cols(grad_w * delta_b.x, grad_w * delta_b.y, grad_w * delta_b.z),
        d_b_over_rho,
        du_resistive,
        resistive_rate,
    }
}

/// What particle a's own kernel gradient gives to the pair (a, b): every
/// term of [`mhd_pair`] that carries grad_a W_ab(h_a)/(Omega_a rho_a^2),
/// from a's side and as the reaction on b. Per unit m_b for a; b receives,
/// per unit m_a, `-acceleration`, `-div_b_symmetric`, `du_resistive` and
/// `reaction_d_b_over_rho`.
///
/// The single loop (Price 2012 §III.B) sums these as each particle's
/// density converges: the terms that carry b's own kernel gradient come from
/// b's half, so a half reads of b only what is known at the start of the
/// step (B, alpha_B, v), never its density. [`mhd_pair`] of (a, b) is
/// a's half of (a, b) plus the reaction of b's half of (b, a) (the test
/// below). Needs a resistive signal speed that reads no density
/// ([`ResistiveSignalSpeed::VCrossR`]) and a tensile correction other than
/// Morris's, whose force is all b's half.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MhdHalfTerms {
    /// a's Maxwell stress over Omega_a rho_a^2 (Eqs. 6, 8).
    pub acceleration: Vec3,
    /// a's part of (div B)_sym / rho_a (Eq. 11).
    pub div_b_symmetric: f64,
    /// grad_a W_ab(h_a) (outer) (B_a - B_b), as in [`MhdPairTerms::grad_b`].
    pub grad_b: Mat3,
    /// a's d(B_a/rho_a)/dt: induction (Eq. 4) and a's half of the
    /// resistivity (Eq. 13).
    pub d_b_over_rho: Vec3,
    /// a's half of its resistive heating (>= 0).
    pub du_resistive: f64,
    /// The resistivity's half for b's d(B_b/rho_b)/dt, per unit m_a.
    pub reaction_d_b_over_rho: Vec3,
    /// a's half of [`MhdPairTerms::resistive_rate`] (per unit m_b).
    pub resistive_rate: f64,
    /// b's, per unit m_a and before the factor rho_b (b's density is not
    /// read here): b receives rho_b m_a times it.
    pub reaction_resistive_rate: f64,
}

/// a's half of the MHD terms of pair (a, b) ([`MhdHalfTerms`]): `side_a`
/// is a's record, `b` the neighbour's (its density is not needed),
/// `v_ab = v_a - v_b`, `r_hat` the unit vector from b to a and
/// `f_a = dW/dr(r_ab, h_a)`.
#[inline]
pub fn mhd_half_pair(
    side_a: &MhdSide<'_>,
    b: &MhdParticle,
    v_ab: Vec3,
    r_hat: Vec3,
    f_a: f64,
    params: &MhdParams,
) -> MhdHalfTerms {
    debug_assert!(params.tensile != TensileCorrection::Morris);
    let a = side_a.mhd;
    let wa = f_a * side_a.inv_omega_rho2;
    let ba_r = a.b.dot(r_hat);
    let acceleration = -(a.magnetic_pressure() * wa) * r_hat + a.b * (ba_r * wa);
    let delta_b = a.b - b.b;
    let grad_w = r_hat * f_a;
    let mut d_b_over_rho = -v_ab * (ba_r * wa);
    let mut du_resistive = 0.0;
    let mut reaction_d_b_over_rho = Vec3::ZERO;
    let (mut resistive_rate, mut reaction_resistive_rate) = (0.0, 0.0);
    let alpha = 0.5 * (a.alpha_b + b.alpha_b);
    if alpha > 0.0 {
        debug_assert!(params.resistive_signal_speed == ResistiveSignalSpeed::VCrossR);
        let v_sig = v_ab.cross(r_hat).length();
        let k = 0.5 * alpha * v_sig * wa;
        d_b_over_rho += k * delta_b;
        reaction_d_b_over_rho = -k * delta_b;
        du_resistive = -0.5 * k * delta_b.length_squared();
        resistive_rate = -k * side_a.density;
        reaction_resistive_rate = -k;
    }
    MhdHalfTerms {
        acceleration,
        div_b_symmetric: ba_r * wa,
        grad_b: Mat3::from_cols(grad_w * delta_b.x, grad_w * delta_b.y, grad_w * delta_b.z),
        d_b_over_rho,
        du_resistive,
        reaction_d_b_over_rho,
        resistive_rate,
        reaction_resistive_rate,
    }
}

/// div B, curl B and |grad B| (Frobenius) of a particle from the summed
/// [`MhdPairTerms::grad_b`] (times m_b) and its Omega and rho: the
/// difference operators PHANTOM reports (PHYSICS_REFERENCE §5).
pub fn field_derivatives(grad_b_sum: &Mat3, omega: f64, density: f64) -> (f64, Vec3, f64) {
    let g = *grad_b_sum * (-1.0 / (omega * density));
    // g.col(j)[i] = d B^j / d x^i.
    let div = g.x_axis.x + g.y_axis.y + g.z_axis.z;
    let curl = Vec3::new(
        g.z_axis.y - g.y_axis.z,
        g.x_axis.z - g.z_axis.x,
        g.y_axis.x - g.x_axis.y,
    );
    let norm =
        (g.x_axis.length_squared() + g.y_axis.length_squared() + g.z_axis.length_squared()).sqrt();
    (div, curl, norm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vec3> {
        (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    /// A particle's MHD record with its density and Omega.
    fn particle() -> impl Strategy<Value = (MhdParticle, f64, f64)> {
        (vec3(), 0.5..2.0f64, 0.8..1.2f64, 0.0..1.0f64)
            .prop_map(|(b, rho, omega, alpha_b)| (MhdParticle { b, alpha_b }, rho, omega))
    }

    proptest! {
        /// SWIFT's testSymmetry: the stress force of (a, b) and (b, a) is
        /// equal and opposite (momentum is conserved pair by pair), and the
        /// resistive heating is non-negative.
        #[test]
        fn stress_force_is_antisymmetric(a in particle(), b in particle(), v in vec3(),
                                         sep in vec3(), fa in -3.0..0.0f64, fb in -3.0..0.0f64) {
            prop_assume!(sep.length() > 1e-3);
            let params = MhdParams::default();
            let (a, b) = (MhdSide::new(&a.0, a.1, a.2), MhdSide::new(&b.0, b.1, b.2));
            let ab = mhd_pair(&a, &b, v, &PairGeometry::new(sep, fa, fb), &params);
            let ba = mhd_pair(&b, &a, -v, &PairGeometry::new(-sep, fb, fa), &params);
            let sum = ab.acceleration + ba.acceleration;
            prop_assert!(sum.length() <= 1e-12 * (1.0 + ab.acceleration.length()), "{sum}");
            prop_assert!(ab.du_resistive >= 0.0 && ba.du_resistive >= 0.0);
            // The symmetric divergence terms of the pair swap roles exactly.
            prop_assert!((ab.div_b_symmetric + ba.div_b_symmetric).abs()
                <= 1e-12 * (1.0 + ab.div_b_symmetric.abs()));
        }
    }

    proptest! {
        /// The halves are the pair: mhd_pair(a, b) is a's half of (a, b)
        /// plus the reaction of b's half of (b, a), term by term (what the
        /// single loop sums against what the two-pass form sums).
        #[test]
        fn the_halves_add_up_to_the_pair(a in particle(), b in particle(), v in vec3(),
                                         sep in vec3(), fa in -3.0..0.0f64, fb in -3.0..0.0f64,
                                         tensile in 0u8..3) {
            prop_assume!(sep.length() > 1e-3);
            let params = MhdParams {
                tensile: [TensileCorrection::Phantom, TensileCorrection::Always,
                          TensileCorrection::Never][tensile as usize],
                ..MhdParams::default()
            };
            let (ra, rb) = (a.0, b.0);
            let (a, b) = (MhdSide::new(&a.0, a.1, a.2), MhdSide::new(&b.0, b.1, b.2));
            let geometry = PairGeometry::new(sep, fa, fb);
            let pair = mhd_pair(&a, &b, v, &geometry, &params);
            let r_hat = geometry.r_hat;
            let own = mhd_half_pair(&a, &rb, v, r_hat, fa, &params);
            let theirs = mhd_half_pair(&b, &ra, -v, -r_hat, fb, &params);
            let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 1e-12 * (1.0 + scale);
            let close3 = |x: Vec3, y: Vec3| (x - y).length() <= 1e-12 * (1.0 + y.length());
            prop_assert!(close3(own.acceleration - theirs.acceleration, pair.acceleration));
            prop_assert!(close(own.div_b_symmetric - theirs.div_b_symmetric,
                               pair.div_b_symmetric, pair.div_b_symmetric.abs()));
            prop_assert!(close3(own.d_b_over_rho + theirs.reaction_d_b_over_rho,
                                pair.d_b_over_rho));
            prop_assert!(close(own.du_resistive + theirs.du_resistive, pair.du_resistive,
                               pair.du_resistive.abs()));
            prop_assert!(close(own.resistive_rate + a.density * theirs.reaction_resistive_rate,
                               pair.resistive_rate, pair.resistive_rate.abs()));
            prop_assert!(pair.resistive_rate >= 0.0);
            prop_assert_eq!(own.grad_b, pair.grad_b);
        }
    }

    /// Negative control for the test above: without the reaction of b's
    /// half, a's half alone is not the pair.
    #[test]
    fn a_half_alone_is_not_the_pair() {
        let params = MhdParams {
            resistivity: crate::Resistivity::Constant { alpha: 1.0 },
            ..MhdParams::default()
        };
        let (ra, rb) = (
            MhdParticle::new(Vec3::new(1.0, 0.5, 0.0), &params),
            MhdParticle::new(Vec3::new(-0.3, 0.2, 0.7), &params),
        );
        let (a, b) = (MhdSide::new(&ra, 1.0, 1.0), MhdSide::new(&rb, 2.0, 1.1));
        let v = Vec3::new(0.1, 0.4, -0.2);
        let geometry = PairGeometry::new(Vec3::new(0.1, 0.05, 0.02), -1.5, -0.7);
        let pair = mhd_pair(&a, &b, v, &geometry, &params);
        let own = mhd_half_pair(&a, &rb, v, geometry.r_hat, -1.5, &params);
        let missing = |x: Vec3, y: Vec3| (x - y).length() / y.length();
        assert!(missing(own.acceleration, pair.acceleration) > 0.05);
        assert!(missing(own.d_b_over_rho, pair.d_b_over_rho) > 0.05);
    }

    #[test]
    fn a_uniform_field_has_no_difference_derivatives() {
        let params = MhdParams::default();
        let record = MhdParticle::new(Vec3::new(0.3, -0.2, 0.9), &params);
        let a = MhdSide::new(&record, 1.0, 1.0);
        let t = mhd_pair(
            &a,
            &a,
            Vec3::ZERO,
            &PairGeometry::new(Vec3::X, -1.0, -1.0),
            &params,
        );
        assert_eq!(t.grad_b, Mat3::ZERO);
        assert_eq!(t.du_resistive, 0.0);
        assert_eq!(t.d_b_over_rho, Vec3::ZERO);
    }
}
