//! Running one simulation over several ranks (processes of an MPI run, or
//! threads of one process): the communicator interface the engine needs,
//! the reductions it makes with it in a fixed order, and an in-process
//! world of ranks for tests and examples.
//!
//! The engine's distributed form (docs/parallel.md): the box is cut into
//! a top grid of cells numbered along a Morton curve, and each rank owns
//! a contiguous run of that curve holding an equal share of the measured
//! work ([`decomposition`]). Before the density pass every rank receives
//! as ghosts the other ranks' particles within the grid's search radius
//! of its cells (the halo); after it, the ghosts' density results and
//! force records from their owners; the force pass then runs over the
//! rank's own particles, and the ghosts are dropped. Particles that drift
//! out of a rank's cells move to their new owner after each drift, and the
//! cells are re-shared when the work per rank drifts apart.
//!
//! Every reduction gathers each rank's value and combines them in rank
//! order, so a result depends on the rank count, never on timing.

pub mod decomposition;
pub(crate) mod halo;
mod world;

pub(crate) use world::World;
pub use world::{ParallelStats, REBALANCE_THRESHOLD, particle_work};

use sph_core::module::GlobalSum;
use std::fmt;
use std::sync::{Arc, Barrier, Mutex};

/// What the engine needs of a message-passing library: a rank, a size and
/// one collective exchange of words. An MPI implementation is an
/// `MPI_Alltoallv`; [`InProcessWorld`] is one over threads.
pub trait Communicator: Send + Sync + fmt::Debug {
    /// This rank, in `0..size`.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Collective: send `outgoing[r]` to rank `r` (one entry per rank, this
    /// rank's own included) and return what each rank sent to this one,
    /// indexed by the sending rank.
    fn exchange(&self, outgoing: Vec<Vec<u64>>) -> Vec<Vec<u64>>;

    /// Collective: each of `values` replaced by its largest value over the
    /// ranks (exact in any order). The default gathers every rank's values
    /// (words x ranks on each rank); an MPI implementation reduces instead
    /// (`MPI_Allreduce`, log(ranks) steps), which the per-cell arrays of
    /// the halo and the re-cut need at many ranks.
    fn max_each(&self, values: &mut [f64]) {
        let words: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
        let all = all_gather(self.as_dyn(), &words);
        for (k, v) in values.iter_mut().enumerate() {
            *v = all
                .iter()
                .map(|w| f64::from_bits(w[k]))
                .fold(f64::NEG_INFINITY, f64::max);
        }
    }

    /// Collective: each of `values` replaced by its sum over the ranks
    /// (exact: integers; as [`Communicator::max_each`] for its cost).
    fn sum_each(&self, values: &mut [u64]) {
        let all = all_gather(self.as_dyn(), values);
        for (k, v) in values.iter_mut().enumerate() {
            *v = all.iter().map(|w| w[k]).sum();
        }
    }

    /// `self` as a trait object (for the provided methods).
    fn as_dyn(&self) -> &dyn Communicator;
}

/// Collective: every rank's `local` words, indexed by rank.
pub fn all_gather(comm: &dyn Communicator, local: &[u64]) -> Vec<Vec<u64>> {
    comm.exchange(vec![local.to_vec(); comm.size()])
}

/// Collective: each of `values` replaced by its sum over the ranks, added
/// in rank order (the same bits on every rank, whatever the timing).
pub fn sum_in_rank_order(comm: &dyn Communicator, values: &mut [f64]) {
    let words: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
    let all = all_gather(comm, &words);
    for (k, v) in values.iter_mut().enumerate() {
        *v = all.iter().map(|w| f64::from_bits(w[k])).sum();
    }
}

/// Collective: each of `values` replaced by its largest value over the ranks.
pub fn max_over_ranks(comm: &dyn Communicator, values: &mut [f64]) {
    comm.max_each(values);
}

/// Collective: the smallest `value` over the ranks.
pub fn min_over_ranks(comm: &dyn Communicator, value: f64) -> f64 {
    let mut negated = [-value];
    max_over_ranks(comm, &mut negated);
    -negated[0]
}

/// Collective: each of `values` replaced by its sum over the ranks (exact:
/// integers).
pub fn sum_counts(comm: &dyn Communicator, values: &mut [u64]) {
    comm.sum_each(values);
}

/// A communicator's sums as the [`GlobalSum`] a body force takes.
pub(crate) struct RankSums<'a>(pub &'a dyn Communicator);

impl GlobalSum for RankSums<'_> {
    fn sum(&self, values: &mut [f64]) {
        sum_in_rank_order(self.0, values);
    }
}

/// Ranks as threads of one process: [`InProcessWorld::ranks`] gives one
/// communicator per rank, each to be moved to its own thread. Collective
/// calls meet at a barrier, as an MPI run's ranks meet in MPI's.
pub struct InProcessWorld;

impl InProcessWorld {
    /// `size` ranks of one world (`size` at least 1).
    pub fn ranks(size: usize) -> Vec<InProcessRank> {
        let size = size.max(1);
        let shared = Arc::new(Shared {
            mailboxes: Mutex::new(vec![vec![None; size]; size]),
            barrier: Barrier::new(size),
        });
        (0..size)
            .map(|rank| InProcessRank {
                rank,
                size,
                shared: Arc::clone(&shared),
            })
            .collect()
    }
}

/// Messages in flight: `mailboxes[to][from]`.
#[derive(Debug)]
struct Shared {
    mailboxes: Mutex<Vec<Vec<Option<Vec<u64>>>>>,
    barrier: Barrier,
}

/// One rank of an [`InProcessWorld`].
#[derive(Debug, Clone)]
pub struct InProcessRank {
    rank: usize,
    size: usize,
    shared: Arc<Shared>,
}

impl Communicator for InProcessRank {
    fn as_dyn(&self) -> &dyn Communicator {
        self
    }

    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn exchange(&self, outgoing: Vec<Vec<u64>>) -> Vec<Vec<u64>> {
        assert_eq!(outgoing.len(), self.size, "one message per rank");
        {
            let mut boxes = self.shared.mailboxes.lock().expect("a rank panicked");
            for (to, message) in outgoing.into_iter().enumerate() {
                boxes[to][self.rank] = Some(message);
            }
        }
        // Everyone has posted; then everyone has collected before the next
        // exchange may post again.
        self.shared.barrier.wait();
        let incoming = {
            let mut boxes = self.shared.mailboxes.lock().expect("a rank panicked");
            boxes[self.rank]
                .iter_mut()
                .map(|m| m.take().expect("every rank posts to every rank"))
                .collect()
        };
        self.shared.barrier.wait();
        incoming
    }
}

/// Run `body` on every rank of an in-process world of `size` ranks, each
/// on its own thread, and return the results in rank order (a panic on a
/// rank is re-raised here).
pub fn run_in_process<T: Send>(
    size: usize,
    body: impl Fn(InProcessRank) -> T + Send + Sync,
) -> Vec<T> {
    let ranks = InProcessWorld::ranks(size);
    std::thread::scope(|scope| {
        let handles: Vec<_> = ranks
            .into_iter()
            .map(|rank| {
                let body = &body;
                scope.spawn(move || body(rank))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each rank receives exactly what every rank addressed to it, and the
    /// reductions give every rank the same totals, summed in rank order.
    #[test]
    fn in_process_exchange_and_reductions_agree_on_every_rank() {
        let results = run_in_process(3, |comm| {
            let me = comm.rank() as u64;
            let outgoing = (0..3)
                .map(|to| vec![10 * me + to as u64; me as usize + 1])
                .collect();
            let incoming = comm.exchange(outgoing);
            let mut sums = [0.1 * (me + 1) as f64, 1.0];
            sum_in_rank_order(&comm, &mut sums);
            let mut maxima = [me as f64];
            max_over_ranks(&comm, &mut maxima);
            let least = min_over_ranks(&comm, me as f64 + 0.5);
            (incoming, sums, maxima[0], least)
        });
        for (rank, (incoming, sums, max, least)) in results.iter().enumerate() {
            for (from, message) in incoming.iter().enumerate() {
                assert_eq!(message, &vec![10 * from as u64 + rank as u64; from + 1]);
            }
            assert_eq!(
                sums[0].to_bits(),
                (0.1 + 0.2 + 0.30000000000000004f64).to_bits()
            );
            assert_eq!(sums[1], 3.0);
            assert_eq!(*max, 2.0);
            assert_eq!(*least, 0.5);
        }
    }
}
