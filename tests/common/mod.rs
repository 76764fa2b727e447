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
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.toml");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}
