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
    if !range.clone().any(|a| is_active(inputs.active, a)) {
        return Ok(());
    }
    let positions = grid.cell_positions(cell);
    let mut reach =
        (kernel.support(cell_h_max(grid, cell, inputs.h)) * TRIAL_HEADROOM).min(grid.radius());
    grid.trial_list(cell, reach, None, &mut scratch.trial)?;
    for (k, a) in range.enumerate() {
        if !is_active(inputs.active, a) {
            continue;
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::passes::test_support::lattice_grid;
    use sph_hydro::eos::EquationOfState;
    use sph_hydro::force::ForceParams;
    use sph_hydro::switches::ViscositySwitch;
    use sph_kernels::CubicM4;

    /// The density pass over a jittered 10^3 lattice for the particles
    /// `active` marks (all when `None`): h, Omega and the force records;
    /// inactive particles' outputs start at a sentinel.
    fn solve(active: Option<&[bool]>) -> (Vec<DensityResult>, Vec<ForceParticle>) {
        let kernel = CubicM4;
        let side = 10;
        let h0 = 1.2 / side as f64;
        let grid = lattice_grid(side, kernel.support(h0) * 1.05, kernel.support(h0) * 1.4);
        let n = grid.n_particles();
        let mass = vec![1.0 / n as f64; n];
        let h = vec![h0; n];
        let velocity: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i as f64 * 0.37).sin(), 0.2, 0.0))
            .collect();
        let acceleration = vec![Vec3::ZERO; n];
        let inputs = PassInputs {
            mass: &mass,
            h: &h,
            velocity: PredictedVelocity {
                velocity: &velocity,
                acceleration: &acceleration,
                dt: 0.0,
                fixed: None,
            },
            internal_energy: None,
            alpha: AlphaSource::Constant(1.0),
            fixed: None,
            magnetic: None,
            euler: None,
            active,
        };
        let (eos, viscosity, force) = (
            EquationOfState::Isothermal { sound_speed: 1.0 },
            ViscositySwitch::default(),
            ForceParams::default(),
        );
        let physics = PassPhysics {
            solver: SmoothingLengthSolver {
                hfact: 1.2,
                tolerance: 1e-4,
                max_iterations: 100,
            },
            eos: &eos,
            viscosity: &viscosity,
            force: &force,
            switch_dt: 0.0,
        };
        let context = DensityContext {
            grid: &grid,
            inputs: &inputs,
            physics: &physics,
        };
        let sentinel = DensityResult {
            h: -1.0,
            ..DensityResult::default()
        };
        let mut density = vec![sentinel; n];
        let mut alpha = vec![-1.0; n];
        let mut particles = vec![ForceParticle::default(); n];
        let cells = grid.occupied_cells();
        let out = DensityOutputs {
            density: &mut density,
            alpha: &mut alpha,
            particles: &mut particles,
            potential_gradients: None,
        };
        density_pass(kernel, &context, &cells, out).unwrap();
        (density, particles)
    }

    /// Over an active subset (every fourth particle) each active particle
    /// gets the h, Omega and force record of the pass over all, bit for bit
    /// (no cell's trial list grows on this lattice), and an inactive one's
    /// outputs are untouched.
    #[test]
    fn a_density_pass_over_an_active_subset_gives_the_active_particles_results() {
        let (all, all_records) = solve(None);
        let active: Vec<bool> = (0..all.len()).map(|i| i % 4 == 1).collect();
        let (some, some_records) = solve(Some(&active));
        for i in 0..all.len() {
            if active[i] {
                assert_eq!(some[i].h, all[i].h, "particle {i}");
                assert_eq!(some[i].omega, all[i].omega, "particle {i}");
                assert_eq!(some_records[i], all_records[i], "particle {i}");
            } else {
                assert_eq!(some[i].h, -1.0, "particle {i}");
                assert_eq!(some_records[i], ForceParticle::default(), "particle {i}");
            }
        }
    }
}
