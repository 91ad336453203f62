//! One evaluation of the derivatives: the grid, the passes in the form the
//! physics runs, and storing their results with the next timestep.

use super::*;
use crate::parallel::RankSums;
use crate::parallel::halo::{GhostRecords, Halo, Reach, RenumberedHalo};
use sph_core::module::{GlobalSum, OneProcess};
use sph_core::retain_marked;
use sph_hydro::timestep::TimestepInputs;

impl Simulation {
    /// The grid's search radius must stay below half of every periodic box
    /// length; name the particle whose h set it when it does not.
    fn check_box_holds(&self, radius: f64) -> Result<(), EngineError> {
        for axis in sph_core::Axis::ALL {
            let half_length = 0.5 * self.domain.lengths()[axis.index()];
            if self.domain.is_periodic(axis) && radius >= half_length {
                let p = &self.particles;
                let widest = (0..p.len())
                    .max_by(|&a, &b| p.smoothing_length[a].total_cmp(&p.smoothing_length[b]))
                    .unwrap_or(0);
                return Err(EngineError::BoxTooSmall {
                    step: self.steps,
                    id: p.id.get(widest).copied().unwrap_or(0),
                    h: p.smoothing_length.get(widest).copied().unwrap_or(0.0),
                    radius,
                    axis: axis.name(),
                    half_length,
                });
            }
        }
        Ok(())
    }

    /// Rebuild the grid, renumber the particles into cell order, and compute
    /// density, h, Omega, switches, accelerations, du/dt and the next dt.
    /// Velocities and energies are predicted ahead and the switch evolves
    /// alpha as `stepping` says: by one span for all particles (global
    /// steps), or over the active particles with each particle's own spans
    /// (individual steps).
    pub(super) fn evaluate(&mut self, mut stepping: Stepping<'_>) -> Result<(), EngineError> {
        let kernel = self.physics.kernel;
        loop {
            let grid_started = Instant::now();
            let mut max_h = [self
                .particles
                .smoothing_length
                .iter()
                .copied()
                .fold(0.0, f64::max)];
            if let Some(world) = &self.world {
                parallel::max_over_ranks(&*world.comm, &mut max_h);
            }
            let radius = kernel.radius() * max_h[0] * TRIAL_HEADROOM * self.grid_growth;
            self.check_box_holds(radius)?;
            // Over ranks: the other ranks' particles that may interact with
            // this rank's join as ghosts for this attempt. A particle reaches
            // as far as the grid's search does for it: R h x the headroom x
            // the growth.
            let reach = Reach {
                per_h: kernel.radius() * TRIAL_HEADROOM * self.grid_growth,
            };
            let halo = match &mut self.world {
                Some(world) => {
                    let halo = Halo::gather(
                        &*world.comm,
                        &world.decomposition,
                        &mut self.particles,
                        reach,
                    )?;
                    world.stats.own = halo.local as u64;
                    world.stats.ghosts = halo.ghosts() as u64;
                    world.stats.words_sent += halo.words_sent;
                    world.stats.evaluations += 1;
                    Some(halo)
                }
                None => None,
            };
            let n = self.particles.len();
            // Cells sized for the median particle: in a clustered flow a few
            // particles in voids have a much larger h, and cells sized for
            // them would hold hundreds of particles in the dense regions.
            let cell_size =
                (kernel.radius() * median(&self.particles.smoothing_length) * TRIAL_HEADROOM)
                    .min(radius);
            // The grid holds the only copy of the positions while the passes
            // run (they read them from it); they come back in cell order.
            let mut grid = NeighbourGrid::build_taking_positions(
                &self.domain,
                &mut self.particles.position,
                cell_size,
                radius,
            )?;
            let order = grid.renumber_to_cell_order();
            self.particles.permute_except_positions(&order);
            let halo = halo.map(|h| h.renumbered(&order));
            if let Some(halo) = &halo {
                // A ghost is read as an inactive neighbour until its
                // owner's records replace what the density pass made of it.
                self.results.resize(n);
                for (k, d) in self.results.density.iter_mut().enumerate() {
                    if !halo.own[k] {
                        *d = DensityResult {
                            h: self.particles.smoothing_length[k],
                            omega: 1.0,
                            ..DensityResult::default()
                        };
                    }
                }
            }
            if let Stepping::Individual { schedule, next } = &mut stepping {
                // The inactive particles' results and schedule are read
                // again: they follow the particles.
                let cycles = sph_core::permutation::Cycles::of(&order);
                schedule.permute(&order, &cycles);
                self.results.permute(&order, &cycles);
                if !self.euler_field.is_empty() {
                    cycles.apply(&mut self.euler_field, &order);
                }
                schedule.prepare(*next);
            }
            let (predict_dt, switch_dt, active, bins) = match &stepping {
                Stepping::Global { predict, switch } => (
                    TimeSpans::Uniform(*predict),
                    TimeSpans::Uniform(*switch),
                    // Over ranks the passes evaluate the own particles.
                    halo.as_ref().map(|h| h.own.as_slice()),
                    None,
                ),
                Stepping::Individual { schedule, .. } => {
                    let (predict, switch, active, bins) = schedule.spans();
                    (predict, switch, Some(active), Some(bins))
                }
            };
            let cells = grid.occupied_cells();
            self.timings.neighbours += grid_started.elapsed();

            // d(B/rho)/dt, div B and curl B are written by the force pass
            // straight into the particles' arrays (moved out while the passes
            // read the rest; the prediction of B reads the rates first).
            let mut field_derivatives = self.particles.magnetic_mut().map(|m| {
                (
                    std::mem::take(&mut m.evolved_rate),
                    std::mem::take(&mut m.div_b),
                    std::mem::take(&mut m.curl_b),
                )
            });
            let mut psi_rates = self
                .particles
                .cleaning_mut()
                .map(|c| std::mem::take(&mut c.psi_over_ch_rate));
            let p = &self.particles;
            let scratch = &mut self.scratch;
            // Isothermal runs have no internal energy array, and read none.
            let internal_energy = p.thermal().map(|t| {
                let out = &mut scratch.internal_energy;
                predict_into(
                    p,
                    &t.internal_energy,
                    &t.internal_energy_rate,
                    predict_dt,
                    out,
                );
            });
            let potentials = p.euler_potentials().map(|e| {
                scratch.potentials.clear();
                scratch.potentials.extend((0..n).map(|i| {
                    let fixed = p.is_fixed(i);
                    [
                        predict_dt.predict(i, e.alpha[i], e.alpha_rate[i], fixed),
                        predict_dt.predict(i, e.beta[i], e.beta_rate[i], fixed),
                    ]
                }));
            });
            scratch.alpha.resize(n, 0.0);
            let EvaluationScratch {
                previous_acceleration: _,
                internal_energy: predicted_u,
                potentials: predicted_potentials,
                alpha: new_alpha,
                records,
            } = scratch;
            let magnetic = match (p.magnetic(), &self.physics.mhd) {
                (Some(m), Some(params)) => Some(MagneticInputs {
                    evolved: &m.evolved,
                    predict_dt,
                    alpha_b: &m.alpha_b,
                    params,
                    // Predicted by the cleaning's density module, from the
                    // rates moved out above (read before the force pass
                    // writes the new ones in their place).
                    cleaning: p
                        .cleaning()
                        .map(|c| c.psi_over_ch.as_slice())
                        .zip(self.physics.cleaning.as_ref()),
                }),
                _ => None,
            };
            let euler = match (potentials, &self.physics.euler_potentials) {
                (Some(()), Some(params)) => Some(EulerInputs {
                    potentials: predicted_potentials,
                    params,
                }),
                _ => None,
            };
            let alpha = match (p.viscosity_switch(), self.physics.viscosity.initial_alpha()) {
                (Some(v), _) => AlphaSource::PerParticle(&v.alpha),
                (None, alpha) => AlphaSource::Constant(alpha),
            };
            let inputs = PassInputs {
                mass: &p.mass,
                h: &p.smoothing_length,
                velocity: PredictedVelocity {
                    velocity: &p.velocity,
                    acceleration: &p.acceleration,
                    dt: predict_dt,
                    fixed: p.boundary().map(|b| b.fixed.as_slice()),
                },
                internal_energy: internal_energy.map(|()| predicted_u.as_slice()),
                alpha,
                fixed: p.boundary().map(|b| b.fixed.as_slice()),
                magnetic,
                euler,
                active,
                bins,
            };
            let force = self.physics.force_params();
            let physics = PassPhysics {
                solver: SmoothingLengthSolver {
                    hfact: self.physics.hfact,
                    tolerance: self.physics.h_tolerance,
                    max_iterations: 100,
                },
                eos: &self.physics.eos,
                viscosity: &self.physics.viscosity,
                force: &force,
                switch_dt,
                pair_signal: self.physics.courant_signal() == CourantSignal::Pair,
            };
            if euler.is_some() {
                self.euler_field.resize(n, Vec3::ZERO);
            }
            let context = DensityContext {
                grid: &grid,
                inputs: &inputs,
                physics: &physics,
            };
            let outputs = PassOutputs {
                density: &mut self.results.density,
                force: &mut self.results.force,
                heating: (!self.results.heating.is_empty())
                    .then_some(self.results.heating.as_mut_slice()),
                alpha: new_alpha,
                mhd: field_derivatives
                    .as_mut()
                    .filter(|_| !self.results.grad_b_norm.is_empty())
                    .map(|(evolved_rate, div_b, curl_b)| MhdOutputs {
                        evolved_rate,
                        grad_b_norm: self.results.grad_b_norm.as_mut_slice(),
                        div_b,
                        curl_b,
                    }),
                cleaning: psi_rates.as_deref_mut(),
                potential_rates: (!self.results.potential_rates.is_empty())
                    .then_some(self.results.potential_rates.as_mut_slice()),
                euler_field: euler.map(|_| self.euler_field.as_mut_slice()),
                gravity_zeta: self
                    .gravity
                    .as_ref()
                    .filter(|_| !self.results.gravity_zeta.is_empty())
                    .map(|gravity| GravityZetaOutput {
                        softening: gravity.softening(),
                        zeta_over_omega: self.results.gravity_zeta.as_mut_slice(),
                    }),
            };
            let timings = &mut self.timings;
            let ranks = self
                .world
                .as_mut()
                .zip(halo.as_ref())
                .map(|(world, halo)| (world, halo, reach));
            let outcome = match self.physics.loop_form {
                LoopForm::TwoPass => {
                    with_kernel!(kernel, |k| two_pass(
                        k, &context, &cells, outputs, records, timings, ranks
                    ))
                }
                LoopForm::SingleLoop => {
                    let started = Instant::now();
                    let groups = cell_groups(&grid, &cells, single_loop_groups());
                    let outcome =
                        with_kernel!(kernel, |k| single_loop(k, &context, &groups, outputs));
                    timings.single_loop += started.elapsed();
                    outcome
                }
            };
            self.particles.position = grid.into_positions();
            if let (Some(m), Some((rates, div_b, curl_b))) =
                (self.particles.magnetic_mut(), field_derivatives)
            {
                (m.evolved_rate, m.div_b, m.curl_b) = (rates, div_b, curl_b);
            }
            if let (Some(c), Some(rates)) = (self.particles.cleaning_mut(), psi_rates) {
                c.psi_over_ch_rate = rates;
            }
            // The particle a failed h iteration names, before the ghosts
            // leave and the indices move.
            let failed_id = match &outcome {
                Err(PassFailure::SmoothingLength { index, .. }) => self.particles.id[*index],
                _ => 0,
            };
            let (outcome, active) = match &halo {
                None => (outcome, active),
                Some(halo) => {
                    // The ghosts leave with everything made of them; every
                    // rank learns whether any rank failed.
                    self.drop_ghosts(&halo.own);
                    (self.agree_on_passes(outcome), None)
                }
            };
            match outcome {
                Ok(()) => {
                    self.grid_growth = (self.grid_growth * 0.99).max(GRID_MARGIN);
                    self.store(active, switch_dt);
                    return Ok(());
                }
                Err(PassFailure::NeedsLargerGrid { .. }) => self.grid_growth *= GRID_GROWTH_STEP,
                Err(PassFailure::SmoothingLength { h, .. }) => {
                    return Err(EngineError::SmoothingLength {
                        id: failed_id,
                        step: self.steps,
                        h,
                        reason: "did not converge",
                    });
                }
                Err(PassFailure::Neighbours(e)) => return Err(e.into()),
                Err(PassFailure::OnAnotherRank { rank }) => {
                    return Err(EngineError::OnAnotherRank {
                        rank,
                        step: self.steps,
                    });
                }
            }
        }
    }

    /// Remove the ghosts (those `own` does not mark) from the particles and
    /// from every per-particle array the store reads.
    fn drop_ghosts(&mut self, own: &[bool]) {
        self.particles.retain(own);
        self.results.retain(own);
        let scratch = &mut self.scratch;
        for_each_nonempty(&mut scratch.internal_energy, |v| retain_marked(v, own));
        for_each_nonempty(&mut scratch.alpha, |v| retain_marked(v, own));
    }

    /// Collective: this rank's pass `outcome`, or, when another rank's
    /// failed, the same decision here (grow the grid, or stop).
    fn agree_on_passes(&self, outcome: Result<(), PassFailure>) -> Result<(), PassFailure> {
        let Some(world) = &self.world else {
            return outcome;
        };
        agree_on_failure(&*world.comm, outcome)
    }

    /// Self-gravity at the `active` particles (all when `None`) from every
    /// particle as it is now (positions and h), with zeta/Omega of each
    /// particle's last density evaluation and, for the relative opening
    /// criterion, `previous_acceleration` (|a| before this evaluation);
    /// `None` without self-gravity.
    pub(super) fn gravity_field(
        &self,
        active: Option<&[bool]>,
        previous_acceleration: Option<&[f64]>,
    ) -> Option<GravityField> {
        let gravity = self.gravity.as_ref()?;
        let p = &self.particles;
        let sources = GravitySources {
            position: &p.position,
            mass: &p.mass,
            smoothing_length: &p.smoothing_length,
            zeta_over_omega: gravity
                .with_grad_h()
                .then_some(self.results.gravity_zeta.as_slice()),
        };
        Some(gravity.evaluate_sources(&sources, previous_acceleration, active))
    }

    /// Whether the sinks' pull on the gas is kept apart from the gas's
    /// acceleration: with individual steps it is kicked on every substep
    /// (`sinks.rs`), with global steps it joins the acceleration.
    fn sink_pull_kept_apart(&self) -> bool {
        self.sink_system.is_some() && self.physics.timesteps == Timesteps::Individual
    }

    /// Each particle's whole |a| as it stands (its last evaluation's, the
    /// sinks' pull included however it is kicked), into `out`: what the
    /// gravity tree's relative opening criterion measures the error against
    /// (GADGET-2's "total acceleration obtained in the last timestep",
    /// Springel 2005 Eq. 18), so the criterion reads the same |a| with
    /// either steps.
    fn whole_accelerations(&self, out: &mut Vec<f64>) {
        out.clear();
        let a = &self.particles.acceleration;
        if self.sink_pull_kept_apart() {
            let sinks = &self.results.sink_acceleration;
            out.extend(a.iter().zip(sinks).map(|(a, s)| (*a + *s).length()));
        } else {
            out.extend(a.iter().map(|a| a.length()));
        }
    }

    /// Copy the pass results of the particles `active` marks (all when
    /// `None`) into the particles, and find each one's timestep limit and
    /// the smallest of them. An inactive particle keeps the acceleration
    /// and rates of its last evaluation (its step's opening kick used them).
    fn store(&mut self, active: Option<&[bool]>, switch_dt: TimeSpans<'_>) {
        let relative = self
            .gravity
            .as_ref()
            .is_some_and(|g| g.params.force_tolerance > 0.0);
        let mut previous_acceleration = std::mem::take(&mut self.scratch.previous_acceleration);
        if relative {
            self.whole_accelerations(&mut previous_acceleration);
        }
        let p = &mut self.particles;
        let is_active = |i: usize| active.is_none_or(|active| active[i]);
        for (i, (a, f)) in p
            .acceleration
            .iter_mut()
            .zip(&self.results.force)
            .enumerate()
        {
            if is_active(i) {
                *a = f.acceleration;
            }
        }
        // h and rho first: self-gravity softens with them.
        for i in (0..p.len()).filter(|&i| is_active(i)) {
            let d = &self.results.density[i];
            p.smoothing_length[i] = d.h;
            p.density[i] = d.density(p.mass[i], self.physics.hfact);
        }
        // The body forces at the evaluation time join the acceleration (and
        // so the force timestep, as in PHANTOM), added in composition order.
        if !self.body_forces.is_empty() {
            let started = Instant::now();
            match active {
                None => {
                    // Over ranks a force's sums over every particle (the
                    // driving's mean) are taken across them.
                    let rank_sums = self.world.as_ref().map(|w| RankSums(&*w.comm));
                    let sums: &dyn GlobalSum = match &rank_sums {
                        Some(sums) => sums,
                        None => &OneProcess,
                    };
                    for force in &mut self.body_forces {
                        force.add_accelerations_across(
                            self.evaluation_time,
                            &p.position,
                            &p.mass,
                            &mut p.acceleration,
                            sums,
                        );
                    }
                }
                Some(active) => {
                    // The active particles alone, gathered in particle order.
                    let members: Vec<usize> = (0..p.len()).filter(|&i| active[i]).collect();
                    let x: Vec<Vec3> = members.iter().map(|&i| p.position[i]).collect();
                    let m: Vec<f64> = members.iter().map(|&i| p.mass[i]).collect();
                    let mut a: Vec<Vec3> = members.iter().map(|&i| p.acceleration[i]).collect();
                    for force in &mut self.body_forces {
                        force.add_accelerations(self.evaluation_time, &x, &m, &mut a);
                    }
                    for (k, &i) in members.iter().enumerate() {
                        p.acceleration[i] = a[k];
                    }
                }
            }
            self.timings.body_forces += started.elapsed();
        }
        // Self-gravity from every particle (an inactive one at its drifted
        // position with its last h) on the active ones.
        let started = Instant::now();
        let field = self.gravity_field(active, relative.then_some(&previous_acceleration[..]));
        self.scratch.previous_acceleration = previous_acceleration;
        if let Some(field) = field {
            let p = &mut self.particles;
            for i in (0..p.len()).filter(|&i| is_active(i)) {
                p.acceleration[i] += field.acceleration[i];
                self.results.gravity_potential[i] = field.potential[i];
            }
            self.timings.gravity += started.elapsed();
        }
        // The sinks' pull (and the gas's on them), with self-gravity's time:
        // part of the active gas's acceleration with global steps, kept
        // apart for all the gas with individual ones (it is then kicked on
        // every substep, `sinks.rs`).
        let sink_pull_apart = self.sink_pull_kept_apart();
        if self.sink_system.is_some() {
            let started = Instant::now();
            if sink_pull_apart {
                self.refresh_sink_field(None, SinkFieldUse::Record);
            } else {
                self.refresh_sink_field(active, SinkFieldUse::AddToGas);
            }
            self.timings.gravity += started.elapsed();
        }
        let p = &mut self.particles;
        let limits = &mut self.results.dt_limit;
        limits.resize(p.len(), f64::INFINITY);
        for i in (0..p.len()).filter(|&i| is_active(i)) {
            if p.is_fixed(i) {
                p.acceleration[i] = Vec3::ZERO;
                limits[i] = f64::INFINITY;
                continue;
            }
            let d = &self.results.density[i];
            let f = &self.results.force[i];
            // The force limit sees the whole pull, the sinks' part too.
            let total = if sink_pull_apart {
                p.acceleration[i] + self.results.sink_acceleration[i]
            } else {
                p.acceleration[i]
            };
            let mut limit = self.physics.timestep.limit(&TimestepInputs {
                h: d.h,
                signal_speed: f.signal_speed,
                acceleration: total.length(),
                diffusion_rate: f.diffusion_rate,
            });
            // A body force's own time scale (a point mass's orbital one, as
            // PHANTOM's external forces), times C_force.
            for force in &self.body_forces {
                limit = limit.min(self.physics.timestep.force * force.timescale(p.position[i]));
            }
            limits[i] = limit;
        }
        let mut dt_next = limits.iter().copied().fold(f64::INFINITY, f64::min);
        if let Some(world) = &self.world {
            dt_next = parallel::min_over_ranks(&*world.comm, dt_next);
        }
        if let Some(system) = &self.sink_system {
            dt_next = dt_next.min(system.dt_limit(self.physics.timestep.force));
        }
        let heating = &self.results.heating;
        if let (Some(t), fixed) = p.thermal_mut_and_fixed() {
            for (i, rate) in t.internal_energy_rate.iter_mut().enumerate() {
                if !is_active(i) {
                    continue;
                }
                *rate = if fixed.is_some_and(|f| f[i]) {
                    0.0
                } else {
                    heating[i].du_dt()
                };
            }
        }
        if let Some(v) = p.viscosity_switch_mut() {
            // The old alphas' buffer becomes the next evaluation's scratch.
            std::mem::swap(&mut v.alpha, &mut self.scratch.alpha);
        }
        if let Some(params) = self.physics.mhd {
            let density = &self.results.density;
            let (eos, predicted_u) = (&self.physics.eos, &self.scratch.internal_energy);
            if let (Some(m), fixed, rho) = p.magnetic_mut_and_fixed() {
                for (i, &norm) in self.results.grad_b_norm.iter().enumerate() {
                    if !is_active(i) {
                        continue;
                    }
                    let d = &density[i];
                    let (div, curl) = (m.div_b[i], m.curl_b[i]);
                    let b = m.field(i, rho[i]);
                    let sound = evaluated_thermo(eos, predicted_u, i, rho[i]).sound_speed;
                    m.alpha_b[i] = params.resistivity.next_alpha(&AlphaBInputs {
                        alpha: m.alpha_b[i],
                        smoothing_length: d.h,
                        density: rho[i],
                        field: b.length(),
                        grad_b: norm,
                        curl_b: curl.length(),
                        div_b: div.abs(),
                        signal_speed: (sound * sound + b.length_squared() / rho[i]).sqrt(),
                        dt: switch_dt.at(i),
                    });
                    if fixed.is_some_and(|f| f[i]) {
                        m.evolved_rate[i] = Vec3::ZERO;
                    }
                }
                // With Euler potentials B is derived, not evolved.
                if !self.euler_field.is_empty() {
                    for i in 0..m.evolved.len() {
                        m.evolved[i] = m.variable.evolved(self.euler_field[i], rho[i]);
                        m.evolved_rate[i] = Vec3::ZERO;
                    }
                }
            }
        }
        if let (Some(e), fixed) = p.euler_potentials_mut_and_fixed() {
            for (i, r) in self.results.potential_rates.iter().enumerate() {
                if !is_active(i) {
                    continue;
                }
                let moving = !fixed.is_some_and(|f| f[i]);
                e.alpha_rate[i] = if moving { r[0] } else { 0.0 };
                e.beta_rate[i] = if moving { r[1] } else { 0.0 };
            }
        }
        if let (Some(c), Some(fixed)) = p.cleaning_mut_and_fixed() {
            for (rate, _) in c
                .psi_over_ch_rate
                .iter_mut()
                .zip(fixed)
                .filter(|(_, f)| **f)
            {
                *rate = 0.0;
            }
        }
        self.dt_next = dt_next;
    }
}

/// Both passes of the two-pass form.
fn two_pass<K: Kernel>(
    kernel: K,
    context: &DensityContext<'_>,
    cells: &[usize],
    outputs: PassOutputs<'_>,
    records: &mut PassRecords,
    timings: &mut StepTimings,
    ranks: Option<(&mut World, &RenumberedHalo, Reach)>,
) -> Result<(), PassFailure> {
    let density_started = Instant::now();
    let PassOutputs {
        density,
        force,
        heating,
        alpha,
        mhd: mhd_out,
        cleaning: cleaning_out,
        potential_rates,
        euler_field,
        gravity_zeta,
    } = outputs;
    let PassRecords {
        force: particles,
        mhd: magnetic_records,
        psi_over_ch: psi_records,
        support,
    } = records;
    particles.clear();
    particles.resize(density.len(), ForceParticle::default());
    let inputs = context.inputs;
    let magnetic = inputs.magnetic.map(|_| {
        magnetic_records.clear();
        magnetic_records.resize(density.len(), MhdParticle::default());
        MhdRecordsOutput {
            records: magnetic_records.as_mut_slice(),
            // The previous rates, read before the force pass overwrites them.
            previous_rates: mhd_out.as_ref().map_or(&[][..], |o| &*o.evolved_rate),
        }
    });
    let has_magnetic = magnetic.is_some();
    let cleaning_inputs = inputs.magnetic.and_then(|m| m.cleaning);
    let cleaning = cleaning_inputs.map(|_| {
        psi_records.clear();
        psi_records.resize(density.len(), 0.0);
        CleaningRecordsOutput {
            records: psi_records.as_mut_slice(),
            // The previous rates, read before the force pass overwrites them.
            previous_rates: cleaning_out.as_deref().unwrap_or(&[]),
        }
    });
    let density_outcome = density_pass(
        kernel,
        context,
        cells,
        DensityOutputs {
            density: &mut *density,
            alpha,
            particles,
            magnetic,
            cleaning,
            // With Euler potentials B = grad alpha_E x grad beta_E (Price
            // 2012 Eq. 21) replaces rho (B/rho).
            potential_field: euler_field,
            gravity_zeta,
        },
    );
    match ranks {
        None => density_outcome?,
        Some((world, halo, reach)) => {
            // An own particle whose h outgrew the reach its ghosts were
            // chosen by may have missed a neighbour (or been missed):
            // every rank tries again with a larger reach.
            let new_h: Vec<f64> = density.iter().map(|d| d.h).collect();
            let density_outcome = density_outcome.and_then(|()| {
                let held = Halo::reach_held(reach, K::RADIUS, &halo.own, inputs.h, &new_h);
                if held {
                    Ok(())
                } else {
                    Err(PassFailure::NeedsLargerGrid { index: 0 })
                }
            });
            // Every rank passes here, failed or not: the ghosts' records
            // come from their owners only when every density pass held.
            agree_on_failure(&*world.comm, density_outcome)?;
            world.stats.words_sent += halo.exchange_records(
                &*world.comm,
                GhostRecords {
                    density: &mut *density,
                    force: particles,
                    mhd: has_magnetic.then_some(magnetic_records.as_mut_slice()),
                    psi_over_ch: cleaning_inputs.map(|_| psi_records.as_mut_slice()),
                },
            );
        }
    }
    let density = &*density;
    timings.density += density_started.elapsed();
    let force_started = Instant::now();
    let physics = context.physics;
    let magnetic: Option<&[MhdParticle]> = has_magnetic.then_some(&magnetic_records[..]);
    // Cleaning: psi = (psi/c_h) c_h with c_h = overclean x the fast speed
    // (now in `sound_speed`), formed by the force pass where it is read from
    // the predicted psi/c_h.
    let cleaning_inputs = cleaning_inputs.map(|(_, params)| (&psi_records[..], params));
    support.clear();
    support.extend(density.iter().map(|d| kernel.support(d.h)));
    let particles = &*particles;
    let force_inputs = ForceInputs {
        particles,
        mass: inputs.mass,
        support,
        // The density pass's subset: an inactive particle is read as a
        // neighbour, from the records made of its predicted state.
        active: inputs.active,
        pair_signal: context.physics.pair_signal,
        mhd: match (magnetic, inputs.magnetic) {
            (Some(particles), Some(m)) => Some(MhdInputs {
                particles,
                density,
                params: m.params,
                cleaning: cleaning_inputs,
                euler: inputs.euler,
            }),
            _ => None,
        },
    };
    let mut mhd_out = mhd_out;
    force_pass(
        kernel,
        context.grid,
        cells,
        &force_inputs,
        physics.force,
        ForceOutputs {
            force: &mut *force,
            heating,
            mhd: mhd_out.as_mut().map(MhdOutputs::reborrow),
            // The cleaning module writes d(psi/c_h)/dt once a particle's
            // div B is complete, and joins c_h to its signal speed.
            psi_rates: cleaning_out,
            potential_rates,
        },
    )?;
    timings.force += force_started.elapsed();
    Ok(())
}

/// Collective: `outcome` of this rank, or another rank's failure as this
/// rank's: grow the grid when any rank must (and none failed for good),
/// stop when any failed for good.
fn agree_on_failure(
    comm: &dyn Communicator,
    outcome: Result<(), PassFailure>,
) -> Result<(), PassFailure> {
    use parallel::halo::{Outcome, agree};
    let local = match &outcome {
        Ok(()) => Outcome::Done,
        Err(PassFailure::NeedsLargerGrid { .. }) => Outcome::GrowGrid,
        Err(_) => Outcome::Failed,
    };
    let (worst, rank) = agree(comm, local);
    match (outcome, worst) {
        (Err(e), _) if local == worst => Err(e),
        (_, Outcome::Done) => Ok(()),
        (_, Outcome::GrowGrid) => Err(PassFailure::NeedsLargerGrid { index: 0 }),
        (_, Outcome::Failed) => Err(PassFailure::OnAnotherRank { rank }),
    }
}

/// The number of cell groups of the single loop: at least
/// [`MIN_SINGLE_LOOP_GROUPS`], more (a power of two) only with more threads.
/// The reactions are summed group by group, so the result depends on the
/// number of groups, not on the number of threads: any thread count up to
/// `MIN_SINGLE_LOOP_GROUPS` gives bit-identical results.
fn single_loop_groups() -> usize {
    rayon::current_num_threads()
        .next_power_of_two()
        .max(MIN_SINGLE_LOOP_GROUPS)
}

/// The fewest cell groups the single loop sums its reactions in (more, a
/// power of two, only with more threads): the result depends on the number
/// of groups, so any thread count up to this one gives bit-identical
/// results. Each group holds a reaction buffer of 24 bytes (64 with MHD)
/// per particle of the cells around its own that its cells can reach, while
/// the loop runs.
pub const MIN_SINGLE_LOOP_GROUPS: usize = 4;

/// Occupied cells split into `count` runs of consecutive cells with about
/// equal numbers of particles (deterministic for a given count).
fn cell_groups(grid: &NeighbourGrid, cells: &[usize], count: usize) -> Vec<Vec<usize>> {
    let total = grid.n_particles().max(1);
    let count = count.max(1);
    let mut groups = vec![Vec::new(); count];
    let mut seen = 0usize;
    for &cell in cells {
        let group = (seen * count / total).min(count - 1);
        groups[group].push(cell);
        seen += grid.cell_range(cell).len();
    }
    groups.retain(|g| !g.is_empty());
    groups
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::passes::test_support::lattice_grid;

    /// The single loop's groups hold every occupied cell once, in cell
    /// order (each a run of consecutive cells), with particle counts within
    /// one cell's worth of an equal share.
    #[test]
    fn cell_groups_partition_the_cells_in_order_and_balance_them() {
        let grid = lattice_grid(12, 0.1, 0.1);
        let cells = grid.occupied_cells();
        let largest_cell = cells
            .iter()
            .map(|&c| grid.cell_range(c).len())
            .max()
            .unwrap();
        for count in [1, 2, 4, 8] {
            let groups = cell_groups(&grid, &cells, count);
            assert_eq!(groups.len(), count);
            let flat: Vec<usize> = groups.iter().flatten().copied().collect();
            assert_eq!(flat, cells, "{count} groups");
            let share = grid.n_particles() as f64 / count as f64;
            for g in &groups {
                let n: usize = g.iter().map(|&c| grid.cell_range(c).len()).sum();
                assert!(
                    (n as f64 - share).abs() <= largest_cell as f64,
                    "{n} particles against a share of {share} ({count} groups)"
                );
            }
        }
    }

    /// The tree's relative opening criterion reads the same |a| with
    /// either steps when a sink pulls the gas: with individual steps the
    /// pull, kept apart for the substeps' kicks, is added back. From the
    /// same initial evaluation (the same sums in the same order) the two
    /// agree bit for bit; the gas's own |a| alone (the criterion's input
    /// before) differs from it: the negative control.
    #[test]
    fn the_relative_criterion_sees_the_sinks_pull_with_either_steps() {
        let build = |timesteps: Timesteps| {
            let ic = sph_setup::Sphere::evrard(800, 1.2).build().unwrap();
            let mut physics = Physics::new(
                sph_kernels::KernelChoice::CubicM4,
                sph_hydro::eos::EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
            );
            physics.gravity = Some(sph_gravity::GravityParams {
                force_tolerance: 0.005,
                ..sph_gravity::GravityParams::default()
            });
            physics.loop_form = LoopForm::TwoPass;
            physics.sinks = Some(sph_gravity::SinkParams {
                density_threshold: None,
                accretion_radius: 0.05,
                ..sph_gravity::SinkParams::default()
            });
            physics.timesteps = timesteps;
            let sink = sph_core::Sink {
                id: u64::MAX,
                position: Vec3::new(0.3, -0.2, 0.1),
                velocity: Vec3::ZERO,
                mass: 2.0,
                spin: Vec3::ZERO,
                accretion_radius: 0.05,
            };
            Simulation::with_sinks(ic.domain, ic.particles, physics, vec![sink]).unwrap()
        };
        let whole = |sim: &Simulation| {
            let mut out = Vec::new();
            sim.whole_accelerations(&mut out);
            out
        };
        let global = build(Timesteps::Global);
        let individual = build(Timesteps::Individual);
        assert!(individual.sink_pull_kept_apart() && !global.sink_pull_kept_apart());
        let (a, b) = (whole(&individual), whole(&global));
        assert_eq!(a.len(), b.len());
        let differ: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
        assert!(
            differ.is_empty(),
            "{} of {} |a| differ, the first at particle {}: {:e} (individual) against {:e}",
            differ.len(),
            a.len(),
            differ[0],
            a[differ[0]],
            b[differ[0]]
        );
        let own: Vec<f64> = individual
            .particles
            .acceleration
            .iter()
            .map(|a| a.length())
            .collect();
        let largest_change = own
            .iter()
            .zip(whole(&global))
            .fold(0.0f64, |m, (o, w)| m.max((o - w).abs() / w));
        assert!(
            largest_change > 0.1,
            "the sink must change some |a| by more than 10%: {largest_change:e}"
        );
    }

    /// The density pass's zeta/Omega (the engine's `GravityDensity`)
    /// equals sph-gravity's own, summed over the tree's neighbour search
    /// (the oracle), to round-off: the same terms over the same
    /// neighbours in another order.
    #[test]
    fn the_density_pass_zeta_matches_the_gravity_crate_sums() {
        let ic = sph_setup::Sphere::evrard(2000, 1.2).build().unwrap();
        let mut physics = Physics::new(
            sph_kernels::KernelChoice::CubicM4,
            sph_hydro::eos::EquationOfState::Adiabatic { gamma: 5.0 / 3.0 },
        );
        physics.gravity = Some(sph_gravity::GravityParams::default());
        let sim = Simulation::new(ic.domain, ic.particles, physics).unwrap();
        let p = &sim.particles;
        let gravity = sim.gravity.as_ref().unwrap();
        let tree = sph_gravity::GravityTree::build(&p.position, &p.mass, &p.smoothing_length);
        let omega: Vec<f64> = sim.results.density.iter().map(|d| d.omega).collect();
        let oracle =
            sph_gravity::field::zeta_over_omega(gravity.softening(), &tree, &p.density, &omega);
        let zeta = &sim.results.gravity_zeta;
        let largest = oracle.iter().fold(0.0f64, |m, z| m.max(z.abs()));
        let worst = zeta
            .iter()
            .zip(&oracle)
            .fold(0.0f64, |m, (z, o)| m.max((z - o).abs()));
        assert!(largest > 0.0, "zeta must not vanish");
        assert!(
            worst < 1e-12 * largest,
            "density pass zeta differs from the tree's by {worst:e} (largest {largest:e})"
        );
    }
}
