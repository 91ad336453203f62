//! The O(N^2) neighbour oracle: every pair, every periodic image, no grid.
//!
//! It is deliberately naive so that it is obviously right; the fast grid is
//! tested against it. Separations are formed exactly as the grid forms them
//! (wrapped position of `a` minus the shifted wrapped position of `b`), so the
//! two agree bit for bit, not just to a tolerance.

use crate::{Criterion, Neighbour, NeighbourError, check_radii, grid::check_box};
use sph_core::{Domain, Vec3};

/// The neighbour list of every particle (self included), each sorted by index.
pub fn neighbour_lists(
    domain: &Domain,
    positions: &[Vec3],
    radii: &[f64],
    criterion: Criterion,
) -> Result<Vec<Vec<Neighbour>>, NeighbourError> {
    let largest = check_radii(radii, positions.len())?;
    check_box(domain, largest)?;
    if let Some(index) = positions.iter().position(|x| !x.is_finite()) {
        let x = positions[index];
        return Err(NeighbourError::NonFinitePosition {
            index,
            x: x.x,
            y: x.y,
            z: x.z,
        });
    }
    let wrapped: Vec<Vec3> = positions.iter().map(|&x| domain.wrap(x)).collect();
    let lengths = domain.lengths();
    let shifts: [Vec<f64>; 3] = std::array::from_fn(|i| {
        if domain.is_periodic(sph_core::Axis::ALL[i]) {
            vec![-lengths[i], 0.0, lengths[i]]
        } else {
            vec![0.0]
        }
    });
    Ok(wrapped
        .iter()
        .enumerate()
        .map(|(a, &xa)| {
            let mut list = Vec::new();
            for (b, &xb) in wrapped.iter().enumerate() {
                // Nearest image of b, axis by axis.
                let mut shift = Vec3::ZERO;
                for i in 0..3 {
                    let mut best = f64::INFINITY;
                    for &s in &shifts[i] {
                        let d = (xa[i] - (xb[i] + s)).abs();
                        if d < best {
                            best = d;
                            shift[i] = s;
                        }
                    }
                }
                let dx = xa - (xb + shift);
                if criterion.includes(dx.length_squared(), radii[a], radii[b]) {
                    list.push(Neighbour {
                        index: b as u32,
                        separation: dx,
                    });
                }
            }
            list
        })
        .collect())
}
