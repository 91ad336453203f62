//! Kernel softening: the gravitational potential of a particle whose mass is
//! spread over its smoothing kernel (Price & Monaghan 2007, MNRAS 374, 1347,
//! hereafter PM07, §2 and Appendix A).
//!
//! A particle of unit mass spread as W(r, h) = C h^-3 f(r/h) has, by Gauss's
//! theorem, the potential phi(r, h) = phi~(q)/h and the radial force
//! d phi/dr = phi~'(q)/h^2, q = r/h, with
//!
//! ```text
//! m(q) = 4 pi C int_0^q f(s) s^2 ds          (mass inside q; m(R) = 1)
//! t(q) = 4 pi C int_q^R f(s) s ds            (t(q) = 0 for q >= R)
//! phi~(q)  = -(m(q)/q + t(q))                (-1/q for q >= R)
//! phi~'(q) = m(q)/q^2                        (PM07 Eq. 12, the force kernel)
//! d phi/dh = -(phi~ + q phi~')/h^2 = t(q)/h^2 (PM07 Eq. 21's d phi/dh)
//! ```
//!
//! The last line is why `t` is tabulated: the h-derivative of the softened
//! potential, which the grad-h term zeta needs (PM07 Eq. 26), is the outer
//! integral alone. For the cubic spline these are PM07's Eqs. A1-A3 (the
//! tests check the tables against them); for every kernel of sph-kernels
//! the integrals are tabulated once, exactly (Gauss-Legendre on intervals
//! that never straddle a break of the piecewise-polynomial shape), and read
//! by cubic Hermite interpolation from the exact values and derivatives at
//! the nodes: 2048 intervals per unit of q give errors below 1e-13 (the
//! interpolation error of t near q = 0 was 1.3e-13 with 1024).
//!
//! The pair force of PM07 (Eq. 27's first term) symmetrises the two
//! softening lengths: a_a = -G m_b g_ab (x_a - x_b) with
//! g_ab = (m^(q_a)/h_a^3 + m^(q_b)/h_b^3)/2, where m^(q) = m(q)/q^3 (finite
//! at q = 0, 1/q^3 beyond the support, so g_ab = 1/r^3 there).

use sph_kernels::Kernel;
use std::f64::consts::PI;

/// Intervals of the tables per unit of q: the kernels' pieces break at
/// multiples of 0.5, so every interval lies inside one piece.
const INTERVALS_PER_UNIT: usize = 2048;

/// Nodes and weights of 8-point Gauss-Legendre quadrature on [-1, 1]: exact
/// for polynomials of degree <= 15 (the integrands f s^2 reach degree 13 for
/// Wendland C6).
const GAUSS_LEGENDRE_8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

/// One node of the tables: m^ = m/q^3 and t with their q-derivatives.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    mass_over_q3: f64,
    mass_over_q3_slope: f64,
    tail: f64,
    tail_slope: f64,
}

/// The softened potential and force of one kernel, tabulated in q = r/h.
#[derive(Debug, Clone)]
pub struct Softening {
    /// The kernel's support radius R in units of h.
    radius: f64,
    /// q spacing of the nodes.
    dq: f64,
    nodes: Vec<Node>,
}

/// The softening functions at one q: what a pair needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftenedValues {
    /// m(q)/q^3: the force is -G m_b (m^/h^3) (x_a - x_b) for one h.
    pub force_factor: f64,
    /// phi~(q): the potential is G m_b phi~/h.
    pub potential: f64,
    /// t(q): d phi/dh = t/h^2.
    pub potential_dh: f64,
}

impl Softening {
    /// The tables for `kernel`.
    pub fn for_kernel<K: Kernel>(kernel: K) -> Self {
        let radius = K::RADIUS;
        let intervals = (radius * INTERVALS_PER_UNIT as f64).round() as usize;
        let dq = radius / intervals as f64;
        let four_pi_c = 4.0 * PI * K::NORMALISATION;
        let integrate = |a: f64, b: f64, power: i32| {
            let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
            GAUSS_LEGENDRE_8
                .iter()
                .map(|&(x, w)| {
                    let s = mid + half * x;
                    w * kernel.shape(s) * s.powi(power)
                })
                .sum::<f64>()
                * half
                * four_pi_c
        };
        // Cumulative integrals from 0 of f s^2 and f s at every node.
        let mut mass = vec![0.0; intervals + 1];
        let mut inner_tail = vec![0.0; intervals + 1];
        for i in 0..intervals {
            let (a, b) = (i as f64 * dq, (i + 1) as f64 * dq);
            mass[i + 1] = mass[i] + integrate(a, b, 2);
            inner_tail[i + 1] = inner_tail[i] + integrate(a, b, 1);
        }
        let total_tail = inner_tail[intervals];
        let nodes = (0..=intervals)
            .map(|i| {
                let q = i as f64 * dq;
                let f = kernel.shape(q);
                let (mass_over_q3, mass_over_q3_slope) = if i == 0 {
                    // The limit q -> 0: m ~ 4 pi C f(0) q^3 / 3, and the
                    // slope vanishes because f'(0) = 0 for every kernel.
                    (four_pi_c * f / 3.0, 0.0)
                } else {
                    let m = mass[i] / (q * q * q);
                    (m, (four_pi_c * f - 3.0 * m) / q)
                };
                Node {
                    mass_over_q3,
                    mass_over_q3_slope,
                    tail: total_tail - inner_tail[i],
                    tail_slope: -four_pi_c * f * q,
                }
            })
            .collect();
        Self { radius, dq, nodes }
    }

    /// The kernel's support radius R in units of h.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// m(R): the kernel's mass, 1 to round-off (a check of the tables).
    pub fn enclosed_mass_at_support(&self) -> f64 {
        let last = self.nodes[self.nodes.len() - 1];
        last.mass_over_q3 * self.radius.powi(3)
    }

    /// m^(q), phi~(q) and t(q) at `q >= 0`.
    #[inline]
    pub fn at(&self, q: f64) -> SoftenedValues {
        if q >= self.radius {
            let inv = 1.0 / q;
            return SoftenedValues {
                force_factor: inv * inv * inv,
                potential: -inv,
                potential_dh: 0.0,
            };
        }
        let x = q / self.dq;
        let i = (x as usize).min(self.nodes.len() - 2);
        let s = x - i as f64;
        let (n0, n1) = (self.nodes[i], self.nodes[i + 1]);
        // Cubic Hermite basis on [0, 1].
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let hermite = |v0: f64, d0: f64, v1: f64, d1: f64| {
            h00 * v0 + h10 * self.dq * d0 + h01 * v1 + h11 * self.dq * d1
        };
        let force_factor = hermite(
            n0.mass_over_q3,
            n0.mass_over_q3_slope,
            n1.mass_over_q3,
            n1.mass_over_q3_slope,
        );
        let potential_dh = hermite(n0.tail, n0.tail_slope, n1.tail, n1.tail_slope);
        SoftenedValues {
            force_factor,
            potential: -(force_factor * q * q + potential_dh),
            potential_dh,
        }
    }

    /// The softened pair of PM07 Eq. 27's first term for separation `r`
    /// and the two smoothing lengths: (g_ab, phi_ab) with the acceleration
    /// of a being -G m_b g_ab (x_a - x_b) and its potential G m_b phi_ab,
    /// both the mean of the two softenings (1/r^3 and -1/r beyond both
    /// supports).
    #[inline]
    pub fn pair(&self, r: f64, h_a: f64, h_b: f64) -> (f64, f64) {
        let (inv_a, inv_b) = (1.0 / h_a, 1.0 / h_b);
        let a = self.at(r * inv_a);
        let b = self.at(r * inv_b);
        (
            0.5 * (a.force_factor * inv_a * inv_a * inv_a + b.force_factor * inv_b * inv_b * inv_b),
            0.5 * (a.potential * inv_a + b.potential * inv_b),
        )
    }

    /// d phi(r, h)/dh = t(r/h)/h^2: one neighbour's term of PM07 Eq. 26's
    /// sum for zeta (zero beyond the support).
    #[inline]
    pub fn potential_dh(&self, r: f64, h: f64) -> f64 {
        let inv = 1.0 / h;
        self.at(r * inv).potential_dh * inv * inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_kernels::{CubicM4, KernelChoice, with_kernel};

    /// PM07 Eqs. A1-A2 for the cubic spline, written out (phi~, phi~').
    fn cubic_closed_form(q: f64) -> (f64, f64) {
        if q < 1.0 {
            (
                2.0 / 3.0 * q * q - 0.3 * q.powi(4) + 0.1 * q.powi(5) - 1.4,
                4.0 / 3.0 * q - 1.2 * q.powi(3) + 0.5 * q.powi(4),
            )
        } else if q < 2.0 {
            (
                4.0 / 3.0 * q * q - q.powi(3) + 0.3 * q.powi(4) - q.powi(5) / 30.0 - 1.6
                    + 1.0 / (15.0 * q),
                8.0 / 3.0 * q - 3.0 * q * q + 1.2 * q.powi(3)
                    - q.powi(4) / 6.0
                    - 1.0 / (15.0 * q * q),
            )
        } else {
            (-1.0 / q, 1.0 / (q * q))
        }
    }

    #[test]
    fn the_cubic_tables_are_the_closed_forms() {
        let s = Softening::for_kernel(CubicM4);
        let mut worst: f64 = 0.0;
        for k in 0..=5000 {
            let q = k as f64 * 2.5 / 5000.0;
            let v = s.at(q);
            let (phi, dphi) = cubic_closed_form(q);
            let errors = [
                (v.potential - phi).abs(),
                (v.force_factor * q - dphi).abs(),
                // d phi/dh shape t = -(phi~ + q phi~').
                (v.potential_dh + phi + q * dphi).abs(),
            ];
            worst = errors.into_iter().fold(worst, f64::max);
        }
        assert!(worst < 1e-13, "largest difference {worst:e}");
    }

    #[test]
    fn every_kernel_holds_unit_mass_and_is_continuous_at_its_support() {
        for choice in KernelChoice::ALL {
            let s = with_kernel!(choice, |k| Softening::for_kernel(k));
            let m = s.enclosed_mass_at_support();
            assert!((m - 1.0).abs() < 1e-13, "{choice:?}: m(R) = {m}");
            let (inside, outside) = (s.at(s.radius() * (1.0 - 1e-12)), s.at(s.radius()));
            assert!(
                (inside.potential - outside.potential).abs() < 1e-11,
                "{choice:?}"
            );
            assert!(
                (inside.force_factor - outside.force_factor).abs() < 1e-11,
                "{choice:?}"
            );
            assert!(inside.potential_dh.abs() < 1e-11, "{choice:?}");
        }
    }

    #[test]
    fn the_force_is_the_derivative_of_the_potential() {
        // Energy conservation needs phi~' = d phi~/dq of the interpolants to
        // the interpolation error, on every kernel.
        for choice in KernelChoice::ALL {
            let s = with_kernel!(choice, |k| Softening::for_kernel(k));
            for k in 1..300 {
                let q = k as f64 * s.radius() / 300.0 + 1e-3;
                let e = 1e-5;
                let numeric = (s.at(q + e).potential - s.at(q - e).potential) / (2.0 * e);
                let force = s.at(q).force_factor * q;
                assert!((numeric - force).abs() < 1e-8, "{choice:?} q = {q}");
            }
        }
    }
}
