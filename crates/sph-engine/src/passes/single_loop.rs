//! The seed paper's single global loop (Price 2012, §III.B).

use super::density::CellOutputs;
use super::*;
use crate::density_terms::HydroDensity;

/// The particles one group of the single loop can give reactions to: a
/// circular run of `len` indices from `start` (particles are in cell order,
/// so a group of consecutive cells reaches only the cells around it, not the
/// whole box). Each group's reaction buffer holds only this run: 24 bytes
/// per particle in reach instead of per particle.
#[derive(Debug, Clone, Copy)]
struct ReactionWindow {
    start: usize,
    len: usize,
}

impl ReactionWindow {
    /// The circular run of particles every cell of the group can find
    /// neighbours in (at the grid's largest radius, so it holds for any h the
    /// density iteration reaches); the whole box when that is all of them.
    fn of_group(grid: &NeighbourGrid, cells: &[usize]) -> Self {
        let n = grid.n_particles();
        match (cells.first(), cells.last()) {
            (Some(&first), Some(&last)) => grid.reachable_slots(first, last, grid.radius()).map_or(
                Self { start: 0, len: n },
                |(start, len)| Self { start, len },
            ),
            _ => Self { start: 0, len: n },
        }
    }

    /// Index of particle `i` in the buffer, if the window holds it.
    #[inline]
    fn slot(&self, i: usize, n: usize) -> Option<usize> {
        let k = self.offset_of(i, n);
        (k < self.len).then_some(k)
    }

    /// Index of particle `i` in the buffer; past its end (an index panic,
    /// never a wrong slot) when the window does not hold `i`.
    #[inline]
    fn offset_of(&self, i: usize, n: usize) -> usize {
        let k = i + n - self.start;
        if k >= n { k - n } else { k }
    }
}

/// One group's share of the single loop's outputs.
struct GroupOutputs<'a> {
    density: &'a mut [DensityResult],
    force: &'a mut [ForceResult],
    heating: Option<&'a mut [HeatingResult]>,
    alpha: &'a mut [f64],
    /// Reactions given to the particles of `window`.
    received: &'a mut [Vec3],
    window: ReactionWindow,
}

/// The seed's single global loop (Price 2012, §III.B): per cell, the density
/// of each particle on the cached trial list, then its half of every pair
/// force, kept for itself and given (as a reaction) to its neighbour.
///
/// Cells are split into `groups` of consecutive cells, one per thread, each
/// with its own buffers for the reactions it gives; the buffers are then
/// added in group order, so the result is deterministic for a given number of
/// groups but not independent of it.
pub(crate) fn single_loop<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    groups: &[Vec<usize>],
    outputs: PassOutputs<'_>,
) -> Result<(), PassFailure> {
    let DensityContext {
        grid,
        inputs,
        physics,
    } = *context;
    // Every particle gives and takes reactions: no active subset (yet).
    debug_assert!(inputs.active.is_none(), "the single loop evaluates all");
    let n = inputs.mass.len();
    let PassOutputs {
        density,
        force: force_out,
        heating,
        alpha,
        mhd: _,
        cleaning: _,
        potential_rates: _,
        euler_field: _,
    } = outputs;
    let density = split_by_lengths(density, group_lengths(grid, groups));
    let force = split_by_lengths(&mut *force_out, group_lengths(grid, groups));
    let alpha = split_by_lengths(alpha, group_lengths(grid, groups));
    let heating = split_optional(heating, group_lengths(grid, groups));
    let windows: Vec<ReactionWindow> = groups
        .par_iter()
        .map(|cells| ReactionWindow::of_group(grid, cells))
        .collect();
    // Allocated here, on the calling thread, and freed here: buffers made
    // and dropped on worker threads would be kept by their allocator arenas
    // (resident memory that no step reuses).
    let mut reactions: Vec<Vec<Vec3>> = windows.iter().map(|w| vec![Vec3::ZERO; w.len]).collect();
    let mut work: Vec<GroupOutputs<'_>> = Vec::with_capacity(groups.len());
    let slices = density.into_iter().zip(force).zip(alpha);
    for (((((density, force), alpha), heating), received), window) in
        slices.zip(heating).zip(reactions.iter_mut()).zip(&windows)
    {
        work.push(GroupOutputs {
            density,
            force,
            heating,
            alpha,
            received,
            window: *window,
        });
    }
    groups
        .par_iter()
        .zip(work)
        .map(|(cells, out)| {
            let GroupOutputs {
                density,
                force,
                mut heating,
                alpha,
                received,
                window,
            } = out;
            let mut scratch = Scratch::default();
            let hydro = HydroDensity { inputs, physics };
            // The force record of each particle of the cell, made by the
            // density module as the particle converges and read at once.
            let mut records = Vec::new();
            let first = cells.first().map_or(0, |&c| grid.cell_range(c).start);
            let mut offset = 0;
            for &cell in cells {
                let len = grid.cell_range(cell).len();
                records.clear();
                records.resize(len, ForceParticle::default());
                let outputs = CellOutputs {
                    density: &mut density[offset..offset + len],
                    records: &mut records,
                    terms: &mut &mut alpha[offset..offset + len],
                };
                density_cell(
                    kernel,
                    context,
                    &hydro,
                    cell,
                    &mut scratch,
                    outputs,
                    |a, d, p_a, local| {
                        let slot = a - first;
                        let m_a = inputs.mass[a];
                        let mut result = ForceResult {
                            signal_speed: p_a.sound_speed,
                            ..ForceResult::default()
                        };
                        let mut heat = HeatingResult::default();
                        for nb in local {
                            if nb.r == 0.0 {
                                continue;
                            }
                            let b = nb.index as usize;
                            let r_hat = nb.separation / nb.r;
                            let v_dot_r = (p_a.velocity - inputs.velocity.at(b)).dot(r_hat);
                            let half =
                                half_pair(p_a, v_dot_r, kernel.dw_dr(nb.r, d.h), physics.force);
                            let m_b = inputs.mass[b];
                            result.acceleration -= (m_b * half.momentum) * r_hat;
                            received[window.offset_of(b, n)] += (m_a * half.momentum) * r_hat;
                            heat.du_pdv += m_b * half.du_pdv;
                            heat.du_viscous += m_b * half.du_viscous;
                            result.signal_speed = result.signal_speed.max(half.signal_speed);
                        }
                        force[slot] = result;
                        if let Some(h) = heating.as_deref_mut() {
                            h[slot] = heat;
                        }
                    },
                )?;
                offset += len;
            }
            Ok(())
        })
        .collect::<Result<(), PassFailure>>()?;
    // Reactions, added in group order for every particle.
    force_out
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, result)| {
            for (window, received) in windows.iter().zip(reactions.iter()) {
                if let Some(k) = window.slot(i, n) {
                    result.acceleration += received[k];
                }
            }
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::passes::test_support::lattice_grid;

    /// Every candidate any cell of a group can meet (at the grid's largest
    /// radius) falls inside the group's reaction window, and the window is
    /// smaller than the box when the box is many cells across (else the
    /// test could pass with whole-box windows).
    #[test]
    fn reaction_windows_hold_every_neighbour_of_their_group() {
        for (side, cell_size, radius) in [(24, 0.1, 0.1), (24, 0.06, 0.13), (10, 0.3, 0.3)] {
            let grid = lattice_grid(side, cell_size, radius);
            let n = grid.n_particles();
            let cells = grid.occupied_cells();
            let per_group = cells.len().div_ceil(crate::MIN_SINGLE_LOOP_GROUPS);
            let mut trial = TrialList::new();
            let mut smaller = false;
            for group in cells.chunks(per_group) {
                let window = ReactionWindow::of_group(&grid, group);
                smaller |= window.len < n;
                for &cell in group {
                    grid.trial_list(cell, grid.radius(), None, &mut trial)
                        .unwrap();
                    for &b in &trial.index {
                        assert!(
                            window.slot(b as usize, n).is_some(),
                            "particle {b} (a candidate of cell {cell}) is outside the window \
                             {window:?} of {n} (side {side}, cells {cell_size}, radius {radius})"
                        );
                    }
                }
            }
            if side == 24 {
                assert!(smaller, "every window is the whole box at side {side}");
            }
        }
    }
}
