//! The grid against the brute-force oracle (issue: foundation).
//!
//! Random particle sets (1 to 5000 particles; uniform or clustered; with
//! particles placed exactly on cell faces and on the box edges), random
//! per-particle radii up to just under half the box, periodic, open and mixed
//! boundaries, gather and symmetric criteria: the grid must find exactly the
//! oracle's neighbour set of every particle, with bit-identical periodic-image
//! separations. Radii of half the box or more must be refused by both.

use proptest::prelude::*;
use sph_core::{Boundary, Domain, Vec3};
use sph_neighbours::{Criterion, Neighbour, NeighbourError, NeighbourGrid, TrialList, brute_force};

#[derive(Debug, Clone)]
struct Case {
    domain: Domain,
    positions: Vec<Vec3>,
    radii: Vec<f64>,
}

/// A small deterministic generator so that one proptest seed gives a whole
/// particle set without thousands of shrinkable values.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn make_case(
    seed: u64,
    n: usize,
    boundaries: [Boundary; 3],
    clustered: bool,
    radius_fraction: f64,
) -> Case {
    let mut rng = SplitMix(seed);
    let min = Vec3::new(-0.5, 0.0, 2.0);
    let lengths = Vec3::new(1.0, 0.75 + 0.5 * rng.next(), 1.3);
    let domain = Domain::new(min, min + lengths, boundaries).unwrap();
    let shortest = lengths.min_element();
    let radius_max = radius_fraction * 0.5 * shortest;

    // Keep the total pair count bounded: the oracle is O(N^2) in time and the
    // lists are O(pairs) in memory.
    let volume_fraction = (4.0 / 3.0 * std::f64::consts::PI * radius_max.powi(3) / domain.volume())
        .min(1.0)
        * if clustered { 8.0 } else { 1.0 };
    let n = n.min(((2.0e6 / volume_fraction).sqrt() as usize).max(1));

    let centres: Vec<Vec3> = (0..4)
        .map(|_| min + lengths * Vec3::new(rng.next(), rng.next(), rng.next()))
        .collect();
    let mut positions: Vec<Vec3> = (0..n)
        .map(|i| {
            if clustered && i % 4 != 0 {
                let c = centres[i % centres.len()];
                c + 0.05 * lengths * Vec3::new(rng.normal(), rng.normal(), rng.normal())
            } else {
                min + lengths * Vec3::new(rng.next(), rng.next(), rng.next())
            }
        })
        .collect();
    // Particles exactly on the box faces and corners (min and max are the same
    // place on a periodic axis), and on interior cell faces of the grid that
    // this radius will produce.
    let specials = [
        min,
        min + lengths,
        Vec3::new(min.x + lengths.x, min.y, min.z + 0.5 * lengths.z),
        Vec3::new(min.x, min.y + lengths.y, min.z + lengths.z),
    ];
    for (slot, special) in positions.iter_mut().step_by(7).zip(specials) {
        *slot = special;
    }
    if let Ok(grid) = NeighbourGrid::build(&domain, &positions, radius_max) {
        let cells = grid.cells_per_axis();
        for (k, slot) in positions.iter_mut().skip(3).step_by(11).take(8).enumerate() {
            let face = |axis: usize| {
                let n_axis = cells[axis].max(2);
                min[axis] + lengths[axis] * ((k % (n_axis - 1)) + 1) as f64 / n_axis as f64
            };
            *slot = Vec3::new(face(0), face(1), slot.z);
        }
    }
    let radii = (0..positions.len())
        .map(|_| radius_max * (0.3 + 0.7 * rng.next()))
        .collect();
    Case {
        domain,
        positions,
        radii,
    }
}

fn sorted(mut list: Vec<Neighbour>) -> Vec<Neighbour> {
    list.sort_by_key(|n| n.index);
    list
}

fn check_against_oracle(
    case: &Case,
    criterion: Criterion,
    cell_fraction: f64,
) -> Result<(), TestCaseError> {
    let largest = case.radii.iter().copied().fold(0.0, f64::max);
    // Build for a slightly larger radius than needed, as the engine does,
    // with cells of that size (27-cell stencil) or smaller (wider stencils).
    let grid = NeighbourGrid::build_with_cell_size(
        &case.domain,
        &case.positions,
        largest * cell_fraction,
        largest * 1.05,
    )
    .or_else(|_| {
        NeighbourGrid::build_with_cell_size(
            &case.domain,
            &case.positions,
            largest * cell_fraction,
            largest,
        )
    })
    .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let fast = grid
        .neighbour_lists(&case.radii, criterion)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let slow = brute_force::neighbour_lists(&case.domain, &case.positions, &case.radii, criterion)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(fast.len(), slow.len());
    for (a, (f, s)) in fast.into_iter().zip(slow).enumerate() {
        let f = sorted(f);
        prop_assert!(
            f == s,
            "particle {a} at {:?}: grid found {} neighbours, oracle {}",
            case.positions[a],
            f.len(),
            s.len()
        );
    }
    let counts = grid.count_neighbours(&case.radii, criterion).unwrap();
    prop_assert!(counts.candidates >= counts.neighbours);
    Ok(())
}

/// Failing cases are saved (as `cc <seed>` lines) in
/// `tests/oracle.regressions`, which is committed: proptest replays every
/// saved case before its random ones, so a rare failure seen once is
/// reproduced on every later run instead of being lost.
fn regressions() -> Option<Box<dyn proptest::test_runner::FailurePersistence>> {
    Some(Box::new(
        proptest::test_runner::FileFailurePersistence::WithSource("regressions"),
    ))
}

fn criterion_of(symmetric: bool) -> Criterion {
    if symmetric {
        Criterion::Symmetric
    } else {
        Criterion::Gather
    }
}

fn boundary_set(code: u8) -> [Boundary; 3] {
    std::array::from_fn(|i| {
        if code & (1 << i) != 0 {
            Boundary::Periodic
        } else {
            Boundary::Open
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: regressions(), ..ProptestConfig::default() })]

    #[test]
    fn grid_matches_brute_force(
        seed in any::<u64>(),
        n in 1usize..=5000,
        boundaries in 0u8..8,
        clustered in any::<bool>(),
        radius_fraction in prop_oneof![0.001f64..0.05, 0.05f64..0.5, 0.5f64..0.999],
        symmetric in any::<bool>(),
        cell_fraction in prop_oneof![Just(1.0f64), 0.15f64..1.0],
    ) {
        let case = make_case(seed, n, boundary_set(boundaries), clustered, radius_fraction);
        let criterion = criterion_of(symmetric);
        check_against_oracle(&case, criterion, cell_fraction)?;
    }

    #[test]
    fn radius_of_half_a_periodic_box_is_refused(
        seed in any::<u64>(),
        excess in 1.0f64..3.0,
        boundaries in 1u8..8,
    ) {
        let mut case = make_case(seed, 50, boundary_set(boundaries), false, 0.5);
        let lengths = case.domain.lengths();
        let half = (0..3)
            .filter(|&i| case.domain.boundaries()[i] == Boundary::Periodic)
            .map(|i| 0.5 * lengths[i])
            .fold(f64::INFINITY, f64::min);
        let radius = half * excess;
        case.radii[0] = radius;
        let grid = NeighbourGrid::build(&case.domain, &case.positions, radius);
        let refused = matches!(grid, Err(NeighbourError::RadiusTooLargeForBox { .. }));
        prop_assert!(refused, "{:?}", grid);
        let oracle = brute_force::neighbour_lists(&case.domain, &case.positions, &case.radii, Criterion::Gather);
        let refused = matches!(oracle, Err(NeighbourError::RadiusTooLargeForBox { .. }));
        prop_assert!(refused);
    }
}

#[test]
fn error_messages_name_the_culprit() {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let mut positions = vec![Vec3::splat(0.25), Vec3::splat(0.75)];
    let err = NeighbourGrid::build(&domain, &positions, 0.5).unwrap_err();
    assert!(
        err.to_string().contains("half the periodic box along x"),
        "{err}"
    );

    positions[1].y = f64::NAN;
    let err = NeighbourGrid::build(&domain, &positions, 0.1).unwrap_err();
    assert!(
        matches!(err, NeighbourError::NonFinitePosition { index: 1, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("particle 1"));

    positions[1].y = 0.75;
    let grid = NeighbourGrid::build(&domain, &positions, 0.1).unwrap();
    let err = grid
        .neighbour_lists(&[0.1, 0.2], Criterion::Gather)
        .unwrap_err();
    assert!(
        matches!(err, NeighbourError::RadiusExceedsGrid { .. }),
        "{err}"
    );
    let err = grid
        .neighbour_lists(&[0.1, -1.0], Criterion::Gather)
        .unwrap_err();
    assert!(
        matches!(err, NeighbourError::InvalidRadius { index: 1, .. }),
        "{err}"
    );
    let err = grid.neighbour_lists(&[0.1], Criterion::Gather).unwrap_err();
    assert!(
        matches!(err, NeighbourError::LengthMismatch { .. }),
        "{err}"
    );
    assert!(NeighbourGrid::build(&domain, &positions, f64::NAN).is_err());
    assert!(NeighbourGrid::build(&domain, &positions, 0.0).is_err());
}

#[test]
fn empty_and_single_particle_sets() {
    let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
    let grid = NeighbourGrid::build(&domain, &[], 0.2).unwrap();
    assert!(
        grid.neighbour_lists(&[], Criterion::Gather)
            .unwrap()
            .is_empty()
    );
    let one = [Vec3::splat(1.0)]; // on the upper corner: wraps to the origin
    let grid = NeighbourGrid::build(&domain, &one, 0.2).unwrap();
    let lists = grid.neighbour_lists(&[0.2], Criterion::Symmetric).unwrap();
    assert_eq!(
        lists,
        vec![vec![Neighbour {
            index: 0,
            separation: Vec3::ZERO
        }]]
    );
    let open = NeighbourGrid::build(&Domain::open(), &one, 0.2).unwrap();
    assert_eq!(open.n_cells(), 1);
}

/// A tiny box (fewer than three cells per axis) must not double-count images.
#[test]
fn small_periodic_boxes() {
    for n in 1..=4 {
        let domain = Domain::periodic_cube(0.0, 1.0).unwrap();
        let positions: Vec<Vec3> = (0..n * n * n)
            .map(|i| {
                Vec3::new((i % n) as f64, ((i / n) % n) as f64, (i / (n * n)) as f64) / n as f64
                    + 0.01
            })
            .collect();
        let radii = vec![0.49; positions.len()];
        let grid = NeighbourGrid::build(&domain, &positions, 0.49).unwrap();
        let fast: Vec<_> = grid
            .neighbour_lists(&radii, Criterion::Gather)
            .unwrap()
            .into_iter()
            .map(sorted)
            .collect();
        let slow =
            brute_force::neighbour_lists(&domain, &positions, &radii, Criterion::Gather).unwrap();
        assert_eq!(fast, slow, "{n}^3 lattice");
    }
}

/// After renumbering into cell order, the grid's lists (in new indices) are
/// the oracle's lists of the permuted positions.
#[test]
fn renumbering_keeps_the_neighbour_sets() {
    let case = make_case(11, 2000, [Boundary::Periodic; 3], true, 0.2);
    let radius = case.radii.iter().copied().fold(0.0, f64::max);
    let mut grid = NeighbourGrid::build(&case.domain, &case.positions, radius).unwrap();
    let order = grid.renumber_to_cell_order();
    let positions: Vec<Vec3> = order.iter().map(|&i| case.positions[i as usize]).collect();
    let radii: Vec<f64> = order.iter().map(|&i| case.radii[i as usize]).collect();
    for cell in grid.occupied_cells() {
        let range = grid.cell_range(cell);
        assert_eq!(
            grid.cell_particles(cell),
            &(range.start as u32..range.end as u32).collect::<Vec<_>>()[..]
        );
    }
    let fast: Vec<_> = grid
        .neighbour_lists(&radii, Criterion::Symmetric)
        .unwrap()
        .into_iter()
        .map(sorted)
        .collect();
    let slow = brute_force::neighbour_lists(&case.domain, &positions, &radii, Criterion::Symmetric)
        .unwrap();
    assert_eq!(fast, slow);
}

/// The build that takes the positions is the copying build: the same
/// trial lists of every cell, the renumbered positions (wrapped, in cell
/// order) handed back, and on failure the caller's positions untouched.
#[test]
fn taking_build_matches_the_copying_build() {
    let case = make_case(
        5,
        3000,
        [Boundary::Periodic, Boundary::Open, Boundary::Periodic],
        true,
        0.2,
    );
    let radius = case.radii.iter().copied().fold(0.0, f64::max);
    let cell_size = 0.5 * radius;
    let mut copied =
        NeighbourGrid::build_with_cell_size(&case.domain, &case.positions, cell_size, radius)
            .unwrap();
    let mut positions = case.positions.clone();
    let mut taken =
        NeighbourGrid::build_taking_positions(&case.domain, &mut positions, cell_size, radius)
            .unwrap();
    assert!(positions.is_empty());
    assert_eq!(
        copied.renumber_to_cell_order(),
        taken.renumber_to_cell_order()
    );
    let (mut a, mut b) = (TrialList::new(), TrialList::new());
    for cell in copied.occupied_cells() {
        copied.trial_list(cell, radius, None, &mut a).unwrap();
        taken.trial_list(cell, radius, None, &mut b).unwrap();
        assert_eq!((&a.index, &a.x, &a.y, &a.z), (&b.index, &b.x, &b.y, &b.z));
    }
    let mut fresh =
        NeighbourGrid::build_with_cell_size(&case.domain, &case.positions, cell_size, radius)
            .unwrap();
    let expected: Vec<Vec3> = fresh
        .renumber_to_cell_order()
        .iter()
        .map(|&i| case.domain.wrap(case.positions[i as usize]))
        .collect();
    assert_eq!(taken.into_positions(), expected);

    let mut bad = case.positions.clone();
    bad[7].z = f64::INFINITY;
    let before = bad.clone();
    let err = NeighbourGrid::build_taking_positions(&case.domain, &mut bad, cell_size, radius)
        .unwrap_err();
    assert!(
        matches!(err, NeighbourError::NonFinitePosition { index: 7, .. }),
        "{err}"
    );
    assert_eq!(bad.len(), before.len());
    assert!(
        bad.iter()
            .zip(&before)
            .all(|(x, y)| x.x.to_bits() == y.x.to_bits() && x.z.to_bits() == y.z.to_bits())
    );
}

/// A run on a periodic z axis that wraps past the box edge while every
/// layer it leaves out is empty holds every particle: `reachable_slots`
/// must say `None` (all of them), not an empty run. Both particles sit in
/// the top layer of ten, so the run from that layer wraps to layer 0 and
/// the layers it skips hold nothing. (Found by CI's draw of the property
/// below: n = 2, z periodic, reach 0.1 of the radius.)
#[test]
fn wrapped_run_over_empty_layers_is_every_particle() {
    let domain = Domain::new(
        Vec3::ZERO,
        Vec3::ONE,
        [Boundary::Open, Boundary::Open, Boundary::Periodic],
    )
    .unwrap();
    let positions = vec![Vec3::new(0.5, 0.5, 0.95), Vec3::new(0.5, 0.5, 0.96)];
    let mut grid = NeighbourGrid::build_with_cell_size(&domain, &positions, 0.1, 0.1).unwrap();
    grid.renumber_to_cell_order();
    let cells = grid.occupied_cells();
    let (first, last) = (cells[0], cells[cells.len() - 1]);
    assert_eq!(grid.reachable_slots(first, last, 0.01), None);
    // Control: a run that does exclude a particle stays a proper run.
    let positions = vec![Vec3::new(0.5, 0.5, 0.95), Vec3::new(0.5, 0.5, 0.45)];
    let mut grid = NeighbourGrid::build_with_cell_size(&domain, &positions, 0.1, 0.1).unwrap();
    let order = grid.renumber_to_cell_order();
    let cells = grid.occupied_cells();
    let top = cells[cells.len() - 1];
    let (start, len) = grid.reachable_slots(top, top, 0.01).unwrap();
    assert_eq!(len, 1);
    assert_eq!(order[start], 0, "the run holds the particle at z = 0.95");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: regressions(), ..ProptestConfig::default() })]

    /// `reachable_slots(first, last, r)` holds every trial candidate at
    /// reach r of every cell from `first` to `last` (what the single loop
    /// sizes its reaction buffers by), for every boundary set and cell size.
    #[test]
    fn reachable_slots_hold_every_trial_candidate(
        seed in any::<u64>(),
        n in 1usize..=3000,
        boundaries in 0u8..8,
        clustered in any::<bool>(),
        radius_fraction in 0.01f64..0.999,
        cell_fraction in prop_oneof![Just(1.0f64), 0.15f64..1.0],
        reach_fraction in 0.1f64..=1.0,
        runs in 1usize..8,
    ) {
        let case = make_case(seed, n, boundary_set(boundaries), clustered, radius_fraction);
        let radius = case.radii.iter().copied().fold(0.0, f64::max);
        let mut grid = NeighbourGrid::build_with_cell_size(
            &case.domain, &case.positions, cell_fraction * radius, radius,
        ).unwrap();
        grid.renumber_to_cell_order();
        let reach = reach_fraction * radius;
        let total = grid.n_particles();
        let cells = grid.occupied_cells();
        let mut trial = sph_neighbours::TrialList::new();
        for run in cells.chunks(cells.len().div_ceil(runs).max(1)) {
            let (first, last) = (run[0], run[run.len() - 1]);
            let window = grid.reachable_slots(first, last, reach);
            for &cell in run {
                grid.trial_list(cell, reach, None, &mut trial).unwrap();
                for &b in &trial.index {
                    if let Some((start, len)) = window {
                        let offset = (b as usize + total - start) % total;
                        prop_assert!(
                            offset < len,
                            "candidate {b} of cell {cell} is outside slots {start}+{len} of {total}"
                        );
                    }
                }
            }
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Seeds `ORACLE_SCAN_START..+ORACLE_SCAN_COUNT` of the scans below.
fn scan_seeds(default_count: u64) -> std::ops::Range<u64> {
    let start = env_u64("ORACLE_SCAN_START", 0);
    start..start + env_u64("ORACLE_SCAN_COUNT", default_count)
}

/// `grid_matches_brute_force` with fixed seeds and many more cases: the same
/// parameter distribution as the property, or (`ORACLE_SCAN_BIASED=1`)
/// log-uniform particle counts and extra weight on the edge values (radius
/// fraction 0.999, 0.5, 0.001; cell fraction 0.15). Every failure is
/// printed with its parameters before the test fails.
#[test]
#[ignore = "long scan (about 0.3 s a case, 2000 by default): cargo test --profile test \
            -p sph-neighbours --test oracle scan_like_the_property -- --ignored --nocapture \
            (ORACLE_SCAN_START, ORACLE_SCAN_COUNT, ORACLE_SCAN_BIASED=1)"]
fn scan_like_the_property() {
    let biased = env_u64("ORACLE_SCAN_BIASED", 0) == 1;
    let mut failures = 0;
    let seeds = scan_seeds(2000);
    for s in seeds.clone() {
        let mut r = SplitMix(s ^ 0xA5A5_5A5A_1234_5678);
        let seed = (r.next() * (1u64 << 53) as f64) as u64 ^ s.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let n = if biased {
            (5000f64.ln() * r.next()).exp() as usize
        } else {
            1 + (r.next() * 5000.0) as usize
        }
        .clamp(1, 5000);
        let boundaries = (r.next() * 8.0) as u8;
        let clustered = r.next() < 0.5;
        let pick = r.next();
        let radius_fraction = if biased && pick < 0.25 {
            [0.999, 0.9989, 0.5, 0.05, 0.001, 0.998][(r.next() * 6.0) as usize]
        } else {
            let u = r.next();
            match (r.next() * 3.0) as usize {
                0 => 0.001 + 0.049 * u,
                1 => 0.05 + 0.45 * u,
                _ => 0.5 + 0.499 * u,
            }
        };
        let symmetric = r.next() < 0.5;
        let cf = r.next();
        let cell_fraction = if cf < 0.5 {
            1.0
        } else if biased && cf < 0.6 {
            0.15
        } else {
            0.15 + 0.85 * r.next()
        };
        let case = make_case(
            seed,
            n,
            boundary_set(boundaries),
            clustered,
            radius_fraction,
        );
        let criterion = criterion_of(symmetric);
        if let Err(e) = check_against_oracle(&case, criterion, cell_fraction) {
            failures += 1;
            println!(
                "FAIL scan seed {s}: make_case({seed}, {n}, boundary_set({boundaries}), {clustered}, \
                 {radius_fraction:?}), {criterion:?}, cell fraction {cell_fraction:?}: {e}"
            );
        }
    }
    assert_eq!(failures, 0, "{failures} of {} cases failed", seeds.count());
}

/// The measure-zero places a random property rarely hits: particles exactly
/// on the faces of the grid the check builds (both ways of rounding
/// min + k * width), on and one ulp either side of the box faces (wrapped
/// or not), pairs exactly at and an ulp inside the search radius (also
/// across a periodic face), all radii equal (so every cell searches the
/// same reach), and cell fractions 1, 1/2, 1/3, 1/4, 0.15.
#[test]
#[ignore = "long scan (about 0.01 s a case, 20000 by default): cargo test --profile test \
            -p sph-neighbours --test oracle scan_exact_faces_and_radii -- --ignored --nocapture \
            (ORACLE_SCAN_START, ORACLE_SCAN_COUNT)"]
fn scan_exact_faces_and_radii() {
    let mut failures = 0;
    let seeds = scan_seeds(20000);
    for s in seeds.clone() {
        let mut r = SplitMix(s ^ 0x5151_7777_DEAD_BEEF);
        let seed = (r.next() * (1u64 << 53) as f64) as u64;
        let n = 2 + (r.next() * 400.0) as usize;
        let boundaries = (r.next() * 8.0) as u8;
        let clustered = r.next() < 0.3;
        let radius_fraction = if r.next() < 0.5 {
            [0.999, 0.9989, 0.5, 0.05, 0.001, 0.998, 0.25, 0.7][(r.next() * 8.0) as usize]
        } else {
            0.001 + 0.998 * r.next()
        };
        let symmetric = r.next() < 0.5;
        let cell_fraction =
            [1.0, 0.5, 1.0 / 3.0, 0.25, 0.15, 0.15 + 0.85 * r.next()][(r.next() * 6.0) as usize];
        let mut case = make_case(
            seed,
            n,
            boundary_set(boundaries),
            clustered,
            radius_fraction,
        );
        let n = case.positions.len();
        if r.next() < 0.5 {
            let largest = case.radii.iter().copied().fold(0.0, f64::max);
            case.radii.iter_mut().for_each(|x| *x = largest);
        }
        let largest = case.radii.iter().copied().fold(0.0, f64::max);
        let build = |radius| {
            NeighbourGrid::build_with_cell_size(
                &case.domain,
                &case.positions,
                largest * cell_fraction,
                radius,
            )
        };
        let cells = build(largest * 1.05)
            .or_else(|_| build(largest))
            .unwrap()
            .cells_per_axis();
        let (min, max, len) = (case.domain.min(), case.domain.max(), case.domain.lengths());
        for p in &mut case.positions {
            let kind = (r.next() * 12.0) as usize;
            let axis = (r.next() * 3.0) as usize;
            let j = (r.next() * (cells[axis] + 1) as f64) as usize;
            match kind {
                0 => p[axis] = min[axis] + len[axis] * j as f64 / cells[axis] as f64,
                1 => p[axis] = min[axis] + j as f64 * (len[axis] / cells[axis] as f64),
                2 => p[axis] = max[axis],
                3 => p[axis] = max[axis].next_down(),
                4 => p[axis] = min[axis].next_up(),
                5 => p[axis] = min[axis],
                6 => p[axis] = min[axis].next_down(),
                7 => p[axis] = max[axis].next_up(),
                _ => {}
            }
        }
        for k in (0..n.saturating_sub(1)).step_by(5) {
            let axis = (r.next() * 3.0) as usize;
            let (a, ra) = (case.positions[k], case.radii[k]);
            let mut b = a;
            b[axis] = match (r.next() * 4.0) as usize {
                0 => a[axis] + ra,
                1 => a[axis] - ra,
                2 => a[axis] + ra.next_down(),
                _ => a[axis] - len[axis] + ra,
            };
            case.positions[k + 1] = b;
        }
        let criterion = criterion_of(symmetric);
        if let Err(e) = check_against_oracle(&case, criterion, cell_fraction) {
            failures += 1;
            println!(
                "FAIL scan seed {s}: make_case({seed}, {n}, boundary_set({boundaries}), {clustered}, \
                 {radius_fraction:?}) with exact placements, {criterion:?}, cell fraction \
                 {cell_fraction:?}: {e}"
            );
        }
    }
    assert_eq!(failures, 0, "{failures} of {} cases failed", seeds.count());
}

/// An open axis whose particles span far less than the search radius is
/// one cell a hair wide; the stencil must stop at that axis's edge instead
/// of stepping through ceil(radius / width) empty positions past it (here
/// 2e11 of them: the search hung before the stencil was clamped).
#[test]
fn open_axis_much_thinner_than_the_radius() {
    let domain = Domain::open();
    let positions = [
        Vec3::ZERO,
        Vec3::new(1e-12, 0.0, 0.0),
        Vec3::new(0.0, 0.05, 0.0),
    ];
    let radii = [0.1; 3];
    let grid = NeighbourGrid::build(&domain, &positions, 0.1).unwrap();
    for criterion in [Criterion::Gather, Criterion::Symmetric] {
        let fast: Vec<_> = grid
            .neighbour_lists(&radii, criterion)
            .unwrap()
            .into_iter()
            .map(sorted)
            .collect();
        let slow = brute_force::neighbour_lists(&domain, &positions, &radii, criterion).unwrap();
        assert_eq!(fast, slow);
        assert!(fast.iter().all(|l| l.len() == 3));
    }
}
