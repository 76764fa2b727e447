//! systemd's readiness protocol (`sd_notify(3)`), spoken directly: one
//! datagram per message to the Unix socket named by `$NOTIFY_SOCKET`.
//!
//! No libsystemd: the protocol is a newline-separated `KEY=VALUE` text in a
//! datagram (documented in `sd_notify(3)`), and std's `UnixDatagram` covers
//! both path and abstract (`@name`) sockets. Outside systemd every call is a
//! cheap no-op, so the daemon calls them unconditionally.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

/// A handle on the service manager, or on nothing when not run by systemd.
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, SocketAddr)>,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// Reads `$NOTIFY_SOCKET` and `$WATCHDOG_USEC` (ignoring `$WATCHDOG_PID`
    /// for other processes, as `sd_watchdog_enabled` does).
    #[must_use]
    pub fn from_env() -> Self {
        let socket = std::env::var("NOTIFY_SOCKET").ok();
        let watchdog_usec = std::env::var("WATCHDOG_USEC").ok().and_then(|v| v.parse::<u64>().ok());
        let for_us = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .is_none_or(|pid| pid == std::process::id());
        Self::new(socket.as_deref(), watchdog_usec.filter(|_| for_us))
    }

    /// A notifier for an explicit socket (`@name` for abstract) and watchdog.
    #[must_use]
    pub fn new(socket: Option<&str>, watchdog_usec: Option<u64>) -> Self {
        let target = socket.and_then(|s| {
            let addr = if let Some(name) = s.strip_prefix('@') {
                use std::os::linux::net::SocketAddrExt;
                SocketAddr::from_abstract_name(name.as_bytes()).ok()?
            } else {
                SocketAddr::from_pathname(s).ok()?
            };
            Some((UnixDatagram::unbound().ok()?, addr))
        });
        Self { target, watchdog: watchdog_usec.filter(|&u| u > 0).map(Duration::from_micros) }
    }

    /// Whether a service manager is listening.
    #[must_use]
    pub fn enabled(&self) -> bool {
        self.target.is_some()
    }

    /// How often to send `WATCHDOG=1`: half the configured `WatchdogSec`, as
    /// `sd_watchdog_enabled(3)` recommends.
    #[must_use]
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog.map(|d| d / 2)
    }

    fn send(&self, msg: &str) {
        if let Some((sock, addr)) = &self.target {
            // A lost notification is not worth stopping for; systemd's
            // timeouts cover a manager that never hears us.
            if let Err(e) = sock.send_to_addr(msg.as_bytes(), addr) {
                tracing::debug!(err = %e, "sd_notify failed");
            }
        }
    }

    /// `READY=1`: start-up is complete.
    pub fn ready(&self) {
        self.send("READY=1");
    }

    /// `WATCHDOG=1`: still alive and doing work.
    pub fn watchdog(&self) {
        self.send("WATCHDOG=1");
    }

    /// `STATUS=…`: one line shown by `systemctl status`.
    pub fn status(&self, line: &str) {
        self.send(&format!("STATUS={}", line.replace('\n', " ")));
    }

    /// `STOPPING=1`: shutdown has begun.
    pub fn stopping(&self) {
        self.send("STOPPING=1");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_reach_a_path_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let listener = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::new(path.to_str(), Some(10_000_000));
        assert!(n.enabled());
        assert_eq!(n.watchdog_interval(), Some(Duration::from_secs(5)));
        n.ready();
        n.status("mode=sim fps=30.0\nstate=docking");
        let mut buf = [0u8; 256];
        let len = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..len], b"READY=1");
        let len = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..len], b"STATUS=mode=sim fps=30.0 state=docking");
    }

    #[test]
    fn abstract_sockets_work_too() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("aar-hil-test-{}", std::process::id());
        let listener =
            UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap()).unwrap();
        Notifier::new(Some(&format!("@{name}")), None).watchdog();
        let mut buf = [0u8; 64];
        let len = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..len], b"WATCHDOG=1");
    }

    #[test]
    fn without_systemd_nothing_happens() {
        let n = Notifier::new(None, None);
        assert!(!n.enabled());
        assert_eq!(n.watchdog_interval(), None);
        n.ready();
    }
}
