//! A simulation's place among the ranks: its communicator, the cut of the
//! box, moving particles to their owners and re-cutting by measured work.

use super::decomposition::{Decomposition, bits_for};
use super::{Communicator, all_gather, max_over_ranks, sum_counts};
use sph_core::{CoreError, Domain, Particles, Vec3};
use std::sync::Arc;

/// The busiest rank may carry this much more than the mean work before
/// the cells are re-cut (the cut itself balances to within one top cell).
pub const REBALANCE_THRESHOLD: f64 = 0.05;

/// The work of one particle in an evaluation, as the cut balances it:
/// its neighbours times the h iterations plus one (the density pass walks
/// the trial list once per iteration, the force pass once), at least 1.
/// A count, not a time: the cut stays a function of the state, so a rank
/// count gives bit-identical runs.
pub fn particle_work(neighbours: u32, evaluations: u32) -> u64 {
    u64::from(neighbours) * (u64::from(evaluations) + 1) + 1
}

/// What a rank has done with the others, for the performance figures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ParallelStats {
    /// This rank.
    pub rank: usize,
    /// The number of ranks.
    pub ranks: usize,
    /// This rank's own particles at the last evaluation.
    pub own: u64,
    /// Ghosts received at the last evaluation (the halo fraction is
    /// `ghosts / own`).
    pub ghosts: u64,
    /// Words (8 bytes) this rank sent since the start: halo particles,
    /// their records, and migrating particles.
    pub words_sent: u64,
    /// Evaluations made.
    pub evaluations: u64,
    /// Times the cells were re-cut by work.
    pub rebalances: u64,
    /// This rank's work at the last measurement (the sum over its
    /// particles of [`particle_work`]).
    pub work: u64,
    /// The largest rank's work over the mean at the last measurement.
    pub imbalance: f64,
}

/// The communicator, the cut, and the statistics.
#[derive(Debug, Clone)]
pub(crate) struct World {
    pub comm: Arc<dyn Communicator>,
    pub decomposition: Decomposition,
    pub stats: ParallelStats,
    /// The busiest rank's excess over the mean work that triggers a re-cut.
    pub threshold: f64,
}

impl World {
    /// Cut `domain` among the ranks by particle count, and move each of
    /// `particles` (this rank's part of the system: any part, the union
    /// over the ranks being the system) to its owner. Collective.
    pub fn distribute(
        comm: Arc<dyn Communicator>,
        domain: &Domain,
        particles: &mut Particles,
    ) -> Result<Self, CoreError> {
        // The particles' extent, for the open axes.
        let mut bounds = [f64::NEG_INFINITY; 6];
        for x in &particles.position {
            for a in 0..3 {
                bounds[a] = bounds[a].max(-x[a]);
                bounds[3 + a] = bounds[3 + a].max(x[a]);
            }
        }
        max_over_ranks(&*comm, &mut bounds);
        let finite = |v: f64, fallback: f64| if v.is_finite() { v } else { fallback };
        let extent = (
            Vec3::new(
                -finite(bounds[0], 0.0),
                -finite(bounds[1], 0.0),
                -finite(bounds[2], 0.0),
            ),
            Vec3::new(
                finite(bounds[3], 0.0),
                finite(bounds[4], 0.0),
                finite(bounds[5], 0.0),
            ),
        );
        let bits = bits_for(comm.size());
        let cells = 1usize << (3 * bits);
        let uncut = Decomposition::new(domain, extent, bits, &vec![0; cells], comm.size());
        let mut work = uncut.cell_work(&particles.position, std::iter::repeat(1));
        sum_counts(&*comm, &mut work);
        let stats = ParallelStats {
            rank: comm.rank(),
            ranks: comm.size(),
            ..ParallelStats::default()
        };
        let mut world = Self {
            decomposition: uncut.recut(&work),
            comm,
            stats,
            threshold: REBALANCE_THRESHOLD,
        };
        world.migrate(particles)?;
        Ok(world)
    }

    /// Send each particle whose cell another rank owns to that rank, and
    /// append the particles that arrive (in rank order). Collective.
    pub fn migrate(&mut self, particles: &mut Particles) -> Result<(), CoreError> {
        let (me, size) = (self.comm.rank(), self.comm.size());
        let mut leaving: Vec<Vec<usize>> = vec![Vec::new(); size];
        let mut keep = vec![true; particles.len()];
        for (i, &x) in particles.position.iter().enumerate() {
            let owner = self.decomposition.owner_of(x);
            if owner != me {
                leaving[owner].push(i);
                keep[i] = false;
            }
        }
        let mut outgoing = vec![Vec::new(); size];
        for (r, list) in leaving.iter().enumerate() {
            if !list.is_empty() {
                particles.pack(list, &mut outgoing[r]);
                self.stats.words_sent += outgoing[r].len() as u64;
            }
        }
        let per_particle = particles.words_per_particle().max(1);
        let incoming = self.comm.exchange(outgoing);
        if keep.iter().any(|k| !k) {
            particles.retain(&keep);
        }
        for words in &incoming {
            particles.append_packed(words, words.len() / per_particle)?;
        }
        Ok(())
    }

    /// Measure the work of `weights` (one per particle), and when the
    /// busiest rank carries more than the threshold over the mean
    /// ([`REBALANCE_THRESHOLD`] unless set),
    /// re-cut the cells by the work they hold. Returns whether it re-cut
    /// (the caller then migrates). Collective.
    pub fn rebalance_if_needed(&mut self, positions: &[Vec3], weights: &[u64]) -> bool {
        let work: u64 = weights.iter().sum();
        let all = all_gather(&*self.comm, &[work]);
        let total: u64 = all.iter().map(|w| w[0]).sum();
        let busiest = all.iter().map(|w| w[0]).max().unwrap_or(0);
        let mean = total as f64 / self.comm.size() as f64;
        self.stats.work = work;
        self.stats.imbalance = if mean > 0.0 {
            busiest as f64 / mean
        } else {
            1.0
        };
        if self.stats.imbalance <= 1.0 + self.threshold {
            return false;
        }
        let mut cells = self
            .decomposition
            .cell_work(positions, weights.iter().copied());
        sum_counts(&*self.comm, &mut cells);
        self.decomposition = self.decomposition.recut(&cells);
        self.stats.rebalances += 1;
        true
    }
}
