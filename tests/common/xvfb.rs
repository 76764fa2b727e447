//! An Xvfb server of the test's own, stopped on drop.

use std::fs::File;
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
    /// stopped its server). Another test's server may have taken `:n` in the
    /// meantime; [`Xvfb::stop`] and [`Stopped::start_again`] keep it free.
    pub fn start_on(n: u32, width: u32, height: u32) -> Xvfb {
        Self::spawn(Some(n), width, height)
    }

    /// Stops the server and keeps its display number from every server that
    /// [`Xvfb::start`] starts (in any process) until [`Stopped::start_again`].
    /// The caller must not call [`Xvfb::start`] before that: it would wait
    /// for itself.
    pub fn stop(self) -> Stopped {
        let hold = numbering_lock();
        hold.lock().unwrap_or_else(|e| panic!("cannot lock the Xvfb numbering lock: {e}"));
        let number = self.display.trim_start_matches(':').parse().expect("display number");
        drop(self);
        Stopped { number, _hold: hold }
    }

    fn spawn(number: Option<u32>, width: u32, height: u32) -> Xvfb {
        super::fgfs::ensure_installed();
        // Xvfb `-displayfd` takes the lowest free number, which is the one a
        // stopped server just gave up: wait while a test keeps one free.
        let _numbering = number.is_none().then(|| {
            let lock = numbering_lock();
            lock.lock_shared().unwrap_or_else(|e| panic!("cannot lock the Xvfb numbering lock: {e}"));
            lock
        });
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

/// A display number kept free between [`Xvfb::stop`] and [`Stopped::start_again`].
pub struct Stopped {
    number: u32,
    _hold: File,
}

impl Stopped {
    /// Starts a server on the same display number again.
    pub fn start_again(self, width: u32, height: u32) -> Xvfb {
        Xvfb::spawn(Some(self.number), width, height)
    }
}

/// The lock file auto-numbered starts share and a stopped display's holder
/// owns exclusively; machine-wide, as Xvfb's display numbers are.
fn numbering_lock() -> File {
    let path = std::env::temp_dir().join("aar-hil-xvfb-numbering.lock");
    super::lock_file(&path)
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
