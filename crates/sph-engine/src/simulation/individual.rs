//! Individual (hierarchical block) timesteps: the kick-drift-kick leapfrog
//! over PHANTOM's power-of-two bins (`crate::time_bins`; Price et al. 2018,
//! PASA 35, e031, §2.3.2).
//!
//! Each particle's step is its own limit rounded down to a bin of the
//! block (`max_dt`, or the block's share of the time left to `t_end`). A
//! particle takes its opening half-kick when its step begins, is drifted
//! with every substep, and at the end of its step is evaluated (density and
//! forces over the active particles only) and takes its closing half-kick.
//! An inactive neighbour is read as it is predicted to the evaluation:
//! every evolved field (v, u, B/rho, psi/c_h, the Euler potentials) as
//! value + (t - t_mid) rate, where the stored value is the half-kicked one
//! and t_mid the middle of the particle's step (so that an active
//! particle's prediction is the global form's v + dt/2 a exactly), with
//! the h and Omega of its last evaluation.
//!
//! The neighbour limiter (Saitoh & Makino 2009): the density pass tells
//! each particle the deepest bin among the active particles it meets
//! ([`crate::passes::BinNeighbours`]). An active particle's next bin is at
//! least that minus [`NEIGHBOUR_BINS`]; an inactive particle whose
//! neighbour is deeper than that is woken: its step is cut to end on the
//! next tick its required bin can end on, and its opening kick is cut to
//! match (value -= (cut/2) rate, with the rates it was opened with).
//!
//! Global quantities are as the global form has them: the cleaning speed is
//! each particle's own fast speed (no global c_h is taken), and the driving
//! and the external potentials act on the active particles at the
//! evaluation time.

use super::*;
use crate::time_bins::{
    BLOCK_TICKS, BinError, NEIGHBOUR_BINS, bin_for, next_bin, starts_on, step_ticks, wake_step,
};
use crate::{TimestepDiagnostics, Timesteps};
use sph_core::permutation::Cycles;
use std::sync::atomic::{AtomicU8, Ordering};

/// The schedule of the individual timesteps: per particle in cell order
/// (permuted with the particles at every evaluation), and the block's clock.
#[derive(Debug, Clone, Default)]
pub(super) struct Schedule {
    /// Each particle's bin (its step is `block / 2^bin` unless it was woken).
    bin: Vec<u8>,
    /// The ticks its present step started and ends on.
    start: Vec<u64>,
    end: Vec<u64>,
    /// Its step in the previous block (a step at most doubles from one
    /// block to the next, as within one); 0 before the first.
    previous_dt: Vec<f64>,
    /// Whether its step begins at the present tick (it takes its opening
    /// kick).
    opening: Vec<bool>,
    /// The present tick in the block (0: at the block's start, where every
    /// particle is synchronised), the block's length and its start time.
    tick: u64,
    block: f64,
    block_start: f64,
    /// For the evaluation being made: which particles end their step, how
    /// far each particle's fields are predicted, the step each active one
    /// ends, and the deepest neighbour bin each one met.
    active: Vec<bool>,
    predict: Vec<f64>,
    switch: Vec<f64>,
    deepest: DeepestBins,
    /// Particle updates (active particles evaluated) in the last substep.
    updates: u64,
    /// The spans of the kicks of one substep (the opening, closing or
    /// wake-up kick of each particle, 0 for the others), kept so that a
    /// substep allocates no particle-sized array for them.
    kick_spans: Vec<f64>,
    /// Whether the neighbour limiter is off (a negative control only).
    limiter_off: bool,
}

/// The deepest neighbour bin of each particle, filled in parallel by the
/// density pass (a maximum, so in any order the same).
#[derive(Debug, Default)]
struct DeepestBins(Vec<AtomicU8>);

impl Clone for DeepestBins {
    fn clone(&self) -> Self {
        Self(
            self.0
                .iter()
                .map(|d| AtomicU8::new(d.load(Ordering::Relaxed)))
                .collect(),
        )
    }
}

impl Schedule {
    fn quantum(&self) -> f64 {
        self.block / BLOCK_TICKS as f64
    }

    fn time_of(&self, tick: u64) -> f64 {
        self.block_start + tick as f64 * self.quantum()
    }

    /// Keep the particles `keep` marks (accreted gas leaves).
    pub(super) fn retain(&mut self, keep: &[bool]) {
        use sph_core::retain_marked;
        retain_marked(&mut self.bin, keep);
        retain_marked(&mut self.start, keep);
        retain_marked(&mut self.end, keep);
        retain_marked(&mut self.previous_dt, keep);
        retain_marked(&mut self.opening, keep);
        retain_marked(&mut self.active, keep);
        retain_marked(&mut self.predict, keep);
        retain_marked(&mut self.switch, keep);
        retain_marked(&mut self.deepest.0, keep);
    }

    /// Reorder every per-particle array as the particles were (`order`).
    pub(super) fn permute(&mut self, order: &[u32], cycles: &Cycles) {
        cycles.apply(&mut self.bin, order);
        cycles.apply(&mut self.start, order);
        cycles.apply(&mut self.end, order);
        cycles.apply(&mut self.previous_dt, order);
        cycles.apply(&mut self.opening, order);
    }

    /// The active set, the spans and fresh limiter slots for an evaluation
    /// at `next` (in the present particle order).
    pub(super) fn prepare(&mut self, next: u64) {
        let n = self.bin.len();
        let q = self.quantum();
        self.active.clear();
        self.active.extend((0..n).map(|i| self.end[i] == next));
        self.predict.clear();
        self.predict.extend((0..n).map(|i| {
            // t - t_mid = (2 next - start - end) q / 2, exact in ticks.
            let twice = 2 * next as i128 - self.start[i] as i128 - self.end[i] as i128;
            twice as f64 * (0.5 * q)
        }));
        self.switch.clear();
        self.switch.extend((0..n).map(|i| {
            if self.active[i] {
                (self.end[i] - self.start[i]) as f64 * q
            } else {
                0.0
            }
        }));
        self.deepest.0.clear();
        self.deepest.0.extend((0..n).map(|_| AtomicU8::new(0)));
    }

    /// What the passes read of the schedule.
    pub(super) fn spans(&self) -> (TimeSpans<'_>, TimeSpans<'_>, &[bool], BinNeighbours<'_>) {
        (
            TimeSpans::PerParticle(&self.predict),
            TimeSpans::PerParticle(&self.switch),
            &self.active,
            BinNeighbours {
                bins: &self.bin,
                deepest: &self.deepest.0,
            },
        )
    }

    /// The smallest bin the neighbours of particle `i` allow it.
    fn floor(&self, i: usize) -> u8 {
        if self.limiter_off {
            return 0;
        }
        self.deepest.0.get(i).map_or(0, |d| {
            d.load(Ordering::Relaxed).saturating_sub(NEIGHBOUR_BINS)
        })
    }

    /// Half of each marked particle's present step (0 for the others),
    /// into `kick_spans`: the spans of its opening or closing kick.
    fn half_steps(&mut self, marked: impl Fn(&Self, usize) -> bool) {
        let q = self.quantum();
        let mut spans = std::mem::take(&mut self.kick_spans);
        spans.clear();
        spans.extend((0..self.start.len()).map(|i| {
            if marked(self, i) {
                0.5 * (self.end[i] - self.start[i]) as f64 * q
            } else {
                0.0
            }
        }));
        self.kick_spans = spans;
    }

    /// The `.ev` columns of the schedule, with the simulation's particle
    /// updates so far.
    pub(super) fn diagnostics(&self, particle_updates: u64) -> TimestepDiagnostics {
        TimestepDiagnostics {
            updates: particle_updates,
            deepest_bin: self.bin.iter().copied().max().unwrap_or(0),
        }
    }

    /// Particles per bin (index: bin), up to the deepest occupied.
    pub(super) fn occupancy(&self) -> Vec<u64> {
        let deepest = self.bin.iter().copied().max().unwrap_or(0) as usize;
        let mut counts = vec![0u64; deepest + 1];
        for &b in &self.bin {
            counts[b as usize] += 1;
        }
        counts
    }
}

impl Simulation {
    /// Choose how the steps are taken. Switching is allowed whenever the
    /// particles are synchronised (always, with global steps; at the end
    /// of a block with individual ones). The next steps are chosen from
    /// the last evaluation's limits, made with the Courant signal speed
    /// of the form then in force: with `signal = auto` (own with global
    /// steps, pair with individual ones) the first block after a switch
    /// still uses the old one. Set `Physics::timesteps` before
    /// [`Simulation::new`] to start with the right limits, as a scene
    /// does.
    pub fn set_timesteps(&mut self, timesteps: Timesteps) -> Result<(), EngineError> {
        if !self.synchronised() {
            return Err(EngineError::InvalidParameter {
                parameter: "run.timesteps",
                reason: "the particles are between the bins' synchronisation points".into(),
            });
        }
        let mut physics = self.physics.clone();
        physics.timesteps = timesteps;
        physics.validate()?;
        self.physics = physics;
        self.schedule = match timesteps {
            Timesteps::Global => None,
            Timesteps::Individual => Some(Schedule::default()),
        };
        Ok(())
    }

    /// Switch the neighbour limiter of the individual timesteps off (or on
    /// again): without it a particle in a long step does not feel a shock
    /// that arrives during it (a negative control for the tests; no run
    /// should want it off).
    pub fn set_neighbour_limiter(&mut self, on: bool) {
        if let Some(s) = &mut self.schedule {
            s.limiter_off = !on;
        }
    }

    /// How the steps are taken.
    pub fn timesteps(&self) -> Timesteps {
        match self.schedule {
            Some(_) => Timesteps::Individual,
            None => Timesteps::Global,
        }
    }

    /// Whether every particle's step ends now (always with global steps).
    pub fn synchronised(&self) -> bool {
        self.schedule.as_ref().is_none_or(|s| s.tick == 0)
    }

    /// With individual timesteps at a synchronisation point, what a restart
    /// must carry to continue bit for bit.
    pub fn schedule_state(&self) -> Option<ScheduleState> {
        let s = self.schedule.as_ref().filter(|s| s.tick == 0)?;
        let n = self.particles.len();
        // Before the first block: bins 0 and no previous step, which start
        // the first block as a fresh schedule does.
        let started = s.bin.len() == n;
        let density = &self.results.density;
        Some(ScheduleState {
            bin: if started { s.bin.clone() } else { vec![0; n] },
            previous_dt: if started {
                s.previous_dt.clone()
            } else {
                vec![0.0; n]
            },
            dt_limit: self.results.dt_limit.clone(),
            neighbour_bin: (0..n)
                .map(|i| s.deepest.0.get(i).map_or(0, |d| d.load(Ordering::Relaxed)))
                .collect(),
            omega: density.iter().map(|d| d.omega).collect(),
            div_v: density.iter().map(|d| d.div_v).collect(),
            potential_field: (self.physics.euler_potentials.is_some())
                .then(|| self.euler_field.clone()),
            gravity_zeta: (!self.results.gravity_zeta.is_empty())
                .then(|| self.results.gravity_zeta.clone()),
        })
    }

    /// Continue the individual timesteps from `state` (after
    /// [`Simulation::resume`], with the restart's particles in the same
    /// order), so that the run goes on bit for bit.
    pub fn restore_schedule(&mut self, state: ScheduleState) -> Result<(), EngineError> {
        let n = self.particles.len();
        let schedule = self
            .schedule
            .as_mut()
            .ok_or(EngineError::InvalidParameter {
                parameter: "run.timesteps",
                reason: "the restart carries individual timesteps but the scene's are global"
                    .into(),
            })?;
        let lengths = [
            state.bin.len(),
            state.previous_dt.len(),
            state.dt_limit.len(),
            state.neighbour_bin.len(),
            state.omega.len(),
            state.div_v.len(),
        ];
        if lengths.iter().any(|&l| l != n) {
            return Err(EngineError::InvalidParameter {
                parameter: "restart",
                reason: format!("the timestep state has {lengths:?} values for {n} particles"),
            });
        }
        match (
            &state.potential_field,
            self.physics.euler_potentials.is_some(),
        ) {
            (Some(field), true) if field.len() == n => {}
            (None, false) => {}
            (field, euler) => {
                return Err(EngineError::InvalidParameter {
                    parameter: "restart",
                    reason: format!(
                        "the timestep state has {} values of the Euler potentials' field for \
                         {n} particles, {} Euler potentials",
                        field.as_ref().map_or(0, Vec::len),
                        if euler { "with" } else { "without" }
                    ),
                });
            }
        }
        let with_zeta = !self.results.gravity_zeta.is_empty();
        match &state.gravity_zeta {
            Some(zeta) if with_zeta && zeta.len() == n => {}
            None if !with_zeta => {}
            zeta => {
                return Err(EngineError::InvalidParameter {
                    parameter: "restart",
                    reason: format!(
                        "the timestep state has {} values of self-gravity's zeta for {n} \
                         particles, {} the grad-h term",
                        zeta.as_ref().map_or(0, Vec::len),
                        if with_zeta { "with" } else { "without" }
                    ),
                });
            }
        }
        schedule.bin = state.bin;
        schedule.previous_dt = state.previous_dt;
        schedule.deepest =
            DeepestBins(state.neighbour_bin.into_iter().map(AtomicU8::new).collect());
        schedule.tick = 0;
        self.results.dt_limit = state.dt_limit;
        if let Some(field) = state.potential_field {
            self.euler_field = field;
        }
        if let Some(zeta) = state.gravity_zeta {
            self.results.gravity_zeta = zeta;
        }
        for (i, d) in self.results.density.iter_mut().enumerate() {
            d.omega = state.omega[i];
            d.div_v = state.div_v[i];
        }
        Ok(())
    }

    /// With individual timesteps, particles per bin (bin 0: the block) and
    /// the particles the last substep updated.
    pub fn bin_occupancy(&self) -> Option<(Vec<u64>, u64)> {
        self.schedule.as_ref().map(|s| (s.occupancy(), s.updates))
    }

    /// One substep of the individual timesteps, not passing `t_end`.
    pub(super) fn step_individual(&mut self, t_end: f64) -> Result<Diagnostics, EngineError> {
        let started = Instant::now();
        let before = self.timings;
        let mut schedule = self.schedule.take().expect("individual timesteps");
        if schedule.tick == 0 {
            self.start_block(&mut schedule, t_end)?;
        }
        // Opening kicks of the steps that begin now.
        let q = schedule.quantum();
        schedule.half_steps(|s, i| s.opening[i]);
        self.kick(TimeSpans::PerParticle(&schedule.kick_spans));
        schedule.opening.fill(false);
        let next = schedule.end.iter().copied().min().unwrap_or(BLOCK_TICKS);
        let now = schedule.time_of(schedule.tick);
        let then = if next == BLOCK_TICKS {
            schedule.block_start + schedule.block
        } else {
            schedule.time_of(next)
        };
        let dt = then - now;
        // The sinks and their pull on all the gas step with every substep.
        self.kick_sink_pairs(0.5 * dt);
        self.drift(dt);
        self.drift_sinks(dt);
        self.predict_inactive_h(&schedule, next, dt);
        // Accretion by, and creation from, the gas about to be evaluated.
        if self.sink_system.is_some() {
            let ending: Vec<bool> = schedule.end.iter().map(|&e| e == next).collect();
            let events = self.accrete_and_create(Some(&ending), Some(&mut schedule));
            if let Err(e) = events {
                self.schedule = Some(schedule);
                return Err(e);
            }
        }
        self.steps += 1;
        self.evaluation_time = then;
        let evaluated = self.evaluate_individual(&mut schedule, next);
        if let Err(e) = evaluated {
            self.schedule = Some(schedule);
            return Err(e);
        }
        // Closing kicks of the steps that end now, and the next bins.
        schedule.half_steps(|s, i| s.active[i]);
        self.kick(TimeSpans::PerParticle(&schedule.kick_spans));
        self.kick_sink_pairs(0.5 * dt);
        schedule.updates = schedule.active.iter().filter(|&&a| a).count() as u64;
        self.particle_updates += schedule.updates;
        if next == BLOCK_TICKS {
            // Every step ends with the block; the next block re-bins them all.
            for i in 0..self.particles.len() {
                schedule.previous_dt[i] = (schedule.end[i] - schedule.start[i]) as f64 * q;
            }
            schedule.tick = 0;
            self.time = then;
            if self.physics.driving.is_some() {
                self.remove_bulk_motion();
            }
        } else {
            let rebinned = self.rebin(&mut schedule, next);
            if let Err(e) = rebinned {
                self.schedule = Some(schedule);
                return Err(e);
            }
            self.wake(&mut schedule, next);
            schedule.tick = next;
            self.time = then;
        }
        self.schedule = Some(schedule);
        self.finish_step(dt, started, before)
    }

    /// Subtract the mass-weighted mean velocity (PHANTOM's
    /// `correct_bulk_motion`). The driving's force has no mean over the
    /// particles it acts on at one time, but with individual steps its
    /// impulses on them are weighted by their different step lengths, so
    /// a net momentum builds up: 3% of sum m|v| over four crossing times of
    /// the 16^3 Mach-10 box without this correction (measured by hand with
    /// it removed; the hydro forces alone leave far less). Removed where
    /// the bins synchronise, in particle order.
    fn remove_bulk_motion(&mut self) {
        let p = &mut self.particles;
        let (mut momentum, mut mass) = (Vec3::ZERO, 0.0);
        for i in (0..p.len()).filter(|&i| !p.is_fixed(i)) {
            momentum += p.mass[i] * p.velocity[i];
            mass += p.mass[i];
        }
        if mass > 0.0 {
            let bulk = momentum / mass;
            for i in 0..p.len() {
                if !p.is_fixed(i) {
                    p.velocity[i] -= bulk;
                }
            }
        }
    }

    /// The block's length and every particle's bin at its start, where all
    /// are synchronised: the block is `max_dt`, or less to end at `t_end`,
    /// or the largest limit when there is no `max_dt`.
    fn start_block(&mut self, schedule: &mut Schedule, t_end: f64) -> Result<(), EngineError> {
        let n = self.particles.len();
        let limits = &self.results.dt_limit;
        let largest = limits
            .iter()
            .copied()
            .filter(|l| l.is_finite())
            .fold(0.0, f64::max);
        let mut block = self.max_dt.min(t_end - self.time);
        if let Some(system) = &self.sink_system {
            block = block.min(system.dt_limit(self.physics.timestep.force));
        }
        if !block.is_finite() {
            block = largest;
        }
        if !(block.is_finite() && block > 0.0) {
            return Err(EngineError::InvalidParameter {
                parameter: "dt",
                reason: format!(
                    "no finite block for the individual timesteps at step {}: set run.max_dt",
                    self.steps
                ),
            });
        }
        let first = schedule.bin.len() != n;
        if first {
            schedule.bin = vec![0; n];
            schedule.previous_dt = vec![0.0; n];
        }
        schedule.block = block;
        schedule.block_start = self.time;
        schedule.tick = 0;
        schedule.start = vec![0; n];
        schedule.end = vec![0; n];
        schedule.opening = vec![true; n];
        for i in 0..n {
            // A step at most doubles from one block to the next.
            let previous = schedule.previous_dt[i];
            let limit = if previous > 0.0 {
                limits[i].min(2.0 * previous)
            } else {
                limits[i]
            };
            let wanted = self.bin_of(i, limit, block)?;
            let bin = wanted.max(schedule.floor(i));
            schedule.bin[i] = bin;
            schedule.end[i] = step_ticks(bin);
        }
        Ok(())
    }

    /// The bin of particle `i`'s `limit` in a block of `block`.
    fn bin_of(&self, i: usize, limit: f64, block: f64) -> Result<u8, EngineError> {
        bin_for(limit, block).map_err(|BinError::TooShort { limit, shortest }| {
            EngineError::TimestepTooShort {
                step: self.steps,
                id: self.particles.id[i],
                limit,
                shortest,
            }
        })
    }

    /// The next bin of each particle whose step ended at `next`, from its
    /// new limit and its neighbours' bins; its next step starts there.
    fn rebin(&mut self, schedule: &mut Schedule, next: u64) -> Result<(), EngineError> {
        for i in 0..self.particles.len() {
            if !schedule.active[i] {
                continue;
            }
            let wanted = self.bin_of(i, self.results.dt_limit[i], schedule.block)?;
            let mut bin = next_bin(schedule.bin[i], wanted, schedule.floor(i), next);
            // A woken particle's step may end off its own bin's boundaries.
            while !starts_on(bin, next) {
                bin += 1;
            }
            schedule.bin[i] = bin;
            schedule.start[i] = next;
            schedule.end[i] = next + step_ticks(bin);
            schedule.opening[i] = true;
        }
        Ok(())
    }

    /// Wake each inactive particle whose neighbour sits more than
    /// [`NEIGHBOUR_BINS`] deeper (PHANTOM's `ibin_wake`): it joins the
    /// present step of its required bin, the one that contains `now`. The
    /// time since its step began up to that step's start is integrated with
    /// the rates it was opened with (v0 + (t' - t0) a0, a first-order piece
    /// on a part where no neighbour pushed it), and its opening kick becomes
    /// half the new step from there; the drift since the new step's start
    /// is corrected to the new velocity. Its closing kick is then half the
    /// new, short step, not half the long one it was woken in.
    fn wake(&mut self, schedule: &mut Schedule, now: u64) {
        let q = schedule.quantum();
        let mut cuts = std::mem::take(&mut schedule.kick_spans);
        cuts.clear();
        cuts.resize(self.particles.len(), 0.0);
        let mut any = false;
        for i in 0..self.particles.len() {
            let required = schedule.floor(i);
            if schedule.active[i] || required <= schedule.bin[i] {
                continue;
            }
            let (start, end) = wake_step(schedule.start[i], schedule.end[i], required, now);
            if end < schedule.end[i] {
                // The opening kick was (end - start)/2 rate; it becomes
                // (start' - start) + (end' - start')/2.
                let old = 0.5 * (schedule.end[i] - schedule.start[i]) as f64;
                let new = (start - schedule.start[i]) as f64 + 0.5 * (end - start) as f64;
                cuts[i] = (new - old) * q;
                schedule.start[i] = start;
                schedule.end[i] = end;
                schedule.bin[i] = required;
                any = true;
            }
        }
        if any {
            let p = &mut self.particles;
            for i in 0..p.len() {
                if cuts[i] != 0.0 && !p.is_fixed(i) {
                    let since_start = (now - schedule.start[i]) as f64 * q;
                    let x = p.position[i] + (cuts[i] * since_start) * p.acceleration[i];
                    p.position[i] = self.domain.wrap(x);
                }
            }
            self.kick(TimeSpans::PerParticle(&cuts));
        }
        schedule.kick_spans = cuts;
    }

    /// h of each particle that stays inactive at `next`, predicted over the
    /// substep `dt` from its last div v as PHANTOM predicts every h,
    /// dh/dt = -(h/(3 rho)) drho/dt = (h/3) div v, so that an inactive
    /// neighbour that is being compressed is read with the density
    /// rho = m (hfact/h)^3 it has reached, not the one of its last
    /// evaluation.
    fn predict_inactive_h(&mut self, schedule: &Schedule, next: u64, dt: f64) {
        let hfact = self.physics.hfact;
        let p = &mut self.particles;
        for i in 0..p.len() {
            if schedule.end[i] == next || p.is_fixed(i) {
                continue;
            }
            let d = &mut self.results.density[i];
            d.h *= 1.0 + dt * d.div_v / 3.0;
            p.smoothing_length[i] = d.h;
            p.density[i] = d.density(p.mass[i], hfact);
        }
    }

    /// The evaluation at tick `next` over the particles whose step ends
    /// there.
    fn evaluate_individual(
        &mut self,
        schedule: &mut Schedule,
        next: u64,
    ) -> Result<(), EngineError> {
        self.evaluate(Stepping::Individual { schedule, next })
    }
}

/// How an evaluation predicts and which particles it evaluates.
pub(super) enum Stepping<'s> {
    /// Every particle, predicted `predict` ahead, its switch evolved over
    /// `switch`.
    Global { predict: f64, switch: f64 },
    /// The particles whose step ends at tick `next`.
    Individual {
        schedule: &'s mut Schedule,
        next: u64,
    },
}
