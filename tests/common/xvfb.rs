//! An Xvfb server of the test's own, stopped on drop.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub struct Xvfb {
    child: Child,
    pub display: String,
}

impl Xvfb {
    /// Starts Xvfb on the first free display number from `:300` (the headless
    /// FlightGear script searches from `:100`, so the two do not collide).
    pub fn start(width: u32, height: u32) -> Xvfb {
        super::fgfs::ensure_installed();
        let n = (300 + std::process::id() % 300..700)
            .find(|n| !Path::new(&format!("/tmp/.X{n}-lock")).exists())
            .expect("a free X display number");
        let child = Command::new("Xvfb")
            .args([&format!(":{n}"), "-screen", "0", &format!("{width}x{height}x24"), "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb");
        let socket = format!("/tmp/.X11-unix/X{n}");
        let t0 = Instant::now();
        while !Path::new(&socket).exists() {
            assert!(t0.elapsed() < Duration::from_secs(10), "Xvfb :{n} did not come up");
            std::thread::sleep(Duration::from_millis(50));
        }
        Xvfb { child, display: format!(":{n}") }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
