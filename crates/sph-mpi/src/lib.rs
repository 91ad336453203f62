//! [`sph_engine::parallel::Communicator`] over MPI: rsmpi (the `mpi`
//! crate) over the system's MPI library (Debian's Open MPI:
//! `libopenmpi-dev`, `openmpi-bin`, and `libclang-dev` for the bindings),
//! behind this crate's `mpi` feature (without it the crate is empty, so
//! that a plain build of the workspace needs no MPI).
//!
//! `Mpi::initialize` starts MPI for the process (once) and gives the
//! world's communicator; the engine's exchange is one `MPI_Alltoall` of
//! the message sizes and one `MPI_Alltoallv` of the words, its maxima and
//! integer sums one `MPI_Allreduce` (exact in any order). The engine calls MPI from the thread that called
//! `Mpi::initialize` only (never from inside its rayon loops), so MPI's
//! default single-thread level suffices.
//!
//! ```no_run
//! # #[cfg(feature = "mpi")]
//! # fn main() {
//! use sph_engine::parallel::{Communicator, sum_in_rank_order};
//!
//! // Under `mpirun -np 4`: every rank adds its rank, in rank order.
//! let mpi = sph_mpi::Mpi::initialize().expect("MPI starts once");
//! let world = mpi.world();
//! let mut total = [world.rank() as f64];
//! sum_in_rank_order(&world, &mut total);
//! assert_eq!(total[0], (0..world.size()).sum::<usize>() as f64);
//! # }
//! # #[cfg(not(feature = "mpi"))]
//! # fn main() {}
//! ```

#[cfg(feature = "mpi")]
mod world;
#[cfg(feature = "mpi")]
pub use world::{Mpi, MpiWorld};
