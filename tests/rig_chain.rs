//! The rig's measurement chain without hardware: the synthetic camera draws
//! what FlightGear's tanker camera sees (700x540, 41°), a physical camera
//! with a distorting lens (1292x964) films that picture on a monitor from
//! an oblique placement, and the vision measures the physical frames
//! through the lens model and the screen homography. The pose must come out
//! in the tanker camera's frame; taking the physical camera for the tanker
//! camera (no homography) must not.

use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::screen::ScreenHomography;
use aar_hil::camera::{Frame, FrameSource, PixelFormat};
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::camera_chain::{CameraChain, FilmedScreen, check_fit};
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion};
use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

/// The camera that films the monitor: the Manta's sensor behind a lens of
/// 32° with barrel distortion.
fn physical_camera() -> CameraModel {
    let mut m = CameraModel::from_hfov(1292, 964, 32.0);
    m.dist = [-0.16, 0.09, 0.0004, -0.0002, 0.0];
    m
}

/// 0.9 m from a monitor 0.36 m wide showing FlightGear's 700x540 window,
/// turned 22° about the vertical and 6° about the horizontal axis.
fn placement() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.03, -0.02, 0.9),
        UnitQuaternion::from_euler_angles(6f64.to_radians(), 22f64.to_radians(), 1f64.to_radians()),
    )
}

/// For each physical-camera pixel, the screen pixel it shows: the lens
/// undone, then H⁻¹.
fn filming_maps(camera: &CameraModel, h: &ScreenHomography) -> (Mat, Mat) {
    let (w, ht) = (camera.width as i32, camera.height as i32);
    let mut mx = Mat::new_rows_cols_with_default(ht, w, core::CV_32FC1, Scalar::all(0.0)).unwrap();
    let mut my = Mat::new_rows_cols_with_default(ht, w, core::CV_32FC1, Scalar::all(0.0)).unwrap();
    let (dx, dy) = (mx.data_typed_mut::<f32>().unwrap(), my.data_typed_mut::<f32>().unwrap());
    for y in 0..ht as usize {
        for x in 0..w as usize {
            let ideal = camera.undistort_pixel(Point2::new(x as f64, y as f64));
            let s = h.screen_from_camera_px(ideal);
            dx[y * w as usize + x] = s.x as f32;
            dy[y * w as usize + x] = s.y as f32;
        }
    }
    (mx, my)
}

/// The physical camera's frame of the screen showing `screen`.
fn film(screen: &Frame, maps: &(Mat, Mat), camera: &CameraModel) -> Frame {
    let flat = Mat::new_rows_cols_with_data(screen.height as i32, 3 * screen.width as i32, &screen.data[..])
        .unwrap();
    let src = flat.reshape(3, screen.height as i32).unwrap();
    let mut out = Mat::default();
    // Black around the window: the monitor's bezel and the room.
    imgproc::remap(
        &src,
        &mut out,
        &maps.0,
        &maps.1,
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )
    .unwrap();
    let data = out.data_bytes().unwrap().to_vec();
    Frame::new(screen.seq, camera.width, camera.height, PixelFormat::Bgr8, data, screen.stamp_ns).unwrap()
}

struct Outcome {
    tracked_after_lock: f64,
    locked_at: Option<u64>,
    /// (true range, measured range) of each tracked frame, m.
    ranges: Vec<(f64, f64)>,
    worst_m: f64,
}

fn approach(chain: CameraChain, frames: usize) -> Outcome {
    let window = CameraModel::nominal();
    let poses = approach_poses(frames, 31.0, 9.0);
    let mut fg =
        SyntheticCamera::new(&window, Scene::default(), poses, Duration::from_millis(33), 7).unwrap();
    let physical = chain.physical().clone();
    let h = chain.screen().map(|s| s.homography.clone()).unwrap_or_else(|| true_homography(&physical));
    let maps = filming_maps(&physical, &h);
    let mut pipe =
        Pipeline::with_chain(&VisionConfig::default(), chain, MarkerLayout::default(), None).unwrap();
    let (mut tracked, mut after_lock) = (0usize, 0usize);
    let mut out = Outcome { tracked_after_lock: 0.0, locked_at: None, ranges: Vec::new(), worst_m: 0.0 };
    while let Some(frame) = fg.next_frame().unwrap() {
        let truth = fg.truth(frame.seq).unwrap();
        let m = pipe.process(&film(&frame, &maps, &physical)).unwrap();
        if m.status == TrackStatus::Tracking && out.locked_at.is_none() {
            out.locked_at = Some(frame.seq);
        }
        if out.locked_at.is_some() {
            after_lock += 1;
        }
        if m.status == TrackStatus::Tracking {
            tracked += 1;
            let est = m.cam_from_rcv.unwrap();
            let (t, e) = (truth.translation.vector, est.translation.vector);
            out.ranges.push((t.norm(), e.norm()));
            out.worst_m = out.worst_m.max((t - e).norm());
        }
    }
    out.tracked_after_lock = tracked as f64 / after_lock.max(1) as f64;
    out
}

fn true_homography(physical: &CameraModel) -> ScreenHomography {
    ScreenHomography::of_monitor(physical, &placement(), (700, 540), 0.36)
}

#[test]
fn the_pose_is_measured_in_flightgears_camera_through_the_screen() {
    let physical = physical_camera();
    let h = true_homography(&physical);
    check_fit(&h, &physical, Some((700, 540))).unwrap();
    let screen = FilmedScreen::new(h, 41.0);
    let r = approach(CameraChain::through_screen(&physical, screen), 40);
    let worst_range = r.ranges.iter().map(|(t, e)| ((e - t) / t).abs()).fold(0.0, f64::max);
    eprintln!(
        "through the screen: lock at {:?}, {:.1} % tracked after lock, worst range error {:.2} %, worst position error {:.3} m",
        r.locked_at,
        100.0 * r.tracked_after_lock,
        100.0 * worst_range,
        r.worst_m
    );
    assert!(r.locked_at.is_some_and(|f| f <= 2), "lock at {:?}", r.locked_at);
    assert!(r.tracked_after_lock >= 0.95, "{:.3} tracked after lock", r.tracked_after_lock);
    assert!(worst_range <= 0.01, "worst range error {:.2} %", 100.0 * worst_range);
    assert!(r.worst_m <= 0.15, "worst position error {:.3} m", r.worst_m);
}

#[test]
fn without_the_homography_the_range_is_wrong() {
    // The same frames measured as if the physical camera were the tanker
    // camera: whatever it locks on, its range is off by the ratio of the two
    // cameras' scales (here several tens of per cent).
    let physical = physical_camera();
    let r = approach(CameraChain::direct(&physical), 40);
    let within_5 = r.ranges.iter().filter(|(t, e)| ((e - t) / t).abs() <= 0.05).count();
    eprintln!("without the homography: {} tracked frames, {within_5} within 5 % in range", r.ranges.len());
    assert!(
        r.ranges.is_empty() || within_5 * 10 < r.ranges.len(),
        "{within_5} of {} tracked frames within 5 % without the homography",
        r.ranges.len()
    );
}
