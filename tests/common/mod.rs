//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test binary uses a different part

pub mod emulator;
pub mod fgfs;
pub mod ports;
pub mod slurm;
pub mod xvfb;

use std::path::PathBuf;

/// The `aar-hil` binary under test.
pub fn aar_hil() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_aar-hil"))
}

/// A config file derived from `config/sim.toml` with textual replacements,
/// written into a fresh temporary directory.
pub fn sim_config_with(replacements: &[(&str, &str)]) -> (tempfile::TempDir, PathBuf) {
    let mut text = std::fs::read_to_string(fgfs::repo().join("config/sim.toml")).unwrap();
    for (from, to) in replacements {
        assert!(text.contains(from), "config/sim.toml has no {from:?}");
        text = text.replace(from, to);
    }
    config_in_temp("sim.toml", &text)
}

/// Writes config `text` as `config/NAME` of a fresh temporary directory laid
/// out like the repository: the other files of `config/` and the
/// `calibration/` folder are linked beside it, so the file names a shipped
/// config holds (relative to the config's folder) still resolve.
pub fn config_in_temp(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let repo = fgfs::repo();
    let dir = tempfile::tempdir().unwrap();
    let config_dir = dir.path().join("config");
    std::fs::create_dir(&config_dir).unwrap();
    for entry in std::fs::read_dir(repo.join("config")).unwrap() {
        let entry = entry.unwrap();
        if entry.file_name() != name {
            std::os::unix::fs::symlink(entry.path(), config_dir.join(entry.file_name())).unwrap();
        }
    }
    std::os::unix::fs::symlink(repo.join("calibration"), dir.path().join("calibration")).unwrap();
    let path = config_dir.join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// `systemd-analyze security --offline=true UNIT`: the overall exposure
/// level it prints (0 safest, 10 most exposed) and that line.
pub fn systemd_exposure(unit: &std::path::Path) -> (f64, String) {
    let out = std::process::Command::new("systemd-analyze")
        .args(["security", "--offline=true"])
        .arg(unit)
        .output()
        .expect("systemd-analyze (Debian package systemd) is installed by make test");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("Overall exposure level"))
        .unwrap_or_else(|| panic!("{text}"))
        .to_string();
    let score: f64 = line
        .split(':')
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    (score, line)
}

/// Opens (creating it if need be) a file used only for its lock; panics
/// naming it if that fails. The callers take the lock they need on it.
pub fn lock_file(path: &std::path::Path) -> std::fs::File {
    std::fs::File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .unwrap_or_else(|e| panic!("cannot open {}: {e}", path.display()))
}

/// Writes a Bayer frame demosaiced (as the daemon does) to `path` as a
/// PNG: a camera's shot on disk, for the calibrations that read folders.
pub fn write_demosaiced_png(frame: &aar_hil::camera::Frame, path: &std::path::Path) {
    use opencv::prelude::*;
    let bgr = aar_hil::camera::bayer::to_bgr(frame).unwrap();
    let flat = opencv::core::Mat::new_rows_cols_with_data::<u8>(
        bgr.height as i32,
        (bgr.width * 3) as i32,
        &bgr.data,
    )
    .unwrap();
    let img = flat.reshape(3, bgr.height as i32).unwrap();
    assert!(opencv::imgcodecs::imwrite_def(path.to_str().unwrap(), &img).unwrap());
}

/// `calibrate-screen`'s measurement of `cam`'s monitor: `pattern` shown full
/// screen in grey, three frames filmed and written to `dir` as PNGs, and
/// the homography fitted to them through `model` (the camera's lens).
pub fn calibrate_filmed_screen(
    cam: &aar_hil::emulator::screen::ScreenCamera,
    pattern: &aar_hil::calibration::screen::ScreenBoard,
    model: &aar_hil::calibration::CameraModel,
    dir: &std::path::Path,
) -> aar_hil::calibration::screen::ScreenHomography {
    use aar_hil::camera::{Frame, PixelFormat};
    use opencv::prelude::*;
    let grey = pattern.render().unwrap();
    let bgr: Vec<u8> = grey.data_bytes().unwrap().iter().flat_map(|&g| [g, g, g]).collect();
    let monitor = cam.monitor();
    let shown = Frame::new(0, monitor.width_px, monitor.height_px, PixelFormat::Bgr8, bgr, 0).unwrap();
    for i in 0..3 {
        write_demosaiced_png(
            &cam.render(&shown, 8000.0, 0.0, i, 0).unwrap(),
            &dir.join(format!("frame-{i:03}.png")),
        );
    }
    let files = aar_hil::calibration::calibrate::image_files(dir).unwrap();
    aar_hil::calibration::screen::calibrate_screen(&files, pattern, model, |_| {}).unwrap()
}

/// The test's working folder, removed when the test passes and kept (its
/// path printed) when it fails, so a failed run can be looked at.
pub struct KeptOnFailure(Option<tempfile::TempDir>);

impl KeptOnFailure {
    /// A fresh temporary folder.
    pub fn temp() -> Self {
        Self(Some(tempfile::tempdir().unwrap()))
    }

    pub fn path(&self) -> &std::path::Path {
        self.0.as_ref().map_or(std::path::Path::new("/nonexistent"), tempfile::TempDir::path)
    }
}

impl Drop for KeptOnFailure {
    fn drop(&mut self) {
        if std::thread::panicking()
            && let Some(dir) = self.0.take()
        {
            eprintln!("the test's folder is kept: {}", dir.keep().display());
        }
    }
}
