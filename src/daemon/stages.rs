//! The two threads every mode shares: the source thread pulls frames from a
//! [`FrameSource`] into a [`Latest`] hand-over, and the vision thread measures
//! each frame and passes the result to a [`VisionSink`].
//!
//! `sim`, `run` and `replay` differ only in the policy at each hand-over, so
//! they run the same two stage functions:
//! - a live source ([`Feed::Live`]: the camera, the synthetic world,
//!   FlightGear's window) hands over the latest frame only, counting replaced
//!   frames as drops, and a fault is a lost camera, retried with backoff;
//! - a file source ([`Feed::File`]: `aar-hil replay`) hands over every frame,
//!   the source waiting for the vision, and each fault goes on in order (the
//!   replay writes a row for it).
//!
//! Behind the vision, a `watch` keeps only the latest measurement for control
//! (a stale one is worthless to a controller) and a bounded channel that
//! blocks gives the replay's writer every one.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use crate::camera::defects::{DefectError, DefectMap};
use crate::camera::latest::{Handover, Latest};
use crate::camera::{Frame, FrameSource, PixelFormat, SourceFault, StreamCounters};
use crate::stage::Stage;
use crate::vision::occluder::Occluder;
use crate::vision::{Measurement, Pipeline, TrackStatus, VisionError};

/// Frames a file source may read ahead of the vision: decoding the next ones
/// overlaps with measuring this one (8 frames of 700x540 BGR are 9 MB).
const FILE_READ_AHEAD: usize = 8;

/// How frames and faults cross from the source to the vision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feed {
    /// Latest frame only (replacements counted as drops); a fault is a lost
    /// camera, retried after a backoff of 0.1 s doubling to 2 s.
    Live,
    /// Every frame, the source waiting for the vision; faults are passed on
    /// in order and the source is asked again at once.
    File,
}

impl Feed {
    /// The hand-over this feed needs.
    #[must_use]
    fn handover(self) -> Latest {
        match self {
            Feed::Live => Latest::default(),
            Feed::File => Latest::lossless(FILE_READ_AHEAD),
        }
    }
}

/// Counts shared between the stages and whoever reports on them.
#[derive(Default)]
pub struct StageCounters {
    /// Frames the vision measured (or failed to).
    pub frames: AtomicU64,
    /// Measurements the vision handed over (a latest-only consumer may see
    /// fewer).
    pub measurements: AtomicU64,
    pub camera_lost: AtomicBool,
    /// The source's own counters (GigE stream health), refreshed per frame.
    pub camera: Mutex<Option<StreamCounters>>,
}

/// Runs `source` on a thread of its own until it ends, `stop` fires or the
/// consumer hangs up (closes the hand-over); closes the hand-over when done.
/// Returns the hand-over `feed` needs, for the vision to take frames from.
pub fn spawn_source(
    mut source: Box<dyn FrameSource>,
    feed: Feed,
    stop: CancellationToken,
    counters: Arc<StageCounters>,
) -> std::io::Result<(Arc<Latest>, Stage<()>)> {
    let frames = Arc::new(feed.handover());
    let handover = frames.clone();
    let thread = crate::stage::spawn("source", move || {
        info!(source = source.describe(), "source started");
        let mut backoff = Duration::from_millis(100);
        while !stop.is_cancelled() {
            match source.next_frame() {
                Ok(Some(frame)) => {
                    backoff = Duration::from_millis(100);
                    counters.camera_lost.store(false, Ordering::Relaxed);
                    if let Some(c) = source.counters()
                        && let Ok(mut slot) = counters.camera.lock()
                    {
                        *slot = Some(c);
                    }
                    if !frames.publish(frame) {
                        break; // the consumer hung up
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    // A camera fault is a state, not the end: report it, retry.
                    counters.camera_lost.store(true, Ordering::Relaxed);
                    frames.report_lost(e);
                    if feed == Feed::Live {
                        std::thread::sleep(backoff);
                        backoff = (backoff * 2).min(Duration::from_secs(2));
                    }
                }
            }
        }
        frames.close();
    })?;
    Ok((handover, thread))
}

/// One processed frame, handed from the vision thread on.
#[derive(Debug, Clone)]
pub struct VisionOut {
    pub seq: u64,
    pub stamp_ns: u64,
    pub received_at: Instant,
    /// Arrival to the start of its vision (the wait in the hand-over), ms.
    pub queue_ms: f64,
    pub vision_ms: f64,
    pub status: TrackStatus,
    pub markers: usize,
    pub cam_from_rcv: Option<Isometry3<f64>>,
    /// RMS reprojection error of the pose, px (NaN without one).
    pub rms_px: f64,
    /// LED candidates found.
    pub blobs: usize,
    /// Whether the whole frame was searched.
    pub full_frame: bool,
    /// Before the first lock: the most LEDs an acquisition seed matched and
    /// the smallest residual reached, px (why it did not lock).
    pub acquire_matched: usize,
    pub acquire_rms_px: Option<f64>,
    /// A first lock being confirmed: the frames it has been found in so far
    /// (the measurement's `confirming`), 0 otherwise.
    pub confirming: u32,
    /// Blobs taken as cut by the boom and trusted less.
    pub occluded: usize,
    /// Why the frame was not measured (wrong size, undecodable), if so;
    /// shared, so the result can go to several consumers.
    pub error: Option<Arc<FrameFault>>,
}

/// Why a frame has no lock, as the telemetry and the replay's rows report
/// it: the best acquisition's LEDs and residual (empty while tracking), the
/// frames a first lock has been confirmed in (empty when none is).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NoLockReason {
    pub acquire_leds: Option<usize>,
    pub acquire_rms_px: Option<f64>,
    pub confirming: Option<u32>,
}

impl VisionOut {
    /// Why this frame has no lock ([`NoLockReason`]).
    #[must_use]
    pub fn no_lock_reason(&self) -> NoLockReason {
        let locked = self.status == TrackStatus::Tracking;
        NoLockReason {
            acquire_leds: (!locked).then_some(self.acquire_matched),
            acquire_rms_px: self.acquire_rms_px.filter(|_| !locked),
            confirming: Some(self.confirming).filter(|&c| c > 0),
        }
    }
}

/// Why one frame was not measured; the vision goes on with the next.
#[derive(Debug, thiserror::Error)]
pub enum FrameFault {
    /// The pipeline refused it (a size or pixel format other than the
    /// camera model's) or failed on it.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// A Bayer or mono frame could not be converted to BGR.
    #[error(transparent)]
    Demosaic(#[from] crate::camera::CameraError),
    /// The defect map is for frames of another size or format.
    #[error(transparent)]
    Defects(#[from] DefectError),
}

/// What a lossless consumer of the vision receives, in source order.
#[derive(Debug)]
pub enum VisionEvent {
    Measured(VisionOut),
    /// The source failed instead of giving a frame, for this reason.
    SourceFault(SourceFault),
}

/// Where the vision thread's results go. Each call returns false when
/// nobody listens any more, which ends the vision thread.
pub trait VisionSink: Send + 'static {
    fn measured(&mut self, out: VisionOut) -> bool;
    fn source_fault(&mut self, fault: SourceFault) -> bool;
}

/// Control's side: the latest measurement only; a fault is a lost camera
/// (control keeps flying on its last state).
impl VisionSink for watch::Sender<Option<VisionOut>> {
    fn measured(&mut self, out: VisionOut) -> bool {
        self.send(Some(out)).is_ok()
    }

    fn source_fault(&mut self, fault: SourceFault) -> bool {
        warn!(reason = %fault, "camera-lost: no frames; FlightGear keeps the last state");
        true
    }
}

/// A writer's side: every result and fault, waiting while the channel is full.
impl VisionSink for SyncSender<VisionEvent> {
    fn measured(&mut self, out: VisionOut) -> bool {
        self.send(VisionEvent::Measured(out)).is_ok()
    }

    fn source_fault(&mut self, fault: SourceFault) -> bool {
        self.send(VisionEvent::SourceFault(fault)).is_ok()
    }
}

/// Debug PNGs (saliency, LED mask, overlay with the detected and
/// reprojected LEDs) of some frames.
#[derive(Debug, Clone)]
pub struct DebugImages {
    pub dir: PathBuf,
    /// How many frames get them.
    pub frames: u64,
    /// One hand-over (frames and faults, counted from the first) in this
    /// many: 1 for the first `frames`, 30 for one a second at 30 fps.
    pub every: u64,
}

/// A copy of every measured frame, with what the vision found in it, for a
/// recorder on another thread. Offered with `try_send`, so a slow recorder
/// costs frames of the recording (counted in `dropped`), never time in the
/// vision.
#[derive(Debug, Clone)]
pub struct FrameTap {
    pub tx: SyncSender<crate::live::LiveImage>,
    pub dropped: Arc<AtomicU64>,
}

/// Where the vision learns what hides LEDs in a frame.
pub enum OccluderFeed {
    /// As control last published it (a live run on FlightGear's view).
    Latest(watch::Receiver<Vec<Occluder>>),
    /// As a recording says each frame was told, by the replay's frame id
    /// (`crate::replay::recorded_occluders`); a frame beyond them is told
    /// nothing.
    Recorded(Arc<[Vec<Occluder>]>),
}

/// The vision thread's work: the pipeline and what else to do per frame.
pub struct VisionStage {
    /// The pipeline; frames not of its camera's size are refused before
    /// demosaicing, so they cost nothing but their error.
    pub pipeline: Pipeline,
    pub debug: Option<DebugImages>,
    pub tap: Option<FrameTap>,
    /// The live view's images (`--foxglove`), offered at its rate.
    pub live: Option<crate::live::ImageTap>,
    /// What hides LEDs (the boom FlightGear draws), told to the pipeline
    /// before each frame.
    pub occluders: Option<OccluderFeed>,
    /// The camera's hot sites (`[camera] defect_map`), replaced in each
    /// frame before it is demosaiced and measured.
    pub defects: Option<Arc<DefectMap>>,
    /// The raw frame's corrected copy and the demosaiced frame's bytes,
    /// kept from frame to frame: megabyte-sized buffers made afresh for
    /// every frame cost their page faults each time (`docs/defect-map.md`,
    /// "What it costs").
    corrected_raw: Vec<u8>,
    bgr: Option<Arc<[u8]>>,
}

impl VisionStage {
    #[must_use]
    pub fn new(pipeline: Pipeline) -> Self {
        Self {
            pipeline,
            debug: None,
            tap: None,
            live: None,
            occluders: None,
            defects: None,
            corrected_raw: Vec::new(),
            bgr: None,
        }
    }

    /// Measures one frame (its hot sites replaced, then Bayer and mono
    /// frames demosaiced); the BGR frame is returned when it had to be made,
    /// for the debug images.
    fn measure(&mut self, frame: &Frame) -> Result<(Measurement, Option<Frame>), FrameFault> {
        self.pipeline.check_frame_size(frame)?;
        match self.occluders.as_mut() {
            Some(OccluderFeed::Latest(rx)) => self.pipeline.set_occluders(&rx.borrow_and_update()),
            Some(OccluderFeed::Recorded(per_frame)) => {
                let told = usize::try_from(frame.seq).ok().and_then(|i| per_frame.get(i));
                self.pipeline.set_occluders(told.map_or(&[], Vec::as_slice));
            }
            None => {}
        }
        let bgr = match (&self.defects, frame.format) {
            (None, PixelFormat::Bgr8) => return Ok((self.pipeline.process(frame)?, None)),
            (Some(map), PixelFormat::Bgr8) => {
                let corrected = map.correct(frame)?;
                return Ok((self.pipeline.process(&corrected)?, Some(corrected)));
            }
            (None, _) => crate::camera::bayer::to_bgr_reusing(frame, &frame.data, &mut self.bgr)?,
            (Some(map), _) => {
                map.check(frame)?;
                self.corrected_raw.clear();
                self.corrected_raw.extend_from_slice(&frame.data);
                map.correct_in_place(&mut self.corrected_raw);
                crate::camera::bayer::to_bgr_reusing(frame, &self.corrected_raw, &mut self.bgr)?
            }
        };
        let m = self.pipeline.process(&bgr)?;
        Ok((m, Some(bgr)))
    }
}

/// Runs the vision on a thread of its own until `frames` closes or `sink`
/// stops listening; then closes `frames`, so a source waiting to hand over
/// (a lossless feed) is released. Ends with an error only when a debug image
/// cannot be written.
pub fn spawn_vision(
    mut stage: VisionStage,
    frames: Arc<Latest>,
    mut sink: impl VisionSink,
    counters: Arc<StageCounters>,
) -> std::io::Result<Stage<Result<(), VisionError>>> {
    crate::stage::spawn("vision", move || {
        // OpenCV's own thread pool would split each small per-frame call
        // across the cores the source (the synthetic renderer, Aravis) and
        // control run on; one thread keeps the vision's time steady.
        if let Err(e) = opencv::core::set_num_threads(1) {
            warn!(err = %e, "OpenCV keeps its thread pool");
        }
        let mut seen_losses = 0;
        // Frames and faults handed over so far (the debug images' index).
        let mut handed = 0u64;
        let mut debug_written = 0u64;
        let result = loop {
            let Some(h) = frames.wait(&mut seen_losses, Duration::from_millis(200)) else { break Ok(()) };
            let frame = match h {
                Handover::Frame(f) => f,
                Handover::Lost(reason) => {
                    handed += 1;
                    if !sink.source_fault(reason) {
                        break Ok(());
                    }
                    continue;
                }
                Handover::Timeout(_) => continue,
            };
            let debug_dir = stage
                .debug
                .as_ref()
                .filter(|d| debug_written < d.frames && handed.is_multiple_of(d.every.max(1)))
                .map(|d| d.dir.clone());
            debug_written += u64::from(debug_dir.is_some());
            handed += 1;
            stage.pipeline.set_keep_debug(debug_dir.is_some());
            let t0 = Instant::now();
            let queue_ms = t0.saturating_duration_since(frame.received_at).as_secs_f64() * 1e3;
            let measured = stage.measure(&frame);
            let vision_ms = t0.elapsed().as_secs_f64() * 1e3;
            if let (Some(dir), Ok((_, bgr))) = (&debug_dir, &measured)
                && let Err(e) = crate::vision::debug::write_debug(
                    dir,
                    bgr.as_ref().unwrap_or(&frame),
                    stage.pipeline.debug_view(),
                )
            {
                break Err(e);
            }
            let wants_live = stage.live.as_mut().is_some_and(|l| l.due(frame.received_at));
            let image =
                (wants_live || stage.tap.is_some()).then(|| live_image(&stage.pipeline, &frame, &measured));
            if let (Some(live), true, Some(image)) = (&stage.live, wants_live, &image) {
                live.offer(image.clone());
            }
            let out = match measured {
                Ok((m, _)) => VisionOut {
                    seq: frame.seq,
                    stamp_ns: frame.stamp_ns,
                    received_at: frame.received_at,
                    queue_ms,
                    vision_ms,
                    status: m.status,
                    markers: m.markers,
                    cam_from_rcv: m.cam_from_rcv,
                    rms_px: m.rms_px,
                    blobs: m.blobs,
                    full_frame: m.full_frame,
                    acquire_matched: m.acquire_matched,
                    acquire_rms_px: m.acquire_rms_px,
                    confirming: m.confirming,
                    occluded: m.occluded,
                    error: None,
                },
                Err(e) => VisionOut {
                    seq: frame.seq,
                    stamp_ns: frame.stamp_ns,
                    received_at: frame.received_at,
                    queue_ms,
                    vision_ms,
                    status: TrackStatus::Lost,
                    markers: 0,
                    cam_from_rcv: None,
                    rms_px: f64::NAN,
                    blobs: 0,
                    full_frame: false,
                    acquire_matched: 0,
                    acquire_rms_px: None,
                    confirming: 0,
                    occluded: 0,
                    error: Some(Arc::new(e)),
                },
            };
            counters.frames.fetch_add(1, Ordering::Relaxed);
            // The recorder gets the frame before the result goes on, so a
            // writer that drains the tap after each result finds it there.
            if let (Some(tap), Some(image)) = (&stage.tap, image) {
                match tap.tx.try_send(image) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                        tap.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            counters.measurements.fetch_add(1, Ordering::Relaxed);
            if !sink.measured(out) {
                break Ok(());
            }
        };
        frames.close();
        result
    })
}

/// What the live view and the recording show of one frame: the frame as it
/// came (Bayer frames stay Bayer) and the marker points in its raw pixels.
fn live_image(
    pipeline: &Pipeline,
    frame: &Frame,
    measured: &Result<(Measurement, Option<Frame>), FrameFault>,
) -> crate::live::LiveImage {
    let chain = pipeline.chain();
    let k = chain.pinhole();
    let m = measured.as_ref().ok().map(|(m, _)| m);
    // A detected point is an ideal pixel of the measuring camera: back to a
    // ray in that camera, then through the chain to the frame's pixels.
    let detected_px = m
        .map(|m| {
            m.marker_points
                .iter()
                .filter_map(|p| {
                    let ray = nalgebra::Point3::new(
                        (p.ideal_px.x - k.cx) / k.fx,
                        (p.ideal_px.y - k.cy) / k.fy,
                        1.0,
                    );
                    chain.raw_from_cam(&ray)
                })
                .collect()
        })
        .unwrap_or_default();
    let reprojected_px = m
        .and_then(|m| m.cam_from_rcv)
        .map(|pose| pipeline.layout().leds_m.iter().filter_map(|p| chain.raw_from_cam(&(pose * p))).collect())
        .unwrap_or_default();
    crate::live::LiveImage {
        frame: frame.clone(),
        status: m.map_or(TrackStatus::Lost, |m| m.status),
        markers: m.map_or(0, |m| m.markers),
        rms_px: m.map_or(f64::NAN, |m| m.rms_px),
        detected_px,
        reprojected_px,
        roi: m.and_then(|m| m.roi).map(|r| [r.x, r.y, r.width, r.height]),
        occluders: pipeline.occluders().to_vec(),
    }
}
