//! MPI started for the process, and its world as the engine's communicator.

use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use sph_engine::parallel::Communicator as EngineCommunicator;

/// MPI, started for this process: finalised when dropped (keep it alive
/// for as long as any simulation uses [`Mpi::world`]).
pub struct Mpi {
    _universe: mpi::environment::Universe,
    rank: usize,
    size: usize,
}

impl std::fmt::Debug for Mpi {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Mpi {{ rank: {}, size: {} }}", self.rank, self.size)
    }
}

impl Mpi {
    /// Start MPI (`None` if it was started already in this process).
    pub fn initialize() -> Option<Self> {
        let universe = mpi::initialize()?;
        let world = universe.world();
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        Some(Self {
            _universe: universe,
            rank,
            size,
        })
    }

    /// The communicator of every process of the run (`MPI_COMM_WORLD`).
    pub fn world(&self) -> MpiWorld {
        MpiWorld {
            rank: self.rank,
            size: self.size,
        }
    }
}

/// `MPI_COMM_WORLD` as the engine's communicator. It holds no MPI handle
/// (the world's is a constant, fetched per call), so it is `Send` and
/// `Sync` as the engine's simulations are; it is valid while the [`Mpi`]
/// that made it lives.
#[derive(Debug, Clone, Copy)]
pub struct MpiWorld {
    rank: usize,
    size: usize,
}

/// Counts and displacements as MPI's 32-bit integers (a message of more
/// than 2^31 words, 16 GiB, is refused rather than truncated).
fn layout(counts: &[usize]) -> (Vec<i32>, Vec<i32>) {
    let to_i32 = |v: usize| i32::try_from(v).expect("an MPI message below 2^31 words");
    let mut displacements = Vec::with_capacity(counts.len());
    let mut at = 0usize;
    for &c in counts {
        displacements.push(to_i32(at));
        at += c;
    }
    (counts.iter().map(|&c| to_i32(c)).collect(), displacements)
}

impl EngineCommunicator for MpiWorld {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn as_dyn(&self) -> &dyn EngineCommunicator {
        self
    }

    /// `MPI_Allreduce` with `MPI_MAX`: exact, whatever the order.
    fn max_each(&self, values: &mut [f64]) {
        let world = SimpleCommunicator::world();
        let local = values.to_vec();
        world.all_reduce_into(&local[..], values, SystemOperation::max());
    }

    /// `MPI_Allreduce` with `MPI_SUM` on integers: exact, whatever the order.
    fn sum_each(&self, values: &mut [u64]) {
        let world = SimpleCommunicator::world();
        let local = values.to_vec();
        world.all_reduce_into(&local[..], values, SystemOperation::sum());
    }

    fn exchange(&self, outgoing: Vec<Vec<u64>>) -> Vec<Vec<u64>> {
        assert_eq!(outgoing.len(), self.size, "one message per rank");
        let world = SimpleCommunicator::world();
        let send_sizes: Vec<u64> = outgoing.iter().map(|m| m.len() as u64).collect();
        let mut receive_sizes = vec![0u64; self.size];
        world.all_to_all_into(&send_sizes[..], &mut receive_sizes[..]);
        let sizes = |v: &[u64]| v.iter().map(|&s| s as usize).collect::<Vec<_>>();
        let (send_counts, send_displacements) = layout(&sizes(&send_sizes));
        let (receive_counts, receive_displacements) = layout(&sizes(&receive_sizes));
        let send: Vec<u64> = outgoing.concat();
        let total: usize = receive_sizes.iter().map(|&s| s as usize).sum();
        let mut receive = vec![0u64; total];
        {
            let partition = Partition::new(&send[..], &send_counts[..], &send_displacements[..]);
            let mut into = PartitionMut::new(
                &mut receive[..],
                &receive_counts[..],
                &receive_displacements[..],
            );
            world.all_to_all_varcount_into(&partition, &mut into);
        }
        let mut incoming = Vec::with_capacity(self.size);
        let mut at = 0;
        for &s in &receive_sizes {
            incoming.push(receive[at..at + s as usize].to_vec());
            at += s as usize;
        }
        incoming
    }
}
