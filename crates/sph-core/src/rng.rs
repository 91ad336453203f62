//! A small, portable, seedable random number generator.
//!
//! xoshiro256** (Blackman & Vigna 2018, "Scrambled linear pseudorandom
//! number generators", ACM TOMS 47, 36), seeded through SplitMix64 as its
//! authors recommend. Integer arithmetic only, so every machine produces the
//! same sequence for the same seed; the whole state is four `u64`, so it can
//! be written to a restart file and resumed exactly.

/// xoshiro256** state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Xoshiro256StarStar {
    state: [u64; 4],
}

/// One step of SplitMix64 (Steele, Lea & Flood 2014), used for seeding.
#[inline]
pub fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Xoshiro256StarStar {
    /// A generator whose state is filled from `seed` by SplitMix64.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut x = seed;
        Self {
            state: std::array::from_fn(|_| splitmix64(&mut x)),
        }
    }

    /// A generator with the given raw state (not all zero), e.g. from a restart.
    /// An all-zero state, which would only ever produce zeros, is replaced by
    /// the state of `seed_from_u64(0)`.
    pub fn from_state(state: [u64; 4]) -> Self {
        if state == [0; 4] {
            Self::seed_from_u64(0)
        } else {
            Self { state }
        }
    }

    /// The raw state, for restart files.
    pub fn state(&self) -> [u64; 4] {
        self.state
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    #[inline]
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal deviate (Box-Muller; one of the pair is discarded so
    /// the generator holds no hidden cached value outside its state).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.next_f64(); // in (0, 1], so ln(u) is finite
        let v = self.next_f64();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First outputs from state {1, 2, 3, 4}, worked by hand from the
    /// algorithm's definition: rotl(2 * 5, 7) * 9 = 11520; the updated s[1]
    /// is 2 ^ (3 ^ 1) = 0, so the second output is 0.
    #[test]
    fn reference_sequence() {
        let mut rng = Xoshiro256StarStar::from_state([1, 2, 3, 4]);
        assert_eq!(rng.next_u64(), 11520);
        assert_eq!(rng.state()[0], 7);
        assert_eq!(rng.next_u64(), 0);
    }

    #[test]
    fn seeding_is_deterministic_and_resumable() {
        let mut a = Xoshiro256StarStar::seed_from_u64(42);
        let first: Vec<u64> = (0..5).map(|_| a.next_u64()).collect();
        let mut b = Xoshiro256StarStar::seed_from_u64(42);
        assert_eq!(first, (0..5).map(|_| b.next_u64()).collect::<Vec<_>>());
        let mut c = Xoshiro256StarStar::from_state(b.state());
        assert_eq!(b.next_u64(), c.next_u64());
        // SplitMix64 from 0: its first output is the published 0xE220A8397B1DCDAF.
        let mut x = 0u64;
        assert_eq!(splitmix64(&mut x), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn uniform_moments() {
        let mut rng = Xoshiro256StarStar::seed_from_u64(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.next_f64()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: 1/sqrt(12 n) = 6.5e-4 for the mean; test at ~6 sigma.
        assert!((mean - 0.5).abs() < 4e-3, "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 2e-3, "{var}");
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        let normals: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let m = normals.iter().sum::<f64>() / n as f64;
        let v = normals.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
        assert!(m.abs() < 1.5e-2 && (v - 1.0).abs() < 2e-2, "{m} {v}");
    }
}
