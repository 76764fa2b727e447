//! The synthetic camera's sensor noise read from a bank of deviates made
//! once, instead of one fresh Gaussian draw per pixel and frame.
//!
//! Drawing 1.1 M Gaussian deviates for every 700x540 BGR frame costs more
//! than drawing the scene and measuring it. The bank holds [`UNIT_LEN`]
//! unit-normal deviates, made once per process from a fixed seed; a camera
//! scales them once by its σ and rounds them to whole DN (what the fresh
//! path gets from OpenCV's `RNG::fill` into 16-bit integers), and each frame
//! reads a run of them at an offset drawn from (camera seed, frame number).
//! Every value of a frame still gets its own N(0, σ²) deviate, independent of
//! the others of that frame; what is given up is independence between
//! frames: two frames whose offsets lie closer than a frame's length share
//! deviates, shifted to other pixels by the difference of the offsets. The
//! vision measures one frame at a time, so nothing it sees depends on that
//! (`docs/batch-simulation.md`).

use std::sync::{Arc, Mutex, OnceLock};

use crate::control::noise::{Gaussian, sub_seed};

/// Unit-normal deviates in the bank: 2^21, enough for one 700x540 BGR frame
/// (1.13 M values) at any of almost a million offsets.
pub const UNIT_LEN: usize = 1 << 21;

/// The process's unit-normal deviates, from a fixed seed.
fn unit_bank() -> &'static [f32] {
    static BANK: OnceLock<Vec<f32>> = OnceLock::new();
    BANK.get_or_init(|| {
        let mut g = Gaussian::new(0x5e45_0a0e_b4c4_0001);
        (0..UNIT_LEN).map(|_| g.standard() as f32).collect()
    })
}

/// The bank scaled to σ (its bits) and rounded to whole DN, made once per σ.
fn scaled_bank(sigma_dn: f64) -> Arc<Vec<i8>> {
    static BANKS: Mutex<Vec<(u64, Arc<Vec<i8>>)>> = Mutex::new(Vec::new());
    let mut banks = BANKS.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, b)) = banks.iter().find(|(bits, _)| *bits == sigma_dn.to_bits()) {
        return b.clone();
    }
    let b: Arc<Vec<i8>> = Arc::new(
        unit_bank().iter().map(|&u| (f64::from(u) * sigma_dn).round().clamp(-127.0, 127.0) as i8).collect(),
    );
    // A campaign's runs use a handful of σ; keep the last few.
    if banks.len() >= 8 {
        banks.remove(0);
    }
    banks.push((sigma_dn.to_bits(), b.clone()));
    b
}

/// A camera's noise: the bank scaled to its σ, in whole DN.
#[derive(Clone)]
pub struct NoiseBank {
    dn: Arc<Vec<i8>>,
    seed: u64,
}

impl NoiseBank {
    /// The bank at σ = `sigma_dn`, its offsets drawn from `seed`.
    #[must_use]
    pub fn new(sigma_dn: f64, seed: u64) -> Self {
        Self { dn: scaled_bank(sigma_dn), seed }
    }

    /// The `n` deviates (DN) of frame `seq`: all of the bank when `n` is not
    /// smaller than it.
    #[must_use]
    pub fn frame(&self, seq: u64, n: usize) -> &[i8] {
        let span = self.dn.len().saturating_sub(n) as u64;
        let at = (sub_seed(self.seed, seq) % (span + 1)) as usize;
        &self.dn[at..(at + n).min(self.dn.len())]
    }

    /// Adds frame `seq`'s noise to `src` into `dst`, saturating to 8 bits
    /// (`dst` and `src` of one length, at most the bank's).
    pub fn add(&self, seq: u64, src: &[u8], dst: &mut [u8]) {
        let noise = self.frame(seq, src.len());
        let n = src.len().min(dst.len()).min(noise.len());
        let (src, dst, noise) = (&src[..n], &mut dst[..n], &noise[..n]);
        // In the signed domain (s − 128, by flipping the top bit) a
        // saturating i8 add clamps exactly where s + n leaves 0..=255: one
        // vector instruction per 16 values, no widening.
        for i in 0..n {
            dst[i] = (((src[i] ^ 0x80) as i8).saturating_add(noise[i]) as u8) ^ 0x80;
        }
    }

    /// Scales `src` by `exposure` as OpenCV's 8-bit `convertTo` does (a
    /// float product rounded half to even, saturated), then adds frame
    /// `seq`'s noise, into `dst`.
    pub fn add_exposed(&self, seq: u64, src: &[u8], exposure: f64, dst: &mut [u8]) {
        let noise = self.frame(seq, src.len());
        let scale = exposure as f32;
        for ((d, &s), &n) in dst.iter_mut().zip(src).zip(noise) {
            let exposed = (f32::from(s) * scale).round_ties_even().clamp(0.0, 255.0) as i32;
            *d = (exposed + i32::from(n)).clamp(0, 255) as u8;
        }
    }

    /// Number of deviates.
    #[must_use]
    pub fn len(&self) -> usize {
        self.dn.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.dn.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bank_has_its_sigma_and_frames_move() {
        let bank = NoiseBank::new(2.0, 7);
        let n = bank.len() as f64;
        let mean = bank.dn.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = bank.dn.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n;
        // Rounding N(0, 4) to integers adds 1/12 to the variance.
        assert!(mean.abs() < 0.01 && (var - 4.0 - 1.0 / 12.0).abs() < 0.03, "mean {mean}, var {var}");
        let a = bank.frame(1, 1000).to_vec();
        assert_eq!(a, bank.frame(1, 1000), "a frame's noise depends on its number alone");
        assert_ne!(a, bank.frame(2, 1000), "two frames read the same deviates");
        assert_ne!(a, NoiseBank::new(2.0, 8).frame(1, 1000), "two seeds read the same deviates");
        assert_eq!(bank.frame(3, UNIT_LEN + 5).len(), UNIT_LEN);
        // Saturation: a large σ pushes values past both ends.
        let wide = NoiseBank::new(60.0, 1);
        let src = [0u8, 255, 128, 128, 30, 220];
        let mut dst = [0u8; 6];
        wide.add(4, &src, &mut dst);
        let expected: Vec<u8> = src
            .iter()
            .zip(wide.frame(4, src.len()))
            .map(|(&s, &n)| (i32::from(s) + i32::from(n)).clamp(0, 255) as u8)
            .collect();
        assert_eq!(dst.to_vec(), expected);
    }
}
