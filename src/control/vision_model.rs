//! A stochastic stand-in for the vision pipeline, for `sim` and Monte Carlo
//! until the real pipeline feeds [`RelativePoseMeasurement`]s.
//!
//! # Where the figures come from
//! The model is the closed form of `docs/vision-measurements.md`,
//!
//!   σ_range ≈ Z² σ_px / (f r √(N/2)),   σ_lateral ≈ Z σ_px / (f √N),
//!
//! and the shipped config fits it to the project's own pipeline as measured
//! by `cargo bench --bench vision` (3 synthetic approaches × 440 frames at
//! 30 fps, 31 m to 9 m, with a red beacon and a sun glint in view): range
//! error std 3.6-14.8 mm and lateral 0.1-0.4 mm per range bin, and 0 of 1320
//! frames without a pose. σ_px is chosen so the worst bin (9-13 m, 6.8 mm)
//! is met, with r the 0.80 m RMS radius of `config/markers.csv`; the model
//! is then pessimistic at long range (4× at 30 m). The dropout probability
//! is the 95 % upper bound for 0 misses in 1320 frames (rule of three), with
//! no bursts, since none were seen; the latency is the sim's measured p99
//! from frame arrival to command. The noise is white per frame, which
//! ignores the correlated errors a real tracker has.

use std::collections::VecDeque;

use nalgebra::Vector3;
use serde::Deserialize;

use super::measurement::RelativePoseMeasurement;
use super::noise::Gaussian;
use crate::validate::{Validate, Validator};

/// `[control.vision_model]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionModelConfig {
    /// Camera frame rate, frames/s (paper: 30).
    pub frame_rate_hz: f64,
    /// Exposure-to-pose latency, s.
    pub latency_s: f64,
    /// Centroid noise, px (0.5 in `docs/vision-measurements.md`).
    pub pixel_sigma_px: f64,
    /// Focal length, px (41° over 700 px: 936.1).
    pub focal_px: f64,
    /// Image size, px (paper: 700 x 540); the receptacle must project inside it.
    pub image_size_px: [u32; 2],
    /// Number of LEDs (paper: 7).
    pub led_count: u32,
    /// RMS radius of the LED constellation, m [assumption: 0.3].
    pub led_radius_m: f64,
    /// Probability that a frame in the good state yields no pose [assumption].
    pub dropout_probability: f64,
    /// Probability per frame of entering a burst of lost frames [assumption].
    pub burst_start_probability: f64,
    /// Mean burst length, frames [assumption].
    pub burst_mean_frames: f64,
}

impl Validate for VisionModelConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("frame_rate_hz", self.frame_rate_hz);
        v.non_negative("latency_s", self.latency_s);
        v.non_negative("pixel_sigma_px", self.pixel_sigma_px);
        v.positive("focal_px", self.focal_px);
        v.check(
            self.image_size_px.iter().all(|&s| s > 0),
            "image_size_px",
            self.image_size_px,
            "must be > 0",
        );
        v.check(self.led_count >= 4, "led_count", self.led_count, "must be at least 4");
        v.positive("led_radius_m", self.led_radius_m);
        v.in_range("dropout_probability", self.dropout_probability, 0.0, 1.0);
        v.in_range("burst_start_probability", self.burst_start_probability, 0.0, 1.0);
        v.check(
            self.burst_mean_frames.is_finite() && self.burst_mean_frames >= 1.0,
            "burst_mean_frames",
            self.burst_mean_frames,
            "must be at least 1",
        );
    }
}

impl VisionModelConfig {
    /// 1-σ error (x, y, z) in the camera frame at range `z_m`, m.
    #[must_use]
    pub fn sigma_cam_m(&self, z_m: f64) -> Vector3<f64> {
        let n = f64::from(self.led_count);
        let lateral = z_m * self.pixel_sigma_px / (self.focal_px * n.sqrt());
        let range = z_m * z_m * self.pixel_sigma_px / (self.focal_px * self.led_radius_m * (n / 2.0).sqrt());
        Vector3::new(lateral, lateral, range)
    }
}

/// The measurement model: call [`VisionModel::sample`] once per world step.
#[derive(Debug, Clone)]
pub struct VisionModel {
    cfg: VisionModelConfig,
    noise: Gaussian,
    next_frame_s: f64,
    in_burst: bool,
    pending: VecDeque<RelativePoseMeasurement>,
    pub frames: u64,
    pub dropped: u64,
}

impl VisionModel {
    #[must_use]
    pub fn new(cfg: &VisionModelConfig, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            noise: Gaussian::new(seed),
            next_frame_s: 0.0,
            in_burst: false,
            pending: VecDeque::new(),
            frames: 0,
            dropped: 0,
        }
    }

    fn in_view(&self, p: &Vector3<f64>) -> bool {
        if p.z <= 0.1 {
            return false;
        }
        let [w, h] = self.cfg.image_size_px;
        let u = self.cfg.focal_px * p.x / p.z;
        let v = self.cfg.focal_px * p.y / p.z;
        u.abs() <= f64::from(w) / 2.0 && v.abs() <= f64::from(h) / 2.0
    }

    /// At time `t_s`, with the true receptacle at `truth_cam_m` (camera frame):
    /// exposes a frame if one is due and returns the newest measurement whose
    /// latency has passed, if any.
    pub fn sample(&mut self, t_s: f64, truth_cam_m: &Vector3<f64>) -> Option<RelativePoseMeasurement> {
        if t_s + 1e-9 >= self.next_frame_s {
            self.next_frame_s += 1.0 / self.cfg.frame_rate_hz;
            self.frames += 1;
            // Gilbert-Elliott: bursts start with p_b and end with 1/mean length.
            if self.in_burst {
                self.in_burst = self.noise.uniform() >= 1.0 / self.cfg.burst_mean_frames;
            } else {
                self.in_burst = self.noise.uniform() < self.cfg.burst_start_probability;
            }
            let lost = self.in_burst || self.noise.uniform() < self.cfg.dropout_probability;
            if lost || !self.in_view(truth_cam_m) {
                self.dropped += 1;
            } else {
                let s = self.cfg.sigma_cam_m(truth_cam_m.z);
                let err = Vector3::new(
                    s.x * self.noise.standard(),
                    s.y * self.noise.standard(),
                    s.z * self.noise.standard(),
                );
                self.pending
                    .push_back(RelativePoseMeasurement { t_s, receptacle_in_cam_m: truth_cam_m + err });
            }
        }
        let mut out = None;
        while self.pending.front().is_some_and(|m| m.t_s + self.cfg.latency_s <= t_s + 1e-9) {
            out = self.pending.pop_front();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> VisionModelConfig {
        VisionModelConfig {
            frame_rate_hz: 30.0,
            latency_s: 0.033,
            pixel_sigma_px: 0.5,
            focal_px: 936.1,
            image_size_px: [700, 540],
            led_count: 7,
            led_radius_m: 0.3,
            dropout_probability: 0.05,
            burst_start_probability: 0.01,
            burst_mean_frames: 10.0,
        }
    }

    #[test]
    fn noise_matches_the_reference_closed_form() {
        // docs/vision-measurements.md: Z = 10 m gives σ_Z ≈ 0.095 m.
        let s = cfg().sigma_cam_m(10.0);
        assert!((s.z - 0.0954).abs() < 1e-3, "{s:?}");
        let mut m = VisionModel::new(&cfg(), 4);
        let truth = Vector3::new(0.0, 0.0, 10.0);
        let mut errs = Vec::new();
        for k in 0..300_000 {
            if let Some(meas) = m.sample(k as f64 * 0.01, &truth) {
                errs.push(meas.receptacle_in_cam_m.z - 10.0);
            }
        }
        let sd = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        assert!((sd / s.z - 1.0).abs() < 0.03, "{sd}");
        let loss = m.dropped as f64 / m.frames as f64;
        // Isolated 5 % plus bursts: 1 % start × 10 frames ≈ 9 % of frames in bursts.
        assert!((0.09..0.2).contains(&loss), "{loss}");
    }

    #[test]
    fn out_of_view_is_not_measured() {
        let mut m = VisionModel::new(
            &VisionModelConfig { dropout_probability: 0.0, burst_start_probability: 0.0, ..cfg() },
            1,
        );
        let behind = Vector3::new(0.0, 0.0, -5.0);
        assert!((0..100).all(|k| m.sample(k as f64 * 0.01, &behind).is_none()));
        let wide = Vector3::new(10.0, 0.0, 10.0);
        assert!((100..200).all(|k| m.sample(k as f64 * 0.01, &wide).is_none()));
    }
}
