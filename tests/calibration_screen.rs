//! The screen homography on images warped by a known H: a full-screen
//! chessboard on an 800x600 "monitor", filmed through the test camera's lens
//! (fixture renderer: camera pixel -> lens undistortion -> H⁻¹ -> screen
//! pixel), must give H back, through the library and `aar-hil calibrate-screen`.

mod calibration_fixture;

use std::path::Path;
use std::process::Command;

use aar_hil::calibration::chessboard::BoardSize;
use aar_hil::calibration::screen::{self, ScreenBoard, ScreenHomography};
use calibration_fixture::{BLACK, RayGrid, WHITE, render_scene, test_camera, write_png};
use nalgebra::{Matrix3, Point2, Vector3};
use opencv::prelude::*;

const SCREEN: (u32, u32) = (800, 600);
const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

/// Screen pixels to undistorted camera pixels: the monitor seen a little
/// from the side and below, filling most of the 640x480 frame.
fn true_h() -> Matrix3<f64> {
    Matrix3::new(0.575, 0.021, 92.0, -0.012, 0.560, 68.0, 4.0e-5, 2.5e-5, 1.0)
}

/// The same view with the camera turned about its axis by `quarter_turns`
/// x 90° (about the image centre) and moved back so the screen shrinks by `scale`.
fn turned(h: &Matrix3<f64>, quarter_turns: i32, scale: f64) -> Matrix3<f64> {
    let cam = test_camera();
    let a = f64::from(quarter_turns) * std::f64::consts::FRAC_PI_2;
    let (c, s) = (a.cos().round() * scale, a.sin().round() * scale);
    let to_centre = Matrix3::new(1.0, 0.0, -cam.cx, 0.0, 1.0, -cam.cy, 0.0, 0.0, 1.0);
    let back = Matrix3::new(1.0, 0.0, cam.cx, 0.0, 1.0, cam.cy, 0.0, 0.0, 1.0);
    back * Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0) * to_centre * h
}

fn film(dir: &Path, h: &Matrix3<f64>, names: &[&str]) {
    let cam = test_camera();
    let rays = RayGrid::new(&cam);
    let board = ScreenBoard::centred(SCREEN.0, SCREEN.1, BOARD).unwrap();
    let screen_from_camera = h.try_inverse().unwrap();
    let to_screen = |x: f64, y: f64| {
        let q = screen_from_camera * Vector3::new(cam.fx * x + cam.cx, cam.fy * y + cam.cy, 1.0);
        let (sx, sy) = (q.x / q.z, q.y / q.z);
        let on_screen = (-0.5..f64::from(SCREEN.0) - 0.5).contains(&sx)
            && (-0.5..f64::from(SCREEN.1) - 0.5).contains(&sy);
        on_screen.then_some((sx, sy))
    };
    let grey = |x: f64, y: f64| if board.is_black(Point2::new(x, y)) { BLACK } else { WHITE };
    for (seed, name) in names.iter().enumerate() {
        let px = render_scene(&rays, to_screen, grey, 3.0, seed as u64 + 10);
        write_png(&dir.join(name), rays.width, rays.height, &px);
    }
}

/// Largest distance, camera pixels, between where the two H put a grid of
/// screen points.
fn worst_px(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let map = |h: &Matrix3<f64>, x: f64, y: f64| {
        let q = h * Vector3::new(x, y, 1.0);
        Point2::new(q.x / q.z, q.y / q.z)
    };
    let mut worst = 0.0f64;
    for i in 0..=8 {
        for j in 0..=6 {
            let (x, y) = (f64::from(i) * 799.0 / 8.0, f64::from(j) * 599.0 / 6.0);
            worst = worst.max((map(a, x, y) - map(b, x, y)).norm());
        }
    }
    worst
}

#[test]
fn recovers_a_known_screen_homography_whichever_way_up() {
    let cam = test_camera();
    let board = ScreenBoard::centred(SCREEN.0, SCREEN.1, BOARD).unwrap();
    let cases = [
        ("upright", true_h()),
        ("upside down", turned(&true_h(), 2, 1.0)),
        ("quarter turn", turned(&true_h(), 1, 0.85)),
        ("three quarter turn", turned(&true_h(), 3, 0.85)),
    ];
    for (label, h) in cases {
        let dir = tempfile::tempdir().unwrap();
        // Two shots of the upright screen (H fitted to both), one of each other.
        let shots: &[&str] = if label == "upright" { &["s1.png", "s2.png"] } else { &["s1.png"] };
        film(dir.path(), &h, shots);
        let files = aar_hil::calibration::calibrate::image_files(dir.path()).unwrap();
        let got = screen::calibrate_screen(&files, &board, &cam, |_| {}).unwrap();
        let worst = worst_px(&got.camera_from_screen, &h);
        println!(
            "{label}: H = {:.6}, RMS {:.4} px, worst {worst:.4} px over the screen",
            got.camera_from_screen, got.rms_px
        );
        assert_eq!(got.views as usize, shots.len());
        // Over the whole screen, beyond the board, where errors in H grow.
        assert!(worst < 0.3, "{label}: H off by up to {worst} px");
        assert!(got.rms_px < 0.1, "{label}: RMS {}", got.rms_px);
        // The inverse takes a camera pixel back to its screen pixel.
        let s = Point2::new(400.0, 300.0);
        assert!((got.screen_from_camera_px(got.camera_from_screen_px(s)) - s).norm() < 1e-9);
    }
}

#[test]
fn calibrate_screen_command_stores_h_beside_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("screen-shots");
    std::fs::create_dir(&images).unwrap();
    film(&images, &true_h(), &["shot.png"]);
    let model = dir.path().join("rig.yml");
    test_camera().save_opencv(&model, None).unwrap();
    let pattern = dir.path().join("pattern.png");
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("calibrate-screen")
        .arg("--images")
        .arg(&images)
        .arg("--model")
        .arg(&model)
        .args(["--screen", "800x600", "--board", "9x6", "--write-pattern"])
        .arg(&pattern)
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{stdout}\n{stderr}");
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("rig.screen.yml"), "{stdout}");

    let shown = calibration_fixture::read_gray(&pattern);
    assert_eq!((shown.cols(), shown.rows()), (800, 600));
    let h = ScreenHomography::load(&dir.path().join("rig.screen.yml")).unwrap();
    assert_eq!((h.screen_width, h.screen_height, h.camera_width, h.camera_height), (800, 600, 640, 480));
    assert!(worst_px(&h.camera_from_screen, &true_h()) < 0.3);

    // A symmetric board is refused as bad input.
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("calibrate-screen")
        .arg("--images")
        .arg(&images)
        .arg("--model")
        .arg(&model)
        .args(["--screen", "800x600", "--board", "8x6"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("one odd and one even"));
}
