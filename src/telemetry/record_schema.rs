//! The JSON Schema of a telemetry record, from the same field list as the
//! CSV ([`super::FIELDS`]), so MCAP readers such as Foxglove plot the
//! records' fields by name with their units.

use serde::Serialize;
use serde_json::json;

use super::{FIELDS, Field, Kind};

/// The schema name of a telemetry record.
pub const RECORD_SCHEMA_NAME: &str = "aar_hil/FrameRecord";

/// The JSON Schema (draft 2020-12) of a record as the MCAP telemetry log writes it: the
/// keyed fields of [`FIELDS`], with their units. `null` where the CSV has an
/// empty cell.
#[must_use]
pub fn record_schema() -> String {
    /// The schema object, its properties in field order.
    #[derive(Serialize)]
    struct Schema {
        #[serde(rename = "$schema")]
        dialect: &'static str,
        title: &'static str,
        #[serde(rename = "type")]
        kind: &'static str,
        #[serde(serialize_with = "properties")]
        properties: (),
        required: Vec<&'static str>,
    }
    fn properties<S: serde::Serializer>((): &(), s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(FIELDS.iter().filter_map(|f| Some((f.key?, property(f)))))
    }
    fn property(f: &Field) -> serde_json::Value {
        let d = f.description;
        match f.kind {
            Kind::Integer => json!({"type": "integer", "description": d}),
            Kind::Status => json!({"enum": ["tracking", "held", "lost", "still"], "description": d}),
            Kind::Number => json!({"type": ["number", "null"], "description": d}),
            Kind::Text => json!({"type": ["string", "null"], "description": d}),
            Kind::Flag => json!({"type": ["boolean", "null"], "description": d}),
            Kind::Numbers => {
                let n = f.columns.len();
                json!({"type": ["array", "null"], "items": {"type": "number"}, "minItems": n, "maxItems": n, "description": d})
            }
        }
    }
    let schema = Schema {
        dialect: "https://json-schema.org/draft/2020-12/schema",
        title: RECORD_SCHEMA_NAME,
        kind: "object",
        properties: (),
        required: FIELDS.iter().filter_map(|f| f.key).collect(),
    };
    // Strings, numbers and maps with string keys: serialising cannot fail.
    serde_json::to_string(&schema).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::FrameRecord;

    #[test]
    fn the_schema_names_every_field_a_record_serializes_to() {
        let schema: serde_json::Value = serde_json::from_str(&record_schema()).unwrap();
        let props: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        let full = FrameRecord {
            pose: Some([0.0; 6]),
            true_pose: Some([0.0; 6]),
            boom: Some([0.0; 3]),
            boom_cmd: Some([0.0; 3]),
            tanker_cmd_mps2: Some([0.0; 3]),
            ..FrameRecord::default()
        };
        let rec = serde_json::to_value(&full).unwrap();
        let mut keys: Vec<&String> = rec.as_object().unwrap().keys().collect();
        let mut props_sorted = props.clone();
        keys.sort();
        props_sorted.sort();
        assert_eq!(keys, props_sorted);
    }
}
