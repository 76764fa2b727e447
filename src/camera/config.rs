//! The `[camera]` config section: which source frames come from, and how the
//! GigE camera or the replay is set up. Units are in the key names.
//!
//! ```toml
//! [camera]
//! source = "aravis"            # or "replay"
//! calibration = "../calibration/rig.yml"   # the camera's model; relative to the config file
//!
//! [camera.screen]              # the camera films FlightGear's monitor (the rig)
//! homography = "../calibration/rig.screen.yml"   # aar-hil calibrate-screen
//! field_of_view_deg = 41.0     # FlightGear's view, horizontal
//! size_px = [1920, 1080]       # FlightGear's window; default: the homography's
//!
//! [camera.aravis]
//! address = "192.168.10.20"   # IP address, serial number or Aravis device id
//! pixel_format = "BayerRG8"
//! exposure_us = 8000.0
//! gain_db = 0.0
//! frame_rate_hz = 30.0
//!
//! [camera.replay]
//! path = "recordings/approach.mcap"   # or a folder of PNG/JPEG images; beside the config
//! pace = "real_time"                  # or "fast"
//! ```

use std::path::PathBuf;
use std::time::Duration;

use serde::Deserialize;

use super::aravis::AravisCamera;
use super::replay::{Pace, ReplayOptions};
use super::{CameraError, FrameSource};
use crate::config::{Validate, Validator};

/// Which kind of source `[camera]` configures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    Aravis,
    Replay,
}

/// The `[camera]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub source: SourceKind,
    /// The camera's model file (`aar-hil calibrate`), relative to the config
    /// file; `run --calibration` replaces it. Absent: the nominal camera.
    pub calibration: Option<PathBuf>,
    /// The monitor the camera films. Absent: the camera is the tanker
    /// camera itself (its frames are measured as they are).
    pub screen: Option<ScreenConfig>,
    /// Required when `source = "aravis"`; `record --camera` fills in the rest with defaults.
    pub aravis: Option<AravisConfig>,
    /// Required when `source = "replay"`.
    pub replay: Option<ReplayConfig>,
}

/// `[camera.screen]`: the monitor on which FlightGear draws the tanker
/// camera's view, as the camera films it (paper, section VII-B). Poses are
/// measured in FlightGear's virtual camera: the window's size and this
/// field of view (`docs/rig-chain.md`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScreenConfig {
    /// The screen homography file (`aar-hil calibrate-screen`), relative to
    /// the config file; `run --screen-homography` replaces it.
    pub homography: PathBuf,
    /// FlightGear's view's horizontal field of view, degrees; `run
    /// --fg-view` keeps FlightGear at it.
    #[serde(default = "default_screen_fov")]
    pub field_of_view_deg: f64,
    /// FlightGear's window size, pixels; the homography must be for it.
    /// Absent: the size the homography file names.
    pub size_px: Option<[u32; 2]>,
}

/// The paper's tanker camera (section VII-A: a 41° horizontal sight angle).
fn default_screen_fov() -> f64 {
    41.0
}

impl Validate for ScreenConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.homography.as_os_str().is_empty(), "homography", &self.homography, "must name a file");
        v.in_range("field_of_view_deg", self.field_of_view_deg, 1.0, 170.0);
        if let Some([w, h]) = self.size_px {
            v.check(w > 0 && h > 0, "size_px", [w, h], "width and height must be > 0");
        }
    }
}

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
    /// GenICam pixel format name: `BayerRG8`, `Mono8`, `BGR8`/`BGR8Packed` or `RGB8`/`RGB8Packed`.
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
            super::aravis::pixel_format_from_name(&self.pixel_format).is_some(),
            "pixel_format",
            &self.pixel_format,
            "must be one of BayerRG8, Mono8, BGR8, BGR8Packed, RGB8, RGB8Packed",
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

/// `[camera.replay]`: a recording or an image folder standing in for the camera.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayConfig {
    /// An `.mcap` file or a folder of PNG/JPEG images. Relative paths are
    /// taken from the config file's folder ([`crate::config::Config::load`]).
    pub path: PathBuf,
    #[serde(default = "default_pace")]
    pub pace: Pace,
    #[serde(default)]
    pub looping: bool,
    /// For image folders without `timestamps.csv`.
    #[serde(default = "default_folder_rate")]
    pub frame_rate_hz: f64,
    /// The `sensor_msgs/msg/Image` topic of an MCAP file.
    #[serde(default = "default_topic")]
    pub topic: String,
}

fn default_pace() -> Pace {
    Pace::RealTime
}
fn default_folder_rate() -> f64 {
    ReplayOptions::default().frame_rate_hz
}
fn default_topic() -> String {
    ReplayOptions::default().topic
}

impl ReplayConfig {
    #[must_use]
    pub fn options(&self) -> ReplayOptions {
        ReplayOptions {
            pace: self.pace,
            looping: self.looping,
            frame_rate_hz: self.frame_rate_hz,
            topic: self.topic.clone(),
        }
    }
}

impl Validate for ReplayConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.path.as_os_str().is_empty(), "path", &self.path, "must name an .mcap file or a folder");
        v.positive("frame_rate_hz", self.frame_rate_hz);
        v.check(self.topic.starts_with('/'), "topic", &self.topic, "must be a topic name starting with '/'");
    }
}

impl CameraConfig {
    /// Opens the configured source.
    pub fn open(&self) -> Result<Box<dyn FrameSource>, CameraError> {
        match (self.source, &self.aravis, &self.replay) {
            (SourceKind::Aravis, Some(a), _) => Ok(Box::new(AravisCamera::open(a)?)),
            (SourceKind::Replay, _, Some(r)) => super::replay::open(&r.path, &r.options()),
            (SourceKind::Aravis, None, _) => {
                Err(CameraError::Config { key: "camera.aravis".into(), reason: "missing section".into() })
            }
            (SourceKind::Replay, _, None) => {
                Err(CameraError::Config { key: "camera.replay".into(), reason: "missing section".into() })
            }
        }
    }
}

impl Validate for CameraConfig {
    fn validate(&self, v: &mut Validator) {
        match (self.source, &self.aravis, &self.replay) {
            (SourceKind::Aravis, None, _) => {
                v.check(false, "aravis", "(missing)", "source = \"aravis\" needs a [camera.aravis] section")
            }
            (SourceKind::Replay, _, None) => {
                v.check(false, "replay", "(missing)", "source = \"replay\" needs a [camera.replay] section")
            }
            _ => {}
        }
        if let Some(a) = &self.aravis {
            v.section("aravis", |v| a.validate(v));
        }
        if let Some(r) = &self.replay {
            v.section("replay", |v| r.validate(v));
        }
        if let Some(s) = &self.screen {
            v.section("screen", |v| s.validate(v));
        }
    }
}
