//! What a finished run reports: the JSON object `sim` and `run` print as
//! their last line (its first seven keys are the README's sample line).

use std::path::{Path, PathBuf};

use serde::{Serialize, Serializer};

use crate::camera::StreamCounters;
use crate::flightgear::sender::SenderStats;
use crate::json_line::rounded;

/// What a finished run reports (the JSON last line of `sim`).
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    pub final_state: String,
    pub docked: bool,
    pub miss_m: f64,
    pub sim_time_s: f64,
    pub separation_m: f64,
    pub frames: u64,
    pub frames_tracking: u64,
    /// Frames tracked on a still picture and not flown on (FlightGear's
    /// view only: `None` where the picture is not FlightGear's).
    pub frames_still: Option<u64>,
    pub frames_dropped_source: u64,
    pub measurements_dropped: u64,
    pub telemetry_dropped: u64,
    pub latency_ms_p50: f64,
    pub latency_ms_p99: f64,
    pub sender: SenderStats,
    pub telemetry: PathBuf,
    /// The camera's stream counters at the end, where the source has them.
    pub camera: Option<StreamCounters>,
    /// What went into `telemetry.mcap`, with `--mcap`.
    pub mcap: Option<McapSummary>,
    /// What the live view published, with `--foxglove`.
    pub live: Option<crate::live::LiveCounts>,
}

/// Messages in `telemetry.mcap`: the `mcap` object of the summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct McapSummary {
    #[serde(serialize_with = "path_text")]
    pub path: PathBuf,
    /// Telemetry records (as many as CSV rows).
    pub records: u64,
    /// Camera frames written.
    pub images: u64,
    /// Camera frames the writer could not take in time.
    pub images_dropped: u64,
}

/// A path as the text it prints as (lossy where it is not UTF-8), so a
/// summary always serialises.
fn path_text<S: Serializer>(path: &Path, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&path.display())
}

/// The summary line's shape, keys in print order (the first seven are the
/// README's sample line); figures rounded as printed.
#[derive(Serialize)]
struct SummaryLine<'a> {
    final_state: &'a str,
    docked: bool,
    miss_m: f64,
    frames: u64,
    frames_tracking: u64,
    latency_ms_p50: f64,
    latency_ms_p99: f64,
    sim_time_s: f64,
    separation_m: f64,
    frames_dropped: u64,
    measurements_dropped: u64,
    telemetry_dropped: u64,
    packets_sent: u64,
    refused: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    frames_still: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    camera: Option<StreamCounters>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mcap: Option<&'a McapSummary>,
    #[serde(rename = "foxglove", skip_serializing_if = "Option::is_none")]
    live: Option<crate::live::LiveCounts>,
}

impl RunSummary {
    /// One line of JSON.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string(&SummaryLine {
            final_state: &self.final_state,
            docked: self.docked,
            miss_m: rounded(self.miss_m, 4),
            frames: self.frames,
            frames_tracking: self.frames_tracking,
            latency_ms_p50: rounded(self.latency_ms_p50, 3),
            latency_ms_p99: rounded(self.latency_ms_p99, 3),
            sim_time_s: rounded(self.sim_time_s, 3),
            separation_m: rounded(self.separation_m, 3),
            frames_dropped: self.frames_dropped_source,
            measurements_dropped: self.measurements_dropped,
            telemetry_dropped: self.telemetry_dropped,
            packets_sent: self.sender.packets_sent,
            refused: self.sender.refused,
            frames_still: self.frames_still,
            camera: self.camera,
            mcap: self.mcap.as_ref(),
            live: self.live,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_starts_with_the_readme_keys_and_nests_the_optional_parts() {
        let s = RunSummary {
            final_state: "contact".into(),
            miss_m: 0.124_83,
            camera: Some(StreamCounters { completed: 5, ..StreamCounters::default() }),
            mcap: Some(McapSummary {
                path: "out/telemetry.mcap".into(),
                records: 3,
                ..McapSummary::default()
            }),
            ..RunSummary::default()
        };
        let line = s.to_json().unwrap();
        assert!(
            line.starts_with(r#"{"final_state":"contact","docked":false,"miss_m":0.1248,"frames":0,"#),
            "{line}"
        );
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["camera"]["completed"], 5, "{line}");
        assert_eq!(v["mcap"]["path"], "out/telemetry.mcap", "{line}");
        assert!(v.get("foxglove").is_none(), "{line}");
    }
}
