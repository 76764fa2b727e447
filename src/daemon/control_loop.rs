//! The control side's per-frame work: each measurement from the vision is
//! turned into a command at once (the frame-to-command latency ends here),
//! scored against the truth it was rendered from where there is one, and
//! written out as one telemetry record. On FlightGear's view a measurement
//! of a picture that has stopped following the scene sent is not flown on
//! ([`super::still_picture`]).

use std::collections::VecDeque;
use std::sync::mpsc::{SyncSender, TrySendError};

use nalgebra::{Isometry3, Point3};

use super::FrameInput;
use super::latency::LatencyHistogram;
use super::stages::VisionOut;
use super::still_picture::{Change, StillPictureWatch};
use crate::calibration::Pinhole;
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::world::ControlWorld;
use crate::live::LiveState;
use crate::synthetic::world_view::CameraTruth;
use crate::telemetry::FrameRecord;
use crate::vision::{MarkerLayout, TrackStatus};

/// The telemetry's status of a frame tracked on a still picture.
pub(super) const STILL_STATUS: &str = "still";

/// A pose as the telemetry's six numbers: translation (m), Rodrigues vector (rad).
fn pose_row(p: &Isometry3<f64>) -> [f64; 6] {
    let (t, r) = (p.translation.vector, crate::vision::pose::rodrigues(p));
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// The control side's per-frame bookkeeping.
pub(super) struct ControlLoop {
    /// Recent truths by simulation time, to score each frame against the
    /// truth it was rendered from.
    truth_history: VecDeque<CameraTruth>,
    latencies: LatencyHistogram,
    pub(super) frames_tracking: u64,
    /// Measurements control took from the hand-over.
    pub(super) measurements_seen: u64,
    pub(super) telemetry_dropped: u64,
    k: Pinhole,
    layout: MarkerLayout,
    /// Control flies on the true pose (`control.pose_source = "true"`).
    pub(super) use_truth: bool,
    /// The world is held still at its start: measured, never commanded.
    pub(super) hold: bool,
    clock: FrameClock,
    /// The live view's state hand-over (`--foxglove`).
    live: Option<crate::live::StateTap>,
    /// The camera's mount, for the live view's 3D panel.
    tanker_from_cam: Isometry3<f64>,
    /// On FlightGear's view: whether its picture still moves with the scene.
    pub(super) still: Option<StillPictureWatch>,
}

/// What world time a frame shows.
#[derive(Debug, Clone, Copy)]
pub(super) enum FrameClock {
    /// The synthetic camera stamps each frame with the simulation time it
    /// shows (exact truth per frame).
    Simulated,
    /// The frame shows the world of `latency_s` before its arrival, as
    /// FlightGear's window does.
    Delayed { latency_s: f64 },
    /// A camera of unknown latency: timed by arrival, no truth attached.
    Arrival,
}

impl FrameClock {
    /// The clock of the frames `input` gives.
    pub(super) fn of(input: &FrameInput) -> Self {
        match input {
            FrameInput::SyntheticWorld { .. } => FrameClock::Simulated,
            FrameInput::External(_) => FrameClock::Arrival,
            FrameInput::FlightGear(d) => FrameClock::Delayed { latency_s: d.latency_s },
        }
    }
}

impl ControlLoop {
    /// `k` and `layout`: the pinhole the poses are measured in and the LEDs,
    /// for scoring a pose against the truth in pixels; `live`: the live
    /// view's state hand-over (`--foxglove`).
    pub(super) fn new(
        k: Pinhole,
        layout: MarkerLayout,
        use_truth: bool,
        hold: bool,
        clock: FrameClock,
        tanker_from_cam: Isometry3<f64>,
        live: Option<crate::live::StateTap>,
    ) -> Self {
        Self {
            truth_history: VecDeque::new(),
            latencies: LatencyHistogram::default(),
            frames_tracking: 0,
            measurements_seen: 0,
            telemetry_dropped: 0,
            k,
            layout,
            use_truth,
            hold,
            clock,
            live,
            tanker_from_cam,
            still: matches!(clock, FrameClock::Delayed { .. }).then(StillPictureWatch::default),
        }
    }

    pub(super) fn remember_truth(&mut self, t: CameraTruth) {
        self.truth_history.push_back(t);
        while self.truth_history.len() > 512 {
            self.truth_history.pop_front();
        }
    }

    /// When the world a frame shows was current (`now_s`: the world's time
    /// as the measurement arrives), and the truth of that time if known.
    fn shown_at(&self, stamp_ns: u64, now_s: f64) -> (f64, Option<CameraTruth>) {
        match self.clock {
            FrameClock::Simulated => {
                let t_s = stamp_ns as f64 * 1e-9;
                let truth = self.truth_history.iter().rev().find(|c| (c.t_s - t_s).abs() < 1e-6).copied();
                (truth.map_or(now_s, |t| t.t_s), truth)
            }
            FrameClock::Delayed { latency_s } => {
                let t_s = now_s - latency_s;
                // The world step nearest to that time.
                let truth = self
                    .truth_history
                    .iter()
                    .min_by(|a, b| (a.t_s - t_s).abs().total_cmp(&(b.t_s - t_s).abs()))
                    .copied();
                (t_s, truth)
            }
            FrameClock::Arrival => (now_s, None),
        }
    }

    pub(super) fn on_measurement(
        &mut self,
        world: &mut ControlWorld,
        out: &VisionOut,
        tele: &SyncSender<LiveState>,
    ) {
        self.measurements_seen += 1;
        let (shown_s, truth) = self.shown_at(out.stamp_ns, world.t_s());
        let still = self.watch_still(shown_s, out, truth.as_ref());
        let measurement = match (out.status, out.cam_from_rcv) {
            (TrackStatus::Tracking, Some(p)) if !still => {
                Some(RelativePoseMeasurement { t_s: shown_s, receptacle_in_cam_m: p.translation.vector })
            }
            _ => None,
        };
        if measurement.is_some() {
            self.frames_tracking += 1;
        }
        if !self.use_truth && !self.hold {
            world.command(measurement);
        }
        let latency_ms = out.received_at.elapsed().as_secs_f64() * 1e3;
        self.latencies.record(latency_ms);

        let boom = world.boom_pose();
        let marker_error_px = match (truth, out.cam_from_rcv) {
            (Some(t), Some(p)) => Some(self.reprojection_gap_px(&t.cam_from_rcv, &p)),
            _ => None,
        };
        let why = out.no_lock_reason();
        let record = FrameRecord {
            frame: out.seq,
            stamp_ns: out.stamp_ns,
            status: if still { STILL_STATUS } else { out.status.as_str() }.to_string(),
            markers: out.markers as u32,
            pose: out.cam_from_rcv.as_ref().map(pose_row),
            true_pose: truth.as_ref().map(|t| pose_row(&t.cam_from_rcv)),
            marker_error_px,
            t_s: Some(world.t_s()),
            latency_ms: Some(latency_ms),
            vision_ms: Some(out.vision_ms),
            scenario: Some(world.scenario().phase().name().to_string()),
            distance_m: Some(world.truth().receptacle_m.norm()),
            boom: Some([boom.elevation_rad.to_degrees(), boom.azimuth_rad.to_degrees(), boom.extension_m]),
            boom_cmd: Some({
                let c = world.boom_command();
                [c.elevation_rad.to_degrees(), c.azimuth_rad.to_degrees(), c.extension_m]
            }),
            contact: Some(world.scenario().phase() == crate::control::scenario::Phase::Contact),
            queue_ms: Some(out.queue_ms),
            tanker_cmd_mps2: Some(world.tanker_command_mps2().into()),
            frame_age_ms: crate::camera::exposure_age_ms(out.stamp_ns, out.received_at),
            occluded: u32::try_from(out.occluded).unwrap_or(u32::MAX),
            rms_px: Some(out.rms_px).filter(|r| r.is_finite()),
            blobs: u32::try_from(out.blobs).unwrap_or(u32::MAX),
            acquire_leds: why.acquire_leds.map(|n| u32::try_from(n).unwrap_or(u32::MAX)),
            acquire_rms_px: why.acquire_rms_px,
            confirming: why.confirming,
        };
        if let Some(e) = &out.error {
            tracing::debug!(frame_seq = out.seq, err = %e, "frame not measured");
        }
        let state = LiveState {
            record,
            received_at: out.received_at,
            measured: out.cam_from_rcv,
            truth: truth.map(|t| t.cam_from_rcv),
            tanker_from_cam: self.tanker_from_cam,
            tip_m: world.truth().tip_m,
        };
        if let Some(live) = &self.live {
            live.offer(state.clone());
        }
        match tele.try_send(state) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => self.telemetry_dropped += 1,
        }
    }

    /// Feeds a tracked frame to the still-picture watch (on FlightGear's
    /// view), says what changed, and whether its picture is still.
    fn watch_still(&mut self, shown_s: f64, out: &VisionOut, truth: Option<&CameraTruth>) -> bool {
        let (Some(w), TrackStatus::Tracking, Some(p), Some(t)) =
            (self.still.as_mut(), out.status, out.cam_from_rcv, truth)
        else {
            return false;
        };
        match w.observe(shown_s, p.translation.vector, t.cam_from_rcv.translation.vector) {
            Change::Stopped(s) => tracing::warn!(
                still_for_s = format_args!("{:.2}", s.for_s),
                sent_moved_m = format_args!("{:.2}", s.sent_moved_m),
                measured_moved_m = format_args!("{:.3}", s.measured_moved_m),
                "FlightGear's picture has stopped following the scene it is sent (a frozen window, or a \
                 camera filming something else); its measurements are not flown on until it moves"
            ),
            Change::Moves { still_for_s } => tracing::info!(
                still_for_s = format_args!("{still_for_s:.2}"),
                "FlightGear's picture moves with the scene again"
            ),
            Change::None => {}
        }
        w.is_still()
    }

    /// Mean distance between the LEDs projected with the measured pose and
    /// with the true pose, pixels (the report's fig. 11 column).
    fn reprojection_gap_px(&self, truth: &Isometry3<f64>, measured: &Isometry3<f64>) -> f64 {
        let mut sum = 0.0;
        let mut n = 0;
        for led in &self.layout.leds_m {
            let p: Point3<f64> = *led;
            if let (Some(a), Some(b)) = (self.k.project(&(truth * p)), self.k.project(&(measured * p))) {
                sum += (a - b).norm();
                n += 1;
            }
        }
        if n == 0 { f64::NAN } else { sum / f64::from(n) }
    }

    /// Lets go of the live view's state hand-over, so its server can finish.
    pub(super) fn close_live(&mut self) {
        self.live = None;
    }

    pub(super) fn latency_percentiles(&self) -> (f64, f64) {
        (self.latencies.quantile_ms(0.5), self.latencies.quantile_ms(0.99))
    }
}
