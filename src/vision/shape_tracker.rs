//! The per-frame tracker of the marking detectors (`[vision]
//! marker_detector = "sift" | "orb" | "snake"`): the same hold rule, pose
//! solver and [`Measurement`] as the LED pipeline, with the painted
//! marking's four corners as the marker points (`docs/shape-detectors.md`).
//!
//! Per frame: the marking's corners are predicted with the last pose (the
//! prior before the first lock); the search region is the box around them
//! grown by `context` marking sizes plus the gate, resampled so the marking
//! is `marking_px` wide, in grey. Feature matching maps the template's
//! corners into it; the snake starts from the predicted outline (or the
//! last contour) grown by `snake_init_scale` and closes onto the paint, and
//! the corners of the smallest rectangle enclosing it, paired with the
//! predicted corners by the cyclic order closest to them, are the marker
//! points. Corners farther than `gate_fraction` marking sizes from their
//! predictions (mean) are rejected. The corners, undistorted, go to GLSDC
//! from the last pose; while tracking, a pose that moved more than
//! `max_step_fraction` of the range from the last one is rejected. With no marker points the last pose is held (status
//! `held`, and `hold_reason` says why) for up to `hold_max_frames`, then the
//! track is lost and the search starts again from the last pose, with a
//! region twice as wide.

use nalgebra::{Isometry3, Point2, Point3};
use opencv::core::{self, Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::camera_chain::CameraChain;
use super::measurement::{MarkerPoint, Measurement, TrackStatus};
use super::pose::glsdc::{self, GlsdcSettings};
use super::shape_config::{MarkerDetector, ShapeConfig, SnakeInit};
use super::shape_features::{FeatureKind, FeatureMatcher};
use super::shape_template::{Template, quad_size_px, region_around};
use super::snake::{self, EdgeMap, SnakeSettings};
use super::{CvContext, VisionConfig, VisionError};
use crate::camera::Frame;
use crate::receiver::marking;

/// How the marking is found in the region.
enum Method {
    Features(Box<FeatureMatcher>),
    Snake { settings: SnakeSettings, previous: Option<Vec<Point2<f64>>> },
}

#[derive(Debug, Clone)]
enum Track {
    Searching { prior: Isometry3<f64> },
    Tracking { pose: Isometry3<f64>, held: u32 },
}

/// The marking tracker: construct once, call [`ShapeTracker::process`] per frame.
pub struct ShapeTracker {
    shape: ShapeConfig,
    hold_max_frames: u32,
    glsdc: GlsdcSettings,
    model_m: Vec<Point3<f64>>,
    method: Method,
    track: Track,
}

/// The resampled search region: frame pixels `raw = origin + (p + 0.5)/scale − 0.5`.
struct Region {
    gray: Mat,
    origin: Point2<f64>,
    scale: f64,
}

impl Region {
    fn to_raw(&self, p: Point2<f64>) -> Point2<f64> {
        Point2::new(
            self.origin.x + (p.x + 0.5) / self.scale - 0.5,
            self.origin.y + (p.y + 0.5) / self.scale - 0.5,
        )
    }

    fn region_px(&self, p: Point2<f64>) -> Point2<f64> {
        Point2::new(
            (p.x - self.origin.x + 0.5) * self.scale - 0.5,
            (p.y - self.origin.y + 0.5) * self.scale - 0.5,
        )
    }
}

/// A snake whose contour ends on edges weaker than this (mean |∇I| under
/// it, DN/px of the resampled grey region) found no paint: the marking's
/// edge against the fuselage is a step of about 110 DN, 15-30 DN/px after
/// the smoothing, sensor noise well under 1 DN/px.
pub const MIN_CONTOUR_EDGE_DN: f64 = 6.0;

/// Why a frame gave no marker points (the measurement's `hold_reason`).
type Miss = String;

impl ShapeTracker {
    /// A tracker for a marking detector (`detector.is_shape()`), starting from `prior`.
    pub fn new(
        cfg: &VisionConfig,
        detector: MarkerDetector,
        prior: Isometry3<f64>,
    ) -> Result<Self, VisionError> {
        let shape = cfg.shape.clone();
        let method = match detector {
            MarkerDetector::Sift | MarkerDetector::Orb => {
                let template = match (&shape.template, shape.template_corners_px) {
                    (Some(path), Some(corners)) => Template::load(path, corners)?,
                    _ => Template::render(shape.marking_px, shape.context)?,
                };
                let kind =
                    if detector == MarkerDetector::Sift { FeatureKind::Sift } else { FeatureKind::Orb };
                let matcher =
                    FeatureMatcher::new(kind, &template, &shape).map_err(|e| match (e, &shape.template) {
                        (VisionError::Template { message, .. }, Some(p)) => {
                            VisionError::Template { path: p.display().to_string(), message }
                        }
                        (e, _) => e,
                    })?;
                Method::Features(Box::new(matcher))
            }
            MarkerDetector::Snake | MarkerDetector::Leds => Method::Snake {
                settings: SnakeSettings {
                    iterations: shape.snake_iterations,
                    alpha: shape.snake_alpha,
                    beta: shape.snake_beta,
                    gamma: shape.snake_gamma,
                    kappa: shape.snake_kappa,
                    step_px: shape.snake_step_px,
                },
                previous: None,
            },
        };
        Ok(Self {
            shape,
            hold_max_frames: cfg.hold_max_frames,
            glsdc: GlsdcSettings { max_iterations: cfg.glsdc_max_iterations, tolerance: cfg.glsdc_tolerance },
            model_m: marking::marker_points_m(),
            method,
            track: Track::Searching { prior },
        })
    }

    /// The marker points' coordinates on the receiver (the marking's corners).
    #[must_use]
    pub fn model_m(&self) -> &[Point3<f64>] {
        &self.model_m
    }

    /// Measures one frame (already checked for size and format by the pipeline).
    pub fn process(&mut self, chain: &CameraChain, frame: &Frame) -> Result<Measurement, VisionError> {
        let (prior, tracking) = match &self.track {
            Track::Searching { prior } => (*prior, false),
            Track::Tracking { pose, .. } => (*pose, true),
        };
        let found = self.detect(chain, frame, &prior, tracking)?;
        let max_step = tracking.then(|| self.shape.max_step_fraction * prior.translation.vector.norm());
        let solved = match found {
            Ok(points) => self.solve(chain, &prior, points, max_step),
            Err(miss) => Err(miss),
        };
        let base = Measurement::lost(frame);
        Ok(match (solved, &mut self.track) {
            (Ok((m, pose)), _) => {
                self.track = Track::Tracking { pose, held: 0 };
                m
            }
            (Err(miss), Track::Tracking { pose, held }) => {
                *held += 1;
                if *held > self.hold_max_frames {
                    self.track = Track::Searching { prior };
                    if let Method::Snake { previous, .. } = &mut self.method {
                        *previous = None;
                    }
                    Measurement { hold_reason: Some(miss), ..base }
                } else {
                    Measurement {
                        status: TrackStatus::Held,
                        cam_from_rcv: Some(*pose),
                        hold_reason: Some(miss),
                        ..base
                    }
                }
            }
            (Err(miss), Track::Searching { .. }) => Measurement { hold_reason: Some(miss), ..base },
        }
        .with_frame(frame))
    }

    /// The marker points in raw frame pixels, paired with the model's corners.
    fn detect(
        &mut self,
        chain: &CameraChain,
        frame: &Frame,
        prior: &Isometry3<f64>,
        tracking: bool,
    ) -> Result<Result<[Point2<f64>; 4], Miss>, VisionError> {
        let predicted: Vec<Point2<f64>> =
            self.model_m.iter().filter_map(|p| chain.raw_from_cam(&(prior * p))).collect();
        let Ok(predicted): Result<[Point2<f64>; 4], _> = predicted.try_into() else {
            return Ok(Err("the marking is behind the camera".into()));
        };
        let (w, h) = (frame.width as i32, frame.height as i32);
        let inside =
            |p: &Point2<f64>| p.x >= 0.0 && p.y >= 0.0 && p.x <= f64::from(w - 1) && p.y <= f64::from(h - 1);
        if !predicted.iter().any(inside) {
            return Ok(Err("the marking is predicted outside the frame".into()));
        }
        let size = quad_size_px(&predicted);
        if size < 4.0 {
            return Ok(Err(format!("the marking is predicted {size:.1} px across, too small to find")));
        }
        let gate = self.shape.gate_fraction * size * if tracking { 1.0 } else { 2.0 };
        let rect = region_around(&predicted, self.shape.context, gate, w, h);
        if rect.width < 8 || rect.height < 8 {
            return Ok(Err("the search region is outside the frame".into()));
        }
        let region = resample(frame, rect, (self.shape.marking_px / size).clamp(0.25, 8.0))?;
        let corners = match &mut self.method {
            Method::Features(matcher) => {
                let guide = predicted.map(|p| region.region_px(p));
                let radius =
                    self.shape.guide_fraction * size * region.scale * if tracking { 1.0 } else { 2.0 };
                let ransac = (self.shape.ransac_px * region.scale).max(2.0);
                let located = matcher.locate(&region.gray, Some(&guide), radius, ransac)?;
                match located.corners_px {
                    Some(c) => c.map(|p| region.to_raw(p)),
                    None => {
                        return Ok(Err(format!(
                            "{} keypoints, {} matches, {} homography inliers (needs {})",
                            located.keypoints, located.matches, located.inliers, self.shape.min_matches
                        )));
                    }
                }
            }
            Method::Snake { settings, previous } => {
                let start_raw = match (self.shape.snake_init, previous.as_ref()) {
                    (SnakeInit::Previous, Some(prev)) => prev.clone(),
                    _ => snake::sample_polygon(&predicted, self.shape.snake_points),
                };
                let start: Vec<Point2<f64>> = snake::grow(&start_raw, self.shape.snake_init_scale)
                    .into_iter()
                    .map(|p| region.region_px(p))
                    .collect();
                let (gw, gh) = (region.gray.cols() as usize, region.gray.rows() as usize);
                let gray: Vec<f32> =
                    region.gray.data_bytes().stage("snake: grey")?.iter().map(|&v| f32::from(v)).collect();
                let edges = EdgeMap::from_gray(&gray, gw, gh, 1.5);
                let result = snake::greedy(&edges, &start, settings, edges.otsu_threshold());
                if result.mean_edge < MIN_CONTOUR_EDGE_DN {
                    *previous = None;
                    return Ok(Err(format!(
                        "the contour found no edge (mean |grad I| {:.1} DN/px under it, needs {MIN_CONTOUR_EDGE_DN})",
                        result.mean_edge
                    )));
                }
                let contour: Vec<Point2<f64>> = result.points.iter().map(|p| region.to_raw(*p)).collect();
                let corners = rectangle_marker_points(&contour, &predicted)?;
                *previous = Some(contour);
                corners
            }
        };
        let mean_gap = corners.iter().zip(&predicted).map(|(a, b)| (a - b).norm()).sum::<f64>() / 4.0;
        if mean_gap.is_nan() || mean_gap > gate {
            return Ok(Err(format!(
                "the corners found lie {mean_gap:.1} px from the prediction (gate {gate:.1} px)"
            )));
        }
        Ok(Ok(corners))
    }

    /// GLSDC on the four corners from the last pose.
    fn solve(
        &self,
        chain: &CameraChain,
        prior: &Isometry3<f64>,
        raw: [Point2<f64>; 4],
        max_step_m: Option<f64>,
    ) -> Result<(Measurement, Isometry3<f64>), Miss> {
        let ideal: Vec<Point2<f64>> = raw.iter().map(|p| chain.ideal_from_raw(*p)).collect();
        let r = glsdc::solve(chain.pinhole(), &self.model_m, &ideal, &[1.0; 4], prior, &self.glsdc)
            .map_err(|e| format!("GLSDC: {e}"))?;
        let pose = r.estimate.cam_from_rcv;
        if !super::pose::is_finite(&pose) || pose.translation.vector.z <= 0.0 {
            return Err("GLSDC gave a pose behind the camera".into());
        }
        let step = (pose.translation.vector - prior.translation.vector).norm();
        if let Some(max) = max_step_m
            && step > max
        {
            return Err(format!("the pose moved {step:.2} m from the last one (at most {max:.2} m)"));
        }
        let marker_points =
            self.model_m.iter().zip(&ideal).map(|(m, p)| MarkerPoint { model_m: *m, ideal_px: *p }).collect();
        let m = Measurement {
            seq: 0,
            stamp_ns: 0,
            status: TrackStatus::Tracking,
            markers: 4,
            cam_from_rcv: Some(pose),
            rms_px: r.estimate.rms_px,
            covariance: Some(r.covariance),
            blobs: 0,
            roi: None,
            full_frame: false,
            iterations: r.estimate.iterations,
            acquire_matched: 0,
            acquire_rms_px: None,
            confirming: 0,
            occluded: 0,
            marker_points,
            hold_reason: None,
        };
        Ok((m, pose))
    }
}

impl Measurement {
    fn with_frame(self, frame: &Frame) -> Self {
        Self { seq: frame.seq, stamp_ns: frame.stamp_ns, ..self }
    }
}

/// `rect` of the frame in grey, resampled by `scale` (bicubic).
fn resample(frame: &Frame, rect: Rect, scale: f64) -> Result<Region, VisionError> {
    let (w, h) = (frame.width as i32, frame.height as i32);
    let flat = Mat::new_rows_cols_with_data(h, 3 * w, &frame.data[..]).stage("shape: frame")?;
    let bgr = flat.reshape(3, h).stage("shape: frame")?;
    let crop = Mat::roi(&bgr, rect).stage("shape: crop")?;
    let mut gray = Mat::default();
    imgproc::cvt_color_def(&crop, &mut gray, imgproc::COLOR_BGR2GRAY).stage("shape: grey")?;
    let size = Size::new(
        ((f64::from(rect.width) * scale).round() as i32).max(1),
        ((f64::from(rect.height) * scale).round() as i32).max(1),
    );
    let mut out = Mat::default();
    imgproc::resize(&gray, &mut out, size, 0.0, 0.0, imgproc::INTER_CUBIC).stage("shape: resize")?;
    let scale_x = f64::from(size.width) / f64::from(rect.width);
    Ok(Region { gray: out, origin: Point2::new(f64::from(rect.x), f64::from(rect.y)), scale: scale_x })
}

/// The snake's marker points from its contour (frame pixels): the corners
/// of the smallest rectangle enclosing it, paired with the predicted corners.
pub fn rectangle_marker_points(
    contour: &[Point2<f64>],
    predicted: &[Point2<f64>; 4],
) -> Result<[Point2<f64>; 4], VisionError> {
    Ok(pair_with(&enclosing_rectangle(contour)?, predicted))
}

/// The corners of the smallest-area rectangle enclosing `points` (OpenCV's `minAreaRect`).
fn enclosing_rectangle(points: &[Point2<f64>]) -> Result<[Point2<f64>; 4], VisionError> {
    let v: core::Vector<core::Point2f> =
        points.iter().map(|p| core::Point2f::new(p.x as f32, p.y as f32)).collect();
    let r = imgproc::min_area_rect(&v).stage("snake: minAreaRect")?;
    let mut c = [core::Point2f::default(); 4];
    r.points(&mut c).stage("snake: minAreaRect")?;
    Ok(c.map(|p| Point2::new(f64::from(p.x), f64::from(p.y))))
}

/// `corners` in the cyclic order (either direction) closest to `predicted`.
fn pair_with(corners: &[Point2<f64>; 4], predicted: &[Point2<f64>; 4]) -> [Point2<f64>; 4] {
    let mut best = (f64::INFINITY, *corners);
    for reverse in [false, true] {
        for shift in 0..4 {
            let order: [Point2<f64>; 4] = std::array::from_fn(|i| {
                let k = if reverse { (4 + shift - i) % 4 } else { (shift + i) % 4 };
                corners[k]
            });
            let cost: f64 = order.iter().zip(predicted).map(|(a, b)| (a - b).norm_squared()).sum();
            if cost < best.0 {
                best = (cost, order);
            }
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairing_follows_the_prediction_whatever_the_start_and_direction() {
        let p =
            [Point2::new(0.0, 0.0), Point2::new(10.0, 0.0), Point2::new(10.0, 8.0), Point2::new(0.0, 8.0)];
        let found = [p[2], p[1], p[0], p[3]].map(|q| q + nalgebra::Vector2::new(0.3, -0.2));
        let paired = pair_with(&found, &p);
        for (a, b) in paired.iter().zip(&p) {
            assert!((a - b).norm() < 0.5);
        }
    }
}
