//! `[control.montecarlo.appearance]`: how the synthetic camera looks in each
//! run of a campaign with the vision pipeline in the loop, drawn per run.
//!
//! Each run draws its exposure, defocus and motion blur uniformly from the
//! configured ranges, and switches on the red navigation light on the
//! receiver's spine, a sun glint (at a uniform position in the frame) and
//! the boom's nozzle over the receptacle near contact, each with its
//! configured probability. The draw depends on the run's seed alone (one
//! stream, always read in the same order whatever the ranges), so a run
//! repeats bit for bit, and a shard draws what the whole campaign draws.
//! The defaults draw nothing: the plain camera of `--scene`.

use serde::{Deserialize, Serialize};

use crate::control::noise::{Gaussian, sub_seed};
use crate::validate::{Validate, Validator};

/// `[control.montecarlo.appearance]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AppearanceDistribution {
    /// Radiance scale before clipping, uniform in [lo, hi].
    pub exposure: [f64; 2],
    /// Defocus: Gaussian blur σ, px, uniform in [lo, hi].
    pub defocus_sigma_px: [f64; 2],
    /// Motion blur: the smear's length, px, uniform in [lo, hi]; its
    /// direction uniform in [0°, 180°).
    pub motion_blur_px: [f64; 2],
    /// Probability of the red navigation light on the spine (an LED's
    /// colour and size, 3.3 m behind the receptacle).
    pub red_beacon: f64,
    /// Probability of a sun glint, at a uniform position in the frame.
    pub sun_glint: f64,
    /// Probability that the boom's nozzle reaches over the receptacle near
    /// contact (below 14 m) and hides part of the constellation.
    pub boom_occlusion: f64,
}

impl Default for AppearanceDistribution {
    fn default() -> Self {
        Self {
            exposure: [1.0, 1.0],
            defocus_sigma_px: [0.0, 0.0],
            motion_blur_px: [0.0, 0.0],
            red_beacon: 0.0,
            sun_glint: 0.0,
            boom_occlusion: 0.0,
        }
    }
}

/// What one run drew (a run row's `appearance`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AppearanceDraw {
    pub exposure: f64,
    pub defocus_sigma_px: f64,
    pub motion_blur_px: f64,
    pub motion_blur_deg: f64,
    pub red_beacon: bool,
    /// The glint's position as fractions of the frame's width and height.
    pub sun_glint_at: Option<[f64; 2]>,
    pub boom_occlusion: bool,
}

impl AppearanceDistribution {
    /// The draw of the run whose seed is `run_seed`.
    #[must_use]
    pub fn draw(&self, run_seed: u64) -> AppearanceDraw {
        let mut g = Gaussian::new(sub_seed(run_seed, 12));
        let mut within = |[lo, hi]: [f64; 2]| lo + (hi - lo) * g.uniform();
        let exposure = within(self.exposure);
        let defocus_sigma_px = within(self.defocus_sigma_px);
        let motion_blur_px = within(self.motion_blur_px);
        let motion_blur_deg = within([0.0, 180.0]);
        let red_beacon = within([0.0, 1.0]) < self.red_beacon;
        let glint = within([0.0, 1.0]) < self.sun_glint;
        let at = [within([0.0, 1.0]), within([0.0, 1.0])];
        let boom_occlusion = within([0.0, 1.0]) < self.boom_occlusion;
        AppearanceDraw {
            exposure,
            defocus_sigma_px,
            motion_blur_px,
            motion_blur_deg,
            red_beacon,
            sun_glint_at: glint.then_some(at),
            boom_occlusion,
        }
    }
}

impl Validate for AppearanceDistribution {
    fn validate(&self, v: &mut Validator) {
        let range = |v: &mut Validator, key: &str, [lo, hi]: [f64; 2], min: f64| {
            v.check(
                lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi,
                key,
                [lo, hi],
                format!("must be [lo, hi] with {min} <= lo <= hi"),
            );
        };
        range(v, "exposure", self.exposure, 0.01);
        range(v, "defocus_sigma_px", self.defocus_sigma_px, 0.0);
        range(v, "motion_blur_px", self.motion_blur_px, 0.0);
        v.in_range("red_beacon", self.red_beacon, 0.0, 1.0);
        v.in_range("sun_glint", self.sun_glint, 0.0, 1.0);
        v.in_range("boom_occlusion", self.boom_occlusion, 0.0, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_draws_nothing_and_a_draw_follows_its_distribution() {
        let plain = AppearanceDistribution::default().draw(3);
        assert_eq!((plain.exposure, plain.defocus_sigma_px, plain.motion_blur_px), (1.0, 0.0, 0.0));
        assert!(!plain.red_beacon && plain.sun_glint_at.is_none() && !plain.boom_occlusion);
        let d = AppearanceDistribution {
            exposure: [0.6, 1.4],
            defocus_sigma_px: [0.0, 1.5],
            motion_blur_px: [0.0, 4.0],
            red_beacon: 0.3,
            sun_glint: 0.5,
            boom_occlusion: 1.0,
        };
        assert_eq!(d.draw(17), d.draw(17), "a run's draw depends on its seed alone");
        let draws: Vec<AppearanceDraw> = (0..2000).map(|s| d.draw(s)).collect();
        let share =
            |f: &dyn Fn(&AppearanceDraw) -> bool| draws.iter().filter(|x| f(x)).count() as f64 / 2000.0;
        assert!((share(&|x| x.red_beacon) - 0.3).abs() < 0.04);
        assert!((share(&|x| x.sun_glint_at.is_some()) - 0.5).abs() < 0.04);
        assert_eq!(share(&|x| x.boom_occlusion), 1.0);
        assert!(
            draws
                .iter()
                .all(|x| (0.6..=1.4).contains(&x.exposure) && (0.0..=4.0).contains(&x.motion_blur_px))
        );
        let mean = draws.iter().map(|x| x.exposure).sum::<f64>() / 2000.0;
        assert!((mean - 1.0).abs() < 0.02, "mean exposure {mean}");
        // The same seed draws the same numbers whatever the ranges: only the
        // mapping changes.
        let plain17 = AppearanceDistribution::default().draw(17);
        assert_eq!(plain17.motion_blur_deg, d.draw(17).motion_blur_deg);
    }

    #[test]
    fn bad_ranges_and_probabilities_are_named() {
        let d = AppearanceDistribution { exposure: [1.2, 0.8], sun_glint: 1.5, ..Default::default() };
        let mut v = Validator::new();
        v.section("appearance", |v| d.validate(v));
        let keys: Vec<&str> = v.issues().iter().map(|i| i.key.as_str()).collect();
        assert_eq!(keys, ["appearance.exposure", "appearance.sun_glint"]);
    }
}
