//! Density, smoothing length and the grad-h term.
//!
//! Price (2012) Eq. 5: rho_a = sum_b m_b W_ab(h_a), solved together with
//! h_a = hfact (m_a / rho_a)^(1/3) (Price & Monaghan 2007; PHYSICS_REFERENCE
//! §15). The grad-h term is Omega_a = 1 - (dh_a/drho_a) sum_b m_b dW_ab(h_a)/dh_a
//! with dh/drho = -h/(3 rho).

use sph_core::Vec3;
use sph_kernels::KernelValues;

/// The h-dependent sums over a particle's neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DensitySums {
    /// sum_b m_b W_ab(h_a).
    pub rho: f64,
    /// sum_b m_b dW_ab(h_a)/dh_a.
    pub drho_dh: f64,
    /// Number of neighbours inside the support (self included).
    pub neighbours: u32,
}

impl DensitySums {
    /// Add neighbour `b` of mass `mass` with kernel values at h_a.
    #[inline]
    pub fn add(&mut self, mass: f64, kernel: KernelValues) {
        self.rho += mass * kernel.w;
        self.drho_dh += mass * kernel.dw_dh;
        self.neighbours += 1;
    }
}

/// The density that h implies: rho(h) = m (hfact / h)^3.
#[inline]
pub fn density_from_h(mass: f64, h: f64, hfact: f64) -> f64 {
    let x = hfact / h;
    mass * x * x * x
}

/// The smoothing length that a density implies: h = hfact (m/rho)^(1/3).
#[inline]
pub fn h_from_density(mass: f64, rho: f64, hfact: f64) -> f64 {
    hfact * (mass / rho).cbrt()
}

/// Omega = 1 + h/(3 rho) sum_b m_b dW/dh (PHANTOM's gradh is 1/Omega).
#[inline]
pub fn omega(h: f64, rho: f64, drho_dh: f64) -> f64 {
    1.0 + h / (3.0 * rho) * drho_dh
}

/// The accepted range of hfact: below 0.8 a particle has too few neighbours
/// for any kernel here; above 3 the neighbour count (~10^3 for M4) makes
/// no sense for these kernels.
pub const HFACT_RANGE: std::ops::RangeInclusive<f64> = 0.8..=3.0;

/// The accepted range of the relative h tolerance (open at both ends).
pub const H_TOLERANCE_RANGE: (f64, f64) = (0.0, 0.1);

/// Parameters of the smoothing-length iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothingLengthSolver {
    /// h = hfact (m/rho)^(1/3).
    pub hfact: f64,
    /// Converged when |h_new - h| < tolerance * h (PHANTOM's tolh, 1e-4 by default).
    pub tolerance: f64,
    /// Give up after this many density evaluations.
    pub max_iterations: u32,
}

impl Default for SmoothingLengthSolver {
    fn default() -> Self {
        Self {
            hfact: 1.2,
            tolerance: 1e-4,
            max_iterations: 50,
        }
    }
}

/// How the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HSolveOutcome {
    /// Converged to `h` after `evaluations` density sums.
    Converged {
        /// The smoothing length.
        h: f64,
        /// Density evaluations used.
        evaluations: u32,
    },
    /// Even at `h_max` the neighbours found give too little density: the
    /// caller must search further (a larger trial list) and try again.
    NeedsLargerRadius {
        /// The largest h the current neighbour candidates allow.
        h_max: f64,
    },
    /// No convergence within the iteration limit (the last iterate is given).
    NotConverged {
        /// The last h tried.
        h: f64,
    },
}

impl SmoothingLengthSolver {
    /// Solve rho_sum(h) = m (hfact/h)^3 for h.
    ///
    /// `sums(h)` evaluates the density sums at a trial h (on the cached trial
    /// list); `h_max` is the largest h the trial list supports. Newton-Raphson
    /// on f(h) = rho_sum(h) - rho(h), f'(h) = sum m dW/dh + 3 rho(h)/h, kept
    /// inside a bracket [lo, hi] (f < 0 at small h, where only the self term
    /// remains, and f > 0 at large h); a step that leaves the bracket bisects.
    pub fn solve(
        &self,
        mass: f64,
        h_guess: f64,
        h_max: f64,
        mut sums: impl FnMut(f64) -> DensitySums,
    ) -> HSolveOutcome {
        let (mut lo, mut hi, mut hi_checked) = (0.0f64, h_max, false);
        let mut h = h_guess.min(h_max);
        for evaluations in 1..=self.max_iterations {
            let s = sums(h);
            let rho_h = density_from_h(mass, h, self.hfact);
            let f = s.rho - rho_h;
            let df = s.drho_dh + 3.0 * rho_h / h;
            if f < 0.0 {
                if h >= h_max {
                    return HSolveOutcome::NeedsLargerRadius { h_max };
                }
                lo = h;
            } else {
                hi = h;
                hi_checked = true;
            }
            let newton = h - f / df;
            let newton_valid = df > 0.0 && newton.is_finite();
            // Converged when the Newton correction is small; it is then
            // accurate to about its own square, so it is accepted even if
            // round-off puts it an ulp outside the bracket.
            if newton_valid && (newton - h).abs() < self.tolerance * h {
                return HSolveOutcome::Converged {
                    h: newton,
                    evaluations,
                };
            }
            if hi_checked && hi - lo < self.tolerance * h {
                return HSolveOutcome::Converged {
                    h: 0.5 * (lo + hi),
                    evaluations,
                };
            }
            h = if newton_valid && newton > lo && newton < hi {
                newton
            } else if hi_checked {
                0.5 * (lo + hi)
            } else {
                // No upper bracket yet: try the largest h the list allows.
                h_max
            };
        }
        HSolveOutcome::NotConverged { h }
    }
}

/// Sums for the velocity derivatives a particle's switches need, computed in
/// the density pass with the standard SPH estimator
/// d v^i/d x^j = -(1/(Omega_a rho_a)) sum_b m_b v_ab^i dW_ab(h_a)/dx^j.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityGradientSums {
    /// sum_b m_b v_ab^i (grad_a W_ab(h_a))^j.
    pub dv: [[f64; 3]; 3],
    /// sum_b m_b a_ab . grad_a W_ab(h_a), with the previous accelerations.
    pub da: f64,
}

/// Velocity derivatives at one particle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityDerivatives {
    /// div v.
    pub div_v: f64,
    /// curl v.
    pub curl_v: Vec3,
    /// d(div v)/dt = div a - tr[(grad v)(grad v)] (Cullen & Dehnen 2010, Eq. 5).
    pub ddiv_v_dt: f64,
}

impl VelocityGradientSums {
    /// Add neighbour b: `v_ab = v_a - v_b`, `a_ab = a_a - a_b`, `grad_w = grad_a W_ab(h_a)`.
    #[inline]
    pub fn add(&mut self, mass: f64, v_ab: Vec3, a_ab: Vec3, grad_w: Vec3) {
        let mv = v_ab * mass;
        for i in 0..3 {
            for j in 0..3 {
                self.dv[i][j] += mv[i] * grad_w[j];
            }
        }
        self.da += mass * a_ab.dot(grad_w);
    }

    /// The derivatives, given the particle's Omega and rho.
    pub fn finish(&self, omega: f64, rho: f64) -> VelocityDerivatives {
        let factor = -1.0 / (omega * rho);
        let g: [[f64; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| factor * self.dv[i][j]));
        // g[i][j] = d v^i / d x^j.
        let div_v = g[0][0] + g[1][1] + g[2][2];
        let curl_v = Vec3::new(g[2][1] - g[1][2], g[0][2] - g[2][0], g[1][0] - g[0][1]);
        let mut trace_gg = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                trace_gg += g[i][j] * g[j][i];
            }
        }
        VelocityDerivatives {
            div_v,
            curl_v,
            ddiv_v_dt: factor * self.da - trace_gg,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic density sum with a known root: rho_sum(h) = A + B h, so
    /// f(h) = A + B h - m hfact^3 / h^3.
    #[test]
    fn newton_converges_to_the_root() {
        let solver = SmoothingLengthSolver {
            hfact: 1.2,
            tolerance: 1e-10,
            max_iterations: 50,
        };
        let (a, b, m) = (0.9, 0.3, 1e-3);
        let sums = |h: f64| DensitySums {
            rho: a + b * h,
            drho_dh: b,
            neighbours: 1,
        };
        for guess in [0.01, 0.1, 0.5] {
            let HSolveOutcome::Converged { h, .. } = solver.solve(m, guess, 1.0, sums) else {
                panic!("no convergence from {guess}");
            };
            let residual = a + b * h - density_from_h(m, h, 1.2);
            assert!(residual.abs() < 1e-8, "{guess}: {residual}");
        }
    }

    #[test]
    fn too_few_neighbours_asks_for_more() {
        let solver = SmoothingLengthSolver::default();
        // Only the self term: rho_sum = m W(0) = m / (pi h^3) < m hfact^3 / h^3 always.
        let m = 1.0;
        let sums = |h: f64| DensitySums {
            rho: m / (std::f64::consts::PI * h * h * h),
            drho_dh: -3.0 * m / (std::f64::consts::PI * h * h * h * h),
            neighbours: 1,
        };
        assert!(matches!(
            solver.solve(m, 0.1, 0.2, sums),
            HSolveOutcome::NeedsLargerRadius { .. }
        ));
    }

    #[test]
    fn linear_velocity_field_derivatives() {
        // v = (2x + y, -3z, 0.5x) around a particle, neighbours on a symmetric
        // star, with grad W ~ -r (any radial weight works for a symmetric star
        // once normalised by the same sum).
        let grad_v = [[2.0, 1.0, 0.0], [0.0, 0.0, -3.0], [0.5, 0.0, 0.0]];
        let mut sums = VelocityGradientSums::default();
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut r = Vec3::ZERO;
                r[axis] = sign * 0.1;
                let v = Vec3::from_array(std::array::from_fn(|i| {
                    grad_v[i][0] * r.x + grad_v[i][1] * r.y + grad_v[i][2] * r.z
                }));
                // x_a = 0: x_ab = -r, v_ab = -v, grad_a W = x_ab F/|x_ab| with F = -1.
                let grad_w = -r / r.length() * -1.0;
                sums.add(1.0, -v, Vec3::ZERO, grad_w);
            }
        }
        // For this star sum_b m v_ab^i gradW^j = -0.2 (grad v)^{ij}, so
        // Omega rho = 0.2 makes the estimator exact.
        let d = sums.finish(1.0, 2.0 * 0.1);
        assert!((d.div_v - 2.0).abs() < 1e-12, "{d:?}");
        assert!(
            (d.curl_v - Vec3::new(3.0, -0.5, -1.0)).length() < 1e-12,
            "{d:?}"
        );
        let mut tr = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                tr += grad_v[i][j] * grad_v[j][i];
            }
        }
        assert!((d.ddiv_v_dt + tr).abs() < 1e-12);
    }
}
