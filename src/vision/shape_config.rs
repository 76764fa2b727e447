//! Which marker detector the pipeline runs (`[vision] marker_detector`), and
//! the `[vision.shape]` settings of the two that look for the white
//! receptacle marking instead of the LEDs (`docs/shape-detectors.md`).

use std::path::PathBuf;

use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// The marker detector: the LEDs (the default), or the painted marking by
/// feature matching (SIFT or ORB) or by an active contour.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Hash, Default)]
#[serde(rename_all = "lowercase")]
pub enum MarkerDetector {
    /// LED colour segmentation, Munkres matching (`[vision] detector` picks the colour test).
    #[default]
    Leds,
    /// SIFT keypoints of the marking matched to a template, RANSAC homography.
    /// (The paper used SURF, which this OpenCV build does not have.)
    Sift,
    /// ORB keypoints (binary descriptors, Hamming distance): the fast variant.
    Orb,
    /// A greedy active contour on the marking; the corners of its smallest
    /// enclosing rectangle.
    Snake,
}

impl MarkerDetector {
    /// Every detector, in the order reports list them.
    pub const ALL: [MarkerDetector; 4] =
        [MarkerDetector::Leds, MarkerDetector::Sift, MarkerDetector::Orb, MarkerDetector::Snake];

    /// The config and command-line spelling.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            MarkerDetector::Leds => "leds",
            MarkerDetector::Sift => "sift",
            MarkerDetector::Orb => "orb",
            MarkerDetector::Snake => "snake",
        }
    }

    /// Parses the spelling of [`MarkerDetector::as_str`]; the error lists the choices.
    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|d| d.as_str() == s)
            .ok_or_else(|| format!("unknown marker detector {s:?}; expected one of leds, sift, orb, snake"))
    }

    /// Whether it looks for the painted marking (not the LEDs).
    #[must_use]
    pub fn is_shape(self) -> bool {
        self != MarkerDetector::Leds
    }
}

/// Where the snake starts in each frame.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum SnakeInit {
    /// The marking's outline projected with the predicted pose, grown by `snake_init_scale`.
    #[default]
    Predicted,
    /// The previous frame's contour, grown by `snake_init_scale` about its centre
    /// (the predicted outline while there is none).
    Previous,
}

/// `[vision.shape]`: the settings of the marking detectors.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeConfig {
    /// A template image of the marking (PNG or JPEG, read as grey); relative
    /// to the config's folder. Default: rendered from the receiver model at
    /// a known pose when the pipeline starts.
    pub template: Option<PathBuf>,
    /// With `template`: the marking's four corners in the template image,
    /// pixels, in the order aft-left, aft-right, fore-right, fore-left.
    pub template_corners_px: Option<[[f64; 2]; 4]>,
    /// The search region is resampled so the marking's predicted width is
    /// this many pixels (the rendered template is drawn at this width).
    pub marking_px: f64,
    /// Around the predicted marking the region also holds this many marking
    /// sizes on each side (the LEDs and fuselage give the matcher context).
    pub context: f64,
    /// Lowe's ratio test: a match is kept if its distance is below this
    /// fraction of the second-best.
    pub ratio: f64,
    /// RANSAC's reprojection threshold for the homography, frame pixels
    /// (at least 2 pixels of the resampled region).
    pub ransac_px: f64,
    /// Guided matching: a keypoint is compared only with the template
    /// keypoints the predicted pose puts within this fraction of the
    /// marking's size of it (twice that before the first lock).
    pub guide_fraction: f64,
    /// Fewest homography inliers to use a frame (the paper's four).
    pub min_matches: usize,
    /// Keypoints detected at most per image.
    pub max_features: usize,
    /// A detection whose corners lie farther from the predicted ones than
    /// this fraction of the marking's predicted size (mean over corners) is
    /// rejected and the last pose held.
    pub gate_fraction: f64,
    /// While tracking, a pose whose position lies farther than this fraction
    /// of the range from the last pose is rejected and the last pose held:
    /// four corners of a small marking give no redundancy to reject a bad
    /// homography or contour by its residual, and the receiver moves a few
    /// centimetres between frames.
    pub max_step_fraction: f64,
    /// Snake: iterations per frame (the paper's 35).
    pub snake_iterations: usize,
    /// Snake: points on the contour.
    pub snake_points: usize,
    /// Snake: the initial contour is the prediction grown by this factor
    /// (>1: from outside, so it closes onto the paint's edge).
    pub snake_init_scale: f64,
    /// Snake: where it starts each frame.
    pub snake_init: SnakeInit,
    /// Snake energy weights (Williams & Shah 1992): continuity α, curvature
    /// β, image (edge) γ.
    pub snake_alpha: f64,
    pub snake_beta: f64,
    pub snake_gamma: f64,
    /// Snake: the pressure weight κ (0: Williams & Shah's three terms only).
    pub snake_kappa: f64,
    /// Snake: each point moves within a square of this half size per
    /// iteration, pixels of the resampled region.
    pub snake_step_px: usize,
}

impl Default for ShapeConfig {
    fn default() -> Self {
        Self {
            template: None,
            template_corners_px: None,
            marking_px: 64.0,
            context: 1.0,
            ratio: 0.8,
            ransac_px: 1.5,
            guide_fraction: 0.2,
            min_matches: 4,
            max_features: 500,
            gate_fraction: 0.5,
            max_step_fraction: 0.05,
            snake_iterations: 35,
            snake_points: 48,
            snake_init_scale: 1.1,
            snake_init: SnakeInit::Predicted,
            snake_alpha: 1.0,
            snake_beta: 1.0,
            snake_gamma: 1.2,
            snake_kappa: 0.6,
            snake_step_px: 1,
        }
    }
}

impl Validate for ShapeConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(
            self.template.is_some() == self.template_corners_px.is_some(),
            "template_corners_px",
            self.template_corners_px,
            "template and template_corners_px go together",
        );
        if let Some(c) = &self.template_corners_px {
            v.check(
                c.iter().flatten().all(|x| x.is_finite() && *x >= 0.0),
                "template_corners_px",
                c,
                "must be four [x, y] pairs of finite pixels >= 0",
            );
        }
        v.in_range("marking_px", self.marking_px, 8.0, 512.0);
        v.in_range("context", self.context, 0.0, 4.0);
        v.in_range("ratio", self.ratio, 0.1, 1.0);
        v.positive("ransac_px", self.ransac_px);
        v.in_range("guide_fraction", self.guide_fraction, 0.01, 4.0);
        v.check(
            self.min_matches >= 4,
            "min_matches",
            self.min_matches,
            "must be >= 4 (a homography needs 4)",
        );
        v.check(
            (16..=10_000).contains(&self.max_features),
            "max_features",
            self.max_features,
            "must be between 16 and 10000",
        );
        v.in_range("gate_fraction", self.gate_fraction, 0.01, 4.0);
        v.in_range("max_step_fraction", self.max_step_fraction, 0.001, 10.0);
        v.check(
            (1..=1000).contains(&self.snake_iterations),
            "snake_iterations",
            self.snake_iterations,
            "must be between 1 and 1000",
        );
        v.check(
            (8..=512).contains(&self.snake_points),
            "snake_points",
            self.snake_points,
            "must be between 8 and 512",
        );
        v.in_range("snake_init_scale", self.snake_init_scale, 0.5, 2.0);
        for (k, x) in [
            ("snake_alpha", self.snake_alpha),
            ("snake_beta", self.snake_beta),
            ("snake_kappa", self.snake_kappa),
        ] {
            v.in_range(k, x, 0.0, 100.0);
        }
        v.positive("snake_gamma", self.snake_gamma);
        v.check(
            (1..=5).contains(&self.snake_step_px),
            "snake_step_px",
            self.snake_step_px,
            "must be between 1 and 5",
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for d in MarkerDetector::ALL {
            assert_eq!(MarkerDetector::parse(d.as_str()), Ok(d));
        }
        let e = MarkerDetector::parse("surf").unwrap_err();
        assert!(e.contains("surf") && e.contains("sift"), "{e}");
    }

    #[test]
    fn a_template_needs_its_corners() {
        let cfg = ShapeConfig { template: Some("t.png".into()), ..ShapeConfig::default() };
        let mut v = Validator::new();
        cfg.validate(&mut v);
        assert!(v.issues().iter().any(|i| i.key.contains("template_corners_px")), "{:?}", v.issues());
        let mut v = Validator::new();
        ShapeConfig::default().validate(&mut v);
        assert!(v.issues().is_empty(), "{:?}", v.issues());
    }
}
