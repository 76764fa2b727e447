//! The operator's live view: a Foxglove WebSocket server (protocol
//! `foxglove.websocket.v1`) fed while the loop runs (`--foxglove`), and the
//! same channels recorded with the telemetry records into `telemetry.mcap`
//! (`--mcap`, [`mcap_log`]).
//!
//! ```text
//!  vision thread ──try_send LiveImage (at --foxglove-image-rate)──┐
//!                                                                  ├─▶ live thread ──▶ foxglove server (own runtime)
//!  control loop ──try_send LiveState (every measurement)──────────┘    (JPEG, messages)    per-client backlog, oldest dropped
//! ```
//!
//! Publishing must never slow the loop, so the loop only offers: both
//! hand-overs are bounded `sync_channel`s fed with `try_send`, and a full
//! one drops the sample and counts it ([`LiveCounts::dropped`], the
//! `foxglove` object of the run summary). Everything that costs time — the
//! JPEG encoding, the protobuf and JSON encoding, the sockets — happens on
//! the live thread and on the server's own tokio runtime. A client that
//! reads slowly or not at all costs the server's backlog of
//! [`CLIENT_BACKLOG`] messages (the oldest are dropped), never the loop.
//!
//! The channels and their frames are listed in `docs/foxglove.md`. The
//! parts: [`messages`] (our measurements as the `foxglove.*` messages),
//! [`jpeg`] (the frame as JPEG through OpenCV), [`server`] (the thread) and
//! [`mcap_log`] (the file).

pub mod jpeg;
pub mod mcap_log;
pub mod messages;
pub mod server;
pub mod topics;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point2, Vector3};

use crate::camera::Frame;
use crate::telemetry::FrameRecord;
use crate::vision::TrackStatus;

pub use server::{LiveServer, LiveServerError};

/// Messages the server keeps per client before it drops the oldest: at
/// the default rates (10 images, 30 states a second, each state four
/// messages) about 2 s of the view, and at most `CLIENT_BACKLOG` JPEGs
/// (about 60 kB each for the synthetic camera) for a client that never reads.
pub const CLIENT_BACKLOG: usize = 256;
/// Images the live thread may lag behind the vision (then they are dropped).
const IMAGE_QUEUE: usize = 2;
/// Control states the live thread may lag behind the loop (about 2 s).
const STATE_QUEUE: usize = 64;

/// Where the server listens and how often it shows the camera image.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    pub host: String,
    pub port: u16,
    /// Camera images a second sent to clients (annotations go with them).
    pub image_rate_hz: f64,
    /// JPEG quality, 1-100.
    pub jpeg_quality: i32,
}

/// The default image rate: 10 Hz, a third of the camera's 30 frames/s, so
/// that the JPEG encoding takes little of a 2-core rig.
pub const DEFAULT_IMAGE_RATE_HZ: f64 = 10.0;

impl LiveOptions {
    /// Options for `addr` at the default image rate.
    #[must_use]
    pub fn new(host: String, port: u16) -> Self {
        Self { host, port, image_rate_hz: DEFAULT_IMAGE_RATE_HZ, jpeg_quality: 80 }
    }
}

/// Parses `--foxglove [HOST:]PORT`: a bare port listens on loopback
/// (127.0.0.1) only; `0.0.0.0:PORT` or `[::]:PORT` opens it to the network.
pub fn parse_listen(s: &str) -> Result<(String, u16), String> {
    let (host, port) = match s.rsplit_once(':') {
        Some((h, p)) => (h.trim_start_matches('[').trim_end_matches(']'), p),
        None => ("127.0.0.1", s),
    };
    if host.is_empty() {
        return Err(format!("{s:?}: the host before ':' is empty"));
    }
    let port: u16 = port.parse().map_err(|_| format!("{s:?}: {port:?} is not a port number (0-65535)"))?;
    Ok((host.to_string(), port))
}

/// What the live thread has done: the `foxglove` object of a summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LiveCounts {
    /// Camera images published.
    pub images: u64,
    /// Control states published.
    pub states: u64,
    /// Images and states the loop dropped because the live thread lagged.
    pub dropped: u64,
    /// The port the server listened on (the one asked for, or the one the
    /// system chose for port 0).
    pub port: u16,
}

/// One camera image and what the vision found in it, in the frame's pixels.
#[derive(Debug, Clone)]
pub struct LiveImage {
    /// The frame (BGR, or a Bayer/mono frame the live thread demosaics).
    pub frame: Frame,
    pub status: TrackStatus,
    pub markers: usize,
    pub rms_px: f64,
    /// The detected marker points the pose used, raw (distorted) pixels.
    pub detected_px: Vec<Point2<f64>>,
    /// The LEDs reprojected with the measured pose, raw pixels.
    pub reprojected_px: Vec<Point2<f64>>,
    /// The saliency region: x, y, width, height, pixels.
    pub roi: Option<[i32; 4]>,
    /// What the vision was told hides LEDs in this frame (the boom), in
    /// the measuring camera's frame; empty when it was told nothing.
    pub occluders: Vec<crate::vision::occluder::Occluder>,
}

/// One control step: the telemetry record and the geometry for the 3D view.
#[derive(Debug, Clone)]
pub struct LiveState {
    pub record: FrameRecord,
    /// When the frame behind the record arrived (the messages' log time).
    pub received_at: Instant,
    /// Measured and true `cam_from_rcv` (camera optical frame).
    pub measured: Option<Isometry3<f64>>,
    pub truth: Option<Isometry3<f64>>,
    /// The camera's mount on the tanker (tanker body frame: x fwd, y right, z down).
    pub tanker_from_cam: Isometry3<f64>,
    /// The boom tip in the tanker frame, m.
    pub tip_m: Vector3<f64>,
}

/// The vision thread's end: offers an image at most every `every`.
#[derive(Debug)]
pub struct ImageTap {
    tx: SyncSender<LiveImage>,
    every: Duration,
    next_at: Option<Instant>,
    dropped: Arc<AtomicU64>,
}

impl ImageTap {
    /// Whether a frame arriving `at` is due.
    pub fn due(&mut self, at: Instant) -> bool {
        due_at(&mut self.next_at, self.every, at)
    }

    /// Offers one image; a full queue drops it (counted).
    pub fn offer(&self, image: LiveImage) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.tx.try_send(image) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Whether a frame arriving `at` is due at one every `every`: the next is
/// due `every` after this one was, not after it came, so frames 33 ms apart
/// at a 100 ms rate give 10 a second rather than every fourth (7.5); a
/// schedule fallen behind by more than `every` starts again from `at`.
pub(crate) fn due_at(next_at: &mut Option<Instant>, every: Duration, at: Instant) -> bool {
    if next_at.is_some_and(|n| at < n) {
        return false;
    }
    *next_at = Some(match *next_at {
        Some(n) if at < n + every => n + every,
        _ => at + every,
    });
    true
}

/// The control loop's end: offers every state.
#[derive(Debug, Clone)]
pub struct StateTap {
    tx: SyncSender<LiveState>,
    dropped: Arc<AtomicU64>,
}

impl StateTap {
    /// Offers one state; a full queue drops it (counted).
    pub fn offer(&self, state: LiveState) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.tx.try_send(state) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_port_listens_on_loopback() {
        assert_eq!(parse_listen("8765"), Ok(("127.0.0.1".into(), 8765)));
        assert_eq!(parse_listen("0.0.0.0:9000"), Ok(("0.0.0.0".into(), 9000)));
        assert_eq!(parse_listen("[::1]:9000"), Ok(("::1".into(), 9000)));
        assert!(parse_listen("host:").is_err());
        assert!(parse_listen(":80").is_err());
        assert!(parse_listen("70000").is_err());
    }

    #[test]
    fn the_image_tap_keeps_its_rate() {
        let (tx, _rx) = std::sync::mpsc::sync_channel(1);
        let mut tap =
            ImageTap { tx, every: Duration::from_millis(100), next_at: None, dropped: Arc::default() };
        let t0 = Instant::now();
        let due: Vec<bool> = (0..10).map(|i| tap.due(t0 + Duration::from_millis(i * 33))).collect();
        // Frames at 0, 33, ..., 297 ms: due at 0, 132 and 231 ms (the
        // first at or after 0, 100 and 200 ms).
        assert_eq!(due, [true, false, false, false, true, false, false, true, false, false]);
        // 30 frames a second for 10 s give 100 at 10 Hz.
        let mut tap = ImageTap {
            tx: tap.tx,
            every: Duration::from_millis(100),
            next_at: None,
            dropped: Arc::default(),
        };
        let n = (0..300).filter(|i| tap.due(t0 + Duration::from_micros(i * 33_333))).count();
        assert_eq!(n, 100);
    }
}
