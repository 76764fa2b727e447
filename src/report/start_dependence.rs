//! How much each detector's marker points depend on where it starts: the
//! paper's finding that "the performance of active contour relies more on
//! the initial conditions" (section VII-A, after fig. 11), as a measurement.
//!
//! One frame of the synthetic camera (the same scene and sensor noise as
//! the loop) at 30, 20 and 10 m. Each detector gets a fresh tracker whose
//! prior (the pose it predicts the marking from) is the true pose moved
//! sideways by 0 to 40 cm, or with its range 10 % long; the snake also
//! starts from the true outline grown by 0.9 to 2 times
//! (`[vision.shape] snake_init_scale`, 1.1 by default, which the other
//! starts use). Reported per start
//! and range: ε (eq. 43) of the one frame, or the state when it gave no
//! pose. A detector that does not depend on its start shows the same ε
//! down a column.

use std::fmt::Write as _;
use std::time::Duration;

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::calibration::CameraModel;
use crate::calibration::Pinhole;
use crate::receiver::viewing::nominal_cam_from_rcv;
use crate::synthetic::camera::{Scene, SyntheticCamera};
use crate::vision::{MarkerDetector, MarkerLayout, Pipeline, TrackStatus, VisionConfig};

/// The ranges of the frames, m: the approach's far end, middle and near end.
pub const RANGES_M: [f64; 3] = [30.0, 20.0, 10.0];

/// Where a detector starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// The prior's error across the line of sight (camera x), m.
    pub sideways_m: f64,
    /// The prior's range over the true range.
    pub range_factor: f64,
    /// For the snake: the predicted outline grown by this factor
    /// (`None`: the configured `snake_init_scale`).
    pub snake_scale: Option<f64>,
}

impl Start {
    fn label(&self) -> String {
        let mut parts = Vec::new();
        if self.sideways_m != 0.0 {
            parts.push(format!("prior {:.0} cm sideways", self.sideways_m * 100.0));
        }
        if self.range_factor != 1.0 {
            parts.push(format!("prior range {:+.0} %", (self.range_factor - 1.0) * 100.0));
        }
        if let Some(s) = self.snake_scale {
            parts.push(format!("outline x{s:.1}"));
        }
        if parts.is_empty() { "true pose".to_string() } else { parts.join(", ") }
    }
}

/// The starts every detector is given.
pub const PRIOR_STARTS: [Start; 6] = [
    Start { sideways_m: 0.0, range_factor: 1.0, snake_scale: None },
    Start { sideways_m: 0.05, range_factor: 1.0, snake_scale: None },
    Start { sideways_m: 0.10, range_factor: 1.0, snake_scale: None },
    Start { sideways_m: 0.20, range_factor: 1.0, snake_scale: None },
    Start { sideways_m: 0.40, range_factor: 1.0, snake_scale: None },
    Start { sideways_m: 0.0, range_factor: 1.1, snake_scale: None },
];

/// The snake's own starts: the true outline grown or shrunk.
pub const SNAKE_SCALES: [f64; 4] = [0.9, 1.3, 1.5, 2.0];

/// One detector from one start, at each range of [`RANGES_M`].
#[derive(Debug, Clone)]
pub struct StartRow {
    pub detector: MarkerDetector,
    pub start: Start,
    /// ε, px, or why the frame gave no pose, per range.
    pub results: Vec<Result<f64, TrackStatus>>,
}

/// The true pose of the frame at `range_m`: the nominal boom-camera view.
fn truth_at(range_m: f64) -> Isometry3<f64> {
    nominal_cam_from_rcv(range_m, 30f64.to_radians())
}

fn prior(truth: &Isometry3<f64>, start: &Start) -> Isometry3<f64> {
    let t = truth.translation.vector * start.range_factor + Vector3::new(start.sideways_m, 0.0, 0.0);
    Isometry3::from_parts(Translation3::from(t), truth.rotation)
}

/// Measures every detector of `detectors` from every start, on frames with
/// the camera-noise `seed`.
pub fn measure(
    vision: &VisionConfig,
    layout: &MarkerLayout,
    detectors: &[MarkerDetector],
    seed: u64,
) -> Result<Vec<StartRow>, String> {
    let model = CameraModel::nominal();
    let k = Pinhole::of(&model);
    let frames = RANGES_M
        .iter()
        .map(|&r| {
            let truth = truth_at(r);
            let cam = SyntheticCamera::new(&model, Scene::default(), vec![truth], Duration::ZERO, seed)
                .map_err(|e| e.to_string())?;
            Ok((truth, cam.render(1, &truth).map_err(|e| e.to_string())?))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let mut rows = Vec::new();
    for &detector in detectors {
        let snake_starts =
            SNAKE_SCALES.iter().map(|&s| Start { sideways_m: 0.0, range_factor: 1.0, snake_scale: Some(s) });
        let starts: Vec<Start> = if detector == MarkerDetector::Snake {
            PRIOR_STARTS.iter().copied().chain(snake_starts).collect()
        } else {
            PRIOR_STARTS.to_vec()
        };
        for start in starts {
            let mut cfg = vision.clone();
            cfg.marker_detector = detector;
            // One frame from each start: the LEDs' lock is reported at once,
            // as the marking's trackers report theirs.
            cfg.lock_confirm_frames = 1;
            if let Some(s) = start.snake_scale {
                cfg.shape.snake_init_scale = s;
            }
            let mut results = Vec::with_capacity(frames.len());
            for (truth, frame) in &frames {
                let mut p = Pipeline::new(&cfg, &model, layout.clone(), Some(prior(truth, &start)))
                    .map_err(|e| e.to_string())?;
                let m = p.process(frame).map_err(|e| e.to_string())?;
                results.push(if m.status == TrackStatus::Tracking && !m.marker_points.is_empty() {
                    let gaps: Vec<f64> = m
                        .marker_points
                        .iter()
                        .filter_map(|q| k.project(&(truth * q.model_m)).map(|t| (q.ideal_px - t).norm()))
                        .collect();
                    Ok(gaps.iter().sum::<f64>() / gaps.len().max(1) as f64)
                } else {
                    Err(m.status)
                });
            }
            rows.push(StartRow { detector, start, results });
        }
    }
    Ok(rows)
}

/// The Markdown table: one row per detector and start, a column per range.
#[must_use]
pub fn markdown(rows: &[StartRow]) -> String {
    let mut s = String::from(
        "### Where each detector starts from (the paper: active contour \"relies more on the initial conditions\")\n\n",
    );
    s.push_str("ε (px) of one frame from a fresh tracker; a state where it gave no pose.\n\n");
    s.push_str("| detector | start |");
    for r in RANGES_M {
        let _ = write!(s, " {r:.0} m |");
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(RANGES_M.len()));
    s.push('\n');
    for row in rows {
        let _ = write!(s, "| {} | {} |", row.detector.as_str(), row.start.label());
        for r in &row.results {
            match r {
                Ok(eps) => {
                    let _ = write!(s, " {eps:.2} |");
                }
                Err(status) => {
                    let _ = write!(s, " {} |", status.as_str());
                }
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_say_what_is_off() {
        assert_eq!(PRIOR_STARTS[0].label(), "true pose");
        assert_eq!(PRIOR_STARTS[3].label(), "prior 20 cm sideways");
        assert_eq!(PRIOR_STARTS[5].label(), "prior range +10 %");
        let s = Start { sideways_m: 0.0, range_factor: 1.0, snake_scale: Some(1.3) };
        assert_eq!(s.label(), "outline x1.3");
    }

    #[test]
    fn the_table_has_a_column_per_range_and_names_a_state() {
        let rows = vec![StartRow {
            detector: MarkerDetector::Snake,
            start: PRIOR_STARTS[0],
            results: vec![Ok(1.234), Err(TrackStatus::Lost), Ok(2.0)],
        }];
        let md = markdown(&rows);
        assert!(md.contains("| snake | true pose | 1.23 | lost | 2.00 |"), "{md}");
        assert!(md.contains("| 30 m | 20 m | 10 m |"), "{md}");
    }
}
