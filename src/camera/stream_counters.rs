//! The transport counters of a streaming camera, one copy at an instant:
//! what every stage and summary reports of the stream's health, whichever
//! source fills it in (today the Aravis camera: `camera::aravis::counters`
//! counts them as they happen).

/// A copy of the counters at one instant, for logs and telemetry; the
/// `camera` object of the `run`, `sim` and `record` summaries, all keys.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct StreamCounters {
    /// Buffers received complete.
    pub completed: u64,
    /// Buffers that arrived incomplete or bad (sum of the three below).
    pub failed: u64,
    pub failed_timeout: u64,
    pub failed_missing_packets: u64,
    pub failed_other: u64,
    /// The stream had no free buffer when a frame began.
    pub underruns: u64,
    /// GVSP packets never received, and packets the camera resent.
    pub missing_packets: u64,
    pub resent_packets: u64,
    /// Gaps in the camera's block ids: frames that never showed up at all.
    pub missing_frame_ids: u64,
    /// Frames replaced in the hand-over before the consumer took them.
    pub dropped_downstream: u64,
    /// Times the camera was lost, and successful (re)connections.
    pub losses: u64,
    pub connects: u64,
}
