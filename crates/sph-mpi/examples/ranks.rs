//! Every rank sends its rank to every other and sums them in rank order:
//! `mpirun -np 4 cargo run --release -p sph-mpi --example ranks` (as root
//! add `--allow-run-as-root --oversubscribe`).

use sph_engine::parallel::{Communicator, sum_in_rank_order};

fn main() {
    let mpi = sph_mpi::Mpi::initialize().expect("MPI starts once");
    let world = mpi.world();
    let incoming = world.exchange(vec![vec![world.rank() as u64]; world.size()]);
    let heard: Vec<u64> = incoming.iter().map(|m| m[0]).collect();
    let mut total = [world.rank() as f64];
    sum_in_rank_order(&world, &mut total);
    println!(
        "rank {} of {}: heard {heard:?}, sum of ranks {}",
        world.rank(),
        world.size(),
        total[0]
    );
    assert_eq!(heard, (0..world.size() as u64).collect::<Vec<_>>());
}
