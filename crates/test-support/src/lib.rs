//! What rovmap's tests and benches share, so that no file carries its own
//! copy: a small seeded generator (the tests need no `rand`), the path of the
//! workspace's `fixtures/` folder (wherever the test's crate sits), and the
//! benches' timing and their Python peers ([`timing`]).
//!
//! No dependencies: every crate of the core takes it as a dev-dependency
//! without waiting for anything to compile.
#![deny(missing_docs)]

use std::path::PathBuf;

pub mod timing;

/// SplitMix64 (Steele, Lea and Flood, 2014): 64 bits of state, a fixed
/// increment and a mixing finaliser. Deterministic for a seed on every
/// platform (integer arithmetic only; the floats are exact conversions).
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): the top 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A number in `0..n`, 0 when `n` is 0 (modulo: very slightly uneven).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        (self.next_u64() % n as u64) as usize
    }

    /// True with probability `p`.
    pub fn coin(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Standard normal (Box-Muller, the cosine half).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A file or folder under the workspace's `fixtures/`.
pub fn fixture(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures").join(relative)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_is_the_published_sequence() {
        // The reference implementation's first outputs for seed 1234567
        // (Vigna's splitmix64.c).
        let mut rng = SplitMix64(1234567);
        let first: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
        assert_eq!(first, [6457827717110365317, 3203168211198807973, 9817491932198370423]);
    }

    #[test]
    fn draws_stay_in_their_ranges() {
        let mut rng = SplitMix64(7);
        for _ in 0..10_000 {
            let u = rng.unit();
            assert!((0.0..1.0).contains(&u));
            assert!((-2.0..3.0).contains(&rng.range(-2.0, 3.0)));
            assert!(rng.below(5) < 5);
            assert_eq!(rng.below(0), 0);
            assert!(rng.normal().is_finite());
        }
    }

    #[test]
    fn fixtures_are_found() {
        assert!(fixture("demo.mcap").is_file(), "{}", fixture("demo.mcap").display());
    }
}
