//! The halo: the other ranks' particles a rank's own particles interact
//! with. Before the density pass each rank sends every particle within the
//! grid's search radius of another rank's cells to that rank, whole (its
//! position, h, velocity and every evolved field: what the density pass
//! reads of a neighbour); the receiver appends them after its own. After
//! the density pass, each owner sends what it made of those particles (h,
//! Omega and the force records) to the same ranks in the same order, so
//! the force pass reads every neighbour exactly as its owner computed it.

use super::decomposition::Decomposition;
use super::{Communicator, all_gather};
use crate::passes::DensityResult;
use sph_core::wire::Words;
use sph_core::{CoreError, Particles};
use sph_hydro::force::ForceParticle;
use sph_mhd::MhdParticle;

/// The ghosts of one evaluation, by the particles' indices before the
/// grid renumbered them.
#[derive(Debug, Clone, Default)]
pub(crate) struct Halo {
    /// This rank's own particles (indices `0..local` before renumbering).
    pub local: usize,
    /// For each rank, the own particles sent to it, in sending order.
    sent: Vec<Vec<u32>>,
    /// For each rank, how many of its particles arrived (appended after the
    /// own ones in rank order).
    received: Vec<usize>,
    /// Words sent by this rank (particles now, records later), for the
    /// communication statistics.
    pub words_sent: u64,
}

/// The ghosts by their indices after renumbering.
#[derive(Debug, Clone, Default)]
pub(crate) struct RenumberedHalo {
    /// Whether each particle (new index) is this rank's own.
    pub own: Vec<bool>,
    sent: Vec<Vec<u32>>,
    received: Vec<Vec<u32>>,
}

/// How far the particles reach in one evaluation: each particle `reach`
/// times its h (R x the trial headroom x the grid's growth: as far as its
/// h may grow in the evaluation and still be found by its neighbours'
/// trial lists), and its consequence per top cell.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reach {
    /// Reach per unit h.
    pub per_h: f64,
}

impl Halo {
    /// Send each of this rank's `particles` to every rank owning a cell
    /// `c` within max(its own reach, the reach of `c`'s particles) of it,
    /// and append the ghosts that arrive. Collective (it first learns every
    /// cell's reach from its owner).
    pub fn gather(
        comm: &dyn Communicator,
        decomposition: &Decomposition,
        particles: &mut Particles,
        reach: Reach,
    ) -> Result<Self, CoreError> {
        let (me, size) = (comm.rank(), comm.size());
        let local = particles.len();
        // Each cell's reach is its owner's particles' largest.
        let mut cell_reach = vec![0.0f64; decomposition.cells()];
        for (x, h) in particles.position.iter().zip(&particles.smoothing_length) {
            let key = decomposition.key_of(*x);
            cell_reach[key] = cell_reach[key].max(reach.per_h * h);
        }
        super::max_over_ranks(comm, &mut cell_reach);
        let largest = cell_reach.iter().copied().fold(0.0, f64::max);
        let mut sent: Vec<Vec<u32>> = vec![Vec::new(); size];
        let mut interior: Vec<Option<bool>> = vec![None; decomposition.cells()];
        let mut ranks = Vec::new();
        for (i, &x) in particles.position.iter().enumerate() {
            let key = decomposition.key_of(x);
            let inside =
                *interior[key].get_or_insert_with(|| decomposition.interior(key, largest, me));
            if inside {
                continue;
            }
            let own = reach.per_h * particles.smoothing_length[i];
            decomposition.ranks_reaching(x, (own, largest), |c| cell_reach[c], me, &mut ranks);
            for &r in &ranks {
                sent[r].push(i as u32);
            }
        }
        let mut outgoing = vec![Vec::new(); size];
        let mut words_sent = 0;
        for (r, list) in sent.iter().enumerate() {
            if r == me || list.is_empty() {
                continue;
            }
            let indices: Vec<usize> = list.iter().map(|&i| i as usize).collect();
            particles.pack(&indices, &mut outgoing[r]);
            words_sent += outgoing[r].len() as u64;
        }
        let incoming = comm.exchange(outgoing);
        let per_particle = particles.words_per_particle();
        let mut received = vec![0; size];
        for (r, words) in incoming.iter().enumerate() {
            let count = words.len() / per_particle.max(1);
            particles.append_packed(words, count)?;
            received[r] = count;
        }
        Ok(Self {
            local,
            sent,
            received,
            words_sent,
        })
    }

    /// Whether every one of this rank's particles (the first `own` marks:
    /// with h `old_h` before the density pass and `new_h` after it) stayed
    /// within the reach its ghosts were chosen by: then every neighbour of
    /// an own particle was here, and every particle it reaches elsewhere
    /// received it. A particle whose h grew further makes every rank try
    /// again with a larger reach.
    pub fn reach_held(
        reach: Reach,
        radius: f64,
        own: &[bool],
        old_h: &[f64],
        new_h: &[f64],
    ) -> bool {
        (0..own.len())
            .filter(|&i| own[i])
            .all(|i| radius * new_h[i] <= reach.per_h * old_h[i])
    }

    /// How many ghosts arrived.
    pub fn ghosts(&self) -> usize {
        self.received.iter().sum()
    }

    /// The same ghosts after the particles were renumbered by `order`
    /// (the particle now at `k` was at `order[k]`).
    pub fn renumbered(&self, order: &[u32]) -> RenumberedHalo {
        let mut now = vec![0u32; order.len()];
        for (k, &old) in order.iter().enumerate() {
            now[old as usize] = k as u32;
        }
        let own = order
            .iter()
            .map(|&old| (old as usize) < self.local)
            .collect();
        let sent = self
            .sent
            .iter()
            .map(|list| list.iter().map(|&old| now[old as usize]).collect())
            .collect();
        let mut next = self.local;
        let received = self
            .received
            .iter()
            .map(|&count| {
                let ghosts = (next..next + count).map(|old| now[old]).collect();
                next += count;
                ghosts
            })
            .collect();
        RenumberedHalo {
            own,
            sent,
            received,
        }
    }
}

/// What the force pass reads of a ghost, made by its owner's density pass.
pub(crate) struct GhostRecords<'a> {
    pub density: &'a mut [DensityResult],
    pub force: &'a mut [ForceParticle],
    pub mhd: Option<&'a mut [MhdParticle]>,
    pub psi_over_ch: Option<&'a mut [f64]>,
}

impl Words for DensityResult {
    const WORDS: usize = 5;
    fn write(self, out: &mut Vec<u64>) {
        self.h.write(out);
        self.omega.write(out);
        self.div_v.write(out);
        self.evaluations.write(out);
        self.neighbours.write(out);
    }
    fn read(w: &[u64]) -> Self {
        Self {
            h: f64::read(&w[0..1]),
            omega: f64::read(&w[1..2]),
            div_v: f64::read(&w[2..3]),
            evaluations: u32::read(&w[3..4]),
            neighbours: u32::read(&w[4..5]),
        }
    }
}

impl RenumberedHalo {
    /// Send the records of this rank's particles that are ghosts elsewhere
    /// and overwrite the ghosts' records with their owners'. Collective.
    /// Returns the words sent.
    pub fn exchange_records(&self, comm: &dyn Communicator, records: GhostRecords<'_>) -> u64 {
        let GhostRecords {
            density,
            force,
            mut mhd,
            mut psi_over_ch,
        } = records;
        let me = comm.rank();
        let mut outgoing = vec![Vec::new(); comm.size()];
        let mut words_sent = 0;
        for (r, list) in self.sent.iter().enumerate() {
            if r == me {
                continue;
            }
            let out = &mut outgoing[r];
            for &i in list {
                let i = i as usize;
                density[i].write(out);
                force[i].write(out);
                if let Some(m) = &mhd {
                    m[i].write(out);
                }
                if let Some(psi) = &psi_over_ch {
                    psi[i].write(out);
                }
            }
            words_sent += out.len() as u64;
        }
        let incoming = comm.exchange(outgoing);
        for (r, words) in incoming.iter().enumerate() {
            let mut at = 0;
            let mut take = |n: usize| {
                let chunk = &words[at..at + n];
                at += n;
                chunk
            };
            for &k in &self.received[r] {
                let k = k as usize;
                density[k] = DensityResult::read(take(DensityResult::WORDS));
                force[k] = ForceParticle::read(take(ForceParticle::WORDS));
                if let Some(m) = &mut mhd {
                    m[k] = MhdParticle::read(take(MhdParticle::WORDS));
                }
                if let Some(psi) = &mut psi_over_ch {
                    psi[k] = f64::read(take(1));
                }
            }
        }
        words_sent
    }
}

/// How an attempt at a collective phase went on one rank.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Outcome {
    Done = 0,
    /// The grid (and with it the halo) must grow: every rank tries again.
    GrowGrid = 1,
    /// A failure that ends the run.
    Failed = 2,
}

/// Collective: the worst outcome over the ranks and the first rank that
/// had it.
pub(crate) fn agree(comm: &dyn Communicator, local: Outcome) -> (Outcome, usize) {
    let all = all_gather(comm, &[local as u64]);
    let (rank, worst) = all
        .iter()
        .map(|w| w[0])
        .enumerate()
        .max_by_key(|&(rank, w)| (w, std::cmp::Reverse(rank)))
        .unwrap_or((0, 0));
    let outcome = match worst {
        0 => Outcome::Done,
        1 => Outcome::GrowGrid,
        _ => Outcome::Failed,
    };
    (outcome, rank)
}
