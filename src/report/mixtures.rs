//! Random mixtures of the corpus's imaging conditions.
//!
//! The corpus ([`super::scorecard::conditions`]) mostly changes one thing
//! at a time. A camera the project has never seen changes several at once,
//! by amounts nobody chose to suit the detector: a glow of some saturation,
//! a little defocus, some white balance, a Bayer sensor, a textured
//! background. A mixture draws every axis of the appearance model at once
//! from a range around what the corpus covers, deterministically for a
//! seed, so that the scorecard and a test can fly approaches under
//! combinations no one picked (`docs/vision.md`, "Random mixtures of the
//! conditions").
//!
//! The ranges are about those the corpus's single conditions cover, except
//! JPEG: only qualities 85-95 are drawn, because at 75 and below the far
//! LEDs are lost to the codec even alone (README).

use nalgebra::Point2;

use super::scorecard::{Condition, camera_model};
use crate::control::noise::Gaussian;
use crate::synthetic::appearance::{Appearance, Background, LedProfile};
use crate::synthetic::camera::Scene;

/// Draws from one seeded stream: the simulation's portable ChaCha8
/// uniforms ([`Gaussian::uniform`]), so a mixture is the same on every
/// machine and crate version.
struct Draw(Gaussian);

impl Draw {
    /// Uniform in [lo, hi).
    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }

    /// True with probability `p`.
    fn chance(&mut self, p: f64) -> bool {
        self.0.uniform() < p
    }

    /// One of `n` choices, each as likely.
    fn pick(&mut self, n: usize) -> usize {
        ((self.0.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// Mixture `index` of the stream `seed`: the same pair always gives the same
/// scene, and each index draws from a stream of its own, so adding mixtures
/// never changes the earlier ones.
#[must_use]
pub fn mixture(seed: u64, index: u64) -> Condition {
    let mut d = Draw(Gaussian::new(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index));
    let mut parts = Vec::new();

    let led_profile = match d.pick(3) {
        0 => {
            parts.push("disc".to_string());
            LedProfile::Disc
        }
        1 => {
            // Saturation S of the glow's centre (R 255): G and B at
            // 255·(1 − S), each varied by up to ±10 % so the hue moves too.
            let s = d.between(0.5, 0.8);
            let g = 255.0 * (1.0 - s) * d.between(0.9, 1.1);
            let b = 255.0 * (1.0 - s) * d.between(0.9, 1.1);
            parts.push(format!("glow S{s:.2}"));
            LedProfile::Glow { rgb: [255.0, g, b] }
        }
        _ => {
            parts.push("core+halo".to_string());
            LedProfile::CoreHalo
        }
    };
    // Exposure log-uniform over 0.5-1.6 (the corpus's dark 0.45 with gain
    // and over-exposed 1.6); a dark frame is brightened by gain, as an
    // auto-gain camera does, which raises its noise with it.
    let exposure = (d.between(0.5f64.ln(), 1.6f64.ln())).exp();
    let gain = if exposure < 0.8 { d.between(1.0, 2.2) } else { 1.0 };
    parts.push(format!("exp {exposure:.2}"));
    if gain > 1.0 {
        parts.push(format!("gain {gain:.1}"));
    }
    let white_balance = [d.between(0.85, 1.25), 1.0, d.between(0.8, 1.3)];
    parts.push(format!("wb {:.2}/{:.2}", white_balance[0], white_balance[2]));
    let crosstalk = if d.chance(0.3) { d.between(0.1, 0.3) } else { 0.0 };
    if crosstalk > 0.0 {
        parts.push(format!("crosstalk {crosstalk:.2}"));
    }
    let defocus_sigma_px = d.between(0.0, 1.5);
    parts.push(format!("defocus {defocus_sigma_px:.1}"));
    let (motion_blur_px, motion_blur_deg) =
        if d.chance(0.5) { (d.between(1.0, 6.0), d.between(0.0, 180.0)) } else { (0.0, 0.0) };
    if motion_blur_px > 0.0 {
        parts.push(format!("blur {motion_blur_px:.1} px"));
    }
    let bayer = d.chance(0.5);
    if bayer {
        parts.push("bayer".to_string());
    }
    let jpeg_quality = if d.chance(0.25) { Some(85 + d.pick(11) as u8) } else { None };
    if let Some(q) = jpeg_quality {
        parts.push(format!("jpeg {q}"));
    }
    let background =
        [Background::Sky, Background::Overcast, Background::Terrain, Background::Clouds][d.pick(4)];
    if background != Background::Sky {
        parts.push(format!("{background:?}").to_lowercase());
    }
    let paint_to_led = d.chance(0.3).then_some(0);
    if paint_to_led.is_some() {
        parts.push("paint".to_string());
    }
    let boom_occlusion = d.chance(0.3);
    if boom_occlusion {
        parts.push("boom over".to_string());
    }
    let distractors = d.chance(0.5);
    // Anywhere in the upper third of the corpus's 700x540 frame, where the
    // sky or the tanker's skin would reflect the sun.
    let glint = Point2::new(d.between(20.0, 680.0), d.between(20.0, 180.0));
    if distractors {
        parts.push("distractors".to_string());
    }
    let noise_sigma_dn = d.between(1.0, 4.0);
    parts.push(format!("noise {noise_sigma_dn:.1}"));

    Condition {
        name: format!("mix {seed}.{index}: {}", parts.join(", ")),
        scene: Scene {
            noise_sigma_dn,
            red_beacon: distractors,
            sun_glint_px: distractors.then_some(glint),
            appearance: Appearance {
                led_profile,
                background,
                exposure,
                gain,
                white_balance,
                crosstalk,
                defocus_sigma_px,
                motion_blur_px,
                motion_blur_deg,
                bayer,
                jpeg_quality,
                paint_to_led,
                boom_occlusion,
                lateral_colour: 0.0,
                hot_pixels: 0,
                defect_map: None,
                exposure_hunt_ev: 0.0,
            },
            ..Scene::default()
        },
        camera: camera_model(),
    }
}

/// Mixtures 0..`count` of the stream `seed`.
#[must_use]
pub fn mixtures(seed: u64, count: u64) -> Vec<Condition> {
    (0..count).map(|k| mixture(seed, k)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mixture_is_the_same_for_the_same_seed_and_index() {
        let a = mixture(7, 3);
        let b = mixture(7, 3);
        assert_eq!(a.name, b.name);
        assert_eq!(a.scene.appearance, b.scene.appearance);
        assert_ne!(mixture(7, 4).name, a.name);
        assert_ne!(mixture(8, 3).name, a.name);
    }

    #[test]
    fn mixtures_cover_every_axis_within_their_ranges() {
        let all = mixtures(1, 200);
        let looks: Vec<&Appearance> = all.iter().map(|c| &c.scene.appearance).collect();
        assert!(looks.iter().any(|a| a.bayer) && looks.iter().any(|a| !a.bayer));
        assert!(looks.iter().any(|a| a.jpeg_quality.is_some()));
        assert!(looks.iter().all(|a| a.jpeg_quality.is_none_or(|q| (85..=95).contains(&q))));
        assert!(looks.iter().all(|a| (0.5..1.6).contains(&a.exposure)));
        assert!(looks.iter().any(|a| a.motion_blur_px > 0.0) && looks.iter().any(|a| a.crosstalk > 0.0));
        for profile in [LedProfile::Disc, LedProfile::CoreHalo] {
            assert!(looks.iter().any(|a| a.led_profile == profile), "{profile:?} never drawn");
        }
        assert!(looks.iter().any(|a| matches!(a.led_profile, LedProfile::Glow { .. })));
        for bg in [Background::Sky, Background::Overcast, Background::Terrain, Background::Clouds] {
            assert!(looks.iter().any(|a| a.background == bg), "{bg:?} never drawn");
        }
        assert!(all.iter().any(|c| c.scene.red_beacon) && all.iter().any(|c| !c.scene.red_beacon));
    }
}
