//! Seeded random streams. One configured seed drives everything: each use
//! (a selection, a fit's restarts, ...) derives its own stream from the seed
//! and an index, so a run restarted from a checkpoint draws the same numbers
//! without storing generator state.

use rand_core::{Error as RandError, RngCore, impls};

/// SplitMix64's increment, the golden ratio in 64 bits.
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective mixer, so
/// distinct (seed, stream) pairs give unrelated generator seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++ (Blackman & Vigna 2021, "Scrambled linear pseudorandom
/// number generators"), seeded from a u64 by four SplitMix64 outputs: the
/// stream of rand_xoshiro's `Xoshiro256PlusPlus::seed_from_u64`, bit for bit
/// (a test compares them). Written here because that crate's seeding reads
/// its bytes through `rand_core::le::read_u64_into`, whose length assertion
/// stays a panic path in a bare-metal build at opt-level z.
#[derive(Clone, Debug)]
struct Xoshiro256PlusPlus {
    s: [u64; 4],
}

impl Xoshiro256PlusPlus {
    fn seed_from_u64(seed: u64) -> Self {
        let splitmix = |mut x: u64| {
            [0u64; 4].map(|_| {
                let v = mix(x);
                x = x.wrapping_add(GOLDEN_GAMMA);
                v
            })
        };
        let s = splitmix(seed);
        // An all-zero state is a fixed point; rand_xoshiro reseeds from 0
        // (four consecutive SplitMix64 outputs are never all zero anyway).
        let s = if s == [0; 4] { splitmix(0) } else { s };
        Self { s }
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
}

/// A xoshiro256++ stream with uniform and standard-normal draws.
#[derive(Clone, Debug)]
pub struct Rng {
    inner: Xoshiro256PlusPlus,
    spare_normal: Option<f64>,
}

impl Rng {
    /// The stream `stream` of the run seeded with `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        Self {
            inner: Xoshiro256PlusPlus::seed_from_u64(mix(seed ^ mix(stream))),
            spare_normal: None,
        }
    }

    /// Next raw 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.inner.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on [lo, hi).
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in 0..n (n > 0), by Lemire's multiply-shift; the bias
    /// is below n / 2⁶⁴, negligible for the sizes used here.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.inner.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Standard normal by the Box–Muller transform (Box & Muller 1958); the
    /// second value of each pair is kept for the next call.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        // 1 − u lies in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = libm::sqrt(-2.0 * libm::log(u1));
        let (s, c) = libm::sincos(core::f64::consts::TAU * u2);
        self.spare_normal = Some(r * s);
        r * c
    }
}

/// The rand ecosystem's generator trait, so that a Rust caller can draw
/// from a stream with rand's distributions.
impl RngCore for Rng {
    fn next_u32(&mut self) -> u32 {
        (self.inner.next_u64() >> 32) as u32
    }

    fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        impls::fill_bytes_via_next(self, dest)
    }

    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), RandError> {
        self.fill_bytes(dest);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generator_is_rand_xoshiros_stream_bit_for_bit() {
        use rand_core::SeedableRng;
        for seed in (0..2000u64).chain([u64::MAX, 1 << 63, GOLDEN_GAMMA.wrapping_neg()]) {
            let mut ours = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut theirs = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            for _ in 0..64 {
                assert_eq!(ours.next_u64(), theirs.next_u64(), "seed {seed}");
            }
        }
    }

    #[test]
    fn the_rand_core_trait_draws_from_the_same_stream() {
        let (mut a, mut b) = (Rng::new(5, 2), Rng::new(5, 2));
        assert_eq!(RngCore::next_u64(&mut a), b.next_u64());
        assert_eq!(a.next_u32(), (b.next_u64() >> 32) as u32);
        let mut bytes = [0u8; 12];
        a.fill_bytes(&mut bytes);
        // Whole words first, a 4-byte tail from one 32-bit draw.
        assert_eq!(bytes[..8], b.next_u64().to_le_bytes());
        assert_eq!(bytes[8..], ((b.next_u64() >> 32) as u32).to_le_bytes());
    }

    #[test]
    fn same_seed_and_stream_give_the_same_bits() {
        let mut a = Rng::new(42, 3);
        let mut b = Rng::new(42, 3);
        for _ in 0..100 {
            assert_eq!(a.normal().to_bits(), b.normal().to_bits());
            assert_eq!(a.next_u64(), b.next_u64());
        }
    }

    #[test]
    fn streams_and_seeds_differ() {
        assert_ne!(Rng::new(1, 0).next_u64(), Rng::new(1, 1).next_u64());
        assert_ne!(Rng::new(1, 0).next_u64(), Rng::new(2, 0).next_u64());
    }

    #[test]
    fn golden_values_pin_the_stream() {
        // A change of generator or derivation must be deliberate.
        let mut r = Rng::new(0, 0);
        assert_eq!(r.next_u64(), 4_526_510_421_850_589_242);
        assert_eq!(r.normal().to_bits(), GOLDEN_NORMAL_BITS);
    }
    const GOLDEN_NORMAL_BITS: u64 = 13_831_193_654_042_447_826;

    #[test]
    fn normal_moments_match_within_monte_carlo_error() {
        let mut r = Rng::new(7, 0);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
        }
        let nf = n as f64;
        // Standard errors: mean 1/√n, E z² √2/√n, E z⁴ √96/√n; 5 of each allowed.
        assert!((s1 / nf).abs() < 5.0 / nf.sqrt());
        assert!((s2 / nf - 1.0).abs() < 5.0 * 2f64.sqrt() / nf.sqrt());
        assert!((s4 / nf - 3.0).abs() < 5.0 * 96f64.sqrt() / nf.sqrt());
    }

    #[test]
    fn uniform_stays_in_the_half_open_unit_interval() {
        let mut r = Rng::new(9, 9);
        for _ in 0..10_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            assert!(r.below(7) < 7);
        }
    }

    #[test]
    fn uniform_in_maps_the_unit_draw_onto_the_interval() {
        let (mut r, mut unit) = (Rng::new(4, 1), Rng::new(4, 1));
        let (lo, hi) = (-3.0, 5.0);
        let n = 100_000;
        let mut sum = 0.0;
        for _ in 0..n {
            let v = r.uniform_in(lo, hi);
            assert_eq!(v.to_bits(), (lo + (hi - lo) * unit.uniform()).to_bits());
            assert!((lo..hi).contains(&v));
            sum += v;
        }
        // Mean 1 with standard error 8/√12/√n; 5 of them allowed.
        let se = 8.0 / 12f64.sqrt() / (n as f64).sqrt();
        assert!((sum / n as f64 - 1.0).abs() < 5.0 * se);
    }

    #[test]
    fn below_draws_every_integer_of_its_range_equally_often() {
        let mut r = Rng::new(6, 2);
        for n in [1usize, 2, 3, 7, 1000] {
            let draws = 200 * n;
            let mut counts = std::vec![0usize; n];
            for _ in 0..draws {
                counts[r.below(n)] += 1;
            }
            // Binomial(draws, 1/n) counts: 6 standard deviations allowed.
            let p = 1.0 / n as f64;
            let sd = (draws as f64 * p * (1.0 - p)).sqrt();
            for (k, &c) in counts.iter().enumerate() {
                let dev = (c as f64 - 200.0).abs();
                assert!(dev <= 6.0 * sd, "n = {n}: {k} drawn {c} times");
            }
        }
    }

    #[test]
    fn try_fill_bytes_fills_as_fill_bytes_does() {
        let (mut a, mut b) = (Rng::new(8, 0), Rng::new(8, 0));
        let (mut x, mut y) = ([0u8; 20], [0u8; 20]);
        a.try_fill_bytes(&mut x).unwrap();
        b.fill_bytes(&mut y);
        assert_eq!(x, y);
        assert_ne!(x, [0u8; 20]);
    }
}
