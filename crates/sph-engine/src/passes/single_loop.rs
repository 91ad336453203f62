//! The seed paper's single global loop (Price 2012, §III.B).

use super::density::CellOutputs;
use super::*;
use crate::density_terms::HydroDensity;
use crate::half_terms::{Accumulate, Half, HalfShares, HalfTerms, HydroOnly, MhdHalves, MhdWhole};

/// The particles one group of the single loop can give reactions to: a
/// circular run of `len` indices from `start` (particles are in cell order,
/// so a group of consecutive cells reaches only the cells around it, not the
/// whole box). Each group's reaction buffer holds only this run less the
/// group's own particles ([`Halo`]): 24 bytes (64 with MHD) per particle in
/// reach instead of per particle.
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

/// A group's reaction buffer: its window without the group's own
/// particles (`own_start..own_start + own_len`, a contiguous part of the
/// window), which take their reactions straight into their outputs.
#[derive(Debug, Clone, Copy)]
struct Halo {
    window: ReactionWindow,
    own_start: usize,
    own_len: usize,
    /// The own particles' offset in the window.
    own_offset: usize,
}

impl Halo {
    fn new(window: ReactionWindow, own_start: usize, own_len: usize, n: usize) -> Self {
        let own_offset = if own_len == 0 {
            0
        } else {
            window.offset_of(own_start, n)
        };
        Self {
            window,
            own_start,
            own_len,
            own_offset,
        }
    }

    /// Buffer length: the window's particles not in the group.
    fn len(&self) -> usize {
        self.window.len - self.own_len
    }

    /// The group's own slot of particle `b`, if it is one of them.
    #[inline]
    fn own_slot(&self, b: usize) -> Option<usize> {
        b.checked_sub(self.own_start).filter(|&s| s < self.own_len)
    }

    /// Index in the buffer of `b`, not one of the group's own (past its end,
    /// an index panic, when the window does not hold it).
    #[inline]
    fn index_of(&self, b: usize, n: usize) -> usize {
        let k = self.window.offset_of(b, n);
        if k < self.own_offset {
            k
        } else {
            k - self.own_len
        }
    }

    /// Index in the buffer of particle `i`, if the buffer holds it.
    #[inline]
    fn slot(&self, i: usize, n: usize) -> Option<usize> {
        if self.own_slot(i).is_some() {
            return None;
        }
        self.window.slot(i, n).map(|_| self.index_of(i, n))
    }
}

/// Particles per task of the pass that adds the reactions.
const RECEIVE_CHUNK: usize = 4096;

/// One group's share of the single loop's outputs.
struct GroupOutputs<'a, 'o, T: HalfTerms> {
    density: &'a mut [DensityResult],
    force: &'a mut [ForceResult],
    heating: Option<&'a mut [HeatingResult]>,
    alpha: &'a mut [f64],
    /// The further modules' outputs.
    terms: T::Out<'o>,
    /// What each particle of the group needs to complete what it receives.
    scales: &'a mut [T::Scale],
    /// Reactions given to the particles of `halo`.
    received: &'a mut [Vec3],
    received_terms: &'a mut [T::Reaction],
    halo: Halo,
}

/// The seed's single global loop (Price 2012, §III.B): per cell, the density
/// of each particle on the cached trial list, then its half of every pair
/// force, kept for itself and given (as a reaction) to its neighbour; with
/// MHD (evolving B), the MHD halves too ([`MhdHalves`]).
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
    let PassOutputs {
        density,
        force,
        heating,
        alpha,
        mhd,
        cleaning,
        potential_rates: _,
        euler_field: _,
        gravity_zeta,
    } = outputs;
    debug_assert!(
        gravity_zeta.is_none(),
        "Physics::single_loop_refusal: self-gravity's zeta comes from the two-pass density pass"
    );
    let common = CommonOutputs {
        density,
        force,
        heating,
        alpha,
    };
    let inputs = context.inputs;
    let (Some(magnetic), Some(fields)) = (inputs.magnetic, mhd) else {
        return loop_with(kernel, context, groups, common, &HydroOnly, ());
    };
    // B of every particle at the evaluation, from the rates the loop is
    // about to overwrite.
    debug_assert_eq!(
        magnetic.params.variable,
        sph_core::MagneticVariable::Field,
        "Physics::single_loop_refusal: a half reads the neighbour's B before its density"
    );
    let fixed = inputs.fixed;
    let field: Vec<Vec3> = (0..inputs.mass.len())
        .into_par_iter()
        .map(|a| {
            let rate = fields.evolved_rate[a];
            magnetic.predicted_evolved(a, rate, fixed.is_some_and(|f| f[a]))
        })
        .collect();
    let terms = MhdHalves {
        magnetic,
        field: &field,
        fixed,
    };
    let whole = MhdWhole {
        fields,
        psi_rates: cleaning,
    };
    loop_with(kernel, context, groups, common, &terms, whole)
}

/// The outputs every form of the loop writes.
struct CommonOutputs<'a> {
    density: &'a mut [DensityResult],
    force: &'a mut [ForceResult],
    heating: Option<&'a mut [HeatingResult]>,
    alpha: &'a mut [f64],
}

/// The single loop, once for any further modules `T`.
fn loop_with<K: Kernel, T: HalfTerms>(
    kernel: K,
    context: &DensityContext<'_>,
    groups: &[Vec<usize>],
    common: CommonOutputs<'_>,
    terms: &T,
    mut whole: T::Whole<'_>,
) -> Result<(), PassFailure> {
    let DensityContext {
        grid,
        inputs,
        physics,
    } = *context;
    // Every particle gives and takes reactions: no active subset (yet).
    debug_assert!(inputs.active.is_none(), "the single loop evaluates all");
    let n = inputs.mass.len();
    let CommonOutputs {
        density,
        force: force_out,
        mut heating,
        alpha,
    } = common;
    let lengths: Vec<usize> = group_lengths(grid, groups).collect();
    // With direct reactions, a particle's output slots gather what its own
    // group gives it before it finishes: they start at zero.
    let direct = T::DIRECT_OWN_REACTIONS;
    if direct {
        force_out.fill(ForceResult::default());
        if let Some(h) = heating.as_deref_mut() {
            h.fill(HeatingResult::default());
        }
        T::clear(&mut whole);
    }
    let density = split_by_lengths(density, lengths.iter().copied());
    let force = split_by_lengths(&mut *force_out, lengths.iter().copied());
    let alpha = split_by_lengths(alpha, lengths.iter().copied());
    let heating_parts = split_optional(heating.as_deref_mut(), lengths.iter().copied());
    let mut scales = vec![T::Scale::default(); n];
    let scale_parts = split_by_lengths(&mut scales, lengths.iter().copied());
    let term_parts = T::split(&mut whole, &lengths);
    let mut own_start = 0;
    let halos: Vec<Halo> = groups
        .iter()
        .zip(&lengths)
        .map(|(cells, &len)| {
            // Without direct reactions the group's own particles stay in
            // its buffer: a halo with no own part.
            let own_len = if direct { len } else { 0 };
            let halo = Halo::new(ReactionWindow::of_group(grid, cells), own_start, own_len, n);
            own_start += len;
            halo
        })
        .collect();
    // Allocated here, on the calling thread, and freed here: buffers made
    // and dropped on worker threads would be kept by their allocator arenas
    // (resident memory that no step reuses).
    let mut reactions: Vec<Vec<Vec3>> = halos.iter().map(|h| vec![Vec3::ZERO; h.len()]).collect();
    let mut reaction_terms: Vec<Vec<T::Reaction>> = halos
        .iter()
        .map(|h| vec![T::Reaction::default(); h.len()])
        .collect();
    let mut work: Vec<GroupOutputs<'_, '_, T>> = Vec::with_capacity(groups.len());
    let parts = density
        .into_iter()
        .zip(force)
        .zip(alpha)
        .zip(heating_parts)
        .zip(term_parts)
        .zip(scale_parts);
    let buffers = reactions
        .iter_mut()
        .zip(reaction_terms.iter_mut())
        .zip(&halos);
    for (
        (((((density, force), alpha), heating), terms_out), scales),
        ((received, received_terms), halo),
    ) in parts.zip(buffers)
    {
        work.push(GroupOutputs {
            density,
            force,
            heating,
            alpha,
            terms: terms_out,
            scales,
            received,
            received_terms,
            halo: *halo,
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
                terms: mut terms_out,
                scales,
                received,
                received_terms,
                halo,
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
                        let mut p_a = *p_a;
                        let own = terms.own(a, &mut p_a, &terms_out, slot);
                        let mut result = ForceResult {
                            signal_speed: p_a.sound_speed,
                            ..ForceResult::default()
                        };
                        let mut heat = HeatingResult::default();
                        let mut sums = T::Sums::default();
                        for nb in local {
                            if nb.r == 0.0 {
                                continue;
                            }
                            let b = nb.index as usize;
                            let r_hat = nb.separation / nb.r;
                            let v_ab = p_a.velocity - inputs.velocity.at(b);
                            let v_dot_r = v_ab.dot(r_hat);
                            let f_a = kernel.dw_dr(nb.r, d.h);
                            let half = half_pair(&p_a, v_dot_r, f_a, physics.force);
                            let m_b = inputs.mass[b];
                            result.acceleration -= (m_b * half.momentum) * r_hat;
                            let mut reaction_acceleration = (m_a * half.momentum) * r_hat;
                            let mut reaction = T::Reaction::default();
                            heat.du_pdv += m_b * half.du_pdv;
                            heat.du_viscous += m_b * half.du_viscous;
                            result.signal_speed = result.signal_speed.max(half.signal_speed);
                            let pair = Half {
                                b,
                                v_ab,
                                r_hat,
                                f_a,
                                m_a,
                                m_b,
                                hydro_a: &p_a,
                            };
                            let shares = HalfShares {
                                acceleration: &mut result.acceleration,
                                diffusion_rate: &mut result.diffusion_rate,
                                heating: &mut heat,
                                sums: &mut sums,
                                reaction_acceleration: &mut reaction_acceleration,
                                reaction: &mut reaction,
                            };
                            terms.half(&own, &pair, shares);
                            // (A constant per `T`: the hydro loop has no
                            // branch here.)
                            let own_target = if T::DIRECT_OWN_REACTIONS {
                                halo.own_slot(b)
                            } else {
                                None
                            };
                            match own_target {
                                // A particle of the group: into its outputs,
                                // completed at once if it has finished (it
                                // comes earlier in cell order), else
                                // gathered there until it does.
                                Some(s) => {
                                    force[s].acceleration += reaction_acceleration;
                                    let heat_b = heating.as_deref_mut().map(|h| &mut h[s]);
                                    if b < a {
                                        let scale = &scales[s];
                                        let result_b = &mut force[s];
                                        terms.receive(
                                            b,
                                            &reaction,
                                            scale,
                                            result_b,
                                            heat_b,
                                            &mut terms_out,
                                            s,
                                        );
                                    } else {
                                        terms.gather(
                                            &reaction,
                                            &mut force[s],
                                            heat_b,
                                            &mut terms_out,
                                            s,
                                        );
                                    }
                                }
                                None => {
                                    let k = if T::DIRECT_OWN_REACTIONS {
                                        halo.index_of(b, n)
                                    } else {
                                        halo.window.offset_of(b, n)
                                    };
                                    received[k] += reaction_acceleration;
                                    received_terms[k].accumulate(&reaction);
                                }
                            }
                        }
                        // What the group gave a before it finished.
                        if direct {
                            result.acceleration += force[slot].acceleration;
                            result.diffusion_rate += p_a.density * force[slot].diffusion_rate;
                            if let Some(h) = heating.as_deref_mut() {
                                heat.du_resistive += h[slot].du_resistive;
                            }
                        }
                        scales[slot] =
                            terms.finish(&own, &p_a, d, &sums, &mut result, &mut terms_out, slot);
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
    // Reactions, added in group order for every particle, in chunks of
    // consecutive particles (each completes its own with its scale).
    let chunks: Vec<usize> = (0..n)
        .step_by(RECEIVE_CHUNK)
        .map(|start| RECEIVE_CHUNK.min(n - start))
        .collect();
    let force_chunks = split_by_lengths(force_out, chunks.iter().copied());
    let heating_chunks = split_optional(heating, chunks.iter().copied());
    let term_chunks = T::split(&mut whole, &chunks);
    force_chunks
        .into_par_iter()
        .zip(heating_chunks)
        .zip(term_chunks)
        .zip(scales.par_chunks(RECEIVE_CHUNK))
        .enumerate()
        .for_each(|(c, (((force, mut heating), mut out), scales))| {
            for (k, result) in force.iter_mut().enumerate() {
                let i = c * RECEIVE_CHUNK + k;
                let mut total = T::Reaction::default();
                for ((halo, received), received_terms) in halos
                    .iter()
                    .zip(reactions.iter())
                    .zip(reaction_terms.iter())
                {
                    if let Some(s) = halo.slot(i, n) {
                        result.acceleration += received[s];
                        total.accumulate(&received_terms[s]);
                    }
                }
                let heat = heating.as_deref_mut().map(|h| &mut h[k]);
                terms.receive(i, &total, &scales[k], result, heat, &mut out, k);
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
