//! How far the LED detector's centroids lie from where the LEDs are, before
//! any matching or pose: each LED of the synthetic camera's frames projected
//! through the camera model, against the nearest blob the detector found in
//! the whole frame (with its second tier on JPEG frames,
//! `vision::faint_leds`). It separates what an imaging condition (a codec,
//! a sensor) costs the centroids from what the pose makes of them, which
//! the scorecard ([`super::scorecard`]) measures.

use std::time::Duration;

use opencv::core::Rect;

use super::scorecard::{Condition, GLOW_RGB, ScorecardError, camera_model};
use crate::camera::FrameCoding;
use crate::synthetic::appearance::{Appearance, LedProfile};
use crate::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use crate::vision::VisionConfig;
use crate::vision::leds::{BgrView, LedDetector};

/// A blob farther than this from an LED's projection is not that LED's, px.
const MATCH_RADIUS_PX: f64 = 3.0;

/// The centroid errors of one condition over an approach.
#[derive(Debug, Clone, PartialEq)]
pub struct CentroidErrors {
    /// LEDs in front of the camera and inside the frame, over all frames.
    pub leds: usize,
    /// Of them, those with a blob within [`MATCH_RADIUS_PX`].
    pub found: usize,
    /// Distance from the projection to the blob's centroid over the found
    /// LEDs: RMS, 90th percentile and largest, px.
    pub rms_px: f64,
    pub p90_px: f64,
    pub max_px: f64,
    /// The mean signed error (centroid − projection) in x and y, px: a
    /// bias shows here, scatter does not.
    pub mean_px: [f64; 2],
}

impl CentroidErrors {
    /// One markdown table row (`name`, then the columns of [`TABLE_HEADER`]).
    #[must_use]
    pub fn row(&self, name: &str) -> String {
        format!(
            "| {name} | {}/{} | {:.3} px | {:.3} px | {:.3} px | {:+.3}, {:+.3} px |",
            self.found, self.leds, self.rms_px, self.p90_px, self.max_px, self.mean_px[0], self.mean_px[1]
        )
    }
}

/// The markdown header matching [`CentroidErrors::row`].
pub const TABLE_HEADER: &str = "| condition | LEDs found | centroid RMS | 90th percentile | largest | mean x, y |\n|---|---|---|---|---|---|";

/// The corpus's glow (saturation about 0.6) with no codec, then JPEG at
/// falling quality (OpenCV's encoder: 4:2:0 chroma subsampling at every
/// quality in OpenCV 4.6, which has no option for another).
#[must_use]
pub fn jpeg_conditions() -> Vec<Condition> {
    let glow = |name: &str, jpeg_quality| Condition {
        name: name.to_string(),
        scene: Scene {
            appearance: Appearance {
                led_profile: LedProfile::Glow { rgb: GLOW_RGB },
                jpeg_quality,
                ..Appearance::default()
            },
            ..Scene::default()
        },
        camera: camera_model(),
    };
    vec![
        glow("glow, no codec", None),
        glow("glow, jpeg 95", Some(95)),
        glow("glow, jpeg 85", Some(85)),
        glow("glow, jpeg 75", Some(75)),
        glow("glow, jpeg 50", Some(50)),
    ]
}

/// The detector's centroid errors on `frames` frames of `condition` from
/// `range_m.0` to `range_m.1`, m (seed 1 of the camera's noise).
pub fn centroid_errors(
    condition: &Condition,
    cfg: &VisionConfig,
    frames: usize,
    range_m: (f64, f64),
) -> Result<CentroidErrors, ScorecardError> {
    let model = &condition.camera;
    let poses = approach_poses(frames, range_m.0, range_m.1);
    let cam =
        SyntheticCamera::new(model, condition.scene.clone(), poses.clone(), Duration::from_millis(33), 1)?;
    let mut detector = LedDetector::new(cfg)?;
    let (w, h) = (model.width as usize, model.height as usize);
    let mut errors = Vec::new();
    let mut sum = nalgebra::Vector2::zeros();
    let mut leds = 0;
    for (i, cam_from_rcv) in poses.iter().enumerate() {
        let frame = cam.render(i as u64, cam_from_rcv)?;
        let view = BgrView { data: &frame.data, width: w, height: h };
        // As the pipeline does: a source that decoded JPEG says so.
        detector.set_block_coded(frame.coding == FrameCoding::Jpeg);
        let first_tier = detector.detect(&view, Rect::new(0, 0, w as i32, h as i32))?;
        // Both tiers (the second only on JPEG frames): the pipeline asks
        // for the second where the first leaves LEDs out, and the two
        // never hold the same LED.
        let faint = detector.detect_faint(&view, &first_tier)?;
        let blobs = detector.merge_tiers(&first_tier, faint);
        for led in &condition.scene.leds_m {
            let Some(truth) = model.project(&(cam_from_rcv * led)) else { continue };
            if !(0.0..w as f64).contains(&truth.x) || !(0.0..h as f64).contains(&truth.y) {
                continue;
            }
            leds += 1;
            let nearest =
                blobs.iter().map(|b| b.centroid_px - truth).min_by(|a, b| a.norm().total_cmp(&b.norm()));
            if let Some(e) = nearest.filter(|e| e.norm() <= MATCH_RADIUS_PX) {
                errors.push(e.norm());
                sum += e;
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    let at = |q: f64| if n == 0 { f64::NAN } else { errors[((n - 1) as f64 * q).round() as usize] };
    Ok(CentroidErrors {
        leds,
        found: n,
        rms_px: if n == 0 { f64::NAN } else { (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt() },
        p90_px: at(0.9),
        max_px: at(1.0),
        mean_px: if n == 0 { [f64::NAN; 2] } else { [sum.x / n as f64, sum.y / n as f64] },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glows_are_found_where_they_are_and_jpeg_moves_them() {
        let ladder = jpeg_conditions();
        let cfg = VisionConfig::default();
        let plain = centroid_errors(&ladder[0], &cfg, 8, (20.0, 18.0)).unwrap();
        assert!(plain.found == plain.leds && plain.leds >= 50, "{plain:?}");
        assert!(plain.rms_px < 0.1, "{plain:?}");
        let jpeg = centroid_errors(&ladder[4], &cfg, 8, (20.0, 18.0)).unwrap();
        assert!(jpeg.rms_px > 2.0 * plain.rms_px, "JPEG moves the centroids: {jpeg:?} against {plain:?}");
    }

    #[test]
    fn averaging_with_the_luminance_helps_jpeg_and_keeps_clean_glows() {
        use crate::vision::config::LuminanceCentroid;
        let ladder = jpeg_conditions();
        let parted =
            VisionConfig { luminance_centroid: LuminanceCentroid::WhereParted, ..VisionConfig::default() };
        let averaged = VisionConfig { luminance_centroid: LuminanceCentroid::Averaged, ..parted.clone() };
        let range = (20.0, 18.0);
        let jpeg_parted = centroid_errors(&ladder[2], &parted, 8, range).unwrap();
        let jpeg_averaged = centroid_errors(&ladder[2], &averaged, 8, range).unwrap();
        assert!(
            jpeg_averaged.rms_px < 0.7 * jpeg_parted.rms_px,
            "JPEG 85: {jpeg_averaged:?} against {jpeg_parted:?}"
        );
        let clean_parted = centroid_errors(&ladder[0], &parted, 8, range).unwrap();
        let clean_averaged = centroid_errors(&ladder[0], &averaged, 8, range).unwrap();
        assert!(
            clean_averaged.rms_px < 1.2 * clean_parted.rms_px,
            "no codec: {clean_averaged:?} against {clean_parted:?}"
        );
        // The default chooses by the frame: averaged on the JPEG frames,
        // where parted on the clean ones.
        let auto = VisionConfig::default();
        assert_eq!(auto.luminance_centroid, LuminanceCentroid::Auto);
        assert_eq!(centroid_errors(&ladder[2], &auto, 8, range).unwrap(), jpeg_averaged);
        assert_eq!(centroid_errors(&ladder[0], &auto, 8, range).unwrap(), clean_parted);
    }
}
