//! One row of the replay's CSV. Its columns are listed once, in
//! [`COLUMNS`]: the header is that list, and a row writes one cell per
//! entry in the same order, empty where the frame has no value.

use crate::daemon::stages::VisionOut;
use crate::vision::TrackStatus;
use crate::vision::pose::rodrigues;

/// The columns, in order.
pub const COLUMNS: [&str; 18] = [
    "frame",
    "stamp_ns",
    "status",
    "markers",
    "tx",
    "ty",
    "tz",
    "rx",
    "ry",
    "rz",
    "rms_px",
    "blobs",
    "full_frame",
    "acquire_leds",
    "acquire_rms_px",
    "confirming",
    "occluded",
    "error",
];

/// The header line.
#[must_use]
pub fn header() -> String {
    COLUMNS.join(",")
}

/// One frame's (or one source fault's) values.
#[derive(Debug, Default)]
pub(super) struct Row {
    frame: u64,
    stamp_ns: Option<u64>,
    status: &'static str,
    markers: usize,
    /// Translation (m) and Rodrigues vector (rad) of `cam_from_rcv`.
    pose: Option<[f64; 6]>,
    rms_px: Option<f64>,
    blobs: Option<usize>,
    full_frame: Option<bool>,
    /// Before a lock: the most LEDs an acquisition seed matched, and the
    /// smallest residual reached, px.
    acquire_leds: Option<usize>,
    acquire_rms_px: Option<f64>,
    confirming: Option<u32>,
    /// LED candidates taken as cut by the boom the recording told of.
    occluded: Option<usize>,
    error: Option<String>,
}

impl Row {
    /// A source that gave no frame (the `frame` is the row's index).
    pub(super) fn fault(frame: u64, stamp_ns: Option<u64>, error: String) -> Self {
        Self { frame, stamp_ns, status: TrackStatus::Lost.as_str(), error: Some(error), ..Self::default() }
    }

    /// A frame the vision measured, or could not.
    pub(super) fn measured(m: &VisionOut) -> Self {
        if let Some(e) = &m.error {
            return Self::fault(m.seq, Some(m.stamp_ns), e.to_string());
        }
        let why = m.no_lock_reason();
        Self {
            frame: m.seq,
            stamp_ns: Some(m.stamp_ns),
            status: m.status.as_str(),
            markers: m.markers,
            pose: m.cam_from_rcv.map(|p| {
                let (t, r) = (p.translation.vector, rodrigues(&p));
                [t.x, t.y, t.z, r.x, r.y, r.z]
            }),
            rms_px: Some(m.rms_px),
            blobs: Some(m.blobs),
            full_frame: Some(m.full_frame),
            acquire_leds: why.acquire_leds,
            acquire_rms_px: why.acquire_rms_px,
            confirming: why.confirming,
            occluded: Some(m.occluded),
            error: None,
        }
    }

    /// The CSV line, one cell per [`COLUMNS`] entry.
    pub(super) fn to_csv(&self) -> String {
        let opt = |v: Option<String>| v.unwrap_or_default();
        let mut cells = vec![
            self.frame.to_string(),
            opt(self.stamp_ns.map(|s| s.to_string())),
            self.status.to_string(),
            self.markers.to_string(),
        ];
        match self.pose {
            Some(p) => cells.extend(p.iter().map(|v| format!("{v:.6}"))),
            None => cells.extend(std::iter::repeat_n(String::new(), 6)),
        }
        cells.extend([
            opt(self.rms_px.map(|r| format!("{r:.4}"))),
            opt(self.blobs.map(|b| b.to_string())),
            opt(self.full_frame.map(|f| u8::from(f).to_string())),
            opt(self.acquire_leds.map(|n| n.to_string())),
            opt(self.acquire_rms_px.map(|r| format!("{r:.4}"))),
            opt(self.confirming.map(|c| c.to_string())),
            opt(self.occluded.map(|n| n.to_string())),
            opt(self.error.as_deref().map(csv_escape)),
        ]);
        debug_assert_eq!(cells.len(), COLUMNS.len());
        cells.join(",")
    }
}

/// A free-text cell: quoted, quotes doubled, on one line.
fn csv_escape(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
}
