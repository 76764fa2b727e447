//! The `[flightgear]` config section: where the multiplayer packets go and
//! what each aircraft looks like there.

use serde::Deserialize;

use super::mp::{CALLSIGN_MAX, MODEL_MAX, Protocol};
use crate::config::{Validate, Validator};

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
