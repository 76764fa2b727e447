//! What the vision was told hides LEDs in one frame, as `telemetry.mcap`
//! keeps it beside the frame: so that `aar-hil replay` tells the pipeline
//! of the same boom on the same frames, and a recording of FlightGear's
//! view measures as it did live (`docs/foxglove.md`, `docs/vision.md`,
//! "Who tells the pipeline of the boom").
//!
//! One JSON message per recorded frame on its own channel, written just
//! before the frame, with the frame's id as its sequence: `{"frame": id,
//! "occluders": [{"a_cam_m": [x, y, z], "b_cam_m": [x, y, z], "radius_m":
//! r}, …]}`, each occluder a cylinder in the measuring camera's frame
//! ([`Occluder`]); an empty list when nothing was told for that frame.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::vision::occluder::Occluder;

/// The schema name of the channel's messages.
pub const OCCLUDER_SCHEMA_NAME: &str = "aar_hil/ToldOccluders";

/// One frame's occluders.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccluderRecord {
    /// The frame's id from its source (the recorded image's sequence).
    pub frame: u64,
    pub occluders: Vec<CylinderRecord>,
}

/// One [`Occluder`]: its axis from `a_cam_m` to `b_cam_m` in the measuring
/// camera's frame, m, and its radius, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CylinderRecord {
    pub a_cam_m: [f64; 3],
    pub b_cam_m: [f64; 3],
    pub radius_m: f64,
}

impl OccluderRecord {
    /// The record of `occluders`, told for frame `frame`.
    #[must_use]
    pub fn of(frame: u64, occluders: &[Occluder]) -> Self {
        let xyz = |p: &Point3<f64>| [p.x, p.y, p.z];
        Self {
            frame,
            occluders: occluders
                .iter()
                .map(|o| CylinderRecord {
                    a_cam_m: xyz(&o.a_cam),
                    b_cam_m: xyz(&o.b_cam),
                    radius_m: o.radius_m,
                })
                .collect(),
        }
    }

    /// The occluders again; `None` if any number is not finite or a radius
    /// is negative (a file that was not written by this program).
    #[must_use]
    pub fn occluders(&self) -> Option<Vec<Occluder>> {
        let point = |p: [f64; 3]| p.iter().all(|v| v.is_finite()).then(|| Point3::from(p));
        self.occluders
            .iter()
            .map(|c| {
                let ok = c.radius_m.is_finite() && c.radius_m >= 0.0;
                Some(Occluder { a_cam: point(c.a_cam_m)?, b_cam: point(c.b_cam_m)?, radius_m: c.radius_m })
                    .filter(|_| ok)
            })
            .collect()
    }
}

/// The JSON Schema (draft 2020-12) of an [`OccluderRecord`].
#[must_use]
pub fn occluder_schema() -> String {
    let xyz = |description: &str| {
        serde_json::json!({
            "type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
            "description": description
        })
    };
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": OCCLUDER_SCHEMA_NAME,
        "type": "object",
        "properties": {
            "frame": {"type": "integer", "description": "the frame's id from its source"},
            "occluders": {
                "type": "array",
                "description": "cylinders that hide LEDs (the boom), in the measuring camera's frame",
                "items": {
                    "type": "object",
                    "properties": {
                        "a_cam_m": xyz("one end of the axis, m"),
                        "b_cam_m": xyz("the other end of the axis, m"),
                        "radius_m": {"type": "number", "minimum": 0, "description": "radius, m"}
                    },
                    "required": ["a_cam_m", "b_cam_m", "radius_m"]
                }
            }
        },
        "required": ["frame", "occluders"]
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_gives_back_its_occluders_and_refuses_what_is_not_finite() {
        let told = [Occluder {
            a_cam: Point3::new(0.1, -0.2, 3.0),
            b_cam: Point3::new(0.3, 0.4, 9.5),
            radius_m: 0.22,
        }];
        let json = serde_json::to_string(&OccluderRecord::of(41, &told)).unwrap();
        let back: OccluderRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(back.frame, 41);
        assert_eq!(back.occluders().unwrap(), told.to_vec());
        let mut bad = back.clone();
        bad.occluders[0].radius_m = -1.0;
        assert!(bad.occluders().is_none());
        let mut bad = back;
        bad.occluders[0].b_cam_m[2] = f64::NAN;
        assert!(bad.occluders().is_none());
        let schema: serde_json::Value = serde_json::from_str(&occluder_schema()).unwrap();
        assert_eq!(schema["title"], OCCLUDER_SCHEMA_NAME);
    }
}
