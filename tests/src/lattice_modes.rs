//! Linear stability of a uniform SPH lattice: the oracle for how fast
//! round-off noise grows on a lattice at rest.
//!
//! A lattice of equal masses at uniform density and pressure is an
//! equilibrium of the SPH equations by symmetry, but not necessarily a
//! stable one. Displace every particle by a plane wave, dx_b = eps
//! exp(i k . x_b), and linearise the isothermal (P = c_s^2 rho) momentum
//! equation with the symmetric pressure force,
//! dv_a/dt = -sum_b m (P_a/rho_a^2 + P_b/rho_b^2) grad_a W_ab, and the
//! summation density at a fixed h. With r_b the lattice vectors (x_a - x_b)
//! inside the support, g_b = grad W(r_b) and H_b the Hessian of W at r_b,
//! the lattice's inversion symmetry leaves
//!
//! omega^2 eps = D(k) eps,
//! D(k) = (2 c_s^2/rho) sum_b m H_b (1 - cos k.r_b) - (c_s^2/rho^2) S S^T,
//! S = sum_b m g_b sin(k.r_b),
//!
//! (the first term from the perturbed kernel gradients, the second from
//! the perturbed densities). As k -> 0 it gives omega^2 = c_s^2 k^2 for
//! the longitudinal wave (sound); near the edge of the Brillouin zone the
//! smallest eigenvalue can be negative, and the mode grows as
//! exp(sqrt(-omega^2) t): the lattice relaxes towards a glass. This is the
//! kind of lattice stability analysis Dehnen & Aly (2012, MNRAS 425, 1068)
//! make of SPH, in its simplest form: h is held fixed, while the engine's h
//! follows the density (Price 2012 §II.B, the grad-h terms), so the oracle
//! is the leading behaviour, not an exact rate. It is checked against the
//! brute-force SPH sums of a displaced lattice (unit test below).

use sph_core::{Domain, Vec3};
use sph_kernels::KernelChoice;
use sph_setup::{LatticeKind, lattice};

/// The least stable lattice mode among those a periodic box allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastestMode {
    /// The smallest eigenvalue of D(k) over the sampled k, in units of
    /// (c_s / box length)^2 (negative: unstable).
    pub omega2: f64,
    /// Its wavevector, in units of 2 pi / box length.
    pub k: [usize; 3],
    /// sqrt(max(-omega2, 0)): the growth rate, per unit time for c_s = 1
    /// and a unit box.
    pub growth_rate: f64,
}

/// The lattice vectors inside the support of one particle of a uniform
/// unit-density lattice of `cells` cells across the unit periodic box,
/// with the particle mass and the smoothing length at which the summation
/// density is consistent with h = hfact (m/rho)^(1/3).
struct LatticeNeighbours {
    separations: Vec<Vec3>,
    mass: f64,
    density: f64,
    smoothing_length: f64,
}

impl LatticeNeighbours {
    fn new(kernel: KernelChoice, hfact: f64, kind: LatticeKind, cells: usize) -> Self {
        let domain = Domain::periodic_cube(0.0, 1.0).expect("the unit box is valid");
        let grid = lattice(&domain, kind, cells).expect("a lattice of at least one cell");
        let n = grid.positions.len();
        let mass = 1.0 / n as f64;
        let origin = grid.positions[0];
        let all: Vec<Vec3> = grid.positions[1..]
            .iter()
            .map(|&x| domain.separation(origin, x))
            .collect();
        // h = hfact (m/rho)^(1/3) with rho the summation density at h, as
        // the engine's iteration converges to.
        let mut h = hfact * grid.spacing;
        let mut density = 1.0;
        for _ in 0..50 {
            density = mass * kernel.w(0.0, h)
                + all
                    .iter()
                    .map(|r| mass * kernel.w(r.length(), h))
                    .sum::<f64>();
            h = hfact * (mass / density).cbrt();
        }
        let reach = kernel.radius() * h;
        let separations = all.into_iter().filter(|r| r.length() < reach).collect();
        Self {
            separations,
            mass,
            density,
            smoothing_length: h,
        }
    }

    /// D(k) of the module documentation for c_s = 1.
    fn dynamical_matrix(&self, kernel: KernelChoice, k: Vec3) -> [[f64; 3]; 3] {
        let h = self.smoothing_length;
        let mut d = [[0.0; 3]; 3];
        let mut s = Vec3::ZERO;
        for &r_vec in &self.separations {
            let r = r_vec.length();
            let r_hat = r_vec / r;
            let dw = kernel.evaluate(r, h).dw_dr;
            // d2W/dr2 by central differences of dW/dr (the kernels are C2
            // or smoother, so the breakpoints of their pieces cost nothing).
            let step = 1e-6 * h;
            let d2w = (kernel.evaluate(r + step, h).dw_dr - kernel.evaluate(r - step, h).dw_dr)
                / (2.0 * step);
            let phase = k.dot(r_vec);
            let (one_minus_cos, sin) = (1.0 - phase.cos(), phase.sin());
            s += self.mass * dw * sin * r_hat;
            for i in 0..3 {
                for j in 0..3 {
                    let delta = if i == j { 1.0 } else { 0.0 };
                    let hessian =
                        d2w * r_hat[i] * r_hat[j] + dw / r * (delta - r_hat[i] * r_hat[j]);
                    d[i][j] += 2.0 / self.density * self.mass * hessian * one_minus_cos;
                }
            }
        }
        for (i, row) in d.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                *entry -= s[i] * s[j] / (self.density * self.density);
            }
        }
        d
    }
}

/// The eigenvalues of a symmetric 3x3 matrix, ascending (the trigonometric
/// closed form).
pub fn symmetric_eigenvalues(a: [[f64; 3]; 3]) -> [f64; 3] {
    let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let mean = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if off <= 1e-30 * mean.abs().max(1e-300) {
        let mut e = [a[0][0], a[1][1], a[2][2]];
        e.sort_by(f64::total_cmp);
        return e;
    }
    let spread = (a[0][0] - mean).powi(2) + (a[1][1] - mean).powi(2) + (a[2][2] - mean).powi(2);
    let p = ((spread + 2.0 * off) / 6.0).sqrt();
    let b = |i: usize, j: usize| (a[i][j] - if i == j { mean } else { 0.0 }) / p;
    let det_b = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1))
        - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let phi = (det_b / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let largest = mean + 2.0 * p * phi.cos();
    let smallest = mean + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [smallest, 3.0 * mean - largest - smallest, largest]
}

/// The least stable mode of a `cells`-cell lattice of `kind` in the unit
/// periodic box, over every wavevector the box allows (k = 2 pi n with
/// 0 <= n_i <= `cells`: the lattice's reflection symmetries make the other
/// octants copies, and n_i = cells reaches the zone edge of both lattices).
/// Panics for [`LatticeKind::Hexagonal`], which is not a Bravais lattice.
pub fn fastest_mode(
    kernel: KernelChoice,
    hfact: f64,
    kind: LatticeKind,
    cells: usize,
) -> FastestMode {
    let top = match kind {
        LatticeKind::Cubic => cells / 2,
        LatticeKind::ClosePacked => cells,
        // Every site of a Bravais lattice sees the same neighbours; hcp has
        // two kinds of site, and one site's sums do not describe it.
        LatticeKind::Hexagonal => {
            panic!("the lattice-mode analysis is for Bravais lattices (cubic, fcc), not hcp")
        }
    };
    let neighbours = LatticeNeighbours::new(kernel, hfact, kind, cells);
    let mut fastest = FastestMode {
        omega2: f64::INFINITY,
        k: [0; 3],
        growth_rate: 0.0,
    };
    for nx in 0..=top {
        for ny in 0..=top {
            for nz in 0..=top {
                if (nx, ny, nz) == (0, 0, 0) {
                    continue;
                }
                let k = 2.0 * std::f64::consts::PI * Vec3::new(nx as f64, ny as f64, nz as f64);
                let omega2 = symmetric_eigenvalues(neighbours.dynamical_matrix(kernel, k))[0];
                if omega2 < fastest.omega2 {
                    fastest = FastestMode {
                        omega2,
                        k: [nx, ny, nz],
                        growth_rate: (-omega2).max(0.0).sqrt(),
                    };
                }
            }
        }
    }
    fastest
}

/// omega^2 / k^2 of the longitudinal (largest) eigenvalue at wavevector
/// 2 pi n: the lattice's sound speed squared for long waves (c_s = 1).
pub fn sound_speed_squared(
    kernel: KernelChoice,
    hfact: f64,
    kind: LatticeKind,
    cells: usize,
    n: [usize; 3],
) -> f64 {
    let neighbours = LatticeNeighbours::new(kernel, hfact, kind, cells);
    let k = 2.0 * std::f64::consts::PI * Vec3::new(n[0] as f64, n[1] as f64, n[2] as f64);
    symmetric_eigenvalues(neighbours.dynamical_matrix(kernel, k))[2] / k.length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_known_matrices() {
        let diagonal = [[3.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.0]];
        assert_eq!(symmetric_eigenvalues(diagonal), [-1.0, 2.0, 3.0]);
        // [[2,1,0],[1,2,0],[0,0,5]]: 1, 3, 5.
        let e = symmetric_eigenvalues([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        for (got, want) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn long_waves_are_sound() {
        // A wavelength of 64 spacings with the quintic at hfact 1.0, whose
        // lattice sums converge fastest: omega^2 = c_s^2 k^2 within 1%
        // (measured 1.0041). (M4's lattice sums alias: 1.025 at hfact 1.2,
        // 0.82 at 1.5 along an axis, 1.02 at 2.0; the fixed-h analysis
        // keeps that lattice error, which the engine's grad-h terms
        // change.)
        let c2 = sound_speed_squared(
            KernelChoice::QuinticM6,
            1.0,
            LatticeKind::Cubic,
            64,
            [1, 0, 0],
        );
        assert!((c2 - 1.0).abs() < 1e-2, "c_s^2 = {c2}");
    }

    /// D(k) against the SPH sums themselves: displace a small lattice by
    /// eps cos(k.x_b), evaluate the fixed-h summation densities and the
    /// isothermal pressure force by brute force, and compare the
    /// acceleration of each particle with -D(k) eps cos(k.x_a).
    #[test]
    fn dynamical_matrix_is_the_linearised_sph_force() {
        let (kernel, hfact, cells) = (KernelChoice::CubicM4, 1.2, 8);
        let neighbours = LatticeNeighbours::new(kernel, hfact, LatticeKind::Cubic, cells);
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let grid = lattice(&domain, LatticeKind::Cubic, cells).unwrap();
        let (m, h) = (neighbours.mass, neighbours.smoothing_length);
        let k = 2.0 * std::f64::consts::PI * Vec3::new(2.0, 1.0, 0.0);
        let eps = Vec3::new(1.0, -0.5, 0.25) * 1e-7 * grid.spacing;
        let moved: Vec<Vec3> = grid
            .positions
            .iter()
            .map(|&x| x + eps * k.dot(x).cos())
            .collect();
        let n = moved.len();
        let density: Vec<f64> = (0..n)
            .map(|a| {
                (0..n)
                    .map(|b| m * kernel.w(domain.separation(moved[a], moved[b]).length(), h))
                    .sum()
            })
            .collect();
        let d = neighbours.dynamical_matrix(kernel, k);
        let mut worst: f64 = 0.0;
        for a in 0..n {
            let mut acceleration = Vec3::ZERO;
            for b in (0..n).filter(|&b| b != a) {
                let r = domain.separation(moved[a], moved[b]);
                let dw = kernel.evaluate(r.length(), h).dw_dr;
                acceleration -= m * (1.0 / density[a] + 1.0 / density[b]) * dw * r / r.length();
            }
            let phase = k.dot(grid.positions[a]).cos();
            let predicted = -Vec3::from_array(std::array::from_fn(|i| {
                (0..3).map(|j| d[i][j] * eps[j]).sum::<f64>()
            })) * phase;
            let scale = Vec3::from_array(std::array::from_fn(|i| {
                (0..3).map(|j| d[i][j].abs() * eps[j].abs()).sum::<f64>()
            }))
            .max_element();
            worst = worst.max((acceleration - predicted).abs().max_element() / scale);
        }
        // Linear to O(eps) = 1e-7 of the spacing; round-off in the sums of
        // O(1) terms cancelling to O(eps) costs about 1e-16/1e-7.
        eprintln!("largest relative difference {worst:.2e}");
        assert!(worst < 1e-5, "largest relative difference {worst:.2e}");
    }
}
