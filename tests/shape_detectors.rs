//! The four marker detectors (`[vision] marker_detector`) on frames the
//! synthetic camera renders at 30, 20 and 10 m (700x540, 41°, sensor noise
//! of 2 DN, the boom in view): each finds its marker points with the
//! detection error ε of eq. 43 (the mean distance between detected and true
//! marker pixels) within the bound stated in `BOUND_PX`; SIFT and ORB still
//! find the marking (ε < 3 px) when the template is drawn twice as large;
//! the snake, started 10 % too large, closes onto the paint (after 35
//! iterations ε is within 1.2 px of the enclosing rectangle of the true
//! outline, and at least 0.4 px below one iteration's); and each holds the
//! last pose, saying why, when the receiver leaves the frame.

use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::Pinhole;
use aar_hil::camera::Frame;
use aar_hil::receiver::viewing::nominal_cam_from_rcv;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera};
use aar_hil::vision::shape_template::Template;
use aar_hil::vision::{MarkerDetector, MarkerLayout, Measurement, Pipeline, TrackStatus, VisionConfig};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// ε bounds, px, per detector, with margin over what they measured here
/// (LEDs 0.02, SIFT 0.4-1.6, ORB 0.3-1.3, snake 1.4-2.4 px): an LED centroid
/// is sub-pixel; a homography from a dozen keypoints of a 14-40 px shape errs
/// by a fraction of a pixel to a pixel and a half; the snake's enclosing
/// rectangle is not the perspective quadrilateral, so its corners err by the
/// trapezoid's skew (1.4 px at 10 m for a perfect contour) and more.
const BOUND_PX: [(MarkerDetector, f64); 4] = [
    (MarkerDetector::Leds, 0.3),
    (MarkerDetector::Sift, 2.0),
    (MarkerDetector::Orb, 2.5),
    (MarkerDetector::Snake, 3.0),
];

fn truth_at(range_m: f64) -> Isometry3<f64> {
    let base = nominal_cam_from_rcv(range_m, 30f64.to_radians());
    let wobble = UnitQuaternion::from_euler_angles(0.01, -0.015, 0.03);
    Isometry3::from_parts(
        Translation3::from(base.translation.vector + Vector3::new(0.3, -0.2, 0.0)),
        wobble * base.rotation,
    )
}

/// A tracker's prior: the pose of a frame before, 5 cm across, 2 % of range
/// and 1° off the truth.
fn prior_of(truth: &Isometry3<f64>) -> Isometry3<f64> {
    let t = truth.translation.vector;
    Isometry3::from_parts(
        Translation3::from(t + Vector3::new(0.04, -0.03, 0.02 * t.z)),
        UnitQuaternion::from_euler_angles(0.0, 1f64.to_radians(), 0.0) * truth.rotation,
    )
}

fn render(truth: &Isometry3<f64>, seq: u64) -> Frame {
    let cam =
        SyntheticCamera::new(&CameraModel::nominal(), Scene::default(), vec![*truth], Duration::ZERO, 3)
            .unwrap();
    cam.render(seq, truth).unwrap()
}

/// One detector's config. These tests measure each detector on single
/// frames, so the LEDs' first lock is reported at once, as the marking's
/// trackers report theirs (its confirmation over frames is tested in
/// `tests/vision_accuracy.rs`).
fn config(detector: MarkerDetector) -> VisionConfig {
    VisionConfig { marker_detector: detector, lock_confirm_frames: 1, ..VisionConfig::default() }
}

/// Eq. 43: the mean distance between detected and true marker pixels.
fn epsilon(m: &Measurement, truth: &Isometry3<f64>) -> f64 {
    let k = Pinhole::of(&CameraModel::nominal());
    let n = m.marker_points.len().max(1) as f64;
    m.marker_points
        .iter()
        .map(|p| (p.ideal_px - k.project(&(truth * p.model_m)).unwrap()).norm())
        .sum::<f64>()
        / n
}

/// Measures one frame at `range_m` from the rough prior.
fn measure(cfg: &VisionConfig, range_m: f64) -> (Measurement, f64) {
    let truth = truth_at(range_m);
    let mut p =
        Pipeline::new(cfg, &CameraModel::nominal(), MarkerLayout::default(), Some(prior_of(&truth))).unwrap();
    let m = p.process(&render(&truth, 1)).unwrap();
    let e = epsilon(&m, &truth);
    (m, e)
}

#[test]
fn each_detector_finds_its_markers_at_30_20_and_10_m() {
    let mut failures = Vec::new();
    for (detector, bound) in BOUND_PX {
        for range in [30.0, 20.0, 10.0] {
            let (m, e) = measure(&config(detector), range);
            eprintln!(
                "{:>5} at {range:>4} m: {:?}, {} points, eps {e:.3} px, rms {:.3} px {:?}",
                detector.as_str(),
                m.status,
                m.marker_points.len(),
                m.rms_px,
                m.hold_reason
            );
            let want = if detector == MarkerDetector::Leds { 7 } else { 4 };
            if m.status != TrackStatus::Tracking || m.marker_points.len() < want.min(5) || e > bound {
                failures.push(format!(
                    "{} at {range} m: {:?}, eps {e:.3} px (bound {bound})",
                    detector.as_str(),
                    m.status
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn feature_matching_holds_with_a_template_twice_as_large() {
    let dir = tempfile::tempdir().unwrap();
    let base = VisionConfig::default();
    let template = Template::render(base.shape.marking_px, base.shape.context).unwrap().scaled(2.0).unwrap();
    let path = dir.path().join("template-2x.png");
    template.save(&path).unwrap();
    for detector in [MarkerDetector::Sift, MarkerDetector::Orb] {
        let mut cfg = config(detector);
        cfg.shape.template = Some(path.clone());
        cfg.shape.template_corners_px = Some(template.corners_px.map(|c| [c.x, c.y]));
        for range in [20.0, 10.0] {
            let (m, e) = measure(&cfg, range);
            eprintln!(
                "{} 2x template at {range} m: {:?} eps {e:.3} px {:?}",
                detector.as_str(),
                m.status,
                m.hold_reason
            );
            assert_eq!(
                m.status,
                TrackStatus::Tracking,
                "{} at {range} m: {:?}",
                detector.as_str(),
                m.hold_reason
            );
            assert!(e < 3.0, "{} at {range} m: eps {e:.3} px", detector.as_str());
        }
    }
}

#[test]
fn the_snake_converges_from_a_contour_ten_percent_too_large() {
    let mut cfg = config(MarkerDetector::Snake);
    cfg.shape.snake_init_scale = 1.1;
    // The truth as the prior: the start is exactly the outline grown by 10 %.
    let truth = truth_at(10.0);
    let frame = render(&truth, 1);
    let eps = |iterations: usize| {
        let mut c = cfg.clone();
        c.shape.snake_iterations = iterations;
        let mut p = Pipeline::new(&c, &CameraModel::nominal(), MarkerLayout::default(), Some(truth)).unwrap();
        let m = p.process(&frame).unwrap();
        assert_eq!(m.status, TrackStatus::Tracking, "{iterations} iterations: {:?}", m.hold_reason);
        epsilon(&m, &truth)
    };
    // The best a snake can do: the rectangle enclosing the true outline
    // (the perspective makes the outline a trapezoid, not a rectangle).
    let k = Pinhole::of(&CameraModel::nominal());
    let outline: Vec<_> = aar_hil::receiver::marking::marker_points_m()
        .iter()
        .map(|p| k.project(&(truth * p)).unwrap())
        .collect();
    let outline: [_; 4] = outline.try_into().unwrap();
    let ideal = aar_hil::vision::shape_tracker::rectangle_marker_points(&outline, &outline).unwrap();
    let ideal_eps = ideal.iter().zip(&outline).map(|(a, b)| (a - b).norm()).sum::<f64>() / 4.0;
    let (one, full) = (eps(1), eps(35));
    eprintln!(
        "snake from 110 %: eps after 1 iteration {one:.3} px, after 35 {full:.3} px; the enclosing rectangle of the true outline {ideal_eps:.3} px"
    );
    assert!(
        full < ideal_eps + 1.2,
        "after 35 iterations eps {full:.3} px, the rectangle's own {ideal_eps:.3} px"
    );
    assert!(one > full + 0.4, "35 iterations ({full:.3} px) barely improve on one ({one:.3} px)");
}

#[test]
fn each_detector_holds_the_last_pose_when_the_receiver_leaves_the_frame() {
    for detector in MarkerDetector::ALL {
        let truth = truth_at(20.0);
        let mut p =
            Pipeline::new(&config(detector), &CameraModel::nominal(), MarkerLayout::default(), Some(truth))
                .unwrap();
        let first = p.process(&render(&truth, 1)).unwrap();
        assert_eq!(first.status, TrackStatus::Tracking, "{}: {:?}", detector.as_str(), first.hold_reason);
        // The receiver 12 m to the side: out of the 700x540 frame.
        let gone = Isometry3::from_parts(
            Translation3::from(truth.translation.vector + Vector3::new(12.0, 0.0, 0.0)),
            truth.rotation,
        );
        let m = p.process(&render(&gone, 2)).unwrap();
        eprintln!("{}: {:?} {:?}", detector.as_str(), m.status, m.hold_reason);
        assert_eq!(m.status, TrackStatus::Held, "{}", detector.as_str());
        assert_eq!(
            m.cam_from_rcv,
            first.cam_from_rcv,
            "{}: the held pose is the last one",
            detector.as_str()
        );
        assert!(
            m.hold_reason.as_deref().is_some_and(|r| !r.is_empty()),
            "{}: no reason given",
            detector.as_str()
        );
        assert!(m.marker_points.is_empty());
    }
}

#[test]
fn an_unreadable_template_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not-an-image.png");
    std::fs::write(&bad, b"this is not a PNG").unwrap();
    for path in [bad, dir.path().join("missing.png")] {
        let mut cfg = config(MarkerDetector::Sift);
        cfg.shape.template = Some(path.clone());
        cfg.shape.template_corners_px = Some([[1.0, 1.0], [10.0, 1.0], [10.0, 10.0], [1.0, 10.0]]);
        let err = Pipeline::new(&cfg, &CameraModel::nominal(), MarkerLayout::default(), None).err().unwrap();
        let text = err.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
    }
}
