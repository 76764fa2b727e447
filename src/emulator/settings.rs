//! The emulated camera's settings file (`aar-hil screen-camera --config`),
//! validated as a whole like the daemon's config: unknown keys and values
//! out of range exit 2 naming the file and key. Units are in the key names.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::render::{PixelLayout, Sensor};
use super::scene::StandOff;
use super::screen::Display;
use crate::calibration::chessboard::BoardSize;
use crate::config::ConfigError;
use crate::validate::{Validate, Validator};

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    pub camera: CameraSection,
    pub monitor: MonitorSection,
    pub pose: PoseSection,
    pub sensor: SensorSection,
    pub chessboard: ChessboardSection,
}

/// `[camera]`: what the GigE Vision device presents and its lens.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    pub serial: String,
    pub vendor: String,
    pub model: String,
    /// Interface address the fake camera serves on.
    pub interface: String,
    /// The camera model file (intrinsics and distortion, OpenCV FileStorage
    /// or ROS camera_info YAML), relative to this file; its image size is
    /// the sensor's.
    pub lens: PathBuf,
    pub frame_rate_hz: f64,
}

/// `[monitor]`: the screen's visible area; its resolution is the X display's.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorSection {
    pub width_m: f64,
    pub height_m: f64,
    pub display_gamma: f64,
    /// Full white relative to the sensor's reference white.
    pub brightness: f64,
    /// Radiance of the bezel and the room around the screen.
    pub surround: f64,
    /// The panel's subpixels: `uniform` (each pixel lit evenly, the
    /// default), `rgb_stripes` or `bgr_stripes`.
    #[serde(default)]
    pub pixel_layout: PixelLayout,
}

/// `[pose]`: where the camera stands (see [`StandOff`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSection {
    pub distance_m: f64,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub roll_deg: f64,
    #[serde(default)]
    pub aim_offset_m: [f64; 2],
}

/// `[sensor]`: see [`Sensor`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSection {
    pub white_dn: f64,
    pub reference_exposure_us: f64,
    pub full_well_e: f64,
    pub read_noise_e: f64,
    pub black_level_dn: f64,
    pub defocus_sigma_px: f64,
    /// The lens's lateral colour: red imaged magnified by 1 + this relative
    /// to green, blue by 1 − this (0, the default: none).
    #[serde(default)]
    pub lateral_colour: f64,
    /// Hot photosites of the sensor (a fixed pattern; 0, the default:
    /// none): each adds 120-255 DN at the reference exposure and 0 dB,
    /// scaled by the exposure and gain the client sets.
    #[serde(default)]
    pub hot_sites: u32,
}

/// `[chessboard]`: the printed board of `--scene chessboard`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChessboardSection {
    /// Inner corners, COLSxROWS.
    pub board: String,
    pub square_m: f64,
    pub poses: u32,
    /// How long each pose is held, s.
    pub hold_s: f64,
    pub min_distance_m: f64,
    pub max_distance_m: f64,
    pub max_tilt_deg: f64,
    pub seed: u64,
}

impl Settings {
    /// Reads, parses and validates a settings file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        let de =
            toml::Deserializer::parse(&text).map_err(|e| crate::config::parse_error(&text, path, "", &e))?;
        let s: Settings = serde_path_to_error::deserialize(de)
            .map_err(|e| crate::config::parse_error(&text, path, &e.path().to_string(), e.inner()))?;
        let mut v = Validator::new();
        s.validate(&mut v);
        ConfigError::from_validation(v, path)?;
        Ok(s)
    }

    /// The lens file, resolved against the directory of the settings file.
    #[must_use]
    pub fn lens_path(&self, settings_path: &Path) -> PathBuf {
        settings_path.parent().unwrap_or(Path::new(".")).join(&self.camera.lens)
    }

    #[must_use]
    pub fn sensor(&self) -> Sensor {
        let s = &self.sensor;
        Sensor {
            white_dn: s.white_dn,
            reference_exposure_us: s.reference_exposure_us,
            full_well_e: s.full_well_e,
            read_noise_e: s.read_noise_e,
            black_level_dn: s.black_level_dn,
            defocus_sigma_px: s.defocus_sigma_px,
            lateral_colour: s.lateral_colour,
            hot_sites: s.hot_sites,
        }
    }

    #[must_use]
    pub fn standoff(&self) -> StandOff {
        let p = &self.pose;
        StandOff {
            distance_m: p.distance_m,
            azimuth_deg: p.azimuth_deg,
            elevation_deg: p.elevation_deg,
            roll_deg: p.roll_deg,
            aim_offset_m: (p.aim_offset_m[0], p.aim_offset_m[1]),
        }
    }

    #[must_use]
    pub fn display(&self) -> Display {
        let m = &self.monitor;
        Display {
            gamma: m.display_gamma,
            brightness: m.brightness,
            surround: m.surround as f32,
            layout: m.pixel_layout,
        }
    }

    /// The board size (validated at load).
    #[must_use]
    pub fn board_size(&self) -> BoardSize {
        self.chessboard.board.parse().unwrap_or(BoardSize { cols: 9, rows: 6 })
    }
}

impl Validate for Settings {
    fn validate(&self, v: &mut Validator) {
        v.section("camera", |v| {
            let c = &self.camera;
            for (key, s, max) in
                [("serial", &c.serial, 16), ("vendor", &c.vendor, 31), ("model", &c.model, 31)]
            {
                v.check(
                    !s.is_empty() && s.len() <= max && s.is_ascii(),
                    key,
                    s,
                    format!("must be 1 to {max} ASCII characters (a GigE Vision bootstrap field)"),
                );
            }
            v.check(
                c.interface.parse::<std::net::Ipv4Addr>().is_ok(),
                "interface",
                &c.interface,
                "must be an IPv4 address",
            );
            v.in_range("frame_rate_hz", c.frame_rate_hz, 1.0, 120.0);
        });
        v.section("monitor", |v| {
            let m = &self.monitor;
            v.positive("width_m", m.width_m);
            v.positive("height_m", m.height_m);
            v.in_range("display_gamma", m.display_gamma, 1.0, 3.0);
            v.positive("brightness", m.brightness);
            v.in_range("surround", m.surround, 0.0, 1.0);
        });
        v.section("pose", |v| {
            let p = &self.pose;
            v.positive("distance_m", p.distance_m);
            v.in_range("azimuth_deg", p.azimuth_deg, -75.0, 75.0);
            v.in_range("elevation_deg", p.elevation_deg, -75.0, 75.0);
            v.in_range("roll_deg", p.roll_deg, -180.0, 180.0);
            v.check(
                p.aim_offset_m.iter().all(|x| x.is_finite()),
                "aim_offset_m",
                p.aim_offset_m,
                "must be finite",
            );
        });
        v.section("sensor", |v| {
            let s = &self.sensor;
            v.in_range("white_dn", s.white_dn, 1.0, 255.0);
            v.positive("reference_exposure_us", s.reference_exposure_us);
            v.positive("full_well_e", s.full_well_e);
            v.non_negative("read_noise_e", s.read_noise_e);
            v.in_range("black_level_dn", s.black_level_dn, 0.0, 64.0);
            v.in_range("defocus_sigma_px", s.defocus_sigma_px, 0.0, 20.0);
            v.in_range("lateral_colour", s.lateral_colour, -0.01, 0.01);
        });
        v.section("chessboard", |v| {
            let c = &self.chessboard;
            v.check(
                c.board.parse::<BoardSize>().is_ok(),
                "board",
                &c.board,
                "expected COLSxROWS inner corners, e.g. 9x6",
            );
            v.positive("square_m", c.square_m);
            v.check((5..=200).contains(&c.poses), "poses", c.poses, "must be 5 to 200");
            v.positive("hold_s", c.hold_s);
            v.positive("min_distance_m", c.min_distance_m);
            v.check(
                c.max_distance_m.is_finite() && c.max_distance_m >= c.min_distance_m,
                "max_distance_m",
                c.max_distance_m,
                "must be at least min_distance_m",
            );
            v.in_range("max_tilt_deg", c.max_tilt_deg, 0.0, 60.0);
        });
    }
}
