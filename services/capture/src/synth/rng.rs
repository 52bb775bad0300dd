//! Deterministic random numbers written here, so that a seed always gives the
//! same scene whatever the versions of the dependencies.
//!
//! - [`Rng`]: a SplitMix64 generator for drawing scene parameters.
//! - [`hash32`], [`hash2`], [`hash_gauss`]: stateless integer hashes for
//!   per-pixel textures and noise (counter-based, so any pixel can be computed
//!   independently and loops vectorise).

/// SplitMix64: a 64-bit state advanced by the golden-ratio increment and
/// scrambled by two xor-shift-multiply rounds. Small, fast and of ample
/// quality for choosing scene parameters.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

/// The SplitMix64 output scrambler (a bijection of u64).
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator whose sequence is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Rng {
            state: mix64(seed ^ 0x5DEE_CE66_D1CE_4E5B),
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.state)
    }

    /// A fresh seed for a sub-generator or a texture.
    pub fn seed(&mut self) -> u64 {
        self.next_u64()
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// Uniform in [lo, hi) as f32.
    pub fn rangef(&mut self, lo: f32, hi: f32) -> f32 {
        self.range(lo as f64, hi as f64) as f32
    }

    /// Log-uniform in [lo, hi) (both > 0).
    pub fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.f64()).exp()
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// Uniform integer in [0, n) (n > 0), by multiply-shift.
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// Uniform integer in [lo, hi] inclusive.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below(hi - lo + 1)
    }

    /// A uniformly chosen element of a non-empty slice.
    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len())]
    }

    /// ±1 with equal probability.
    pub fn sign(&mut self) -> f64 {
        if self.next_u64() >> 63 == 0 {
            1.0
        } else {
            -1.0
        }
    }
}

/// A 32-bit integer hash (xor-shift / odd-multiply rounds; a bijection).
#[inline(always)]
pub fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x9E37_79B1);
    x ^= x >> 15;
    x = x.wrapping_mul(0x2C1B_3C6D);
    x ^= x >> 16;
    x
}

/// Hash of a pair, e.g. (column, row-hash).
#[inline(always)]
pub fn hash2(a: u32, b: u32) -> u32 {
    hash32(a.wrapping_mul(0x632B_E5AB) ^ hash32(b))
}

/// An approximately standard-normal value from a hash: the sum of four
/// 8-bit uniforms of one 32-bit hash (Irwin–Hall), centred and scaled to unit
/// variance. Bounded by ±3.46; close enough to Gaussian for sensor noise.
#[inline(always)]
pub fn hash_gauss(h: u32) -> f32 {
    let s = (h & 0xFF) + ((h >> 8) & 0xFF) + ((h >> 16) & 0xFF) + (h >> 24);
    // Each byte is uniform on {0..255}: mean 127.5, variance (256²−1)/12.
    (s as f32 - 510.0) * (1.0 / 147.801_9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_deterministic_and_seed_dependent() {
        let a: Vec<u64> = (0..5).scan(Rng::new(7), |r, _| Some(r.next_u64())).collect();
        let b: Vec<u64> = (0..5).scan(Rng::new(7), |r, _| Some(r.next_u64())).collect();
        let c: Vec<u64> = (0..5).scan(Rng::new(8), |r, _| Some(r.next_u64())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn uniform_ranges_hold() {
        let mut r = Rng::new(1);
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let v = r.f64();
            assert!((0.0..1.0).contains(&v));
            sum += v;
            let k = r.below(7);
            assert!(k < 7);
        }
        assert!((sum / 10_000.0 - 0.5).abs() < 0.02);
    }

    #[test]
    fn hash_gauss_has_unit_variance() {
        let n = 200_000u32;
        let (mut m, mut v) = (0.0f64, 0.0f64);
        for i in 0..n {
            let g = hash_gauss(hash32(i)) as f64;
            m += g;
            v += g * g;
        }
        m /= n as f64;
        v = v / n as f64 - m * m;
        assert!(m.abs() < 0.01, "mean {m}");
        assert!((v - 1.0).abs() < 0.02, "var {v}");
    }
}
