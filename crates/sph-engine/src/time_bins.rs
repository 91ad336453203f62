//! Individual (hierarchical block) timesteps: PHANTOM's power-of-two bins
//! below `max_dt` (Price et al. 2018, PASA 35, e031, §2.3.2; the block
//! steps of Aarseth 1963 and Makino 1991). Particle i steps by
//! `dt_i = max_dt / 2^bin_i`, its own limit rounded down to a bin; a step
//! starts on a multiple of its own length, so the bins nest and every
//! particle is synchronised at the end of each `max_dt` block.
//!
//! Time inside a block is integer: a tick is `max_dt / 2^MAX_BIN`, so the
//! schedule (who is active, who may change bin) is exact and the same on
//! any machine; physical times are computed from ticks once.
//!
//! The rules, each a pure function below:
//!
//! * [`bin_for`]: the bin of a step limit (the shallowest bin whose step
//!   does not exceed it).
//! * [`next_bin`]: at the end of a particle's step it may move to a deeper
//!   bin at once, but to a shallower one only where the new, longer step
//!   would start on a multiple of its length, and by one bin at a time (a
//!   step at most doubles, as in PHANTOM).
//! * [`NEIGHBOUR_BINS`]: the neighbour limiter (Saitoh & Makino 2009, ApJ
//!   697, L99): no particle takes a step more than 2^NEIGHBOUR_BINS times
//!   its neighbours'; a particle whose neighbour falls deeper is woken
//!   ([`wake_step`]): it joins the present step of its required bin, so a
//!   shock entering a quiet region is felt there within one of the
//!   shock's own steps.

/// The deepest bin: steps down to `max_dt / 2^MAX_BIN` (~1e-12 max_dt).
pub const MAX_BIN: u8 = 40;

/// Ticks in one `max_dt` block.
pub const BLOCK_TICKS: u64 = 1 << MAX_BIN;

/// How many bins a particle may sit above (longer steps) its deepest
/// neighbour: 1, a factor of 2 in dt (PHANTOM's limiter).
pub const NEIGHBOUR_BINS: u8 = 1;

/// The length in ticks of a step in `bin`.
#[inline]
pub fn step_ticks(bin: u8) -> u64 {
    1 << (MAX_BIN - bin)
}

/// The step of `bin` in time units.
#[inline]
pub fn bin_dt(bin: u8, max_dt: f64) -> f64 {
    max_dt / (1u64 << bin) as f64
}

/// Why a limit has no bin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BinError {
    /// The limit is below `max_dt / 2^MAX_BIN` (or not positive): the
    /// step the physics asks for is out of reach.
    TooShort {
        /// The limit asked for.
        limit: f64,
        /// `max_dt / 2^MAX_BIN`.
        shortest: f64,
    },
}

/// The shallowest bin whose step `max_dt / 2^bin` does not exceed `limit`
/// (bin 0 for a limit of `max_dt` or more, or an infinite one).
pub fn bin_for(limit: f64, max_dt: f64) -> Result<u8, BinError> {
    let shortest = bin_dt(MAX_BIN, max_dt);
    // A NaN limit fails the comparison too.
    if limit.is_nan() || limit < shortest {
        return Err(BinError::TooShort { limit, shortest });
    }
    let mut bin = 0u8;
    while bin_dt(bin, max_dt) > limit {
        bin += 1;
    }
    Ok(bin)
}

/// Whether a step in `bin` may start at `tick` (a multiple of its length).
#[inline]
pub fn starts_on(bin: u8, tick: u64) -> bool {
    tick.is_multiple_of(step_ticks(bin))
}

/// The bin a particle takes for its next step, starting at `tick`, after a
/// step in `current`, when its own limit asks for `wanted` and its
/// neighbours for at least `floor` (their deepest bin minus
/// [`NEIGHBOUR_BINS`]): deeper at once; shallower by one bin at most and
/// only where that step starts on `tick`.
pub fn next_bin(current: u8, wanted: u8, floor: u8, tick: u64) -> u8 {
    let wanted = wanted.max(floor).min(MAX_BIN);
    if wanted >= current {
        return wanted;
    }
    let up = current - 1;
    if starts_on(up, tick) {
        up.max(wanted)
    } else {
        current
    }
}

/// The step a particle joins when it is woken at `tick` into `required`
/// (PHANTOM's `ibin_wake`): the present step of that bin, the one that
/// contains `tick` (start <= tick < end), unless its own step, from
/// `start` to `end`, ends first. Both ends are ticks.
pub fn wake_step(start: u64, end: u64, required: u8, tick: u64) -> (u64, u64) {
    let step = step_ticks(required);
    let joined = (tick / step) * step;
    let (new_start, new_end) = (joined.max(start), joined + step);
    if new_end >= end {
        (start, end)
    } else {
        (new_start, new_end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_limit_takes_the_shallowest_bin_that_fits() {
        assert_eq!(bin_for(1.0, 1.0), Ok(0));
        assert_eq!(bin_for(f64::INFINITY, 1.0), Ok(0));
        assert_eq!(bin_for(0.5, 1.0), Ok(1));
        assert_eq!(bin_for(0.49, 1.0), Ok(2));
        assert_eq!(bin_for(0.3, 0.1), Ok(0));
        assert!(matches!(
            bin_for(1e-13, 1.0),
            Err(BinError::TooShort { .. })
        ));
        assert!(matches!(
            bin_for(f64::NAN, 1.0),
            Err(BinError::TooShort { .. })
        ));
        assert!(matches!(bin_for(0.0, 1.0), Err(BinError::TooShort { .. })));
    }

    #[test]
    fn a_step_lengthens_by_one_bin_on_its_own_boundaries_only() {
        let t = step_ticks(3);
        // At a tick that is a multiple of bin 2's step: may go up one.
        assert_eq!(next_bin(3, 0, 0, 2 * t), 2);
        // Between: stays.
        assert_eq!(next_bin(3, 0, 0, 3 * t), 3);
        // Deeper at once, however far.
        assert_eq!(next_bin(3, 9, 0, 3 * t), 9);
        // The neighbours' floor wins over the own wish.
        assert_eq!(next_bin(3, 1, 5, 2 * t), 5);
    }

    #[test]
    fn a_woken_particle_joins_the_present_step_of_its_required_bin() {
        // A bin-1 step [0, 2^39) woken at tick 3 * 2^36 + 5 into bin 4
        // (steps of 2^36): it joins [3 * 2^36, 4 * 2^36).
        let s = step_ticks(4);
        assert_eq!(wake_step(0, step_ticks(1), 4, 3 * s + 5), (3 * s, 4 * s));
        // Its own step ends first: unchanged.
        let last = step_ticks(1) - 1;
        assert_eq!(wake_step(0, step_ticks(1), 4, last), (0, step_ticks(1)));
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_b1b5),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]
        /// The bin's step is at most the limit and more than half of it
        /// (for limits inside the bins' range).
        #[test]
        fn the_bin_step_brackets_the_limit(limit in 1e-9f64..1.0, max_dt in 0.01f64..10.0) {
            let limit = limit * max_dt;
            let bin = bin_for(limit, max_dt).unwrap();
            let dt = bin_dt(bin, max_dt);
            prop_assert!(dt <= limit);
            prop_assert!(bin == 0 || 2.0 * dt > limit);
        }

        /// Whatever the wishes, every next step starts on a multiple of its
        /// own length, so the bins stay nested.
        #[test]
        fn next_steps_stay_aligned(current in 0u8..MAX_BIN, wanted in 0u8..=MAX_BIN, floor in 0u8..=MAX_BIN, k in 0u64..1000) {
            let tick = (k * step_ticks(current)) % BLOCK_TICKS;
            let bin = next_bin(current, wanted, floor, tick);
            prop_assert!(starts_on(bin, tick));
            prop_assert!(bin >= floor.min(MAX_BIN));
            prop_assert!(bin + 1 >= current);
        }
    }
}
