//! An Xvfb server of the test's own, stopped on drop.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub struct Xvfb {
    child: Child,
    pub display: String,
}

impl Xvfb {
    /// Starts Xvfb on a display number it picks itself (`-displayfd`), so
    /// parallel tests never race for the same number.
    pub fn start(width: u32, height: u32) -> Xvfb {
        Self::spawn(None, width, height)
    }

    /// Starts Xvfb on display `:n` (to bring a display back after a test
    /// stopped its server).
    pub fn start_on(n: u32, width: u32, height: u32) -> Xvfb {
        Self::spawn(Some(n), width, height)
    }

    fn spawn(number: Option<u32>, width: u32, height: u32) -> Xvfb {
        super::fgfs::ensure_installed();
        let mut child = Command::new("Xvfb")
            .args(number.map(|n| format!(":{n}")))
            .args([
                "-displayfd",
                "1",
                "-noreset",
                "-screen",
                "0",
                &format!("{width}x{height}x24"),
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb");
        // Xvfb writes the number followed by a newline once it accepts clients.
        let mut out = child.stdout.take().expect("piped stdout");
        let mut text = String::new();
        let t0 = Instant::now();
        let mut byte = [0u8; 1];
        while !text.ends_with('\n') {
            assert!(t0.elapsed() < Duration::from_secs(10), "Xvfb did not report its display");
            match std::io::Read::read(&mut out, &mut byte) {
                Ok(1) => text.push(byte[0] as char),
                _ => panic!("Xvfb exited before reporting its display ({text:?})"),
            }
        }
        let n: u32 = text.trim().parse().expect("display number");
        assert!(Path::new(&format!("/tmp/.X11-unix/X{n}")).exists());
        Xvfb { child, display: format!(":{n}") }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
