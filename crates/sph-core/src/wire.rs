//! Values as 64-bit words, for messages between ranks: every per-particle
//! type travels bit for bit (an f64 as its bits, a vector as three, an id
//! as itself, a flag as 0 or 1), so what a rank receives is exactly what
//! its neighbour holds.

use crate::Vec3;

/// A value that packs into [`Words::WORDS`] 64-bit words and back, exactly.
pub trait Words: Copy {
    /// How many words one value takes.
    const WORDS: usize;
    /// Append the value's words to `out`.
    fn write(self, out: &mut Vec<u64>);
    /// The value from exactly [`Words::WORDS`] words.
    fn read(words: &[u64]) -> Self;
}

impl Words for f64 {
    const WORDS: usize = 1;
    fn write(self, out: &mut Vec<u64>) {
        out.push(self.to_bits());
    }
    fn read(words: &[u64]) -> Self {
        f64::from_bits(words[0])
    }
}

impl Words for u64 {
    const WORDS: usize = 1;
    fn write(self, out: &mut Vec<u64>) {
        out.push(self);
    }
    fn read(words: &[u64]) -> Self {
        words[0]
    }
}

impl Words for u32 {
    const WORDS: usize = 1;
    fn write(self, out: &mut Vec<u64>) {
        out.push(u64::from(self));
    }
    fn read(words: &[u64]) -> Self {
        // Written from a u32: the high half is zero.
        words[0] as u32
    }
}

impl Words for bool {
    const WORDS: usize = 1;
    fn write(self, out: &mut Vec<u64>) {
        out.push(u64::from(self));
    }
    fn read(words: &[u64]) -> Self {
        words[0] != 0
    }
}

impl Words for Vec3 {
    const WORDS: usize = 3;
    fn write(self, out: &mut Vec<u64>) {
        out.extend([self.x.to_bits(), self.y.to_bits(), self.z.to_bits()]);
    }
    fn read(words: &[u64]) -> Self {
        Vec3::new(
            f64::from_bits(words[0]),
            f64::from_bits(words[1]),
            f64::from_bits(words[2]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every type comes back bit for bit, NaN payloads and -0 included.
    #[test]
    fn words_round_trip_exactly() {
        let mut out = Vec::new();
        let x = f64::from_bits(0x7ff8_dead_beef_0001);
        x.write(&mut out);
        (-0.0f64).write(&mut out);
        u64::MAX.write(&mut out);
        7u32.write(&mut out);
        true.write(&mut out);
        Vec3::new(1.5, -2.0, 1e-300).write(&mut out);
        assert_eq!(out.len(), 8);
        assert_eq!(f64::read(&out[0..1]).to_bits(), x.to_bits());
        assert_eq!(f64::read(&out[1..2]).to_bits(), (-0.0f64).to_bits());
        assert_eq!(u64::read(&out[2..3]), u64::MAX);
        assert_eq!(u32::read(&out[3..4]), 7);
        assert!(bool::read(&out[4..5]));
        assert_eq!(Vec3::read(&out[5..8]), Vec3::new(1.5, -2.0, 1e-300));
    }
}
