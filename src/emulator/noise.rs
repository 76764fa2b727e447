//! The sensor's unit-normal noise, drawn from a bank made once.
//!
//! Shot and read noise need one N(0, 1) deviate per pixel and frame: 1.25 M
//! of them for a 1292x964 sensor, 37 M a second at 30 frames/s, which costs
//! more than the rest of the frame's formation on a small machine. The bank
//! holds `BANK_LEN` deviates (seeded Box-Muller, [`Gaussian`]) made at start;
//! each site plane of each frame reads a run of them starting at a fresh
//! random offset. Every pixel still gets an N(0, 1) deviate scaled by its
//! own signal (so the noise stays signal-dependent, as shot noise is), and
//! the deviates of one frame are independent of each other; what is given up
//! is independence between frames: two frames whose offsets lie closer than
//! a plane's length see partly the same deviates, shifted by the difference
//! of the offsets (a different pixel for each deviate, as the shift is
//! almost never a whole number of frames). The vision only ever uses one
//! frame at a time, so nothing it measures depends on that.

use crate::control::noise::Gaussian;

/// Deviates in the bank: 16 MiB of f32, 13 site planes of the Manta's sensor.
pub const BANK_LEN: usize = 1 << 22;

/// Unit-normal deviates made once, read at random offsets.
pub struct NoiseBank {
    values: Vec<f32>,
    offsets: Gaussian,
}

impl NoiseBank {
    /// A bank of `len` deviates from `seed`.
    #[must_use]
    pub fn new(len: usize, seed: u64) -> Self {
        let mut g = Gaussian::new(seed);
        let values = (0..len).map(|_| g.standard() as f32).collect();
        Self { values, offsets: Gaussian::new(seed ^ 0x9e37_79b9_7f4a_7c15) }
    }

    /// `n` consecutive deviates from a random offset (all of the bank when
    /// `n` is not smaller than it: a bank must be made for the sensor).
    pub fn draw(&mut self, n: usize) -> &[f32] {
        let span = self.values.len().saturating_sub(n);
        let at = ((self.offsets.uniform() * (span + 1) as f64) as usize).min(span);
        &self.values[at..(at + n).min(self.values.len())]
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.values.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bank_is_unit_normal_and_draws_move() {
        let mut bank = NoiseBank::new(1 << 16, 7);
        let n = bank.len() as f64;
        let mean = bank.values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = bank.values.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.02 && (var - 1.0).abs() < 0.03, "mean {mean}, variance {var}");
        let a = bank.draw(1000).to_vec();
        let b = bank.draw(1000).to_vec();
        assert_eq!(a.len(), 1000);
        assert_ne!(a, b, "two draws from the same offset");
        assert_eq!(bank.draw(1 << 20).len(), 1 << 16, "a draw longer than the bank is the bank");
    }
}
