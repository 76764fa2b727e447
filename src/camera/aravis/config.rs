//! `[camera.aravis]`: the GigE Vision camera's section of the config, kept
//! beside the source it builds.

use std::time::Duration;

use serde::Deserialize;

use crate::camera::PixelFormat;
use crate::validate::{Validate, Validator};

/// A region of interest on the sensor, in (binned) pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// `[camera.aravis]`: a GigE Vision camera through Aravis. Defaults suit the
/// AVT Manta G-125C (1292x964, 30 fps, BayerRG8 debayered on the host).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AravisConfig {
    /// IP address, serial number, user id or Aravis device id. Never "the first
    /// camera": the rig and the tests must open the device they mean.
    pub address: String,
    /// GenICam pixel format name: `BayerRG8` (or another Bayer order:
    /// `BayerGR8`, `BayerGB8`, `BayerBG8`), `Mono8`, `BGR8`/`BGR8Packed` or
    /// `RGB8`/`RGB8Packed`.
    pub pixel_format: String,
    pub exposure_us: f64,
    pub gain_db: f64,
    /// Acquisition rate. Uses `TriggerSource=FixedRate` where the camera has it
    /// (AVT classic firmware only honours the rate that way).
    pub frame_rate_hz: f64,
    /// Sensor region; absent = the whole sensor.
    pub region: Option<Region>,
    /// Horizontal and vertical binning; absent = leave as the camera has it.
    pub binning: Option<[u32; 2]>,
    /// GigE Vision stream packet size including IP+UDP headers; absent =
    /// negotiate automatically (test packets at stream creation).
    pub packet_size_bytes: Option<u32>,
    /// Receive socket buffer; absent = automatic (sized to one frame).
    pub socket_buffer_bytes: Option<u32>,
    /// Ask the camera to resend lost packets.
    pub packet_resend: bool,
    /// Use the raw packet socket (needs CAP_NET_RAW; much lower loss than UDP sockets).
    pub packet_socket: bool,
    /// Fixed pool of stream buffers.
    pub buffer_count: u32,
    /// No frame for this long counts as the camera lost.
    pub frame_timeout_ms: u64,
    /// Reconnect backoff: starts at the first value, doubles, capped at the second.
    pub reconnect_initial_ms: u64,
    pub reconnect_max_ms: u64,
}

impl Default for AravisConfig {
    fn default() -> Self {
        Self {
            address: String::new(),
            pixel_format: "BayerRG8".into(),
            exposure_us: 8000.0,
            gain_db: 0.0,
            frame_rate_hz: 30.0,
            region: None,
            binning: None,
            packet_size_bytes: None,
            socket_buffer_bytes: None,
            packet_resend: true,
            packet_socket: true,
            buffer_count: 16,
            frame_timeout_ms: 2000,
            reconnect_initial_ms: 250,
            reconnect_max_ms: 4000,
        }
    }
}

impl AravisConfig {
    #[must_use]
    pub fn frame_timeout(&self) -> Duration {
        Duration::from_millis(self.frame_timeout_ms)
    }
}

impl Validate for AravisConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(
            !self.address.trim().is_empty(),
            "address",
            &self.address,
            "must name the camera (IP, serial or id)",
        );
        v.check(
            pixel_format_from_name(&self.pixel_format).is_some(),
            "pixel_format",
            &self.pixel_format,
            "must be one of BayerRG8, BayerGR8, BayerGB8, BayerBG8, Mono8, BGR8, BGR8Packed, RGB8, RGB8Packed",
        );
        v.positive("exposure_us", self.exposure_us);
        v.check(self.gain_db.is_finite(), "gain_db", self.gain_db, "must be a finite number");
        v.in_range("frame_rate_hz", self.frame_rate_hz, 0.1, 1000.0);
        if let Some(r) = self.region {
            v.check(r.width > 0 && r.height > 0, "region", r, "width and height must be > 0");
        }
        if let Some(b) = self.binning {
            v.check(b.iter().all(|&n| (1..=16).contains(&n)), "binning", b, "each factor must be 1..16");
        }
        if let Some(p) = self.packet_size_bytes {
            v.check(
                (576..=16384).contains(&p),
                "packet_size_bytes",
                p,
                "must be 576..16384 (and <= the NIC MTU)",
            );
        }
        if let Some(s) = self.socket_buffer_bytes {
            v.check(s >= 65536, "socket_buffer_bytes", s, "must be >= 65536");
        }
        v.check((2..=256).contains(&self.buffer_count), "buffer_count", self.buffer_count, "must be 2..256");
        v.check(self.frame_timeout_ms >= 100, "frame_timeout_ms", self.frame_timeout_ms, "must be >= 100");
        v.check(
            self.reconnect_initial_ms >= 10,
            "reconnect_initial_ms",
            self.reconnect_initial_ms,
            "must be >= 10",
        );
        v.check(
            self.reconnect_max_ms >= self.reconnect_initial_ms,
            "reconnect_max_ms",
            self.reconnect_max_ms,
            "must be >= reconnect_initial_ms",
        );
    }
}

/// The GenICam pixel format names the config accepts.
#[must_use]
pub fn pixel_format_from_name(name: &str) -> Option<PixelFormat> {
    match name {
        // RGB frames are turned into BGR as they arrive.
        "BGR8Packed" | "RGB8" | "RGB8Packed" => Some(PixelFormat::Bgr8),
        _ => PixelFormat::from_genicam_name(name),
    }
}
