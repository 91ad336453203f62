//! Neighbour search for SPH on a fixed grid of cells (Price 2012, §III.B,
//! design choices 1 and 3).
//!
//! * [`NeighbourGrid`] bins particles into cells no smaller than the largest
//!   search radius, so every neighbour of a particle lies in the 3x3x3 block of
//!   cells around its own. Periodic images are handled by shifting the
//!   positions of the neighbouring cells as they are read, never by copying
//!   particles.
//! * [`TrialList`]: for each cell, ONE list of candidate neighbours (their
//!   indices and image positions, stored contiguously) shared by all the
//!   particles of that cell. It is searched to a radius of the caller's choice,
//!   usually slightly larger than needed, so that the density iteration can
//!   grow h without a new search.
//! * [`brute_force`]: the O(N^2) oracle every fast path is tested against.
//!
//! A search radius of half a periodic box or more would make a particle a
//! neighbour of two images of another; that, and any non-finite input, is a
//! [`NeighbourError`], never a panic or a silently wrong list.
//!
//! ```
//! use sph_core::{Domain, Vec3};
//! use sph_neighbours::{Criterion, NeighbourGrid, brute_force};
//!
//! let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
//! // A 6^3 cubic lattice.
//! let positions: Vec<Vec3> = (0..216)
//!     .map(|i| Vec3::new((i % 6) as f64, ((i / 6) % 6) as f64, (i / 36) as f64) / 6.0 + 1.0 / 12.0)
//!     .collect();
//! let radii = vec![0.2; positions.len()];
//! let grid = NeighbourGrid::build(&domain, &positions, 0.2).unwrap();
//! let lists = grid.neighbour_lists(&radii, Criterion::Gather).unwrap();
//! // Each particle sees itself and its 6 face neighbours at distance 1/6 < 0.2.
//! assert!(lists.iter().all(|l| l.len() == 7));
//! // The grid and the brute-force oracle agree.
//! let oracle = brute_force::neighbour_lists(&domain, &positions, &radii, Criterion::Gather).unwrap();
//! let sorted = |mut l: Vec<sph_neighbours::Neighbour>| { l.sort_by_key(|n| n.index); l };
//! assert_eq!(sorted(lists[0].clone()), sorted(oracle[0].clone()));
//! ```

pub mod brute_force;
mod error;
mod grid;

pub use error::NeighbourError;
pub use grid::{NeighbourGrid, ScatterRadii, SearchCounts, TrialList};

use sph_core::Vec3;

/// One neighbour `b` of a particle `a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Index of `b` in the caller's particle arrays.
    pub index: u32,
    /// `x_a - x_b` for the periodic image of `b` nearest to `a`.
    pub separation: Vec3,
}

/// Which pairs count as neighbours, given a search radius per particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Criterion {
    /// `b` is a neighbour of `a` when `r_ab < radius_a` (the density sum, Price 2012 Eq. 5).
    #[default]
    Gather,
    /// `b` is a neighbour of `a` when `r_ab < max(radius_a, radius_b)` (the
    /// symmetric force sum, Price 2012 Eq. 6, needs both `W(h_a)` and `W(h_b)`).
    Symmetric,
}

impl Criterion {
    /// Whether a pair at squared distance `r2` is included.
    #[inline]
    pub fn includes(self, r2: f64, radius_a: f64, radius_b: f64) -> bool {
        let radius = match self {
            Criterion::Gather => radius_a,
            Criterion::Symmetric => radius_a.max(radius_b),
        };
        r2 < radius * radius
    }
}

/// Check a radius array: one finite, non-negative entry per particle.
/// Returns the largest radius.
pub(crate) fn check_radii(radii: &[f64], count: usize) -> Result<f64, NeighbourError> {
    if radii.len() != count {
        return Err(NeighbourError::LengthMismatch {
            what: "radii",
            expected: count,
            found: radii.len(),
        });
    }
    let mut largest: f64 = 0.0;
    for (index, &radius) in radii.iter().enumerate() {
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(NeighbourError::InvalidRadius { index, radius });
        }
        largest = largest.max(radius);
    }
    Ok(largest)
}
