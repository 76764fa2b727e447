//! The `[camera]` config section: which source frames come from, and how the
//! GigE camera or the replay is set up. Units are in the key names.
//!
//! ```toml
//! [camera]
//! source = "aravis"            # or "replay"
//! calibration = "../calibration/rig.yml"   # the camera's model; relative to the config file
//! defect_map = "../calibration/rig.defects.toml"   # aar-hil defect-map (hot photosites); optional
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

use serde::Deserialize;

use super::aravis::AravisCamera;
pub use super::aravis::config::{AravisConfig, Region};
use super::replay::{Pace, ReplayOptions};
use super::{CameraError, FrameSource};
use crate::validate::{Validate, Validator};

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
    /// The camera's hot photosites (`aar-hil defect-map`, from dark frames
    /// at the rig's exposure and gain), relative to the config file; `run
    /// --defect-map` replaces it. Absent: frames are measured as they come
    /// (a camera with its own defect correction on needs none).
    pub defect_map: Option<PathBuf>,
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
    /// Significant bits of 16-bit image samples (9-16; default 16).
    #[serde(default = "default_sample_bits")]
    pub sample_bits: u8,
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
fn default_sample_bits() -> u8 {
    ReplayOptions::default().sample_bits
}

impl ReplayConfig {
    #[must_use]
    pub fn options(&self) -> ReplayOptions {
        ReplayOptions {
            pace: self.pace,
            looping: self.looping,
            frame_rate_hz: self.frame_rate_hz,
            topic: self.topic.clone(),
            sample_bits: self.sample_bits,
        }
    }
}

impl Validate for ReplayConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.path.as_os_str().is_empty(), "path", &self.path, "must name an .mcap file or a folder");
        v.positive("frame_rate_hz", self.frame_rate_hz);
        v.check(
            (9..=16).contains(&self.sample_bits),
            "sample_bits",
            self.sample_bits,
            "must be 9 to 16 (the significant bits of a 16-bit sample)",
        );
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
