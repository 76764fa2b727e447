//! What undistortion costs on the paper's image geometry (700x540, BGR):
//! the whole frame through the precomputed remap tables, against undistorting
//! only the 7 LED centroids the pose estimator needs.
//!
//! Baseline in the same run: copying the frame into a new frame buffer, which
//! `Undistorter::undistort_frame` also does after its remap.
//!
//! A second group prices the two places the rig's chain (a 1292x964 camera
//! filming FlightGear's 1920x1080 window, `docs/rig-chain.md`) could be
//! composed: mapping the 7 centroids through the lens model and the screen
//! homography, against warping the frame into screen pixels with one
//! precomputed table (lens and homography together), whole or only a
//! 400x300 region of interest; baseline: copying the frame.
//!
//! `cargo bench --bench undistort` prints criterion's figures and, at the
//! end, the median of each benchmark (from criterion's own estimates).

mod common;

use std::hint::black_box;
use std::sync::Arc;

use aar_hil::calibration::screen::ScreenHomography;
use aar_hil::calibration::undistort::{self, Undistorter};
use aar_hil::calibration::{CameraModel, undistort::undistort_points};
use aar_hil::camera::{Frame, PixelFormat};
use aar_hil::vision::camera_chain::{CameraChain, FilmedScreen};
use criterion::Criterion;
use nalgebra::Point2;
use opencv::calib3d;
use opencv::core::{self, Mat, Point2d, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;

const GROUP: &str = "undistort_700x540";
const RIG_GROUP: &str = "rig_chain_1292x964";

/// The paper's geometry with a lens of typical strength for a machine-vision
/// C-mount lens (the nominal model has none, which would make point
/// undistortion trivially converge in one round).
fn model() -> CameraModel {
    let mut m = CameraModel::from_hfov(700, 540, 41.0);
    m.dist = [-0.25, 0.08, 0.001, -0.0005, 0.0];
    m
}

/// A textured BGR frame (the content does not change the remap's cost).
fn frame() -> Frame {
    let data: Vec<u8> = (0..700 * 540 * 3).map(|i| ((i * 7919) % 251) as u8).collect();
    Frame::new(1, 700, 540, PixelFormat::Bgr8, data, 0).expect("700x540x3 bytes")
}

/// Seven LED centroids spread over the frame, as the vision stage finds them.
fn leds() -> Vec<Point2<f64>> {
    vec![
        Point2::new(350.2, 270.7),
        Point2::new(310.4, 251.9),
        Point2::new(390.8, 252.3),
        Point2::new(290.1, 288.6),
        Point2::new(410.5, 289.2),
        Point2::new(331.7, 318.4),
        Point2::new(369.9, 318.0),
    ]
}

fn benches(c: &mut Criterion) {
    let m = model();
    let f = frame();
    let mut und = Undistorter::new(&m).expect("remap tables");
    let mut g = c.benchmark_group(GROUP);

    g.bench_function("baseline_copy_frame_bgr", |b| b.iter(|| Arc::<[u8]>::from(black_box(&f.data[..]))));
    g.bench_function("full_frame_bgr_undistort_frame", |b| {
        b.iter(|| und.undistort_frame(black_box(&f)).expect("undistort"))
    });
    let src = {
        let flat = Mat::new_rows_cols_with_data::<u8>(540, 700 * 3, &f.data).expect("wrap");
        flat.reshape(3, 540).expect("reshape").try_clone().expect("clone")
    };
    let mut dst = Mat::default();
    g.bench_function("full_frame_bgr_remap_only", |b| b.iter(|| und.remap(black_box(&src), &mut dst)));
    let pts = leds();
    g.bench_function("seven_points", |b| b.iter(|| undistort_points(black_box(&m), black_box(&pts))));
    let k = undistort::camera_matrix(&m).expect("K");
    let d = undistort::distortion_coefficients(&m).expect("dist");
    let cv_pts: Vector<Point2d> = pts.iter().map(|p| Point2d::new(p.x, p.y)).collect();
    let mut out = Vector::<Point2d>::new();
    g.bench_function("seven_points_opencv_undistort_points", |b| {
        b.iter(|| calib3d::undistort_points(black_box(&cv_pts), &mut out, &k, &d, &core::no_array(), &k))
    });
    g.bench_function("build_remap_tables_once", |b| {
        b.iter(|| Undistorter::new(black_box(&m)).expect("tables"))
    });
    g.finish();
}

/// The rig's chain: the shipped nominal Manta behind a distorting lens,
/// filming the 1920x1080 window 15° off the screen normal.
fn rig_benches(c: &mut Criterion) {
    let mut cam = CameraModel::from_hfov(1292, 964, 33.7);
    cam.dist = [-0.2, 0.07, 0.0, 0.0, 0.0];
    let placement = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 1.0),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 15f64.to_radians(), 0.0),
    );
    let h = ScreenHomography::of_monitor(&cam, &placement, (1920, 1080), 0.53);
    let chain = CameraChain::through_screen(&cam, FilmedScreen::new(h.clone(), 41.0));
    let data: Vec<u8> = (0..1292 * 964 * 3).map(|i| ((i * 7919) % 251) as u8).collect();
    let src = {
        let flat = Mat::new_rows_cols_with_data::<u8>(964, 1292 * 3, &data).expect("wrap");
        flat.reshape(3, 964).expect("reshape").try_clone().expect("clone")
    };
    // For each screen pixel of the w x ht block at (x0, y0), the raw camera
    // pixel that shows it.
    let table = |x0: f64, y0: f64, w: i32, ht: i32| {
        let mut mx = Mat::new_rows_cols_with_default(ht, w, core::CV_32FC1, Scalar::all(0.0)).expect("map");
        let mut my = Mat::new_rows_cols_with_default(ht, w, core::CV_32FC1, Scalar::all(0.0)).expect("map");
        let (dx, dy) = (mx.data_typed_mut::<f32>().expect("f32"), my.data_typed_mut::<f32>().expect("f32"));
        for y in 0..ht as usize {
            for x in 0..w as usize {
                let p = aar_hil::calibration::screen::camera_raw_from_screen_px(
                    &h,
                    &cam,
                    Point2::new(x0 + x as f64, y0 + y as f64),
                );
                dx[y * w as usize + x] = p.x as f32;
                dy[y * w as usize + x] = p.y as f32;
            }
        }
        (mx, my)
    };
    let whole = table(0.0, 0.0, 1920, 1080);
    let roi = table(760.0, 390.0, 400, 300);
    let mut g = c.benchmark_group(RIG_GROUP);
    g.bench_function("baseline_copy_frame_bgr", |b| b.iter(|| Arc::<[u8]>::from(black_box(&data[..]))));
    let pts: Vec<Point2<f64>> = leds().iter().map(|p| Point2::new(p.x * 1.8, p.y * 1.8)).collect();
    g.bench_function("seven_points_through_chain", |b| {
        b.iter(|| black_box(&pts).iter().map(|p| chain.ideal_from_raw(*p)).collect::<Vec<_>>())
    });
    let mut dst = Mat::default();
    let warp = |maps: &(Mat, Mat), dst: &mut Mat| {
        imgproc::remap(
            black_box(&src),
            dst,
            &maps.0,
            &maps.1,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
    };
    g.bench_function("warp_whole_frame_to_screen", |b| b.iter(|| warp(&whole, &mut dst)));
    g.bench_function("warp_roi_400x300_to_screen", |b| b.iter(|| warp(&roi, &mut dst)));
    g.finish();
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    rig_benches(&mut c);
    c.final_summary();
    let groups: [(&str, &[&str]); 2] = [
        (
            GROUP,
            &[
                "baseline_copy_frame_bgr",
                "full_frame_bgr_undistort_frame",
                "full_frame_bgr_remap_only",
                "seven_points",
                "seven_points_opencv_undistort_points",
                "build_remap_tables_once",
            ],
        ),
        (
            RIG_GROUP,
            &[
                "baseline_copy_frame_bgr",
                "seven_points_through_chain",
                "warp_whole_frame_to_screen",
                "warp_roi_400x300_to_screen",
            ],
        ),
    ];
    common::print_medians(&groups);
}
