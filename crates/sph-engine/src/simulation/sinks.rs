//! Sink particles in a run (Bate, Bonnell & Price 1995, "BBP95"; as
//! PHANTOM's `ptmass`, Price et al. 2018, PASA 35, e031, §2.8): point
//! masses integrated by the same kick-drift-kick as the gas, pulled by all
//! of it and pulling it (`sph_gravity::SinkGravity`, one pair function for
//! both halves), accreting the bound gas inside their radius and formed
//! where dense gas passes BBP95's checks (`sph_gravity::sinks`).
//!
//! * Steps: with global steps the sinks take the gas's step and their
//!   pull is part of the gas's acceleration; with individual ones the
//!   sinks and their pull on all the gas are kicked every substep (their
//!   field is evaluated at all the gas whenever any gas is), so that the
//!   pair forces stay pairwise in time (`kick_sink_pairs`).
//!   Their own limit C_force sqrt(r_acc/|a|) and the pairs'
//!   C_force sqrt(r^3/(m_k + m_l)) cap the step (global) or the block.
//! * Accretion and creation come between the drift and the evaluation,
//!   as PHANTOM's: the gas then holds its half-step velocities, the sink
//!   takes the accreted particle's mass, momentum and angular momentum
//!   (orbital about the sink, into its spin; `sph_gravity::sinks::accrete`)
//!   and the evaluation that follows no longer sees the particle, so no
//!   force between the removed gas and the rest is left half applied: with
//!   global steps and pairwise forces, mass, momentum and angular momentum
//!   of gas plus sinks change by round-off only.
//! * Accretion: gas about to be evaluated (all of it with global steps,
//!   the particles whose step ends now with individual ones) inside a
//!   sink's r_acc is accreted by the sink it is bound to most tightly
//!   (BBP95 §2.2.2 (i)-(iii); without checks inside f_acc r_acc), in
//!   particle order.
//! * Creation, every step (substep): among the gas about to be evaluated,
//!   the densest above the threshold at its last evaluation is tried
//!   first, at most [`CANDIDATES_PER_STEP`] of them, and the first to pass
//!   every check becomes a sink with all the gas within r_acc of it
//!   (BBP95 §2.2.1); at most one sink per step, as PHANTOM (which tries
//!   the densest active particle each step). With individual steps the
//!   group's inactive members join with their half-step velocities.
//! * A sink carries no magnetic field: the gas's B goes with the removed
//!   particles (its energy leaves the total, as in PHANTOM).

use super::individual::Schedule;
use super::*;
use sph_core::{Sink, retain_marked};
use sph_gravity::sinks::{Candidate, CreationRule, GasParticle, accrete, accretes, creation_check};
use sph_gravity::{GasField, PointMasses, SinkGravity, SinkParams};

/// The densest candidates tried for a new sink per step.
pub const CANDIDATES_PER_STEP: usize = 8;

/// What an evaluation of the sinks' field does with the gas's part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SinkFieldUse {
    /// Add it to the gas's accelerations (an evaluation).
    AddToGas,
    /// Only record it (a resumed run, whose stored accelerations hold it).
    Record,
}

/// The sinks of a run and what their integration keeps between steps.
#[derive(Debug, Clone)]
pub(crate) struct SinkSystem {
    params: SinkParams,
    gravity: SinkGravity,
    pub(super) sinks: Vec<Sink>,
    /// Each sink's acceleration at the last evaluation.
    acceleration: Vec<Vec3>,
    /// Gas particles accreted and sinks created since the simulation was
    /// built or resumed.
    pub(super) accreted: u64,
    pub(super) created: u64,
}

impl SinkSystem {
    pub(crate) fn new(params: SinkParams, physics: &Physics, sinks: Vec<Sink>) -> Self {
        Self {
            params,
            gravity: SinkGravity::new(physics.kernel, params.softening),
            acceleration: vec![Vec3::ZERO; sinks.len()],
            sinks,
            accreted: 0,
            created: 0,
        }
    }

    /// The longest step the sinks allow: C_force sqrt(r_acc/|a|) for each
    /// and C_force sqrt(r^3/(m_k + m_l)) for each pair (a free-fall time of
    /// the pair).
    pub(super) fn dt_limit(&self, c_force: f64) -> f64 {
        let mut limit = f64::INFINITY;
        for (k, s) in self.sinks.iter().enumerate() {
            let a = self.acceleration[k].length();
            if a > 0.0 {
                limit = limit.min(c_force * (s.accretion_radius / a).sqrt());
            }
            for o in &self.sinks[k + 1..] {
                let r = (s.position - o.position).length();
                limit = limit.min(c_force * (r * r * r / (s.mass + o.mass)).sqrt());
            }
        }
        limit
    }

    /// The sinks' mutual potential energy.
    pub(super) fn sink_sink_energy(&self) -> f64 {
        self.gravity.sink_sink_energy(&self.sinks)
    }
}

impl Simulation {
    /// Build a simulation with `sinks` present from the start (they need
    /// `[sinks]` in the physics and an open domain) and evaluate the
    /// initial derivatives, the sinks' pull included.
    pub fn with_sinks(
        domain: Domain,
        particles: Particles,
        physics: Physics,
        sinks: Vec<Sink>,
    ) -> Result<Self, EngineError> {
        Self::build(domain, particles, physics, sinks, None)
    }

    /// The sink particles (empty without `[sinks]`).
    pub fn sinks(&self) -> &[Sink] {
        self.sink_system.as_ref().map_or(&[], |s| &s.sinks)
    }

    /// Gas particles accreted by sinks and sinks created since the
    /// simulation was built or resumed.
    pub fn sink_events(&self) -> (u64, u64) {
        self.sink_system
            .as_ref()
            .map_or((0, 0), |s| (s.accreted, s.created))
    }

    /// Put back the sinks a restart stored (after [`Simulation::resume`]);
    /// their accelerations are computed again from the gas as it is, which
    /// is what the run had computed at that state.
    pub fn restore_sinks(&mut self, sinks: Vec<Sink>) -> Result<(), EngineError> {
        let Some(system) = &mut self.sink_system else {
            if sinks.is_empty() {
                return Ok(());
            }
            return Err(EngineError::InvalidParameter {
                parameter: "sinks",
                reason: format!(
                    "the restart holds {} sinks but the scene has no [sinks] section",
                    sinks.len()
                ),
            });
        };
        crate::modules::check_sinks(&sinks)?;
        system.acceleration = vec![Vec3::ZERO; sinks.len()];
        system.sinks = sinks;
        self.refresh_sink_field(None, SinkFieldUse::Record);
        Ok(())
    }

    /// v += dt a for every sink.
    pub(super) fn kick_sinks(&mut self, dt: f64) {
        if let Some(system) = &mut self.sink_system {
            for (s, a) in system.sinks.iter_mut().zip(&system.acceleration) {
                s.velocity += dt * *a;
            }
        }
    }

    /// With individual steps: v += dt a for every sink and v += dt a_sinks
    /// for every gas particle, a_sinks the sinks' pull at its present
    /// position (`refresh_sink_field` over all the gas each substep). The
    /// pair forces then act on both members over the same substep, so
    /// the sinks' exchange of momentum and angular momentum with the gas
    /// is exact to round-off however the gas is binned; a gas particle
    /// kicked by the sinks only on its own step, the sinks on every
    /// substep, left 3.7e-3 of sum m|v| in the dust test of
    /// `tests/tests/sinks.rs`. PHANTOM likewise integrates its sinks'
    /// pull on every particle with the sinks' own substeps
    /// (`step_extern`). Costs N x sinks pair evaluations per substep, as
    /// the drift costs N.
    pub(super) fn kick_sink_pairs(&mut self, dt: f64) {
        if self.sink_system.is_none() {
            return;
        }
        self.kick_sinks(dt);
        let p = &mut self.particles;
        for (i, a) in self.results.sink_acceleration.iter().enumerate() {
            if !p.is_fixed(i) {
                p.velocity[i] += dt * *a;
            }
        }
    }

    /// x += dt v for every sink.
    pub(super) fn drift_sinks(&mut self, dt: f64) {
        if let Some(system) = &mut self.sink_system {
            for s in &mut system.sinks {
                s.position += dt * s.velocity;
            }
        }
    }

    /// The sinks' pull at the gas `active` marks (all when `None`) and the
    /// gas's and the other sinks' pull on every sink, recorded for the
    /// diagnostics and the sinks' kicks; `use_` says whether the gas's
    /// accelerations take their part (`gas_part`).
    pub(super) fn refresh_sink_field(&mut self, active: Option<&[bool]>, gas_part: SinkFieldUse) {
        let Some(system) = &mut self.sink_system else {
            return;
        };
        let p = &mut self.particles;
        let results = &mut self.results;
        system.acceleration = system.gravity.field(
            &system.sinks,
            &PointMasses {
                position: &p.position,
                mass: &p.mass,
            },
            active,
            GasField {
                acceleration: &mut results.sink_acceleration,
                potential: &mut results.sink_potential,
            },
        );
        if gas_part == SinkFieldUse::AddToGas {
            for i in (0..p.len()).filter(|&i| active.is_none_or(|a| a[i])) {
                p.acceleration[i] += results.sink_acceleration[i];
            }
        }
    }

    /// Accretion onto the sinks of the gas `about_to_evaluate` marks (all
    /// when `None`), then the creation of at most one sink from it; the
    /// gas taken leaves the particles, the results and the schedule.
    /// Called after the drift, before the evaluation (module doc). An
    /// error when no gas would be left.
    pub(super) fn accrete_and_create(
        &mut self,
        about_to_evaluate: Option<&[bool]>,
        schedule: Option<&mut Schedule>,
    ) -> Result<(), EngineError> {
        if self.sink_system.is_none() {
            return Ok(());
        }
        let mut keep = vec![true; self.particles.len()];
        let accreted = self.accrete_gas(about_to_evaluate, &mut keep);
        // (`create_sink` does nothing without a threshold.)
        let created = self.create_sink(about_to_evaluate, &mut keep);
        if !(accreted || created) {
            return Ok(());
        }
        if !keep.contains(&true) {
            return Err(EngineError::InvalidParameter {
                parameter: "sinks",
                reason: format!(
                    "at step {} (t = {:e}) the sinks would take every gas particle left ({}): \
                     the run has nothing to evolve",
                    self.steps,
                    self.time,
                    keep.len()
                ),
            });
        }
        self.remove_gas(&keep, schedule);
        Ok(())
    }

    /// Gas particle `i` as the sink rules see it.
    fn gas_particle(&self, i: usize) -> GasParticle {
        let p = &self.particles;
        // An isothermal or barotropic gas has no u: 3/2 P/rho, PHANTOM's.
        let thermal_energy = match p.thermal() {
            Some(t) => t.internal_energy[i],
            None => 1.5 * self.physics.eos.state(p.density[i], 0.0).pressure / p.density[i],
        };
        GasParticle {
            position: p.position[i],
            velocity: p.velocity[i],
            mass: p.mass[i],
            smoothing_length: p.smoothing_length[i],
            thermal_energy,
        }
    }

    /// Accrete the bound gas among `candidates` (all when `None`) inside
    /// the sinks' radii (BBP95 §2.2.2); marks it in `keep`. Whether any was.
    fn accrete_gas(&mut self, candidates: Option<&[bool]>, keep: &mut [bool]) -> bool {
        let Some(system) = &self.sink_system else {
            return false;
        };
        let p = &self.particles;
        // Each particle's sink: among those that would accrete it, the one
        // it is most bound to (check (ii)).
        let mut claims: Vec<(usize, usize, GasParticle)> = Vec::new();
        for i in 0..p.len() {
            if !keep[i] || p.is_fixed(i) || candidates.is_some_and(|a| !a[i]) {
                continue;
            }
            let gas = self.gas_particle(i);
            let best = system
                .sinks
                .iter()
                .enumerate()
                .filter(|(_, s)| accretes(s, &gas, system.params.unconditional_fraction))
                .map(|(k, s)| {
                    let (r, v) = (gas.position - s.position, gas.velocity - s.velocity);
                    (k, 0.5 * v.length_squared() - s.mass / r.length())
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, _)) = best {
                claims.push((i, k, gas));
            }
        }
        if claims.is_empty() {
            return false;
        }
        let system = self.sink_system.as_mut().expect("sinks");
        for (i, k, gas) in &claims {
            system.sinks[*k] = accrete(&system.sinks[*k], gas);
            keep[*i] = false;
        }
        system.accreted += claims.len() as u64;
        true
    }

    /// Try the densest gas among `candidates` (all when `None`) above the
    /// threshold for a new sink (module doc); marks its group in `keep`.
    /// Whether one was made.
    fn create_sink(&mut self, candidates: Option<&[bool]>, keep: &mut [bool]) -> bool {
        let Some(system) = &self.sink_system else {
            return false;
        };
        let Some(threshold) = system.params.density_threshold else {
            return false;
        };
        let rule = CreationRule {
            density_threshold: threshold,
            accretion_radius: system.params.accretion_radius,
        };
        let p = &self.particles;
        let mut candidates: Vec<usize> = (0..p.len())
            .filter(|&i| {
                keep[i]
                    && !p.is_fixed(i)
                    && candidates.is_none_or(|c| c[i])
                    && p.density[i] > threshold
            })
            .collect();
        candidates.sort_by(|&a, &b| {
            p.density[b]
                .total_cmp(&p.density[a])
                .then(p.id[a].cmp(&p.id[b]))
        });
        for &i in candidates.iter().take(CANDIDATES_PER_STEP) {
            let centre = p.position[i];
            let members: Vec<usize> = (0..p.len())
                .filter(|&j| {
                    keep[j]
                        && !p.is_fixed(j)
                        && (p.position[j] - centre).length() < rule.accretion_radius
                })
                .collect();
            let group: Vec<GasParticle> = members.iter().map(|&j| self.gas_particle(j)).collect();
            let candidate = Candidate {
                density: p.density[i],
                smoothing_length: p.smoothing_length[i],
                position: centre,
                div_v: self.results.density[i].div_v,
            };
            let checked = creation_check(
                &candidate,
                &group,
                &system.sinks,
                &rule,
                system.gravity.softening(),
            );
            if checked.is_err() {
                continue;
            }
            let seed = self.gas_particle(i);
            let mut sink = Sink {
                id: p.id[i],
                position: seed.position,
                velocity: seed.velocity,
                mass: seed.mass,
                spin: Vec3::ZERO,
                accretion_radius: rule.accretion_radius,
            };
            for (gas, &j) in group.iter().zip(&members) {
                if j != i {
                    sink = accrete(&sink, gas);
                }
            }
            for &j in &members {
                keep[j] = false;
            }
            let system = self.sink_system.as_mut().expect("sinks");
            system.sinks.push(sink);
            system.acceleration.push(Vec3::ZERO);
            system.accreted += members.len() as u64 - 1;
            system.created += 1;
            return true;
        }
        false
    }

    /// Drop the gas `keep` does not mark from the particles, the results,
    /// and the schedule.
    fn remove_gas(&mut self, keep: &[bool], schedule: Option<&mut Schedule>) {
        self.particles.retain(keep);
        self.results.retain(keep);
        if !self.euler_field.is_empty() {
            retain_marked(&mut self.euler_field, keep);
        }
        if let Some(s) = schedule {
            s.retain(keep);
        }
    }
}
