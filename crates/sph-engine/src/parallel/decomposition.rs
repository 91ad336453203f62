//! The domain decomposition: a top grid of 2^b cells per axis over the box,
//! numbered along a Morton (Z-order) curve, cut into one contiguous run of
//! cells per rank holding an equal share of the measured work (SWIFT and
//! GADGET-4 cut a space-filling curve the same way; Springel 2005, §5.1).
//! A run of a space-filling curve is compact, so a rank's surface, and with
//! it the halo it exchanges, stays small. Pure functions of the cells' work:
//! every rank computes the same cut from the same totals.

use sph_core::{Axis, Domain, Vec3};

/// The top grid's cells per axis is `2^bits`; at most this many bits (the
/// Morton key of 3 x 6 bits indexes 262144 cells).
pub const MAX_BITS: u32 = 6;

/// Half the most cells per axis (a ghost search lists at most a whole axis).
const MAX_SPAN: usize = 1 << (MAX_BITS - 1);

/// Cells and their owners.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    bits: u32,
    /// The box the cells divide: the domain's on a periodic axis, the
    /// particles' extent on an open one (outer cells reach to infinity).
    lo: Vec3,
    hi: Vec3,
    periodic: [bool; 3],
    /// The rank owning each cell, by Morton key.
    owner: Vec<u32>,
    ranks: usize,
}

/// Interleave the low `bits` bits of `i`, `j`, `k` into a Morton key.
pub fn morton_key(cell: [usize; 3], bits: u32) -> usize {
    let mut key = 0;
    for b in 0..bits {
        for (axis, &c) in cell.iter().enumerate() {
            key |= ((c >> b) & 1) << (3 * b as usize + axis);
        }
    }
    key
}

/// The cell indices of a Morton key.
pub fn morton_cell(key: usize, bits: u32) -> [usize; 3] {
    let mut cell = [0; 3];
    for b in 0..bits {
        for (axis, c) in cell.iter_mut().enumerate() {
            *c |= ((key >> (3 * b as usize + axis)) & 1) << b;
        }
    }
    cell
}

/// The owner of each of the cells with work `work` (in Morton order) when
/// cut into `ranks` contiguous runs of about equal total work: a cell goes
/// to the rank whose share holds the middle of its work (an even cut by
/// cell count when there is no work). Exact integer arithmetic.
pub fn cut_by_work(work: &[u64], ranks: usize) -> Vec<u32> {
    let ranks = ranks.max(1) as u128;
    let total: u128 = work.iter().map(|&w| u128::from(w)).sum();
    let cells = work.len().max(1) as u128;
    let mut before = 0u128;
    work.iter()
        .enumerate()
        .map(|(key, &w)| {
            let rank = if total == 0 {
                key as u128 * ranks / cells
            } else {
                // (before + w/2) * ranks / total, in halves to stay exact.
                (2 * before + u128::from(w)) * ranks / (2 * total)
            };
            before += u128::from(w);
            rank.min(ranks - 1) as u32
        })
        .collect()
}

/// Cells per axis for `ranks` ranks: the fewest that give each rank 256
/// cells or more (fine enough to balance a clustered flow to a few per
/// cent), at most 2^[`MAX_BITS`].
pub fn bits_for(ranks: usize) -> u32 {
    (1..=MAX_BITS)
        .find(|&b| (1usize << (3 * b)) >= 256 * ranks.max(1))
        .unwrap_or(MAX_BITS)
}

impl Decomposition {
    /// The cells of `domain` (`extent` the particles' bounding box, used on
    /// open axes) at `bits` bits per axis, cut among `ranks` by the
    /// per-cell `work` (Morton order; [`Decomposition::cell_work`] sums it).
    pub fn new(
        domain: &Domain,
        extent: (Vec3, Vec3),
        bits: u32,
        work: &[u64],
        ranks: usize,
    ) -> Self {
        let bits = bits.clamp(1, MAX_BITS);
        let mut lo = domain.min();
        let mut hi = domain.max();
        let mut periodic = [false; 3];
        for axis in Axis::ALL {
            let a = axis.index();
            periodic[a] = domain.is_periodic(axis);
            if !periodic[a] {
                // A degenerate extent (one particle, a plane) still gets a
                // cell width.
                let (min, max) = (extent.0[a], extent.1[a]);
                let pad = 1e-6 * (max - min).abs().max(min.abs().max(max.abs())).max(1e-300);
                lo[a] = min - pad;
                hi[a] = max + pad;
            }
        }
        let cells = 1usize << (3 * bits);
        assert_eq!(work.len(), cells, "one work entry per top cell");
        Self {
            bits,
            lo,
            hi,
            periodic,
            owner: cut_by_work(work, ranks),
            ranks: ranks.max(1),
        }
    }

    /// A decomposition with the same cells and box, re-cut by `work`.
    pub fn recut(&self, work: &[u64]) -> Self {
        Self {
            owner: cut_by_work(work, self.ranks),
            ..self.clone()
        }
    }

    /// Bits per axis of the top grid.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    /// The number of top cells.
    pub fn cells(&self) -> usize {
        self.owner.len()
    }

    /// Cells per axis.
    fn per_axis(&self) -> usize {
        1 << self.bits
    }

    /// The cell indices along each axis holding `x` (clamped into the
    /// outer cells on an open axis; wrapped on a periodic one).
    fn cell_of(&self, x: Vec3) -> [usize; 3] {
        let n = self.per_axis();
        let mut cell = [0; 3];
        for (a, c) in cell.iter_mut().enumerate() {
            let t = (x[a] - self.lo[a]) / (self.hi[a] - self.lo[a]) * n as f64;
            let i = t.floor();
            *c = if self.periodic[a] {
                (i as i64).rem_euclid(n as i64) as usize
            } else {
                i.clamp(0.0, (n - 1) as f64) as usize
            };
        }
        cell
    }

    /// The Morton key of the cell holding `x`.
    pub fn key_of(&self, x: Vec3) -> usize {
        morton_key(self.cell_of(x), self.bits)
    }

    /// The rank owning the cell holding `x`.
    pub fn owner_of(&self, x: Vec3) -> usize {
        self.owner[self.key_of(x)] as usize
    }

    /// The rank owning cell `key`.
    pub fn owner(&self, key: usize) -> usize {
        self.owner[key] as usize
    }

    /// Per-cell work (Morton order) of particles at `positions` with
    /// `weights`.
    pub fn cell_work(&self, positions: &[Vec3], weights: impl Iterator<Item = u64>) -> Vec<u64> {
        let mut work = vec![0u64; self.cells()];
        for (x, w) in positions.iter().zip(weights) {
            work[self.key_of(*x)] += w;
        }
        work
    }

    /// The distance from `x` to cell `cell` (per-axis indices): through the
    /// nearest periodic image on a periodic axis; an outer cell of an open
    /// axis reaches to infinity.
    /// The ranks other than `me` owning a cell within `radius` of `x`,
    /// appended to `out` (each once, in increasing order).
    pub fn ranks_within(&self, x: Vec3, radius: f64, me: usize, out: &mut Vec<usize>) {
        self.ranks_reaching(x, (radius, radius), |_| 0.0, me, out);
    }

    /// The ranks other than `me` owning a cell `c` with `x` closer than
    /// max(`own_reach`, `cell_reach(c)`): the ranks whose particles may
    /// interact with a particle at `x` that reaches `own_reach`, where a
    /// cell's particles reach `cell_reach` (at most `reach.1`, the largest;
    /// `reach.0` is `own_reach`). Appended to `out`, each once, in order.
    pub fn ranks_reaching(
        &self,
        x: Vec3,
        reach: (f64, f64),
        cell_reach: impl Fn(usize) -> f64,
        me: usize,
        out: &mut Vec<usize>,
    ) {
        out.clear();
        let (own_reach, largest) = reach;
        let search = own_reach.max(largest);
        let n = self.per_axis();
        let home = self.cell_of(x);
        // Per axis, the cells within `search` of x and x's gap to each
        // (each cell once, however far the search wraps a periodic axis).
        let mut near: [[(usize, f64); 2 * MAX_SPAN + 1]; 3] = [[(0, 0.0); 2 * MAX_SPAN + 1]; 3];
        let mut count = [0usize; 3];
        for a in 0..3 {
            let width = (self.hi[a] - self.lo[a]) / n as f64;
            let span = ((search / width).ceil() + 1.0).min(n as f64) as i64;
            let (lo, hi) = if 2 * span + 1 >= n as i64 {
                // Every cell of the axis (a search as wide as the box).
                (0, n as i64 - 1)
            } else {
                (home[a] as i64 - span, home[a] as i64 + span)
            };
            for i in lo..=hi {
                let cell = if self.periodic[a] {
                    i.rem_euclid(n as i64) as usize
                } else if (0..n as i64).contains(&i) {
                    i as usize
                } else {
                    continue;
                };
                let gap = self.axis_gap(x[a], cell, a);
                if gap < search {
                    if count[a] == near[a].len() {
                        break;
                    }
                    near[a][count[a]] = (cell, gap * gap);
                    count[a] += 1;
                }
            }
        }
        let search2 = search * search;
        for &(i, gi) in &near[0][..count[0]] {
            for &(j, gj) in &near[1][..count[1]] {
                if gi + gj >= search2 {
                    continue;
                }
                for &(k, gk) in &near[2][..count[2]] {
                    let d2 = gi + gj + gk;
                    if d2 >= search2 {
                        continue;
                    }
                    let key = morton_key([i, j, k], self.bits);
                    let owner = self.owner[key] as usize;
                    if owner == me || out.contains(&owner) {
                        continue;
                    }
                    let r = own_reach.max(cell_reach(key));
                    if d2 < r * r {
                        out.push(owner);
                    }
                }
            }
        }
        out.sort_unstable();
    }

    /// x's distance along axis `a` to cell index `cell` of that axis (through
    /// the nearest image on a periodic axis; an outer cell of an open axis
    /// reaches to infinity).
    fn axis_gap(&self, x: f64, cell: usize, a: usize) -> f64 {
        let n = self.per_axis();
        let width = (self.hi[a] - self.lo[a]) / n as f64;
        let lo = self.lo[a] + cell as f64 * width;
        if self.periodic[a] {
            let length = self.hi[a] - self.lo[a];
            let mut s = x - (lo + 0.5 * width);
            s -= length * (s / length).round();
            (s.abs() - 0.5 * width).max(0.0)
        } else {
            let hi = if cell == n - 1 {
                f64::INFINITY
            } else {
                lo + width
            };
            let lo = if cell == 0 { f64::NEG_INFINITY } else { lo };
            (lo - x).max(x - hi).max(0.0)
        }
    }

    /// Whether every cell within `radius` of cell `key`'s cells is owned
    /// by `me` too (its particles are then nobody's ghosts).
    pub fn interior(&self, key: usize, radius: f64, me: usize) -> bool {
        let n = self.per_axis();
        let home = morton_cell(key, self.bits);
        let mut reach = [0i64; 3];
        for a in 0..3 {
            let width = (self.hi[a] - self.lo[a]) / n as f64;
            reach[a] = (radius / width).ceil() as i64;
        }
        for di in -reach[0]..=reach[0] {
            for dj in -reach[1]..=reach[1] {
                for dk in -reach[2]..=reach[2] {
                    let mut cell = [0usize; 3];
                    let mut inside = true;
                    for (a, d) in [di, dj, dk].into_iter().enumerate() {
                        let i = home[a] as i64 + d;
                        if self.periodic[a] {
                            cell[a] = i.rem_euclid(n as i64) as usize;
                        } else if (0..n as i64).contains(&i) {
                            cell[a] = i as usize;
                        } else {
                            inside = false;
                        }
                    }
                    if inside && self.owner[morton_key(cell, self.bits)] as usize != me {
                        return false;
                    }
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Morton keys are a bijection of the cells, and consecutive keys of a
    /// 2x2x2 block are its corners in x-fastest order.
    #[test]
    fn morton_keys_number_every_cell_once() {
        let bits = 3;
        let n = 1 << bits;
        let mut seen = vec![false; n * n * n];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let key = morton_key([i, j, k], bits);
                    assert!(!seen[key]);
                    seen[key] = true;
                    assert_eq!(morton_cell(key, bits), [i, j, k]);
                }
            }
        }
        assert_eq!(morton_cell(1, bits), [1, 0, 0]);
        assert_eq!(morton_cell(2, bits), [0, 1, 0]);
        assert_eq!(morton_cell(4, bits), [0, 0, 1]);
    }

    /// The cut is contiguous and monotone along the curve, each rank's
    /// work within one cell's work of an equal share; no work cuts by count.
    #[test]
    fn the_cut_shares_work_within_one_cell() {
        let work: Vec<u64> = (0..512u64)
            .map(|k| (k * 2654435761) % 97 + (k % 7) * 40)
            .collect();
        for ranks in [1, 2, 3, 4, 7] {
            let owner = cut_by_work(&work, ranks);
            assert!(
                owner.windows(2).all(|w| w[0] <= w[1]),
                "{ranks} ranks: monotone"
            );
            let total: u64 = work.iter().sum();
            let largest = *work.iter().max().unwrap();
            for r in 0..ranks as u32 {
                let share: u64 = owner
                    .iter()
                    .zip(&work)
                    .filter(|(o, _)| **o == r)
                    .map(|(_, w)| w)
                    .sum();
                let ideal = total as f64 / ranks as f64;
                assert!(
                    (share as f64 - ideal).abs() <= largest as f64,
                    "rank {r}: {share} vs {ideal}"
                );
            }
        }
        assert_eq!(cut_by_work(&[0; 8], 2), vec![0, 0, 0, 0, 1, 1, 1, 1]);
    }

    /// The distance from `x` to a cell by brute force, written apart from
    /// the decomposition's own: the cell's box from its index, the three
    /// periodic images on a periodic axis, the outer cells of the open axis
    /// (y here) unbounded outward.
    fn oracle_distance(d: &Decomposition, x: Vec3, cell: [usize; 3]) -> f64 {
        let n = 1usize << d.bits;
        let mut d2 = 0.0;
        for a in 0..3 {
            let width = (d.hi[a] - d.lo[a]) / n as f64;
            let mut lo = d.lo[a] + cell[a] as f64 * width;
            let mut hi = lo + width;
            let images: &[f64] = if d.periodic[a] {
                &[-1.0, 0.0, 1.0]
            } else {
                if cell[a] == 0 {
                    lo = f64::NEG_INFINITY;
                }
                if cell[a] == n - 1 {
                    hi = f64::INFINITY;
                }
                &[0.0]
            };
            let length = d.hi[a] - d.lo[a];
            let gap = images
                .iter()
                .map(|k| {
                    let y = x[a] + k * length;
                    if y < lo {
                        lo - y
                    } else if y > hi {
                        y - hi
                    } else {
                        0.0
                    }
                })
                .fold(f64::INFINITY, f64::min);
            d2 += gap * gap;
        }
        d2.sqrt()
    }

    /// The ranks a particle is a ghost on are exactly those owning a cell
    /// within the radius (or within each cell's own reach), by brute force
    /// over every cell (periodic and open axes), and interior cells have
    /// none.
    #[test]
    fn ranks_within_match_a_brute_force_search() {
        let domain = Domain::new(
            Vec3::ZERO,
            Vec3::ONE,
            [
                sph_core::Boundary::Periodic,
                sph_core::Boundary::Open,
                sph_core::Boundary::Periodic,
            ],
        )
        .unwrap();
        let bits = 3;
        let cells = 1 << (3 * bits);
        let work: Vec<u64> = (0..cells as u64).map(|k| 1 + k % 5).collect();
        let d = Decomposition::new(&domain, (Vec3::ZERO, Vec3::ONE), bits, &work, 4);
        let mut rng = sph_core::rng::Xoshiro256StarStar::seed_from_u64(3);
        let mut out = Vec::new();
        for _ in 0..400 {
            let x = Vec3::new(rng.next_f64(), rng.next_f64() * 1.2 - 0.1, rng.next_f64());
            let radius = 0.02 + 0.2 * rng.next_f64();
            let me = d.owner_of(x);
            d.ranks_within(x, radius, me, &mut out);
            let mut brute: Vec<usize> = (0..cells)
                .filter(|&key| {
                    d.owner(key) != me && oracle_distance(&d, x, morton_cell(key, bits)) < radius
                })
                .map(|key| d.owner(key))
                .collect();
            brute.sort_unstable();
            brute.dedup();
            assert_eq!(out, brute, "x {x:?} radius {radius}");
            if d.interior(d.key_of(x), radius, me) {
                assert!(out.is_empty());
            }
            // Per-cell reaches: a cell is reached within its own reach or
            // the particle's.
            let cell_reach: Vec<f64> = (0..cells)
                .map(|k| 0.3 * ((k * 7919) % 13) as f64 / 13.0)
                .collect();
            let largest = cell_reach.iter().copied().fold(0.0, f64::max);
            d.ranks_reaching(x, (radius, largest), |c| cell_reach[c], me, &mut out);
            let mut brute: Vec<usize> = (0..cells)
                .filter(|&key| {
                    d.owner(key) != me
                        && oracle_distance(&d, x, morton_cell(key, bits))
                            < radius.max(cell_reach[key])
                })
                .map(|key| d.owner(key))
                .collect();
            brute.sort_unstable();
            brute.dedup();
            assert_eq!(out, brute, "x {x:?} reach {radius} and per cell");
        }
    }
}
