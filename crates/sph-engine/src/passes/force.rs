//! The force pass of the two-pass form, generic over a composition of
//! force-pass modules (`crate::force_terms`).

use super::*;

/// The force pass of the two-pass form: every particle gathers both halves
/// of each pair with r < max(R h_a, R h_b). The physics set is chosen here,
/// once: the modules the inputs hold are composed into one type
/// (`force_terms`), and the pair loop is compiled for that composition, so
/// a module that is off costs no branch per pair.
pub(crate) fn force_pass<K: Kernel>(
    kernel: K,
    grid: &NeighbourGrid,
    cells: &[usize],
    inputs: &ForceInputs<'_>,
    params: &ForceParams,
    out: ForceOutputs<'_>,
) -> Result<(), PassFailure> {
    let ForceOutputs {
        force,
        heating,
        mhd: mhd_out,
        psi_rates,
        potential_rates,
    } = out;
    let shared = SharedOutputs { force, heating };
    let hydro = Hydro {
        params,
        pair_signal: inputs.pair_signal,
    };
    let (Some(m), Some(fields)) = (inputs.mhd.as_ref(), mhd_out) else {
        return force_pass_with(kernel, grid, cells, inputs, &hydro, shared, ());
    };
    debug_assert_eq!(
        m.cleaning.is_some(),
        psi_rates.is_some(),
        "the cleaning's inputs and its rates come together"
    );
    let cleaning = m
        .cleaning
        .zip(psi_rates)
        .map(|((psi_over_ch, params), rates)| {
            let terms = Cleaning {
                psi_over_ch,
                params,
            };
            (terms, rates)
        });
    let dissipation = m
        .euler
        .filter(|e| e.params.dissipation > 0.0)
        .zip(potential_rates)
        .map(|(e, rates)| {
            let terms = PotentialDissipation {
                potentials: e.potentials,
                params: e.params,
            };
            (terms, rates)
        });
    macro_rules! run {
        ($field:expr, $field_out:expr) => {{
            let mhd = Mhd {
                particles: m.particles,
                density: m.density,
                params: m.params,
                field: $field,
            };
            let terms = (hydro, mhd);
            force_pass_with(
                kernel,
                grid,
                cells,
                inputs,
                &terms,
                shared,
                ((), (fields, $field_out)),
            )
        }};
    }
    match (cleaning, dissipation) {
        (None, None) => run!(InductionOnly, ()),
        (Some((c, psi)), None) => run!(c, psi),
        (None, Some((d, rates))) => run!(d, rates),
        (Some((c, psi)), Some((d, rates))) => run!((c, d), (psi, rates)),
    }
}

/// What the force pass writes of the sums every module shares, in cell
/// order.
struct SharedOutputs<'a> {
    force: &'a mut [ForceResult],
    /// The parts of du/dt (where u is evolved).
    heating: Option<&'a mut [HeatingResult]>,
}

/// What the force pass writes, in cell order.
pub(crate) struct ForceOutputs<'a> {
    pub force: &'a mut [ForceResult],
    /// The parts of du/dt (where u is evolved).
    pub heating: Option<&'a mut [HeatingResult]>,
    /// The MHD results (with MHD).
    pub mhd: Option<MhdOutputs<'a>>,
    /// d(psi/c_h)/dt, with cleaning.
    pub psi_rates: Option<&'a mut [f64]>,
    /// d/dt of both Euler potentials from their dissipation (with Euler
    /// potentials).
    pub potential_rates: Option<&'a mut [[f64; 2]]>,
}

/// The pair loop of the force pass, once for any composition `M` of
/// modules: per cell one trial list (gather and scatter radii), per
/// particle the sums over its neighbours, then the modules' finish.
fn force_pass_with<K: Kernel, M: ForceTerms>(
    kernel: K,
    grid: &NeighbourGrid,
    cells: &[usize],
    inputs: &ForceInputs<'_>,
    terms: &M,
    out: SharedOutputs<'_>,
    terms_out: M::Out<'_>,
) -> Result<(), PassFailure> {
    let ForceInputs {
        particles: force_particles,
        mass,
        support,
        mhd: _,
        active,
        // Read by the hydro module (`Hydro::pair_signal`).
        pair_signal: _,
    } = *inputs;
    let lengths: Vec<usize> = cell_lengths(grid, cells).collect();
    let slices = split_by_lengths(out.force, lengths.iter().copied());
    let heating_slices = split_optional(out.heating, lengths.iter().copied());
    let term_slices = M::split(terms_out, &lengths);
    let cell_maxima = grid.cell_maxima(support)?;
    let scatter = ScatterRadii::new(support)?.with_cell_maxima(&cell_maxima);
    cells
        .par_iter()
        .zip(slices)
        .zip(heating_slices)
        .zip(term_slices)
        .map_init(
            || (TrialList::new(), Vec::<(Vec3, u32)>::new()),
            |(trial, candidates), (((&cell, slice), mut heating_slice), mut term_out)| {
                let range = grid.cell_range(cell);
                if !range.clone().any(|a| is_active(active, a)) {
                    return Ok(());
                }
                let gather = range.clone().map(|a| support[a]).fold(0.0, f64::max);
                grid.trial_list(cell, gather, Some(&scatter), trial)?;
                candidates.clear();
                candidates.extend((0..trial.len()).map(|k| (trial.position(k), trial.index[k])));
                for (k, a) in range.enumerate() {
                    if !is_active(active, a) {
                        continue;
                    }
                    let x_a = grid.cell_positions(cell)[k];
                    let p_a = &force_particles[a];
                    let s_a = support[a];
                    let mut shared = SharedSums::default();
                    terms.start(p_a, &mut shared);
                    let mut sums = M::Sums::default();
                    for &(y, b) in candidates.iter() {
                        let b = b as usize;
                        let separation = x_a - y;
                        let r2 = separation.length_squared();
                        let s_b = support[b];
                        let reach = s_a.max(s_b);
                        if r2 >= reach * reach || r2 == 0.0 {
                            continue;
                        }
                        let r = r2.sqrt();
                        let p_b = &force_particles[b];
                        let f_a = if r < s_a {
                            kernel.dw_dr(r, p_a.smoothing_length)
                        } else {
                            0.0
                        };
                        let f_b = if r < s_b {
                            kernel.dw_dr(r, p_b.smoothing_length)
                        } else {
                            0.0
                        };
                        let geometry = PairGeometry::new(separation, f_a, f_b);
                        let pair = PairContext {
                            a,
                            b,
                            hydro_a: p_a,
                            hydro_b: p_b,
                            geometry: &geometry,
                            inside_a: r < s_a,
                            m_b: mass[b],
                        };
                        terms.pair(&pair, &mut shared, &mut sums);
                    }
                    terms.finish(a, p_a, &sums, &mut shared, &mut term_out, k);
                    if let Some(out) = heating_slice.as_deref_mut() {
                        out[k] = shared.heating;
                    }
                    slice[k] = shared.force;
                }
                Ok(())
            },
        )
        .collect::<Result<(), PassFailure>>()
}
