//! Our measurements as the well-known `foxglove.*` messages: the camera
//! calibration, the image annotations, the frame transforms of the 3D
//! view and the receiver's poses.
//!
//! Frames (`frame_id`s): `tanker` is the root, the tanker's body frame (x
//! forward, y right, z down, m); `camera` is the tanker camera's optical
//! frame (x right, y down, z along the boresight, as OpenCV and Foxglove
//! both define it); `receiver_measured` and `receiver_true` are the
//! receiver's marker frame as the vision measured it and as it truly was;
//! `boom_tip` is the boom's tip (no orientation of its own).

use foxglove::messages::points_annotation::Type as PointsType;
use foxglove::messages::{
    CameraCalibration, CircleAnnotation, Color, FrameTransform, FrameTransforms, ImageAnnotations,
    KeyValuePair, Point2, PointsAnnotation, Pose, PoseInFrame, Quaternion, TextAnnotation, Timestamp,
    Vector3,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::{LiveImage, LiveState};
use crate::calibration::CameraModel;

pub const TANKER_FRAME: &str = "tanker";
pub const CAMERA_FRAME: &str = "camera";
pub const RECEIVER_MEASURED_FRAME: &str = "receiver_measured";
pub const RECEIVER_TRUE_FRAME: &str = "receiver_true";
pub const BOOM_TIP_FRAME: &str = "boom_tip";

/// A wall-clock time in ns since the Unix epoch as a message timestamp.
#[must_use]
pub fn timestamp(unix_ns: u64) -> Timestamp {
    Timestamp::new((unix_ns / 1_000_000_000) as u32, (unix_ns % 1_000_000_000) as u32)
}

/// The camera model as `foxglove.CameraCalibration` (OpenCV's `plumb_bob`
/// distortion: k1, k2, p1, p2, k3).
#[must_use]
pub fn calibration(model: &CameraModel, unix_ns: u64) -> CameraCalibration {
    let (fx, fy, cx, cy) = (model.fx, model.fy, model.cx, model.cy);
    CameraCalibration {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: CAMERA_FRAME.into(),
        width: model.width,
        height: model.height,
        distortion_model: "plumb_bob".into(),
        d: model.dist.to_vec(),
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

const GREEN: Color = Color { r: 0.1, g: 1.0, b: 0.2, a: 1.0 };
const MAGENTA: Color = Color { r: 1.0, g: 0.2, b: 1.0, a: 1.0 };
const YELLOW: Color = Color { r: 1.0, g: 0.9, b: 0.1, a: 1.0 };
const CLEAR: Color = Color { r: 0.0, g: 0.0, b: 0.0, a: 0.0 };
const SHADE: Color = Color { r: 0.0, g: 0.0, b: 0.0, a: 0.6 };
const WHITE: Color = Color { r: 1.0, g: 1.0, b: 1.0, a: 1.0 };

/// A pixel position of OpenCV's (the vision's: the top-left pixel's centre
/// is (0, 0)) in Foxglove's image coordinates, whose origin is that pixel's
/// top-left corner: half a pixel further right and down.
fn point(p: &nalgebra::Point2<f64>) -> Point2 {
    Point2 { x: p.x + 0.5, y: p.y + 0.5 }
}

/// The image's overlay: detected LEDs (green circles), LEDs reprojected with
/// the measured pose (magenta points), the saliency region (yellow box) and
/// the track state (text, top left). The camera's device timestamp goes
/// along as metadata `stamp_ns`, the frame id as `frame`.
#[must_use]
pub fn annotations(image: &LiveImage, unix_ns: u64) -> ImageAnnotations {
    let ts = Some(timestamp(unix_ns));
    let circles = image
        .detected_px
        .iter()
        .map(|p| CircleAnnotation {
            timestamp: ts,
            position: Some(point(p)),
            diameter: 12.0,
            thickness: 2.0,
            fill_color: Some(CLEAR),
            outline_color: Some(GREEN),
            metadata: Vec::new(),
        })
        .collect();
    let mut points = Vec::new();
    if !image.reprojected_px.is_empty() {
        points.push(PointsAnnotation {
            timestamp: ts,
            r#type: PointsType::Points as i32,
            points: image.reprojected_px.iter().map(point).collect(),
            outline_color: Some(MAGENTA),
            outline_colors: Vec::new(),
            fill_color: Some(MAGENTA),
            thickness: 5.0,
            metadata: Vec::new(),
        });
    }
    if let Some([x, y, w, h]) = image.roi {
        let (x0, y0, x1, y1) = (f64::from(x), f64::from(y), f64::from(x + w), f64::from(y + h));
        points.push(PointsAnnotation {
            timestamp: ts,
            r#type: PointsType::LineLoop as i32,
            points: vec![
                Point2 { x: x0, y: y0 },
                Point2 { x: x1, y: y0 },
                Point2 { x: x1, y: y1 },
                Point2 { x: x0, y: y1 },
            ],
            outline_color: Some(YELLOW),
            outline_colors: Vec::new(),
            fill_color: Some(CLEAR),
            thickness: 2.0,
            metadata: Vec::new(),
        });
    }
    let rms = if image.rms_px.is_finite() { format!(", rms {:.2} px", image.rms_px) } else { String::new() };
    let texts = vec![TextAnnotation {
        timestamp: ts,
        position: Some(Point2 { x: 8.0, y: 20.0 }),
        text: format!("{} · {} LEDs{rms} · frame {}", image.status.as_str(), image.markers, image.frame.seq),
        font_size: 16.0,
        text_color: Some(WHITE),
        background_color: Some(SHADE),
        metadata: Vec::new(),
    }];
    let kv = |key: &str, value: String| KeyValuePair { key: key.into(), value };
    ImageAnnotations {
        timestamp: ts,
        circles,
        points,
        texts,
        metadata: vec![
            kv("frame", image.frame.seq.to_string()),
            kv("stamp_ns", image.frame.stamp_ns.to_string()),
            kv("status", image.status.as_str().into()),
        ],
    }
}

fn pose(p: &Isometry3<f64>) -> Pose {
    let (t, q) = (p.translation.vector, p.rotation);
    Pose {
        position: Some(Vector3 { x: t.x, y: t.y, z: t.z }),
        orientation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
    }
}

fn transform(parent: &str, child: &str, parent_from_child: &Isometry3<f64>, ts: Timestamp) -> FrameTransform {
    let p = pose(parent_from_child);
    FrameTransform {
        timestamp: Some(ts),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: p.position,
        rotation: p.orientation,
    }
}

/// The formation for the 3D panel: tanker → camera → receiver (measured
/// and true, where known), tanker → boom tip.
#[must_use]
pub fn transforms(state: &LiveState, unix_ns: u64) -> FrameTransforms {
    let ts = timestamp(unix_ns);
    let mut transforms = vec![transform(TANKER_FRAME, CAMERA_FRAME, &state.tanker_from_cam, ts)];
    if let Some(m) = &state.measured {
        transforms.push(transform(CAMERA_FRAME, RECEIVER_MEASURED_FRAME, m, ts));
    }
    if let Some(t) = &state.truth {
        transforms.push(transform(CAMERA_FRAME, RECEIVER_TRUE_FRAME, t, ts));
    }
    let tip = Isometry3::from_parts(Translation3::from(state.tip_m), UnitQuaternion::identity());
    transforms.push(transform(TANKER_FRAME, BOOM_TIP_FRAME, &tip, ts));
    FrameTransforms { transforms }
}

/// A receiver pose `cam_from_rcv` in the camera frame.
#[must_use]
pub fn pose_in_camera(cam_from_rcv: &Isometry3<f64>, unix_ns: u64) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(unix_ns)),
        frame_id: CAMERA_FRAME.into(),
        pose: Some(pose(cam_from_rcv)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Frame, PixelFormat};
    use crate::vision::TrackStatus;
    use nalgebra::Vector3 as V3;

    #[test]
    fn the_calibration_matrices_are_row_major() {
        let m = CameraModel::nominal();
        let c = calibration(&m, 1_500_000_000_250);
        assert_eq!((c.width, c.height), (700, 540));
        assert_eq!(c.k[2], m.cx);
        assert_eq!(c.k[5], m.cy);
        assert_eq!(c.p[2], m.cx);
        assert_eq!(c.p[6], m.cy);
        let ts = c.timestamp.unwrap();
        assert_eq!((ts.sec(), ts.nsec()), (1500, 250));
    }

    #[test]
    fn transforms_carry_the_parent_from_child_pose() {
        let cam = Isometry3::new(V3::new(1.0, 2.0, 3.0), V3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let state = LiveState {
            record: crate::telemetry::FrameRecord::default(),
            received_at: std::time::Instant::now(),
            measured: Some(Isometry3::translation(0.0, 0.0, 20.0)),
            truth: None,
            tanker_from_cam: cam,
            tip_m: V3::new(-10.0, 0.0, 5.0),
        };
        let t = transforms(&state, 0).transforms;
        let names: Vec<_> =
            t.iter().map(|f| (f.parent_frame_id.as_str(), f.child_frame_id.as_str())).collect();
        assert_eq!(names, [("tanker", "camera"), ("camera", "receiver_measured"), ("tanker", "boom_tip")]);
        let q = t[0].rotation.unwrap();
        // A quarter turn about z: (0, 0, sin 45°, cos 45°).
        assert!((q.z - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12 && q.x.abs() < 1e-12);
        assert_eq!(t[1].translation.unwrap().z, 20.0);
        assert_eq!(t[2].translation.unwrap().x, -10.0);
    }

    #[test]
    fn annotations_draw_what_the_vision_found() {
        let frame = Frame::new(7, 2, 2, PixelFormat::Bgr8, vec![0; 12], 99).unwrap();
        let image = LiveImage {
            frame,
            status: TrackStatus::Tracking,
            markers: 2,
            rms_px: 0.5,
            detected_px: vec![nalgebra::Point2::new(1.0, 2.0), nalgebra::Point2::new(3.0, 4.0)],
            reprojected_px: vec![nalgebra::Point2::new(1.1, 2.1)],
            roi: Some([10, 20, 30, 40]),
            occluders: Vec::new(),
        };
        let a = annotations(&image, 5);
        assert_eq!(a.circles.len(), 2);
        // The pixel centre (1, 2) of OpenCV's is (1.5, 2.5) of Foxglove's.
        let c = a.circles[0].position.unwrap();
        assert_eq!((c.x, c.y), (1.5, 2.5));
        assert_eq!(a.points.len(), 2);
        assert_eq!(a.points[1].points[2].x, 40.0);
        assert_eq!(a.points[1].points[2].y, 60.0);
        assert!(a.texts[0].text.starts_with("tracking · 2 LEDs"));
        assert!(a.metadata.iter().any(|kv| kv.key == "stamp_ns" && kv.value == "99"));
    }
}
