//! The density pass: h, rho and Omega of each particle by the h-rho
//! iteration on its cell's trial list (Price 2012, §III.B), then the
//! particle's finish (switch, thermodynamic state, force records).

use super::*;

/// Largest h among a cell's particles.
fn cell_h_max(grid: &NeighbourGrid, cell: usize, h: &[f64]) -> f64 {
    grid.cell_range(cell).map(|a| h[a]).fold(0.0, f64::max)
}

/// Solve h and rho for every particle of one cell; fills `out` (the cell's
/// slice) and leaves each particle's velocity derivatives and final local
/// list to `visit`.
pub(super) fn density_cell<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cell: usize,
    scratch: &mut Scratch,
    out: &mut [DensityResult],
    mut visit: impl FnMut(usize, &DensityResult, &VelocityDerivatives, &[Local]),
) -> Result<(), PassFailure> {
    let DensityContext {
        grid,
        inputs,
        physics,
    } = *context;
    let range = grid.cell_range(cell);
    let positions = grid.cell_positions(cell);
    let mut reach =
        (kernel.support(cell_h_max(grid, cell, inputs.h)) * TRIAL_HEADROOM).min(grid.radius());
    grid.trial_list(cell, reach, None, &mut scratch.trial)?;
    for (k, a) in range.enumerate() {
        let m_a = inputs.mass[a];
        if inputs.fixed.is_some_and(|fixed| fixed[a]) {
            let h = inputs.h[a];
            collect_local(
                &scratch.trial,
                positions[k],
                kernel.support(h),
                &mut scratch.local,
            );
            out[k] = DensityResult {
                h,
                omega: 1.0,
                ..DensityResult::default()
            };
            visit(a, &out[k], &VelocityDerivatives::default(), &scratch.local);
            continue;
        }
        let (h, evaluations) = loop {
            collect_local(&scratch.trial, positions[k], reach, &mut scratch.local);
            let local = &scratch.local;
            let sums = |h: f64| {
                let support = kernel.support(h);
                let mut s = DensitySums::default();
                for n in local {
                    if n.r < support {
                        s.add(inputs.mass[n.index as usize], kernel.evaluate(n.r, h));
                    }
                }
                s
            };
            match physics
                .solver
                .solve(m_a, inputs.h[a], reach / K::RADIUS, sums)
            {
                HSolveOutcome::Converged { h, evaluations } => break (h, evaluations),
                HSolveOutcome::NeedsLargerRadius { .. } => {
                    if reach >= grid.radius() {
                        return Err(PassFailure::NeedsLargerGrid { index: a });
                    }
                    reach = (reach * 1.25).min(grid.radius());
                    grid.trial_list(cell, reach, None, &mut scratch.trial)?;
                }
                HSolveOutcome::NotConverged { h } => {
                    return Err(PassFailure::SmoothingLength { index: a, h });
                }
            }
        };
        // Final sums at the converged h: Omega and the velocity derivatives.
        let support = kernel.support(h);
        let acceleration = inputs.velocity.acceleration;
        let (v_a, acc_a) = (inputs.velocity.at(a), acceleration[a]);
        let mut sums = DensitySums::default();
        let mut gradients = VelocityGradientSums::default();
        scratch.local.retain(|n| n.r < support);
        for n in &scratch.local {
            let b = n.index as usize;
            let kv = kernel.evaluate(n.r, h);
            sums.add(inputs.mass[b], kv);
            if n.r > 0.0 {
                let grad_w = n.separation * (kv.dw_dr / n.r);
                gradients.add(
                    inputs.mass[b],
                    v_a - inputs.velocity.at(b),
                    acc_a - acceleration[b],
                    grad_w,
                );
            }
        }
        let rho = density_from_h(m_a, h, physics.solver.hfact);
        let om = omega(h, rho, sums.drho_dh);
        let derivatives = gradients.finish(om, rho);
        out[k] = DensityResult {
            h,
            omega: om,
            div_v: derivatives.div_v,
            evaluations: evaluations + 1,
            neighbours: sums.neighbours,
        };
        visit(a, &out[k], &derivatives, &scratch.local);
    }
    Ok(())
}

/// What the density pass of the two-pass form writes, in cell order.
pub(crate) struct DensityOutputs<'a> {
    pub density: &'a mut [DensityResult],
    pub alpha: &'a mut [f64],
    /// What the force pass reads of each particle (its pressure and sound
    /// speed are the particle's thermodynamic state: none is kept apart).
    pub particles: &'a mut [ForceParticle],
    /// grad alpha_E and grad beta_E (with Euler potentials).
    pub potential_gradients: Option<&'a mut [[Vec3; 2]]>,
}

/// The density pass of the two-pass form, in parallel over cells: h, rho
/// and Omega, then (as each particle converges) its thermodynamic state,
/// new alpha and force inputs; with Euler potentials also grad alpha_E and
/// grad beta_E at the converged h.
pub(crate) fn density_pass<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cells: &[usize],
    out: DensityOutputs<'_>,
) -> Result<(), PassFailure> {
    let grid = context.grid;
    let DensityOutputs {
        density,
        alpha,
        particles,
        potential_gradients,
    } = out;
    let density = split_by_lengths(density, cell_lengths(grid, cells));
    let alpha = split_by_lengths(alpha, cell_lengths(grid, cells));
    let particles = split_by_lengths(particles, cell_lengths(grid, cells));
    let gradient_slices = split_optional(potential_gradients, cell_lengths(grid, cells));
    let (inputs, physics) = (context.inputs, context.physics);
    let euler = inputs.euler;
    let mass = inputs.mass;
    cells
        .par_iter()
        .zip(density)
        .zip(alpha)
        .zip(particles)
        .zip(gradient_slices)
        .map_init(
            Scratch::default,
            |scratch, ((((&cell, density), alpha), particles), mut gradients)| {
                let first = grid.cell_range(cell).start;
                density_cell(
                    kernel,
                    context,
                    cell,
                    scratch,
                    density,
                    |a, d, derivatives, local| {
                        let slot = a - first;
                        let (new_alpha, particle) =
                            physics.finish_particle(inputs, a, d, derivatives);
                        alpha[slot] = new_alpha;
                        particles[slot] = particle;
                        if let (Some(e), Some(g)) = (&euler, gradients.as_deref_mut()) {
                            let rho = particles[slot].density;
                            g[slot] = e.gradients(kernel, mass, a, d, rho, local);
                        }
                    },
                )
            },
        )
        .collect::<Result<(), PassFailure>>()
}
