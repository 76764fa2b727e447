//! `aar-hil run` given bad input files: exit status 2 with the file (and the
//! config key) named, before anything runs. The camera is a replay of a
//! one-image folder, so no hardware is needed.

mod common;

use std::path::Path;

use opencv::core::{Mat, Scalar, Vector};
use opencv::imgcodecs;

/// A folder with one grey 700x540 PNG, and a config for `run` that replays it.
fn rig_config(dir: &Path, replacements: &[(&str, &str)]) -> (tempfile::TempDir, std::path::PathBuf) {
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let grey = Mat::new_rows_cols_with_default(540, 700, opencv::core::CV_8UC3, Scalar::all(60.0)).unwrap();
    assert!(imgcodecs::imwrite(frames.join("f000.png").to_str().unwrap(), &grey, &Vector::new()).unwrap());
    let camera = format!(
        "[camera]\nsource = \"replay\"\n\n[camera.replay]\npath = \"{}\"\n\n[vision]",
        frames.display()
    );
    let mut all = vec![("[vision]", camera.as_str())];
    all.extend_from_slice(replacements);
    common::sim_config_with(&all)
}

fn run(config: &Path, extra: &[&str], out: &Path) -> std::process::Output {
    common::aar_hil()
        .args(["run", "--duration", "1", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn bad_calibration_file_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (_cfg_dir, config) = rig_config(dir.path(), &[]);
    let garbage = dir.path().join("camera.yml");
    std::fs::write(&garbage, "%YAML:1.0\nthis is: [not a camera model\n").unwrap();
    for file in ["/nonexistent/camera.yml", garbage.to_str().unwrap()] {
        let out = run(&config, &["--calibration", file], &dir.path().join("out"));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(file), "{file}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn bad_marker_file_exits_2_naming_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let (_cfg_dir, config) = rig_config(
        dir.path(),
        &[("markers_csv = \"markers.csv\"", "markers_csv = \"/nonexistent/leds.csv\"")],
    );
    let out = run(&config, &[], &dir.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("vision.markers_csv") && err.contains("/nonexistent/leds.csv"), "{err}");
}

#[test]
fn the_same_config_with_good_files_runs() {
    // The control for the two tests above: only the bad file makes them fail.
    let dir = tempfile::tempdir().unwrap();
    let (_cfg_dir, config) = rig_config(dir.path(), &[]);
    let out = run(&config, &[], &dir.path().join("out"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last: serde_json::Value = serde_json::from_str(stdout.trim_end().lines().last().unwrap()).unwrap();
    assert_eq!(last["frames"], 1, "{last}");
}

/// The files a config names are found beside the config, whatever the
/// working directory (a service runs from `/`); the same names from the
/// config's own folder or from `/` give the same run.
#[test]
fn files_the_config_names_are_relative_to_the_config_not_the_working_directory() {
    let dir = tempfile::tempdir().unwrap();
    let (_cfg_dir, config) = rig_config(dir.path(), &[]);
    let beside = config.parent().unwrap().join("frames");
    std::fs::rename(dir.path().join("frames"), &beside).unwrap();
    let text = std::fs::read_to_string(&config).unwrap();
    let named = format!("path = \"{}\"", dir.path().join("frames").display());
    assert!(text.contains(&named) && text.contains("markers_csv = \"markers.csv\""), "{text}");
    std::fs::write(&config, text.replace(&named, "path = \"frames\"")).unwrap();
    let run_from = |cwd: &Path| {
        common::aar_hil()
            .current_dir(cwd)
            .args(["run", "--duration", "1", "--config"])
            .arg(&config)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap()
    };
    for cwd in [Path::new("/"), dir.path()] {
        let out = run_from(cwd);
        assert!(out.status.success(), "from {}: {}", cwd.display(), String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        let last: serde_json::Value =
            serde_json::from_str(stdout.trim_end().lines().last().unwrap()).unwrap();
        assert_eq!(last["frames"], 1, "from {}: {last}", cwd.display());
    }
}

/// A loopback listener standing in for FlightGear's property server: its
/// address, and what the one client that connects sent.
fn property_server() -> (String, std::thread::JoinHandle<String>) {
    use std::io::Read;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
        let mut text = String::new();
        let mut buf = [0u8; 4096];
        // Bounded: the daemon stops after its run and closes the connection.
        while let Ok(n) = s.read(&mut buf) {
            if n == 0 {
                break;
            }
            text.push_str(&String::from_utf8_lossy(&buf[..n]));
        }
        text
    });
    (addr, server)
}

/// `run --fg-view` keeps FlightGear's view at the tanker camera through the
/// property server: a loopback listener stands in for FlightGear and reads
/// what the daemon sends.
#[test]
fn fg_view_drives_the_property_server() {
    let dir = tempfile::tempdir().unwrap();
    // The one frame looped at 30 fps (real-time pace), so the run lasts its 1 s.
    let (_cfg_dir, config) =
        rig_config(dir.path(), &[("[camera.replay]", "[camera.replay]\nlooping = true")]);
    let (addr, server) = property_server();
    let out = run(&config, &["--fg-view", "--fg-telnet", &addr], &dir.path().join("out"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = server.join().unwrap();
    assert!(text.starts_with("data\r\n"), "{text}");
    assert!(text.contains("set /sim/current-view/field-of-view 41"), "{text}");
    // The pose goes with the MP rate (20 Hz) for the 1 s run.
    let poses = text.matches("set /position/latitude-deg ").count();
    assert!((10..=30).contains(&poses), "{poses} poses sent in 1 s");
    assert!(text.contains("set /orientation/heading-deg "), "{text}");

    // Nobody serving: exit 1 with the address, before anything runs.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let gone = closed.local_addr().unwrap().to_string();
    drop(closed);
    let out = run(&config, &["--fg-view", "--fg-telnet", &gone], &dir.path().join("out2"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&gone) && err.contains("property server"), "{err}");
}

/// A 700x540 camera filming a 1024x768 screen from 0.9 m, turned 20° about
/// its vertical axis, written as a homography file; returns its path.
fn oblique_homography(dir: &Path) -> std::path::PathBuf {
    use aar_hil::calibration::CameraModel;
    use aar_hil::calibration::screen::ScreenHomography;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let camera = CameraModel::nominal();
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.9),
        UnitQuaternion::from_euler_angles(0.0, 20f64.to_radians(), 0.0),
    );
    let h = ScreenHomography::of_monitor(&camera, &pose, (1024, 768), 0.35);
    let path = dir.join("screen.yml");
    h.save(&path).unwrap();
    path
}

#[test]
fn bad_or_unfitting_screen_homography_exits_2_naming_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let (_cfg_dir, config) = rig_config(dir.path(), &[]);
    let garbage = dir.path().join("garbage.yml");
    std::fs::write(&garbage, "%YAML:1.0\ncamera_from_screen: 3\n").unwrap();
    // The shipped nominal homography is for the 1292x964 Manta, not the
    // 700x540 camera this config measures with.
    let manta = common::fgfs::repo().join("calibration/rig-screen-nominal.yml");
    for (file, says) in [
        ("/nonexistent/screen.yml", "/nonexistent/screen.yml"),
        (garbage.to_str().unwrap(), "camera_from_screen"),
        (manta.to_str().unwrap(), "1292x964"),
    ] {
        let out = run(&config, &["--screen-homography", file], &dir.path().join("out"));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains("--screen-homography") && err.contains(file) && err.contains(says), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // The same from the config file, named by its key; and a window size
    // the homography is not for.
    let h = oblique_homography(dir.path());
    let screen = |size: &str| {
        format!(
            "[camera.screen]\nhomography = \"{}\"\nfield_of_view_deg = 35.0\nsize_px = {size}\n\n[camera.replay]",
            h.display()
        )
    };
    let (_d1, wrong_size) = rig_config(dir.path(), &[("[camera.replay]", &screen("[1920, 1080]"))]);
    let out = run(&wrong_size, &[], &dir.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("camera.screen.homography") && err.contains("1024x768 screen"), "{err}");
    let (_d2, fits) = rig_config(dir.path(), &[("[camera.replay]", &screen("[1024, 768]"))]);
    let out = run(&fits, &[], &dir.path().join("out"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn fg_view_gets_the_screens_field_of_view_and_the_calibration_is_found_beside_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let h = oblique_homography(dir.path());
    let (cfg_dir, config) = rig_config(
        dir.path(),
        &[(
            "[camera.replay]",
            &format!(
                "[camera.screen]\nhomography = \"{}\"\nfield_of_view_deg = 35.0\n\n[camera.replay]\nlooping = true",
                h.display()
            ),
        )],
    );
    // `calibration` relative to the config file's folder, not the working directory.
    let _ = &cfg_dir;
    aar_hil::calibration::CameraModel::nominal().save_opencv(config.with_file_name("cam.yml"), None).unwrap();
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("[camera]\nsource = \"replay\"", "[camera]\nsource = \"replay\"\ncalibration = \"cam.yml\"");
    std::fs::write(&config, text).unwrap();
    let (addr, server) = property_server();
    let out = run(&config, &["--fg-view", "--fg-telnet", &addr], &dir.path().join("out"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("no camera calibration"), "the calibration beside the config was not used: {err}");
    let text = server.join().unwrap();
    assert!(text.contains("set /sim/current-view/field-of-view 35"), "{text}");
}
