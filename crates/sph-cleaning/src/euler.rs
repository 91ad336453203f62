//! Euler potentials: B = grad alpha_E x grad beta_E (Price 2012 Eq. 21),
//! both potentials advected with the particles, d alpha_E/dt = d beta_E/dt
//! = 0 (Eq. 22; Price & Bate 2007, Rosswog & Price 2007,
//! PHYSICS_REFERENCE §12).
//!
//! div B = 0 holds analytically; in SPH it holds to the accuracy of the
//! gradient operator, so the gradients here are exact for linear potentials
//! ([`PotentialGradientSums::finish`], the corrected gradient the reference
//! recommends). A potential such as beta_E = z is not periodic, so each is
//! stored as a constant background gradient (in [`EulerPotentialParams`])
//! plus a remainder carried by the particles; the remainder changes at
//! d/dt = -g . v as a particle moves through the background.
//!
//! Dissipation acts on the potentials, not on B ([`dissipation_pair`]): the
//! artificial-resistivity form (Price 2012 Eq. 13) applied to each scalar.
//! The formulation cannot represent wound-up or helical fields (no dynamo):
//! it is offered for the problems it suits and as a reference that has no
//! divergence to clean.

use sph_core::module::{ParamError, require_non_negative};
use sph_core::{Mat3, Vec3};
use sph_hydro::force::PairGeometry;

/// The Euler-potential parameters of a run.
/// Built by the engine from the scene's `divergence = "euler-potentials"`
/// and the problem's potentials (not itself a scene section).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerPotentialParams {
    /// The constant background gradients of alpha_E and beta_E.
    pub background: [Vec3; 2],
    /// alpha_B of the dissipation on the potentials (0: none).
    pub dissipation: f64,
}

impl EulerPotentialParams {
    /// The potentials of a field in the x-y plane, B = grad A_z x z_hat:
    /// alpha_E = A_z (periodic, carried by the particles) and beta_E = z
    /// (the background). PHYSICS_REFERENCE §12: "in 2D, alpha_E = A_z and
    /// beta_E = z".
    pub fn planar(dissipation: f64) -> Self {
        Self {
            background: [Vec3::ZERO, Vec3::Z],
            dissipation,
        }
    }

    /// Check the parameters; the error names the key at fault.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_non_negative("dissipation", self.dissipation)?;
        if !self.background.iter().all(|g| g.is_finite()) {
            return Err(ParamError::new(
                "background",
                "the background gradients must be finite",
            ));
        }
        Ok(())
    }

    /// alpha_E,a - alpha_E,b and beta_E,a - beta_E,b with the backgrounds,
    /// for stored remainders `a`, `b` and the separation x_a - x_b (the
    /// nearest periodic image).
    #[inline]
    pub fn difference(&self, a: [f64; 2], b: [f64; 2], separation: Vec3) -> [f64; 2] {
        [
            a[0] - b[0] + self.background[0].dot(separation),
            a[1] - b[1] + self.background[1].dot(separation),
        ]
    }

    /// The rates of the stored remainders from the dissipation and the
    /// advection of the background (d/dt of the full potential is the
    /// dissipation alone).
    #[inline]
    pub fn remainder_rates(&self, dissipation: [f64; 2], velocity: Vec3) -> [f64; 2] {
        [
            dissipation[0] - self.background[0].dot(velocity),
            dissipation[1] - self.background[1].dot(velocity),
        ]
    }
}

/// The density-pass sums for the gradients of both potentials at one
/// particle a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotentialGradientSums {
    /// sum_b m_b (phi_b - phi_a) grad_a W_ab(h_a), for phi = alpha_E, beta_E.
    first: [Vec3; 2],
    /// sum_b m_b grad_a W_ab(h_a) (outer) (x_b - x_a): the matrix whose
    /// inverse makes the gradient exact for a linear phi.
    matrix: Mat3,
}

impl Default for PotentialGradientSums {
    fn default() -> Self {
        Self {
            first: [Vec3::ZERO; 2],
            matrix: Mat3::ZERO,
        }
    }
}

impl PotentialGradientSums {
    /// Add neighbour b: its mass, `a_minus_b` from
    /// [`EulerPotentialParams::difference`], the separation x_a - x_b and
    /// grad_a W_ab(h_a).
    #[inline]
    pub fn add(&mut self, mass: f64, a_minus_b: [f64; 2], separation: Vec3, grad_w: Vec3) {
        let weighted = grad_w * mass;
        self.first[0] -= weighted * a_minus_b[0];
        self.first[1] -= weighted * a_minus_b[1];
        let d = -separation;
        self.matrix += Mat3::from_cols(weighted * d.x, weighted * d.y, weighted * d.z);
    }

    /// grad alpha_E and grad beta_E: the first sums times the inverse of
    /// the matrix (exact for linear potentials on any particle set); where
    /// the matrix is near singular (fewer than three independent
    /// neighbour directions) the standard difference gradient
    /// (1/(Omega rho)) sum m_b (phi_b - phi_a) grad_a W_ab.
    pub fn finish(&self, omega: f64, density: f64) -> [Vec3; 2] {
        let m = self.matrix;
        let scale = (m.x_axis.x + m.y_axis.y + m.z_axis.z) / 3.0;
        let det = m.determinant();
        if scale > 0.0 && det.abs() > 1e-6 * scale.powi(3) {
            let inverse = m.inverse();
            [inverse * self.first[0], inverse * self.first[1]]
        } else {
            let k = 1.0 / (omega * density);
            [self.first[0] * k, self.first[1] * k]
        }
    }
}

/// B = grad alpha_E x grad beta_E (Price 2012 Eq. 21).
#[inline]
pub fn field(gradients: [Vec3; 2]) -> Vec3 {
    gradients[0].cross(gradients[1])
}

/// The dissipation of both potentials of particle a from neighbour b, per
/// unit m_b: K_ab (phi_a - phi_b) with K_ab = 1/2 alpha v_sig
/// [f_a/(Omega_a rho_a) + f_b/(Omega_b rho_b)] (f = dW/dr < 0, so phi
/// diffuses). This is the artificial resistivity of Price (2012) Eq. 13
/// written for a scalar (PHANTOM's mean-kernel form); K_ab = K_ba, so
/// sum m phi is conserved. `coefficient` is alpha v_sig of the pair;
/// `inv_omega_rho` holds 1/(Omega rho) of a and of b.
#[inline]
pub fn dissipation_pair(
    a_minus_b: [f64; 2],
    coefficient: f64,
    geometry: &PairGeometry,
    inv_omega_rho: [f64; 2],
) -> [f64; 2] {
    let k = 0.5 * coefficient * (geometry.f_a * inv_omega_rho[0] + geometry.f_b * inv_omega_rho[1]);
    [k * a_minus_b[0], k * a_minus_b[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use sph_kernels::{CubicM4, Kernel};

    /// A jittered cloud of particles about the origin, with masses.
    fn cloud(jitter: &[f64], spacing: f64) -> Vec<(Vec3, f64)> {
        let mut out = Vec::new();
        let mut k = 0;
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                for l in -3i32..=3 {
                    let shift = Vec3::new(
                        jitter[k % jitter.len()],
                        jitter[(k + 1) % jitter.len()],
                        jitter[(k + 2) % jitter.len()],
                    );
                    k += 3;
                    let x = Vec3::new(i as f64, j as f64, l as f64) * spacing + shift * spacing;
                    out.push((
                        if (i, j, l) == (0, 0, 0) {
                            Vec3::ZERO
                        } else {
                            x
                        },
                        1.0 + 0.1 * shift.x,
                    ));
                }
            }
        }
        out
    }

    proptest! {
        /// The corrected gradient is exact for linear potentials on any
        /// jittered particle set, and B follows as the cross product.
        #[test]
        fn gradients_are_exact_for_linear_potentials(
            jitter in proptest::collection::vec(-0.3..0.3f64, 12),
            ga in (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64),
            gb in (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64),
        ) {
            let (ga, gb) = (Vec3::new(ga.0, ga.1, ga.2), Vec3::new(gb.0, gb.1, gb.2));
            let params = EulerPotentialParams { background: [Vec3::ZERO, gb], dissipation: 0.0 };
            let h = 1.2;
            let mut sums = PotentialGradientSums::default();
            for (x, m) in cloud(&jitter, 1.0) {
                let r = x.length();
                if r == 0.0 || r >= CubicM4.support(h) {
                    continue;
                }
                let separation = -x; // x_a - x_b with a at the origin
                // alpha_E carried by the particles, beta_E all background.
                let diff = params.difference([0.0, 0.0], [ga.dot(x), 0.0], separation);
                let grad_w = separation * (CubicM4.dw_dr(r, h) / r);
                sums.add(m, diff, separation, grad_w);
            }
            let g = sums.finish(1.0, 1.0);
            prop_assert!((g[0] - ga).length() <= 1e-12 * (1.0 + ga.length()), "{:?} vs {ga}", g[0]);
            prop_assert!((g[1] - gb).length() <= 1e-12 * (1.0 + gb.length()), "{:?} vs {gb}", g[1]);
            let b = field(g);
            prop_assert!((b - ga.cross(gb)).length() <= 1e-11 * (1.0 + ga.length() * gb.length()));
        }

        /// The dissipation is antisymmetric pair by pair (sum m phi is
        /// conserved) and diffusive (it lowers the larger value).
        #[test]
        fn dissipation_is_antisymmetric_and_diffusive(
            pa in -2.0..2.0f64, pb in -2.0..2.0f64, fa in -3.0..0.0f64, fb in -3.0..0.0f64,
            ia in 0.2..2.0f64, ib in 0.2..2.0f64, c in 0.0..3.0f64,
        ) {
            let sep = Vec3::new(0.3, -0.2, 0.5);
            let params = EulerPotentialParams::planar(1.0);
            let ab = dissipation_pair(params.difference([pa, 0.0], [pb, 0.0], sep), c,
                &PairGeometry::new(sep, fa, fb), [ia, ib]);
            let ba = dissipation_pair(params.difference([pb, 0.0], [pa, 0.0], -sep), c,
                &PairGeometry::new(-sep, fb, fa), [ib, ia]);
            prop_assert!((ab[0] + ba[0]).abs() <= 1e-12 * (1.0 + ab[0].abs()));
            prop_assert!((ab[1] + ba[1]).abs() <= 1e-12 * (1.0 + ab[1].abs()));
            prop_assert!(ab[0] * (pa - pb) <= 0.0);
        }
    }

    #[test]
    fn too_few_directions_fall_back_to_the_difference_gradient() {
        // Neighbours along x only: the matrix is singular.
        let mut sums = PotentialGradientSums::default();
        for x in [-1.0, 1.0] {
            let separation = Vec3::new(-x, 0.0, 0.0);
            sums.add(1.0, [-2.0 * x, 0.0], separation, separation * -0.5);
        }
        let g = sums.finish(1.0, 2.0);
        assert!(g[0].is_finite() && g[0].y == 0.0 && g[0].z == 0.0);
        assert!(g[0].x > 0.0);
    }

    #[test]
    fn validation_names_the_parameter() {
        let bad = EulerPotentialParams::planar(-1.0);
        assert_eq!(bad.validate().unwrap_err().key, "dissipation");
        assert!(EulerPotentialParams::planar(1.0).validate().is_ok());
    }
}
