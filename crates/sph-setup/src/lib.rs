//! Initial conditions for phantom-rs.
//!
//! This first part holds the particle lattices every problem starts from:
//! a cubic lattice, a face-centred-cubic (close-packed) one and PHANTOM's
//! hexagonal close packing with rows along x, all placed so
//! that the periodic tiling is seamless (no pair of particles across a
//! periodic face is closer than inside the box), and a seeded random
//! perturbation that turns either into a glass-like, irregular distribution.
//! The standard problems are built on them: a generic [`ShockTube`] (of which
//! Sod and Brio-Wu are presets), the [`Sedov`] blast wave (with
//! [`sedov_xi0`], its similarity constant for any gamma), the
//! [`KelvinHelmholtz`] shear layer and a [`Uniform`] gas; and the magnetised
//! [`AlfvenWave`], [`TensileTest`], [`OrszagTang`], [`MhdRotor`],
//! [`DivbAdvection`] and [`FieldLoop`]; the self-gravitating [`Sphere`]s
//! (uniform, Evrard's 1/r, the n = 1 polytrope, Plummer's), Boss &
//! Bodenheimer's [`RotatingCloud`] and the [`MagnetisedCollapse`] of the
//! seed's Fig. 1; each returns [`InitialConditions`]
//! ([`with_planar_potentials`] adds Euler potentials to a planar field).
//! [`riemann`] is the exact ideal-gas Riemann solver (Toro 2009 ch. 4) the
//! shock tubes size their slab with, and the tests measure against.
//! Each builder's `validate` holds its parameters' rules (its `build` calls
//! it first); [`Problem`] is a scene's `[problem]` table (serde, one variant
//! per problem, each key with its default), checked and built through those
//! builders with the physics of the rest of the scene ([`SetupPhysics`]).
//!
//! ```
//! use sph_core::Domain;
//! use sph_setup::{LatticeKind, lattice};
//!
//! let domain = Domain::periodic_cube(-0.5, 0.5).unwrap();
//! let cubic = lattice(&domain, LatticeKind::Cubic, 16).unwrap();
//! assert_eq!(cubic.positions.len(), 16 * 16 * 16);
//! assert!((cubic.spacing - 1.0 / 16.0).abs() < 1e-15);
//!
//! // Close-packed: 4 particles per cubic cell, 8 cells across.
//! let fcc = lattice(&domain, LatticeKind::ClosePacked, 8).unwrap();
//! assert_eq!(fcc.positions.len(), 4 * 8 * 8 * 8);
//!
//! // A problem as a scene names it, built with the scene's physics.
//! use sph_setup::{Problem, SetupPhysics};
//! let problem = Problem::OrszagTang { cells: 8, layers: 4 };
//! let physics = SetupPhysics {
//!     kernel: sph_kernels::KernelChoice::QuinticM6,
//!     hfact: 1.0,
//!     gamma: 5.0 / 3.0,
//!     evolves_energy: true,
//!     duration: 1.0,
//! };
//! problem.validate(&physics).unwrap();
//! assert_eq!(problem.build(&physics).unwrap().particles.len(), 8 * 8 * 4);
//! let too_coarse = Problem::OrszagTang { cells: 4, layers: 4 };
//! assert!(too_coarse.validate(&physics).is_err());
//! ```

mod mhd;
mod problems;
pub mod riemann;
mod rotating_cloud;
mod sedov;
mod spec;
mod sphere_in_box;
mod spheres;
pub use mhd::{
    AlfvenWave, DivbAdvection, FieldLoop, MhdRotor, OrszagTang, TensileTest, with_planar_potentials,
};
pub use problems::{
    Blast, FluidState, InitialConditions, KelvinHelmholtz, Sedov, ShockTube, Uniform,
    with_uniform_field,
};
pub use rotating_cloud::RotatingCloud;
pub use sedov::sedov_xi0;
pub use spec::{PlanarPotential, Problem, SetupPhysics, SideState};
pub use sphere_in_box::{MagnetisedCollapse, critical_mass_to_flux};
pub use spheres::{RadialProfile, Sphere};

use serde::{Deserialize, Serialize};
use sph_core::rng::Xoshiro256StarStar;
use sph_core::{Axis, Domain, Vec3};
use thiserror::Error;

/// Errors in setting up initial conditions; each names the parameter.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SetupError {
    /// A parameter outside its valid range.
    #[error("invalid `{parameter}`: {reason}")]
    InvalidParameter {
        /// Parameter name.
        parameter: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// The arrangement of particles in a lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LatticeKind {
    /// Simple cubic: one particle per cell.
    #[default]
    Cubic,
    /// Face-centred cubic (close-packed): four particles per cubic cell,
    /// the (100) planes normal to x.
    ClosePacked,
    /// Hexagonal close-packed with its rows of nearest neighbours along x,
    /// ABAB layers stacked in z: PHANTOM's `closepacked` lattice
    /// (`set_unifdis`). The cell is orthorhombic, a x sqrt(3) a x
    /// 2 sqrt(2/3) a for nearest-neighbour distance a, with four particles.
    Hexagonal,
}

impl LatticeKind {
    /// Particle positions within one cell, as fractions of the cell's edges.
    /// The offsets keep every particle off the cell faces, so periodic images
    /// tile without overlap.
    pub fn basis(self) -> &'static [Vec3] {
        const CUBIC: [Vec3; 1] = [Vec3::new(0.5, 0.5, 0.5)];
        const CLOSE_PACKED: [Vec3; 4] = [
            Vec3::new(0.25, 0.25, 0.25),
            Vec3::new(0.75, 0.75, 0.25),
            Vec3::new(0.75, 0.25, 0.75),
            Vec3::new(0.25, 0.75, 0.75),
        ];
        // A layer (z = 1/4): (0, 0) and (a/2, sqrt(3) a/2); B layer
        // (z = 3/4): (a/2, sqrt(3) a/6) and (0, 2 sqrt(3) a/3); all shifted
        // by (a/4, sqrt(3) a/12) off the faces.
        const HEXAGONAL: [Vec3; 4] = [
            Vec3::new(0.25, 1.0 / 12.0, 0.25),
            Vec3::new(0.75, 7.0 / 12.0, 0.25),
            Vec3::new(0.75, 3.0 / 12.0, 0.75),
            Vec3::new(0.25, 9.0 / 12.0, 0.75),
        ];
        match self {
            LatticeKind::Cubic => &CUBIC,
            LatticeKind::ClosePacked => &CLOSE_PACKED,
            LatticeKind::Hexagonal => &HEXAGONAL,
        }
    }

    /// The cell's edges in units of its x edge: (1, 1, 1) for the cubic
    /// cells, (1, sqrt(3), 2 sqrt(2/3)) for the hexagonal one.
    pub fn cell_shape(self) -> Vec3 {
        match self {
            LatticeKind::Cubic | LatticeKind::ClosePacked => Vec3::ONE,
            LatticeKind::Hexagonal => Vec3::new(1.0, 3f64.sqrt(), 2.0 * (2.0f64 / 3.0).sqrt()),
        }
    }
}

/// Particle positions on a lattice, with the mean inter-particle spacing.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// Positions, all inside the domain.
    pub positions: Vec<Vec3>,
    /// Mean spacing (volume per particle)^(1/3); h = hfact * spacing for equal masses.
    pub spacing: f64,
}

/// A lattice filling the (finite) domain, with `cells_along_x` cells along x.
///
/// Along y and z the number of cells is chosen so that the cells have the
/// lattice's own shape ([`LatticeKind::cell_shape`]); the domain's y and z
/// lengths must therefore be whole multiples of the cell's edges (to 1e-9
/// relative), or the error says which axis does not fit.
pub fn lattice(
    domain: &Domain,
    kind: LatticeKind,
    cells_along_x: usize,
) -> Result<Lattice, SetupError> {
    if cells_along_x == 0 {
        return Err(SetupError::InvalidParameter {
            parameter: "cells_along_x",
            reason: "must be at least 1".into(),
        });
    }
    let lengths = domain.lengths();
    if !lengths.is_finite() {
        return Err(SetupError::InvalidParameter {
            parameter: "domain",
            reason: "a lattice needs finite bounds on every axis".into(),
        });
    }
    let cell = kind.cell_shape() * (lengths.x / cells_along_x as f64);
    let mut cells = [cells_along_x; 3];
    for axis in [Axis::Y, Axis::Z] {
        let i = axis.index();
        let count = (lengths[i] / cell[i]).round();
        if count < 1.0 || (count * cell[i] - lengths[i]).abs() > 1e-9 * lengths[i] {
            return Err(SetupError::InvalidParameter {
                parameter: "domain",
                reason: format!(
                    "the {} length {} is not a whole number of lattice cells of size {}",
                    axis.name(),
                    lengths[i],
                    cell[i]
                ),
            });
        }
        cells[i] = count as usize;
    }
    let basis = kind.basis();
    let min = domain.min();
    let mut positions = Vec::with_capacity(cells.iter().product::<usize>() * basis.len());
    for k in 0..cells[2] {
        for j in 0..cells[1] {
            for i in 0..cells[0] {
                let corner = Vec3::new(i as f64, j as f64, k as f64);
                for b in basis {
                    positions.push(min + (corner + *b) * cell);
                }
            }
        }
    }
    let spacing = (cell.x * cell.y * cell.z / basis.len() as f64).cbrt();
    Ok(Lattice { positions, spacing })
}

/// Displace every particle by an independent uniform random offset of up to
/// `amplitude` (in length units) per axis, then wrap into the domain: a
/// glass-like irregular distribution for tests and benchmarks. The same seed
/// gives the same positions on every machine.
pub fn perturb(positions: &mut [Vec3], domain: &Domain, amplitude: f64, seed: u64) {
    let mut rng = Xoshiro256StarStar::seed_from_u64(seed);
    for x in positions.iter_mut() {
        let offset = Vec3::new(
            rng.uniform(-amplitude, amplitude),
            rng.uniform(-amplitude, amplitude),
            rng.uniform(-amplitude, amplitude),
        );
        *x = domain.wrap(*x + offset);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_neighbours::{Criterion, NeighbourGrid};

    /// The smallest separation between any two particles, periodic images included.
    fn closest_pair(domain: &Domain, positions: &[Vec3], radius: f64) -> f64 {
        let grid = NeighbourGrid::build(domain, positions, radius).unwrap();
        let lists = grid
            .neighbour_lists(&vec![radius; positions.len()], Criterion::Gather)
            .unwrap();
        lists
            .iter()
            .flatten()
            .map(|n| n.separation.length())
            .filter(|&r| r > 0.0)
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn periodic_tiling_is_seamless() {
        let domain =
            Domain::periodic(Vec3::new(-0.5, 0.0, 0.0), Vec3::new(0.5, 0.25, 0.5)).unwrap();
        let cubic = lattice(&domain, LatticeKind::Cubic, 12).unwrap();
        assert_eq!(cubic.positions.len(), 12 * 3 * 6);
        let dx = 1.0 / 12.0;
        assert!((closest_pair(&domain, &cubic.positions, 0.12) - dx).abs() < 1e-12);
        let fcc = lattice(&domain, LatticeKind::ClosePacked, 8).unwrap();
        // Nearest-neighbour distance of fcc: cell / sqrt(2), across faces too.
        let nn = closest_pair(&domain, &fcc.positions, 0.12);
        assert!((nn - 0.125 / 2f64.sqrt()).abs() < 1e-12, "{nn}");
        assert!((fcc.spacing.powi(3) * fcc.positions.len() as f64 - domain.volume()).abs() < 1e-12);
        for x in fcc.positions.iter().chain(&cubic.positions) {
            assert_eq!(domain.wrap(*x), *x);
        }
    }

    #[test]
    fn hexagonal_lattice_is_close_packed() {
        let shape = LatticeKind::Hexagonal.cell_shape();
        let a = 0.1;
        let domain = Domain::periodic(Vec3::ZERO, shape * Vec3::new(0.8, 0.6, 0.4)).unwrap();
        let hcp = lattice(&domain, LatticeKind::Hexagonal, 8).unwrap();
        assert_eq!(hcp.positions.len(), 4 * 8 * 6 * 4);
        // Twelve nearest neighbours at a, across the periodic faces too.
        let grid = NeighbourGrid::build(&domain, &hcp.positions, 1.01 * a).unwrap();
        let lists = grid
            .neighbour_lists(&vec![1.01 * a; hcp.positions.len()], Criterion::Gather)
            .unwrap();
        for list in &lists {
            let near: Vec<f64> = list
                .iter()
                .map(|n| n.separation.length())
                .filter(|&r| r > 0.0)
                .collect();
            assert_eq!(near.len(), 12);
            assert!(near.iter().all(|r| (r - a).abs() < 1e-12), "{near:?}");
        }
        // The same volume per particle as a close-packed fcc lattice.
        let volume = hcp.spacing.powi(3);
        assert!((volume - a.powi(3) / 2f64.sqrt()).abs() < 1e-15, "{volume}");
    }

    #[test]
    fn bad_parameters_are_named() {
        let domain = Domain::periodic(Vec3::ZERO, Vec3::new(1.0, 0.3, 1.0)).unwrap();
        let err = lattice(&domain, LatticeKind::Cubic, 8).unwrap_err();
        assert!(err.to_string().contains("the y length"), "{err}");
        assert!(lattice(&domain, LatticeKind::Cubic, 0).is_err());
        assert!(lattice(&Domain::open(), LatticeKind::Cubic, 4).is_err());
    }

    #[test]
    fn perturbation_is_seeded() {
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let base = lattice(&domain, LatticeKind::Cubic, 6).unwrap().positions;
        let (mut a, mut b) = (base.clone(), base.clone());
        perturb(&mut a, &domain, 0.05, 3);
        perturb(&mut b, &domain, 0.05, 3);
        assert_eq!(a, b);
        let moved = a
            .iter()
            .zip(&base)
            .map(|(p, q)| domain.separation(*p, *q).abs().max_element());
        assert!(moved.clone().all(|d| d <= 0.05) && moved.clone().any(|d| d > 0.01));
    }
}
