//! The GigE Vision emulator (`arv-fake-gv-camera-0.8`, Debian package
//! aravis-tools) on 127.0.0.1, for tests that need a real GigE peer.
//! Emulator tests share the address: nextest runs them in one group, and a
//! file lock serialises them under plain `cargo test` too.

use std::fs::File;
use std::process::{Child, Command, Stdio};

const EMULATOR: &str = "arv-fake-gv-camera-0.8";

/// Holds the emulator lock for the life of a test.
pub struct EmulatorLock(#[allow(dead_code)] File);

pub fn lock_emulator() -> EmulatorLock {
    let path = std::env::temp_dir().join("aar-hil-gige-emulator.lock");
    let file = super::lock_file(&path);
    file.lock().unwrap();
    EmulatorLock(file)
}

/// One emulator process, killed (by its PID) when dropped.
pub struct Emulator {
    child: Child,
}

impl Emulator {
    pub fn start(serial: &str) -> Self {
        let child = Command::new(EMULATOR)
            .args(["-i", "127.0.0.1", "-s", serial])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {EMULATOR} (Debian package aravis-tools): {e}"));
        Self { child }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The shipped `aar-hil screen-camera` settings with the lens named
/// absolutely and `from` replaced by `to`, written into `dir`.
pub fn screen_camera_settings(dir: &std::path::Path, from: &str, to: &str) -> std::path::PathBuf {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(repo.join("config/emulator/screen-camera.toml")).unwrap();
    let lens = repo.join("calibration/emulator-manta-g125c.yml");
    let text = text
        .replace(
            "lens = \"../../calibration/emulator-manta-g125c.yml\"",
            &format!("lens = \"{}\"", lens.display()),
        )
        .replace(from, to);
    assert!(text.contains(to) && text.contains(&lens.display().to_string()));
    let path = dir.join("screen-camera.toml");
    std::fs::write(&path, text).unwrap();
    path
}
