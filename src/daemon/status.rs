//! What the daemon tells the operator and systemd while it runs: READY once
//! the first frame went through the pipeline, the watchdog fed only while
//! frames are measured (so a stalled camera gets the service restarted), and
//! every 5 s a log line and the unit's STATUS.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tracing::info;

use super::stages::StageCounters;
use crate::notify::Notifier;

/// How often the running line is logged and STATUS is set.
const REPORT_EVERY: Duration = Duration::from_secs(5);

/// The figures of one running line, gathered by the loop.
pub(super) struct Progress<'a> {
    pub(super) counters: &'a StageCounters,
    /// Frames the source's hand-over replaced before the vision took them.
    pub(super) frames_dropped: u64,
    pub(super) frames_tracking: u64,
    pub(super) latency_ms_p50: f64,
    pub(super) latency_ms_p99: f64,
    /// The scenario's phase.
    pub(super) phase: &'static str,
}

/// The daemon's reports, to the log and to systemd.
pub(super) struct Status {
    notifier: Notifier,
    /// Mode name for the log and STATUS (`sim`, `run`).
    mode: &'static str,
    ready_sent: bool,
    last_watchdog: Instant,
    last_report: Instant,
    frames_at_report: u64,
}

impl Status {
    pub(super) fn new(mode: &'static str) -> Self {
        let now = Instant::now();
        Self {
            notifier: Notifier::from_env(),
            mode,
            ready_sent: false,
            last_watchdog: now,
            last_report: now,
            frames_at_report: 0,
        }
    }

    /// After each frame the vision handed over: READY the first time, and
    /// the watchdog at the interval systemd asked for.
    pub(super) fn frame_measured(&mut self) {
        if !self.ready_sent {
            self.notifier.ready();
            self.ready_sent = true;
        }
        if let Some(every) = self.notifier.watchdog_interval()
            && self.last_watchdog.elapsed() >= every
        {
            self.notifier.watchdog();
            self.last_watchdog = Instant::now();
        }
    }

    /// Whether [`REPORT_EVERY`] has passed since the last report: the loop
    /// asks at each tick and gathers the figures only then.
    pub(super) fn report_due(&self) -> bool {
        self.last_report.elapsed() >= REPORT_EVERY
    }

    /// The running line (and the GigE stream's health where the source has
    /// it) and STATUS.
    pub(super) fn report(&mut self, p: &Progress<'_>) {
        let since = self.last_report.elapsed();
        let frames_now = p.counters.frames.load(Ordering::Relaxed);
        let fps = (frames_now - self.frames_at_report) as f64 / since.as_secs_f64();
        self.frames_at_report = frames_now;
        self.last_report = Instant::now();
        let state = if p.counters.camera_lost.load(Ordering::Relaxed) { "camera-lost" } else { p.phase };
        info!(
            fps = format!("{fps:.1}"),
            frames = frames_now,
            drops = p.frames_dropped,
            tracking = p.frames_tracking,
            state,
            latency_ms_p50 = format!("{:.2}", p.latency_ms_p50),
            latency_ms_p99 = format!("{:.2}", p.latency_ms_p99),
            "running"
        );
        if let Some(c) = p.counters.camera.lock().ok().and_then(|c| *c) {
            info!(
                completed = c.completed,
                failed = c.failed,
                underruns = c.underruns,
                missing_packets = c.missing_packets,
                resent_packets = c.resent_packets,
                dropped_downstream = c.dropped_downstream,
                "camera"
            );
        }
        self.notifier.status(&format!("mode={} fps={fps:.1} state={state}", self.mode));
    }

    /// The loop has ended; the stages are being stopped.
    pub(super) fn stopping(&self) {
        self.notifier.stopping();
    }
}
