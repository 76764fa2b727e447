//! The `[flightgear]` config section: where the multiplayer packets go and
//! what each aircraft looks like there.

use serde::Deserialize;

use super::mp::{CALLSIGN_MAX, MODEL_MAX, Protocol};
use crate::validate::{Validate, Validator};

/// `[flightgear]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightGearConfig {
    /// FlightGear multiplayer *input* ports to send to, as `HOST:PORT`
    /// (FlightGear's `--multiplay=in,…,PORT`). Ports must be at most 32767:
    /// FlightGear stores them in a `short`. `--fg-addr` replaces this list.
    pub hosts: Vec<String>,
    /// Packets per second per aircraft (FlightGear itself sends 10–20).
    pub rate_hz: f64,
    /// Property encoding: `v1` (classic, read by every FlightGear) or `v2` (packed).
    #[serde(default)]
    pub protocol: Protocol,
    /// Where FlightGear shows the formation: `earth` (default) flies it over
    /// the ground as simulated; `formation` pins the tanker at its start
    /// point and shows everything relative to it. Use `formation` when
    /// FlightGear's own view rides with the tanker (the rig's camera view):
    /// at 240 m/s the MP interpolation delay (about 1/rate) would otherwise
    /// misplace the receiver by metres relative to a viewpoint set directly.
    #[serde(default)]
    pub display_frame: DisplayFrame,
    /// The tanker's MP entry.
    pub tanker: AircraftConfig,
    /// The receiver's MP entry.
    pub receiver: AircraftConfig,
    /// FlightGear's own window as the camera (`sim --camera flightgear`).
    #[serde(default)]
    pub window: WindowConfig,
}

/// `[flightgear.window]`: how the daemon closes the loop through the window
/// FlightGear draws, with no camera: it puts FlightGear's view at the tanker
/// camera over the property server and reads the window from the X server.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowConfig {
    /// FlightGear's property server, `HOST:PORT` (its `--telnet=…,PORT`;
    /// `flightgear/fgfs-headless.sh` uses 5401).
    pub telnet: String,
    /// The X display FlightGear draws on; default `$DISPLAY`.
    pub display: Option<String>,
    /// Part of the name of the window to read; default the whole screen,
    /// which under `fgfs-headless.sh` is FlightGear's window.
    pub window_name: Option<String>,
    /// The part of the window to read, `[x, y, width, height]` in window
    /// pixels; default the whole window. Its size must be the vision
    /// camera's (700x540).
    pub region: Option<[u16; 4]>,
    /// Capture rate, frames/s.
    pub rate_hz: f64,
    /// Time from an MP packet sent to the captured frame that shows it, s.
    /// A measurement is taken to be valid this long before it arrived.
    /// Measured with FlightGear 2020.3 under Xvfb at `--fps 30`
    /// (tests/fg_scene_live.rs prints the median; about 0.1 s, more when the
    /// machine is loaded).
    pub latency_s: f64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            telnet: "127.0.0.1:5401".into(),
            display: None,
            window_name: None,
            region: None,
            rate_hz: 30.0,
            latency_s: 0.12,
        }
    }
}

impl Validate for WindowConfig {
    fn validate(&self, v: &mut Validator) {
        if let Err(e) = parse_host_port(&self.telnet) {
            v.check(false, "telnet", &self.telnet, e);
        }
        if let Some([x, y, w, h]) = self.region {
            v.check(w > 0 && h > 0, "region", self.region, "width and height must be > 0");
            v.check(
                x <= i16::MAX as u16 && y <= i16::MAX as u16,
                "region",
                self.region,
                "x and y must be at most 32767",
            );
        }
        v.positive("rate_hz", self.rate_hz);
        v.check(self.rate_hz <= 120.0, "rate_hz", self.rate_hz, "must be at most 120");
        v.in_range("latency_s", self.latency_s, 0.0, 1.0);
    }
}

/// See [`FlightGearConfig::display_frame`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DisplayFrame {
    #[default]
    Earth,
    Formation,
}

/// `[flightgear.tanker]`, `[flightgear.receiver]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AircraftConfig {
    /// At most 7 characters of `[A-Za-z0-9_-]`; FlightGear keys MP entries by it.
    pub callsign: String,
    /// Model path relative to `$FG_ROOT` (at most 95 bytes).
    pub model: String,
}

/// Checks a `HOST:PORT` string without resolving the host; returns the port.
pub fn parse_host_port(s: &str) -> Result<(String, u16), String> {
    let (host, port) = s.rsplit_once(':').ok_or("must be HOST:PORT")?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err("host is empty".into());
    }
    let port: u16 = port.parse().map_err(|_| format!("port {port:?} is not a number from 1 to 32767"))?;
    if port == 0 || port > 32767 {
        return Err(format!(
            "port {port} must be from 1 to 32767 (FlightGear keeps MP ports in a signed 16-bit int)"
        ));
    }
    Ok((host.to_string(), port))
}

impl Validate for FlightGearConfig {
    fn validate(&self, v: &mut Validator) {
        for (i, h) in self.hosts.iter().enumerate() {
            if let Err(e) = parse_host_port(h) {
                v.check(false, &format!("hosts[{i}]"), h, e);
            }
        }
        v.positive("rate_hz", self.rate_hz);
        v.check(self.rate_hz <= 100.0, "rate_hz", self.rate_hz, "must be at most 100");
        v.section("tanker", |v| self.tanker.validate(v));
        v.section("receiver", |v| self.receiver.validate(v));
        v.section("window", |v| self.window.validate(v));
        v.check(
            self.tanker.callsign != self.receiver.callsign,
            "receiver.callsign",
            &self.receiver.callsign,
            "must differ from the tanker's (FlightGear keys MP entries by callsign)",
        );
    }
}

impl Validate for AircraftConfig {
    fn validate(&self, v: &mut Validator) {
        let cs = &self.callsign;
        v.check(!cs.is_empty(), "callsign", cs, "must not be empty");
        v.check(
            cs.len() <= CALLSIGN_MAX,
            "callsign",
            cs,
            format!("must be at most {CALLSIGN_MAX} characters (only 7 reach the wire)"),
        );
        v.check(
            cs.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-'),
            "callsign",
            cs,
            "may contain only A-Z, a-z, 0-9, '_' and '-'",
        );
        v.check(!self.model.is_empty(), "model", &self.model, "must not be empty");
        v.check(
            self.model.len() <= MODEL_MAX,
            "model",
            &self.model,
            format!("must be at most {MODEL_MAX} bytes"),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_port_rules() {
        assert_eq!(parse_host_port("127.0.0.1:5000"), Ok(("127.0.0.1".into(), 5000)));
        assert_eq!(parse_host_port("[::1]:5000"), Ok(("::1".into(), 5000)));
        assert!(parse_host_port("fg.local:40000").unwrap_err().contains("32767"));
        assert!(parse_host_port("localhost").is_err());
        assert!(parse_host_port(":5000").is_err());
        assert!(parse_host_port("h:0").is_err());
    }
}
