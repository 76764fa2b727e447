//! What a run measured its frames through besides the camera's model, as
//! `telemetry.mcap` keeps it: the monitor the camera filmed (the rig's
//! screen homography and FlightGear's field of view) and the camera's hot
//! photosites (its defect map). The model itself goes with every frame as
//! its camera info (`camera::recorder`). With the three, `aar-hil replay`
//! measures a recording of the rig as the run did from the file alone,
//! without the calibration files of the lab it was made in
//! (`docs/rig-procedure.md`, "Replaying a run of the rig").
//!
//! One JSON message on its own channel, written when the file is created:
//! `{"screen": null | {"camera_from_screen": [[…], […], […]],
//! "screen_size_px": [w, h], "camera_size_px": [w, h], "rms_px": …,
//! "views": n, "field_of_view_deg": …}, "defect_map": null | {…}}`, the
//! defect map with the fields of the file `aar-hil defect-map` writes.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::calibration::screen::ScreenHomography;
use crate::camera::defects::{DefectError, DefectMap, DefectMapFile};
use crate::vision::camera_chain::FilmedScreen;

/// The schema name of the channel's message.
pub const CHAIN_SCHEMA_NAME: &str = "aar_hil/MeasuringChain";

/// The chain of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChainRecord {
    /// The monitor the camera filmed; `None`: the frames are the measuring
    /// camera's own.
    pub screen: Option<ScreenRecord>,
    /// The hot photosites replaced before each frame was measured; `None`:
    /// none were.
    pub defect_map: Option<DefectMapFile>,
}

/// A [`FilmedScreen`]: its homography, as `calibrate-screen` writes it, and
/// the horizontal field of view FlightGear drew the screen with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScreenRecord {
    /// H: screen pixels to undistorted camera pixels, row by row.
    pub camera_from_screen: [[f64; 3]; 3],
    pub screen_size_px: [u32; 2],
    pub camera_size_px: [u32; 2],
    pub rms_px: f64,
    pub views: u32,
    pub field_of_view_deg: f64,
}

impl ChainRecord {
    /// The record of a run measuring through `screen` with `defects`.
    #[must_use]
    pub fn of(screen: Option<&FilmedScreen>, defects: Option<&DefectMap>) -> Self {
        Self { screen: screen.map(ScreenRecord::of), defect_map: defects.map(DefectMap::to_file) }
    }

    /// Whether the run measured its frames through anything besides the
    /// camera's model.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.screen.is_none() && self.defect_map.is_none()
    }

    /// The defect map again, checked as a file's is; `origin` names the
    /// recording in the errors.
    pub fn defect_map(&self, origin: &str) -> Option<Result<DefectMap, DefectError>> {
        self.defect_map.clone().map(|f| DefectMap::from_file(f, origin))
    }
}

impl ScreenRecord {
    #[must_use]
    pub fn of(screen: &FilmedScreen) -> Self {
        let h = &screen.homography;
        let m = &h.camera_from_screen;
        let v = &screen.virtual_camera;
        Self {
            camera_from_screen: [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]),
            screen_size_px: [h.screen_width, h.screen_height],
            camera_size_px: [h.camera_width, h.camera_height],
            rms_px: h.rms_px,
            views: h.views,
            field_of_view_deg: v.hfov_deg(),
        }
    }

    /// The screen again; `Err` names what no screen of this program has
    /// (a matrix that is not finite or not invertible, an empty size, a
    /// field of view outside (0, 180) degrees).
    pub fn screen(&self) -> Result<FilmedScreen, String> {
        let m = Matrix3::from_fn(|r, c| self.camera_from_screen[r][c]);
        if !m.iter().all(|v| v.is_finite()) || m.determinant().abs() < 1e-12 {
            return Err("camera_from_screen is not an invertible finite matrix".into());
        }
        if self.screen_size_px.contains(&0) || self.camera_size_px.contains(&0) {
            return Err(format!(
                "screen {:?} or camera {:?} has no pixels",
                self.screen_size_px, self.camera_size_px
            ));
        }
        if !(self.field_of_view_deg > 0.0 && self.field_of_view_deg < 180.0) {
            return Err(format!("field of view {} degrees", self.field_of_view_deg));
        }
        let homography = ScreenHomography {
            camera_from_screen: m,
            screen_width: self.screen_size_px[0],
            screen_height: self.screen_size_px[1],
            camera_width: self.camera_size_px[0],
            camera_height: self.camera_size_px[1],
            rms_px: self.rms_px,
            views: self.views,
        };
        Ok(FilmedScreen::new(homography, self.field_of_view_deg))
    }
}

/// The JSON Schema (draft 2020-12) of a [`ChainRecord`].
#[must_use]
pub fn chain_schema() -> String {
    let size = |description: &str| {
        serde_json::json!({
            "type": "array", "items": {"type": "integer", "minimum": 1}, "minItems": 2, "maxItems": 2,
            "description": description
        })
    };
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": CHAIN_SCHEMA_NAME,
        "type": "object",
        "properties": {
            "screen": {
                "description": "the monitor the camera filmed (null: the frames are the measuring camera's own)",
                "type": ["object", "null"],
                "properties": {
                    "camera_from_screen": {
                        "type": "array", "minItems": 3, "maxItems": 3,
                        "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
                        "description": "H, row by row: FlightGear screen pixels to undistorted camera pixels"
                    },
                    "screen_size_px": size("FlightGear's window, pixels"),
                    "camera_size_px": size("the filming camera's frames, pixels"),
                    "rms_px": {"type": "number", "description": "H's fit residual, camera pixels"},
                    "views": {"type": "integer", "description": "images H was fitted to (0: a nominal placement)"},
                    "field_of_view_deg": {"type": "number", "description": "FlightGear's horizontal field of view"}
                },
                "required": ["camera_from_screen", "screen_size_px", "camera_size_px", "rms_px", "views", "field_of_view_deg"]
            },
            "defect_map": {
                "description": "hot photosites replaced before each frame was measured (the fields of `aar-hil defect-map`'s file; null: none)",
                "type": ["object", "null"]
            }
        },
        "required": ["screen", "defect_map"]
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::CameraModel;
    use crate::camera::defects::HotSite;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn a_record_gives_back_the_screen_and_the_map_and_refuses_what_no_screen_is() {
        let camera = CameraModel::from_hfov(1292, 964, 30.0);
        let placement = Isometry3::new(Vector3::new(0.02, -0.01, 1.0), Vector3::new(0.0, 0.4, 0.05));
        let h = ScreenHomography::of_monitor(&camera, &placement, (700, 540), 0.5);
        let screen = FilmedScreen::new(h, 41.0);
        let map = DefectMap::from_file(
            DefectMapFile {
                width_px: 1292,
                height_px: 964,
                pixel_format: "BayerRG8".into(),
                dark_frames: 20,
                dark_level_dn: 3.0,
                dark_noise_dn: 1.1,
                threshold_dn: 12.0,
                sites: vec![HotSite { x: 5, y: 7, channel: 0, dark_dn: 90 }],
            },
            "test",
        )
        .unwrap();
        let json = serde_json::to_string(&ChainRecord::of(Some(&screen), Some(&map))).unwrap();
        let back: ChainRecord = serde_json::from_str(&json).unwrap();
        let again = back.screen.as_ref().unwrap().screen().unwrap();
        assert_eq!(again.homography, screen.homography);
        assert!((again.virtual_camera.fx - screen.virtual_camera.fx).abs() < 1e-9);
        assert_eq!(back.defect_map("test").unwrap().unwrap(), map);
        assert!(ChainRecord::of(None, None).is_empty());

        let mut bad = back.screen.clone().unwrap();
        bad.camera_from_screen[2] = [0.0; 3];
        assert!(bad.screen().is_err());
        let mut bad = back.screen.clone().unwrap();
        bad.camera_from_screen[0][0] = f64::NAN;
        assert!(bad.screen().is_err());
        let mut bad = back.screen.unwrap();
        bad.field_of_view_deg = 0.0;
        assert!(bad.screen().is_err());
        let schema: serde_json::Value = serde_json::from_str(&chain_schema()).unwrap();
        assert_eq!(schema["title"], CHAIN_SCHEMA_NAME);
    }
}
