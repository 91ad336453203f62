//! The gravitational field of the particles at the particles: by the tree
//! ([`tree_field`]) and by direct summation ([`direct_field`], the oracle),
//! both through the same pair terms ([`PairTerms`]).
//!
//! Every pair within the tree's near lists, and every pair of the direct
//! sum, is PM07's (Price & Monaghan 2007) energy-conserving softened pair,
//! Eq. 27:
//!
//! ```text
//! a_a = -G sum_b m_b (phi'_ab(h_a) + phi'_ab(h_b))/2 r_hat_ab
//!       -G/2 sum_b m_b (zeta_a/Omega_a grad_a W_ab(h_a) + zeta_b/Omega_b grad_a W_ab(h_b))
//! zeta_a = (dh_a/drho_a) sum_b m_b d phi_ab(h_a)/dh_a,   dh/drho = -h/(3 rho)   (Eq. 26)
//! Phi_a = G sum_b m_b (phi_ab(h_a) + phi_ab(h_b))/2,     E_pot = 1/2 sum_a m_a Phi_a
//! ```
//!
//! The sums include b = a (phi(0, h) is the self-energy of a's own kernel;
//! it has a d phi/dh), as the Lagrangian E_pot = G/2 sum_a sum_b m_a m_b
//! phi_ab that the equations come from does; then the acceleration is
//! -grad_a E_pot / m_a exactly, with h_a(x) from the density (the tests
//! check it by finite differences). The pair terms are antisymmetric, so
//! the direct sum conserves linear momentum to round-off. Nodes the tree
//! takes whole are unsoftened (the walk's criterion) and contribute their
//! monopole and quadrupole, evaluated at each particle.

use crate::softening::Softening;
use crate::tree::{GravityTree, quadrupole_times};
use rayon::prelude::*;
use sph_core::Vec3;
use sph_kernels::Kernel;

/// The particles as gravity sees them.
#[derive(Debug, Clone, Copy)]
pub struct GravitySources<'a> {
    /// Positions.
    pub position: &'a [Vec3],
    /// Masses.
    pub mass: &'a [f64],
    /// Smoothing lengths: the softening lengths.
    pub smoothing_length: &'a [f64],
    /// zeta/Omega of every particle for PM07's grad-h term
    /// ([`zeta_over_omega`]); `None` leaves the term out (the softening is
    /// then not energy-conserving with adaptive h: a negative control).
    pub zeta_over_omega: Option<&'a [f64]>,
}

/// The field at the target particles: acceleration and specific potential
/// Phi (G included), in the particles' order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GravityField {
    /// Acceleration of each particle (zero for one that was not a target).
    pub acceleration: Vec<Vec3>,
    /// Phi_a = G sum_b m_b phi_ab (zero for one that was not a target).
    pub potential: Vec<f64>,
}

impl GravityField {
    /// E_pot = 1/2 sum m_a Phi_a over the particles (every one a target).
    pub fn potential_energy(&self, mass: &[f64]) -> f64 {
        0.5 * self
            .potential
            .iter()
            .zip(mass)
            .map(|(p, m)| p * m)
            .sum::<f64>()
    }
}

/// One pair's terms: the softening, the kernel for the grad-h term, the
/// constant G.
#[derive(Debug, Clone, Copy)]
pub struct PairTerms<'s, K> {
    /// The kernel's softening tables.
    pub softening: &'s Softening,
    /// The kernel (its gradient in the grad-h term).
    pub kernel: K,
}

impl<K: Kernel> PairTerms<'_, K> {
    /// Add b's terms (`dx = x_a - x_b`, `r = |dx|`) to a's acceleration and
    /// potential (without G). `zeta` is (zeta_a/Omega_a, zeta_b/Omega_b)
    /// when the grad-h term is on.
    #[inline]
    pub fn add(
        &self,
        dx: Vec3,
        (h_a, h_b): (f64, f64),
        m_b: f64,
        zeta: Option<(f64, f64)>,
        acceleration: &mut Vec3,
        potential: &mut f64,
    ) {
        let r2 = dx.length_squared();
        let reach = self.softening.radius() * h_a.max(h_b);
        if r2 >= reach * reach {
            // Beyond both kernels: a point mass (most pairs of the near lists).
            let inv_r = 1.0 / r2.sqrt();
            *acceleration -= dx * (m_b * inv_r * inv_r * inv_r);
            *potential -= m_b * inv_r;
            return;
        }
        let r = r2.sqrt();
        let (g, phi) = self.softening.pair(r, h_a, h_b);
        *acceleration -= dx * (m_b * g);
        *potential += m_b * phi;
        if let Some((za, zb)) = zeta
            && r > 0.0
        {
            let dw = za * self.kernel.dw_dr(r, h_a) + zb * self.kernel.dw_dr(r, h_b);
            *acceleration -= dx * (0.5 * m_b * dw / r);
        }
    }
}

/// zeta_a/Omega_a of every particle (PM07 Eq. 26, b = a included), from the
/// tree's neighbour search within the kernel, the densities and Omega
/// (the density pass's grad-h factor).
pub fn zeta_over_omega(
    softening: &Softening,
    tree: &GravityTree,
    density: &[f64],
    omega: &[f64],
) -> Vec<f64> {
    let radius = softening.radius();
    let per_leaf: Vec<Vec<f64>> = tree
        .leaves
        .par_iter()
        .map_init(Vec::new, |candidates, &leaf| {
            let node = tree.nodes[leaf as usize];
            tree.leaves_within(node.com, node.bmax, radius * node.hmax, candidates);
            (node.start as usize..node.end as usize)
                .map(|k| {
                    let (x, h) = (tree.position[k], tree.smoothing_length[k]);
                    let mut sum = 0.0;
                    for &c in candidates.iter() {
                        let c = tree.nodes[c as usize];
                        for j in c.start as usize..c.end as usize {
                            let r = (x - tree.position[j]).length();
                            if r < radius * h {
                                sum += tree.mass[j] * softening.potential_dh(r, h);
                            }
                        }
                    }
                    let i = tree.order[k] as usize;
                    let dh_drho = -h / (3.0 * density[i]);
                    dh_drho * sum / omega[i]
                })
                .collect()
        })
        .collect();
    scatter(tree, per_leaf.into_iter().flatten())
}

/// Put values in tree order back into particle order.
fn scatter<T: Copy + Default>(tree: &GravityTree, values: impl Iterator<Item = T>) -> Vec<T> {
    let mut out = vec![T::default(); tree.order.len()];
    for (k, v) in values.enumerate() {
        out[tree.order[k] as usize] = v;
    }
    out
}

/// How the tree takes a far node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Multipoles {
    /// Mass at the centre of mass only.
    Monopole,
    /// Monopole and traceless quadrupole (the dipole vanishes about the
    /// centre of mass).
    Quadrupole,
}

/// The field of every particle by the tree, at `targets` (all when
/// `None`), times `constant` (G). For a given tree the result does not
/// depend on the thread count: each particle sums its own terms in walk
/// order.
pub fn tree_field<K: Kernel>(
    terms: PairTerms<'_, K>,
    tree: &GravityTree,
    sources: &GravitySources<'_>,
    targets: Option<&[bool]>,
    (theta, multipoles, constant): (f64, Multipoles, f64),
) -> GravityField {
    let radius = terms.softening.radius();
    let zeta_tree: Option<Vec<f64>> = sources
        .zeta_over_omega
        .map(|z| tree.order.iter().map(|&i| z[i as usize]).collect());
    let is_target = |k: usize| targets.is_none_or(|t| t[tree.order[k] as usize]);
    let per_leaf: Vec<Vec<(Vec3, f64)>> = tree
        .leaves
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(far, near), &leaf| {
                let node = tree.nodes[leaf as usize];
                let range = node.start as usize..node.end as usize;
                if !range.clone().any(is_target) {
                    return vec![(Vec3::ZERO, 0.0); range.len()];
                }
                tree.interaction_lists(leaf as usize, theta, radius, far, near);
                range
                    .map(|k| {
                        if !is_target(k) {
                            return (Vec3::ZERO, 0.0);
                        }
                        let (x, h) = (tree.position[k], tree.smoothing_length[k]);
                        let (mut a, mut phi) = (Vec3::ZERO, 0.0);
                        for &n in near.iter() {
                            let n = tree.nodes[n as usize];
                            for j in n.start as usize..n.end as usize {
                                let zeta = zeta_tree.as_ref().map(|z| (z[k], z[j]));
                                terms.add(
                                    x - tree.position[j],
                                    (h, tree.smoothing_length[j]),
                                    tree.mass[j],
                                    zeta,
                                    &mut a,
                                    &mut phi,
                                );
                            }
                        }
                        for &n in far.iter() {
                            let n = &tree.nodes[n as usize];
                            let d = x - n.com;
                            let r2 = d.length_squared();
                            let inv_r = 1.0 / r2.sqrt();
                            let inv_r3 = inv_r * inv_r * inv_r;
                            a -= d * (n.mass * inv_r3);
                            phi -= n.mass * inv_r;
                            if multipoles == Multipoles::Quadrupole {
                                let qd = quadrupole_times(&n.quadrupole, d);
                                let dqd = d.dot(qd);
                                let inv_r5 = inv_r3 * inv_r * inv_r;
                                a += qd * inv_r5 - d * (2.5 * dqd * inv_r5 * inv_r * inv_r);
                                phi -= 0.5 * dqd * inv_r5;
                            }
                        }
                        (a * constant, phi * constant)
                    })
                    .collect()
            },
        )
        .collect();
    let (acceleration, potential) = scatter(tree, per_leaf.into_iter().flatten())
        .into_iter()
        .unzip();
    GravityField {
        acceleration,
        potential,
    }
}

/// The field by direct summation over every pair (O(N^2)): the oracle of
/// the tree, with the same pair terms, times `constant` (G).
pub fn direct_field<K: Kernel>(
    terms: PairTerms<'_, K>,
    sources: &GravitySources<'_>,
    constant: f64,
) -> GravityField {
    let (x, m, h) = (sources.position, sources.mass, sources.smoothing_length);
    let (acceleration, potential) = (0..x.len())
        .into_par_iter()
        .map(|i| {
            let (mut a, mut phi) = (Vec3::ZERO, 0.0);
            for j in 0..x.len() {
                let zeta = sources.zeta_over_omega.map(|z| (z[i], z[j]));
                terms.add(x[i] - x[j], (h[i], h[j]), m[j], zeta, &mut a, &mut phi);
            }
            (a * constant, phi * constant)
        })
        .unzip();
    GravityField {
        acceleration,
        potential,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_kernels::CubicM4;

    /// A clump seen from afar: the monopole's error falls as (s/d)^2, the
    /// quadrupole's as (s/d)^3.
    #[test]
    fn the_quadrupole_error_falls_one_order_faster() {
        let mut rng = sph_core::rng::Xoshiro256StarStar::seed_from_u64(3);
        let n = 40;
        let mut x: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.next_f64() * 2.0, rng.next_f64(), rng.next_f64() * 0.5) * 0.1)
            .collect();
        let mut m: Vec<f64> = (0..n).map(|_| 0.5 + rng.next_f64()).collect();
        let softening = Softening::for_kernel(CubicM4);
        let terms = PairTerms {
            softening: &softening,
            kernel: CubicM4,
        };
        let mut errors = Vec::new();
        for d in [2.0, 4.0, 8.0] {
            // A test particle of negligible mass at distance d along (1, 0.7, 0.3).
            x.push(Vec3::new(1.0, 0.7, 0.3).normalize() * d);
            m.push(1e-30);
            let h = vec![1e-4; x.len()];
            let sources = GravitySources {
                position: &x,
                mass: &m,
                smoothing_length: &h,
                zeta_over_omega: None,
            };
            let tree = GravityTree::build(&x, &m, &h);
            let target: Vec<bool> = (0..x.len()).map(|i| i == n).collect();
            let exact = direct_field(terms, &sources, 1.0).acceleration[n];
            let mut row = Vec::new();
            for multipoles in [Multipoles::Monopole, Multipoles::Quadrupole] {
                let a = tree_field(
                    terms,
                    &tree,
                    &sources,
                    Some(&target),
                    (1.0, multipoles, 1.0),
                )
                .acceleration[n];
                row.push((a - exact).length() / exact.length());
            }
            errors.push(row);
            x.pop();
            m.pop();
        }
        for k in 0..2 {
            let (mono, quad) = (
                errors[k][0] / errors[k + 1][0],
                errors[k][1] / errors[k + 1][1],
            );
            assert!(
                mono > 3.0 && mono < 5.0,
                "monopole error ratio {mono} ({errors:?})"
            );
            assert!(
                quad > 6.0 && quad < 10.0,
                "quadrupole error ratio {quad} ({errors:?})"
            );
        }
    }
}
