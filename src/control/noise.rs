//! Seeded, portable Gaussian noise for the simulation.
//!
//! Reproducibility across machines and crate upgrades matters more here than
//! speed: a Monte Carlo row must be re-runnable from its seed. So the stream
//! is ChaCha8 (a fully specified algorithm) and the conversion to normal
//! deviates is done here, not by a distribution crate whose sampler may change
//! between versions: 53-bit uniforms from `next_u64`, then the Box-Muller
//! transform (both outputs used).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A standard normal N(0, 1) stream from one seed.
#[derive(Debug, Clone)]
pub struct Gaussian {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Gaussian {
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), spare: None }
    }

    /// A uniform deviate in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// The next N(0, 1) deviate.
    pub fn standard(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 - U lies in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Derives independent sub-seeds from one run seed (SplitMix64 finaliser), so
/// the turbulence, the measurement noise and the initial offsets of one run
/// never share a stream.
#[must_use]
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_of_the_normal_stream() {
        let mut g = Gaussian::new(7);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = g.standard();
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn same_seed_same_stream_and_sub_seeds_differ() {
        let a: Vec<f64> = (0..10)
            .map({
                let mut g = Gaussian::new(3);
                move |_| g.standard()
            })
            .collect();
        let b: Vec<f64> = (0..10)
            .map({
                let mut g = Gaussian::new(3);
                move |_| g.standard()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(sub_seed(1, 0), sub_seed(1, 1));
        assert_ne!(sub_seed(1, 0), sub_seed(2, 0));
    }
}
