//! Calibration from real photographs: the chessboard pictures OpenCV ships
//! with its samples (Debian package `opencv-doc`, `left01.jpg` ... `left14.jpg`,
//! 13 files, 9x6 inner corners), through the `aar-hil calibrate` command and
//! the library, against OpenCV's own reference calibration of those files.

mod calibration_fixture;

use std::path::{Path, PathBuf};
use std::process::Command;

use aar_hil::calibration::calibrate;
use aar_hil::calibration::chessboard::{Board, BoardSize, SubPixWindow};
use aar_hil::calibration::model_file::{self, ModelFormat};

/// OpenCV's reference calibration of the 13 files (findChessboardCorners,
/// cornerSubPix with an 11x11 half-window, calibrateCamera with 5
/// coefficients), run outside this repository and kept here as the target.
/// Not computed by this code.
const REF_FX: f64 = 536.07;
const REF_FY: f64 = 536.02;
const REF_CX: f64 = 342.37;
const REF_CY: f64 = 235.54;
const REF_RMS_PX: f64 = 0.409;

const NAMES: [&str; 13] = [
    "left01", "left02", "left03", "left04", "left05", "left06", "left07", "left08", "left09", "left11",
    "left12", "left13", "left14",
];

/// Where `opencv-doc` put the photographs (`dpkg -L`, falling back to the
/// usual path), as `.jpg` or gzip-compressed `.jpg.gz`.
fn sample_source(name: &str) -> PathBuf {
    let listed = Command::new("dpkg")
        .args(["-L", "opencv-doc"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let wanted = [format!("/{name}.jpg"), format!("/{name}.jpg.gz")];
    listed.lines().find(|l| wanted.iter().any(|w| l.ends_with(w.as_str()))).map(PathBuf::from).unwrap_or_else(
        || {
            let base = Path::new("/usr/share/doc/opencv-doc/examples/data");
            let plain = base.join(format!("{name}.jpg"));
            if plain.exists() { plain } else { base.join(format!("{name}.jpg.gz")) }
        },
    )
}

/// Copies the 13 photographs into `dir` (decompressing `.gz`), returning their paths.
fn copy_samples(dir: &Path, names: &[&str]) -> Vec<PathBuf> {
    names
        .iter()
        .map(|name| {
            let src = sample_source(name);
            let dst = dir.join(format!("{name}.jpg"));
            assert!(
                src.exists(),
                "{} missing: install Debian's opencv-doc (Makefile TEST_PACKAGES)",
                src.display()
            );
            if src.extension().is_some_and(|e| e == "gz") {
                let out = Command::new("gzip").arg("-dc").arg(&src).output().unwrap();
                assert!(out.status.success(), "gzip -dc {}", src.display());
                std::fs::write(&dst, out.stdout).unwrap();
            } else {
                std::fs::copy(&src, &dst).unwrap();
            }
            dst
        })
        .collect()
}

fn board() -> Board {
    Board::new(BoardSize { cols: 9, rows: 6 }, 0.025)
}

#[test]
fn agrees_with_opencvs_reference_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let files = copy_samples(dir.path(), &NAMES);

    let (cal, collected) =
        calibrate::calibrate_images(&files, &board(), SubPixWindow::Adaptive, None, |_| {}).unwrap();
    let m = &cal.model;
    println!("{cal}");
    println!(
        "default window: fx {:.3} ({:+.3} %), fy {:.3} ({:+.3} %), cx {:.3} ({:+.3} px), cy {:.3} ({:+.3} px), \
         RMS {:.4} px (reference {REF_RMS_PX})",
        m.fx,
        100.0 * (m.fx - REF_FX) / REF_FX,
        m.fy,
        100.0 * (m.fy - REF_FY) / REF_FY,
        m.cx,
        m.cx - REF_CX,
        m.cy,
        m.cy - REF_CY,
        cal.rms_px
    );
    assert!(collected.not_found.is_empty(), "{:?}", collected.not_found);
    assert_eq!((collected.width, collected.height, cal.views.len()), (640, 480, 13));
    assert!((m.fx - REF_FX).abs() / REF_FX < 0.01, "fx {}", m.fx);
    assert!((m.fy - REF_FY).abs() / REF_FY < 0.01, "fy {}", m.fy);
    assert!((m.cx - REF_CX).abs() < 2.0, "cx {}", m.cx);
    assert!((m.cy - REF_CY).abs() < 2.0, "cy {}", m.cy);
    assert!(cal.rms_px < 0.5, "RMS {}", cal.rms_px);

    // With OpenCV's sample's fixed 11 px half-window the result is OpenCV's.
    let (cal11, _) =
        calibrate::calibrate_images(&files, &board(), SubPixWindow::Fixed(11), None, |_| {}).unwrap();
    let m = &cal11.model;
    println!(
        "window 11: fx {:.3}, fy {:.3}, cx {:.3}, cy {:.3}, RMS {:.4} px",
        m.fx, m.fy, m.cx, m.cy, cal11.rms_px
    );
    assert!((m.fx - REF_FX).abs() < 0.01 && (m.fy - REF_FY).abs() < 0.01, "{m:?}");
    assert!((m.cx - REF_CX).abs() < 0.01 && (m.cy - REF_CY).abs() < 0.01, "{m:?}");
    assert!((cal11.rms_px - REF_RMS_PX).abs() < 0.001, "{}", cal11.rms_px);
}

fn aar_hil(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_aar-hil")).args(args).output().unwrap()
}

macro_rules! os {
    ($($a:expr),* $(,)?) => { [$(std::ffi::OsStr::new($a)),*] };
}

#[test]
fn calibrate_command_writes_a_model_that_reads_back_through_both_formats() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir(&images).unwrap();
    let files = copy_samples(&images, &NAMES);
    // An image with no board in it.
    let blank = opencv::core::Mat::new_rows_cols_with_default(
        480,
        640,
        opencv::core::CV_8UC1,
        opencv::core::Scalar::all(128.0),
    )
    .unwrap();
    opencv::imgcodecs::imwrite_def(images.join("left99_no_board.png"), &blank).unwrap();
    let (yml, yaml, debug) =
        (dir.path().join("rig.yml"), dir.path().join("rig.yaml"), dir.path().join("debug"));

    let out = aar_hil(&os![
        "calibrate",
        "--images",
        &images,
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--out",
        &yml,
        "--ros-out",
        &yaml,
        "--debug-dir",
        &debug,
    ]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{stdout}\n{stderr}");
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("[ 14/14] left99_no_board.png: board NOT found"), "{stderr}");
    assert!(stderr.contains("board not found in: left99_no_board.png"), "{stderr}");
    assert!(stdout.contains("RMS reprojection error"), "{stdout}");
    for n in NAMES {
        assert!(stdout.contains(&format!("{n}.jpg ")), "per-image line for {n}: {stdout}");
    }
    assert_eq!(calibration_fixture::files_in(&debug).len(), 14, "one debug image per input");

    // The same calibration through the library, for the exact numbers.
    let (cal, _) =
        calibrate::calibrate_images(&files, &board(), SubPixWindow::Adaptive, None, |_| {}).unwrap();
    let cv = model_file::load(&yml).unwrap();
    let ros = model_file::load(&yaml).unwrap();
    assert_eq!(cv.format, ModelFormat::OpenCv);
    assert_eq!(ros.format, ModelFormat::Ros);
    assert_eq!(cv.model, cal.model, "OpenCV file reads back bit for bit");
    assert_eq!(ros.model, cal.model, "ROS file reads back bit for bit");
    assert_eq!(cv.avg_reprojection_error_px, Some(cal.rms_px));
    assert_eq!(ros.camera_name.as_deref(), Some("aar_hil_camera"));
}

#[test]
fn calibrate_command_refuses_bad_input_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let run = |images: &Path| {
        let out = aar_hil(&os![
            "calibrate",
            "--images",
            images,
            "--board",
            "9x6",
            "--square",
            "0.025",
            "--out",
            &dir.path().join("out.yml"),
        ]);
        (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
    };

    // Four views: too few.
    let few = dir.path().join("few");
    std::fs::create_dir(&few).unwrap();
    copy_samples(&few, &NAMES[..4]);
    let (code, err) = run(&few);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("error: only 4 usable views, at least 5 needed"), "{err}");

    // An image of another size.
    let mixed = dir.path().join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    copy_samples(&mixed, &NAMES[..6]);
    let img = calibration_fixture::read_gray(&mixed.join("left01.jpg"));
    let mut small = opencv::core::Mat::default();
    opencv::imgproc::resize(&img, &mut small, opencv::core::Size::new(320, 240), 0.0, 0.0, 1).unwrap();
    opencv::imgcodecs::imwrite_def(mixed.join("left07_small.png"), &small).unwrap();
    let (code, err) = run(&mixed);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("left07_small.png: image is 320x240 but"), "{err}");
    assert!(err.contains("left01.jpg is 640x480; all views must be one size"), "{err}");

    // A file that is not an image.
    let broken = dir.path().join("broken");
    std::fs::create_dir(&broken).unwrap();
    copy_samples(&broken, &NAMES[..6]);
    std::fs::write(broken.join("left05.jpg"), b"not a jpeg").unwrap();
    let (code, err) = run(&broken);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("left05.jpg: cannot be read as an image"), "{err}");

    // No such directory.
    let (code, err) = run(&dir.path().join("nowhere"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("nowhere: cannot list the images"), "{err}");
}
