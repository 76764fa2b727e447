//! What a finished run reports: the JSON object `sim` and `run` print as
//! their last line (its first seven keys are the README's sample line).

use std::path::PathBuf;

use crate::camera::aravis::counters::CounterSnapshot;
use crate::flightgear::sender::SenderStats;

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
    pub frames_dropped_source: u64,
    pub measurements_dropped: u64,
    pub telemetry_dropped: u64,
    pub latency_ms_p50: f64,
    pub latency_ms_p99: f64,
    pub sender: SenderStats,
    pub telemetry: PathBuf,
    /// The camera's stream counters at the end, where the source has them.
    pub camera: Option<CounterSnapshot>,
    /// What went into `telemetry.mcap`, with `--mcap`.
    pub mcap: Option<McapSummary>,
    /// What the live view published, with `--foxglove`.
    pub live: Option<crate::live::LiveCounts>,
}

/// Messages in `telemetry.mcap`.
#[derive(Debug, Clone, Default)]
pub struct McapSummary {
    pub path: PathBuf,
    /// Telemetry records (as many as CSV rows).
    pub records: u64,
    /// Camera frames written.
    pub images: u64,
    /// Camera frames the writer could not take in time.
    pub images_dropped: u64,
}

impl RunSummary {
    /// One line of JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let camera = self.camera.map_or(String::new(), |c| {
            format!(
                ",\"camera\":{{\"completed\":{},\"failed\":{},\"underruns\":{},\"missing_packets\":{},\"resent_packets\":{},\"dropped_downstream\":{}}}",
                c.completed, c.failed, c.underruns, c.missing_packets, c.resent_packets, c.dropped_downstream
            )
        });
        let mcap = self.mcap.as_ref().map_or(String::new(), |m| {
            format!(
                ",\"mcap\":{{\"path\":{},\"records\":{},\"images\":{},\"images_dropped\":{}}}",
                serde_json::Value::from(m.path.display().to_string()),
                m.records,
                m.images,
                m.images_dropped
            )
        });
        let live = self.live.map_or(String::new(), |l| {
            format!(
                ",\"foxglove\":{{\"port\":{},\"images\":{},\"states\":{},\"dropped\":{}}}",
                l.port, l.images, l.states, l.dropped
            )
        });
        format!(
            "{{\"final_state\":\"{}\",\"docked\":{},\"miss_m\":{:.4},\"frames\":{},\"frames_tracking\":{},\
\"latency_ms_p50\":{:.3},\"latency_ms_p99\":{:.3},\"sim_time_s\":{:.3},\"separation_m\":{:.3},\
\"frames_dropped\":{},\"measurements_dropped\":{},\"telemetry_dropped\":{},\"packets_sent\":{},\"refused\":{}{camera}{mcap}{live}}}",
            self.final_state,
            self.docked,
            self.miss_m,
            self.frames,
            self.frames_tracking,
            self.latency_ms_p50,
            self.latency_ms_p99,
            self.sim_time_s,
            self.separation_m,
            self.frames_dropped_source,
            self.measurements_dropped,
            self.telemetry_dropped,
            self.sender.packets_sent,
            self.sender.refused,
        )
    }
}
