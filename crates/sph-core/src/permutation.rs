//! Reordering arrays in place by a permutation.
//!
//! Particles are kept in neighbour-grid cell order, so every step each
//! particle array is reordered by the same permutation. A gather into a new
//! array per field would allocate (and free) a particle-sized copy per field
//! per step; freed every step, such copies stay resident in the allocator's
//! heap. [`Cycles`] finds the permutation's cycles once and moves the
//! elements of each array along them in place.
//!
//! ```
//! use sph_core::permutation::Cycles;
//!
//! // New index k holds old index order[k].
//! let order = [2u32, 0, 1, 3];
//! let mut values = ['a', 'b', 'c', 'd'];
//! Cycles::of(&order).apply(&mut values, &order);
//! assert_eq!(values, ['c', 'a', 'b', 'd']);
//! ```

/// The cycles of a permutation `order` (new index k holds old index
/// `order[k]`), found once and applied to any number of arrays in place.
/// Particles move little between steps, so most indices are fixed points
/// and cost nothing.
#[derive(Debug, Clone, Default)]
pub struct Cycles {
    /// One index of every cycle longer than 1.
    starts: Vec<u32>,
}

impl Cycles {
    /// The cycles of `order`, which must be a permutation of
    /// `0..order.len()` (an index out of range panics; a repeated index is
    /// not a permutation and gives an unspecified reordering).
    pub fn of(order: &[u32]) -> Self {
        let mut seen = vec![false; order.len()];
        let mut starts = Vec::new();
        for start in 0..order.len() {
            if seen[start] || order[start] as usize == start {
                continue;
            }
            starts.push(start as u32);
            let mut k = start;
            while !seen[k] {
                seen[k] = true;
                k = order[k] as usize;
            }
        }
        Self { starts }
    }

    /// `v[k] = old v[order[k]]` for every k (`order` the permutation these
    /// cycles were found from, `v` as long as it).
    pub fn apply<T: Copy>(&self, v: &mut [T], order: &[u32]) {
        for &start in &self.starts {
            let start = start as usize;
            let first = v[start];
            let mut k = start;
            loop {
                let next = order[k] as usize;
                if next == start {
                    v[k] = first;
                    break;
                }
                v[k] = v[next];
                k = next;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// In place along the cycles is the gather `new[k] = old[order[k]]`,
        /// for shuffles, near-identities (a few swaps, as between steps) and
        /// the identity.
        #[test]
        fn cycles_apply_the_permutation(
            n in 1usize..300,
            seed in 0u64..u64::MAX,
            swaps in 0usize..20,
            shuffle in proptest::bool::ANY,
        ) {
            let mut order: Vec<u32> = (0..n as u32).collect();
            let mut state = seed | 1;
            let mut next = |m: usize| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state % m as u64) as usize
            };
            let count = if shuffle { n } else { swaps };
            for k in 0..count {
                let (i, j) = (if shuffle { k } else { next(n) }, next(n));
                order.swap(i, j);
            }
            let values: Vec<u64> = (0..n as u64).map(|i| i * 7 + 3).collect();
            let expected: Vec<u64> = order.iter().map(|&i| values[i as usize]).collect();
            let mut in_place = values.clone();
            Cycles::of(&order).apply(&mut in_place, &order);
            proptest::prop_assert_eq!(in_place, expected);
        }
    }
}
