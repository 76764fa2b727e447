//! The operator's calibrations against the emulated rig camera, through its
//! pure API (no GigE here: `tests/rig_chain_live.rs` runs the same steps
//! over the network with FlightGear). The camera model the emulator renders
//! with is the truth: the intrinsic calibration from chessboard views it
//! renders must recover its focal length within 1 %, and the screen
//! homography measured with the pattern shown on its monitor, from an
//! oblique pose through a distorting lens, must put the screen's corners
//! within 2 px of where the camera really sees them.

mod common;

use std::path::PathBuf;

use aar_hil::calibration::calibrate;
use aar_hil::calibration::chessboard::{Board, BoardSize, SubPixWindow};
use aar_hil::calibration::screen::{self, ScreenBoard};
use aar_hil::calibration::{CameraModel, ModelFormat};
use aar_hil::camera::PixelFormat;
use aar_hil::emulator::chessboard_target;
use aar_hil::emulator::render::Renderer;
use aar_hil::emulator::screen::ScreenCamera;
use aar_hil::emulator::settings::Settings;
use nalgebra::Point2;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Largest distance the lens moves a pixel of the image's border, px.
fn distortion_at_border_px(m: &CameraModel) -> f64 {
    let mut worst = 0.0f64;
    for &(u, v) in &[
        (0.0, 0.0),
        (f64::from(m.width) - 1.0, 0.0),
        (0.0, f64::from(m.height) - 1.0),
        (f64::from(m.width) - 1.0, f64::from(m.height) - 1.0),
    ] {
        worst = worst.max((m.undistort_pixel(Point2::new(u, v)) - Point2::new(u, v)).norm());
    }
    worst
}

#[test]
fn calibrations_recover_the_emulated_camera() {
    let settings_path = repo().join("config/emulator/screen-camera.toml");
    let settings = Settings::load(&settings_path).unwrap();
    let truth = aar_hil::emulator::serve::load_lens(&settings, &settings_path).unwrap();
    assert_eq!((truth.width, truth.height), (1292, 964), "the Manta G-125C's sensor");
    let distortion = distortion_at_border_px(&truth);
    assert!(distortion > 10.0, "the lens should distort visibly, moves corners {distortion:.1} px");
    let dir = tempfile::tempdir().unwrap();

    // 1. Intrinsics from chessboard views the camera renders.
    let board = Board::new(settings.board_size(), settings.chessboard.square_m);
    let c = &settings.chessboard;
    let poses = chessboard_target::poses(
        &truth,
        &board,
        20,
        (c.min_distance_m, c.max_distance_m),
        c.max_tilt_deg,
        c.seed,
    );
    assert_eq!(poses.len(), 20);
    let renderer = Renderer::new(truth.clone(), settings.sensor()).unwrap();
    let texture = chessboard_target::texture(&board).unwrap();
    let views_dir = dir.path().join("views");
    std::fs::create_dir(&views_dir).unwrap();
    for (i, pose) in poses.iter().enumerate() {
        let view = renderer.view(*pose, texture.grid).unwrap();
        let f = renderer.render(&view, &texture, 8000.0, 0.0, i as u64, 0).unwrap();
        assert_eq!((f.width, f.height, f.format), (1292, 964, PixelFormat::BayerRg8));
        common::write_demosaiced_png(&f, &views_dir.join(format!("view-{i:03}.png")));
    }
    let files = calibrate::image_files(&views_dir).unwrap();
    let (cal, _) = calibrate::calibrate_images(&files, &board, SubPixWindow::Adaptive, None, |_| {}).unwrap();
    let m = &cal.model;
    let (efx, efy) = ((m.fx - truth.fx) / truth.fx * 100.0, (m.fy - truth.fy) / truth.fy * 100.0);
    eprintln!(
        "intrinsics: fx {:.2} fy {:.2} (truth {:.2}: {efx:+.3} %, {efy:+.3} %), cx {:.2} cy {:.2} (truth {:.2} {:.2}), RMS {:.4} px",
        m.fx, m.fy, truth.fx, m.cx, m.cy, truth.cx, truth.cy, cal.rms_px
    );
    assert!(efx.abs() < 1.0 && efy.abs() < 1.0, "focal length off by {efx:.3} % / {efy:.3} %");
    let model_path = dir.path().join("camera.yml");
    m.save_opencv(&model_path, Some(cal.rms_px)).unwrap();
    assert_eq!(aar_hil::calibration::model_file::load(&model_path).unwrap().format, ModelFormat::OpenCv);

    // 2. The screen homography, the pattern full screen on the monitor.
    let (sw, sh) = (700u32, 540u32);
    let monitor = aar_hil::emulator::scene::Monitor {
        width_m: settings.monitor.width_m,
        height_m: settings.monitor.height_m,
        width_px: sw,
        height_px: sh,
    };
    let standoff = settings.standoff();
    assert!(
        standoff.off_normal_deg() >= 15.0,
        "oblique: {:.1} deg off the normal",
        standoff.off_normal_deg()
    );
    let cam =
        ScreenCamera::new(truth.clone(), settings.sensor(), monitor, standoff, settings.display()).unwrap();
    let pattern = ScreenBoard::centred(sw, sh, BoardSize { cols: 9, rows: 6 }).unwrap();
    let shots = dir.path().join("pattern");
    std::fs::create_dir(&shots).unwrap();
    let measured = common::calibrate_filmed_screen(&cam, &pattern, m, &shots);
    let true_h = cam.true_homography();
    // Where the camera sees each screen corner: measured H through the
    // calibrated lens, against the truth through the true lens.
    let mut worst = 0.0f64;
    for &(x, y) in &[
        (0.0, 0.0),
        (f64::from(sw) - 1.0, 0.0),
        (0.0, f64::from(sh) - 1.0),
        (f64::from(sw) - 1.0, f64::from(sh) - 1.0),
    ] {
        let p = Point2::new(x, y);
        let seen = screen::camera_raw_from_screen_px(&measured, m, p);
        let really = screen::camera_raw_from_screen_px(&true_h, &truth, p);
        worst = worst.max((seen - really).norm());
    }
    // Without the lens model the corners would be off by far more.
    let ideal_corner = true_h.camera_from_screen_px(Point2::new(0.0, 0.0));
    let raw_corner = screen::camera_raw_from_screen_px(&true_h, &truth, Point2::new(0.0, 0.0));
    eprintln!(
        "screen homography: corners within {worst:.3} px (fit RMS {:.3} px over {} views); the lens moves the top-left corner {:.1} px; {:.1} deg off the normal",
        measured.rms_px,
        measured.views,
        (ideal_corner - raw_corner).norm(),
        standoff.off_normal_deg()
    );
    assert!(worst < 2.0, "screen corners off by up to {worst:.3} px");
    // The corners lie inside the image: the whole screen is filmed.
    for &(x, y) in &[(0.0, 0.0), (699.0, 539.0)] {
        let q = screen::camera_raw_from_screen_px(&true_h, &truth, Point2::new(x, y));
        assert!(
            q.x > 0.0 && q.y > 0.0 && q.x < 1291.0 && q.y < 963.0,
            "screen corner ({x},{y}) at {q} is off the image"
        );
    }
}
