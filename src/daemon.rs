//! The closed loop: frame source → vision → control → FlightGear, as one
//! process that keeps running through the faults a rig has.
//!
//! ```text
//!  source thread ──Latest<Frame>──▶ vision thread ──watch<VisionOut>──▶ control task ──watch<WorldState>──▶ sender task
//!  (camera, replay,                 (Pipeline::process)                 (ControlWorld: command on each       (MP packets)
//!   synthetic world view)                                               measurement, physics at a fixed rate)
//!        ▲                                                                   │
//!        └──────────────── watch<CameraTruth> (digital simulation only) ◀────┘
//!                                                       every frame ──▶ telemetry thread (bounded, CSV)
//! ```
//!
//! Hand-overs carry the latest value where a stale one is worthless (frames,
//! measurements, world snapshots), so nothing can queue up; replaced values
//! are counted as drops. Telemetry goes through a bounded channel with
//! `try_send` and a drop counter. Shutdown comes from the caller as one
//! token: the source stops between frames, its hand-over closes, and the
//! stages behind it finish in turn.
//!
//! Latency is measured per frame from its arrival in this process
//! (`Frame::received_at`) to the control command computed from it
//! ([`ControlWorld::command`] runs the moment the measurement arrives; the
//! physics applies the latest command at its fixed step).

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point3, Vector3};
use tokio::sync::watch;
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use crate::calibration::CameraModel;
use crate::camera::aravis::counters::CounterSnapshot;
use crate::camera::latest::{Handover, Latest};
use crate::camera::synthetic::Scene;
use crate::camera::world_view::{CameraTruth, WorldView};
use crate::camera::{FrameSource, PixelFormat};
use crate::config::Config;
use crate::control::PoseSource;
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::world::{ControlWorld, RunSetup, WorldError};
use crate::flightgear::camera_pose;
use crate::flightgear::sender::{self, SenderError, SenderStats};
use crate::flightgear::view::{self, ViewDriver};
use crate::notify::Notifier;
use crate::telemetry::{CsvWriter, FrameRecord};
use crate::vision::pose::Pinhole;
use crate::vision::{MarkerLayout, Pipeline, TrackStatus, VisionError};

/// Where frames come from.
pub enum SourceKind {
    /// The digital simulation: the synthetic camera renders the world's truth.
    SyntheticWorld,
    /// Any other source (the Aravis camera, a replay); measurements are
    /// timed by their arrival.
    External(Box<dyn FrameSource>),
    /// FlightGear's own window: its view is kept at the tanker camera and
    /// what it draws of the world is measured.
    FlightGearWindow(FlightGearWindow),
}

/// The hardware-in-the-loop chain on one machine with no camera: the MP
/// packets move the scene, FlightGear draws it from the tanker camera
/// ([`view::follow`]), and its window is read as the camera.
pub struct FlightGearWindow {
    /// The window capture (`camera::x11::X11Capture`).
    pub capture: Box<dyn FrameSource>,
    /// FlightGear's property server, connected.
    pub view: ViewDriver,
    /// Packet-to-frame latency, s: a frame shows the world as it was this
    /// long before the frame arrived.
    pub latency_s: f64,
}

/// What world time a frame shows.
#[derive(Debug, Clone, Copy)]
enum FrameClock {
    /// The synthetic camera stamps each frame with the simulation time it
    /// shows (exact truth per frame).
    Simulated,
    /// The frame shows the world of `latency_s` before its arrival, as
    /// FlightGear's window does.
    Delayed { latency_s: f64 },
    /// A camera of unknown latency: timed by arrival, no truth attached.
    Arrival,
}

/// Options beyond the config file.
pub struct DaemonOptions {
    pub source: SourceKind,
    /// Stop after this long; `None`: when the scenario ends (or on shutdown).
    pub duration: Option<Duration>,
    /// Replaces `flightgear.hosts` when not empty.
    pub fg_hosts: Vec<String>,
    /// Keep the world still at its start (zero velocities).
    pub hold: bool,
    /// Telemetry (`telemetry.csv`) and report directory.
    pub out_dir: PathBuf,
    /// Camera model; `None`: the nominal 700x540, 41° camera.
    pub model: Option<CameraModel>,
    /// Camera frame rate of the synthetic camera, Hz.
    pub frame_rate_hz: f64,
    /// Mode name for logs and systemd STATUS.
    pub mode: &'static str,
    /// Write the vision's debug images of some frames (`--debug-dir`).
    pub debug: Option<DebugImages>,
}

/// Which frames' debug images (saliency map, LED mask, overlay with the
/// detected and reprojected LEDs) the vision thread writes, and where.
#[derive(Debug, Clone)]
pub struct DebugImages {
    pub dir: PathBuf,
    /// One frame in this many (by frame sequence number).
    pub every_frames: u64,
    /// At most this many frames in all.
    pub max_frames: u64,
}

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
        format!(
            "{{\"final_state\":\"{}\",\"docked\":{},\"miss_m\":{:.4},\"frames\":{},\"frames_tracking\":{},\
\"latency_ms_p50\":{:.3},\"latency_ms_p99\":{:.3},\"sim_time_s\":{:.3},\"separation_m\":{:.3},\
\"frames_dropped\":{},\"measurements_dropped\":{},\"telemetry_dropped\":{},\"packets_sent\":{},\"refused\":{}{camera}}}",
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

#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Sender(#[from] SenderError),
    #[error("cannot build the simulated world: {0}")]
    World(#[from] WorldError),
    #[error("vision: {0}")]
    Vision(#[from] VisionError),
    #[error("camera: {0}")]
    Camera(#[from] crate::camera::CameraError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("a stage did not stop within 2 s: {0}")]
    Hung(&'static str),
}

/// One processed frame, handed from the vision thread to control.
#[derive(Debug, Clone)]
struct VisionOut {
    seq: u64,
    stamp_ns: u64,
    received_at: Instant,
    vision_ms: f64,
    status: TrackStatus,
    markers: usize,
    cam_from_rcv: Option<Isometry3<f64>>,
    error: Option<String>,
}

/// Counts shared between stages.
#[derive(Default)]
struct Counters {
    frames: AtomicU64,
    /// Measurements the vision handed over (control may see fewer: the
    /// hand-over keeps only the latest).
    measurements: AtomicU64,
    camera_lost: AtomicBool,
    /// The source's own counters (GigE stream health), refreshed per frame.
    camera: std::sync::Mutex<Option<CounterSnapshot>>,
}

fn rodrigues(p: &Isometry3<f64>) -> [f64; 6] {
    let t = p.translation.vector;
    let r = p.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// The true `cam_from_rcv` of a world snapshot: the one definition the
/// synthetic camera renders, FlightGear is shown and the telemetry scores
/// against ([`camera_pose::true_cam_from_rcv`]).
fn true_cam_from_rcv(world: &ControlWorld, receptacle_in_receiver_m: &Vector3<f64>) -> Isometry3<f64> {
    camera_pose::true_cam_from_rcv(&world.snapshot(false), world.mount(), receptacle_in_receiver_m)
}

/// Runs the loop until the scenario ends, `opts.duration` passes, or
/// `shutdown` fires.
pub async fn run(
    cfg: Config,
    opts: DaemonOptions,
    shutdown: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let notifier = Arc::new(Notifier::from_env());
    let hosts = if opts.fg_hosts.is_empty() { cfg.flightgear.hosts.clone() } else { opts.fg_hosts.clone() };
    let setup = RunSetup { turbulence_seed: cfg.control.turbulence.seed, ..RunSetup::default() };
    let mut world = ControlWorld::new(&cfg.control, &cfg.world, &setup)?;
    let model = opts.model.clone().unwrap_or_else(CameraModel::nominal);
    let layout = crate::replay::layout(None, &cfg.vision)?;
    let receptacle_in_receiver_m = Vector3::from(cfg.control.scenario.receptacle_in_receiver_m);
    let truth_pose = true_cam_from_rcv(&world, &receptacle_in_receiver_m);
    let mut pipeline = Pipeline::new(&cfg.vision, &model, layout.clone(), Some(truth_pose))?;

    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|source| DaemonError::Io { path: opts.out_dir.clone(), source })?;
    let telemetry_path = opts.out_dir.join("telemetry.csv");
    let file = std::fs::File::create(&telemetry_path)
        .map_err(|source| DaemonError::Io { path: telemetry_path.clone(), source })?;
    let mut csv = CsvWriter::new(std::io::BufWriter::new(file))
        .map_err(|source| DaemonError::Io { path: telemetry_path.clone(), source })?;

    let stop = shutdown.child_token();
    let counters = Arc::new(Counters::default());

    // World snapshots for FlightGear, truth for the synthetic camera.
    let (world_tx, world_rx) = watch::channel(world.snapshot(opts.hold));
    let (truth_tx, truth_rx) = watch::channel(CameraTruth { t_s: world.t_s(), cam_from_rcv: truth_pose });
    let view_world_rx = world_rx.clone();
    let sender = tokio::spawn(sender::run(cfg.flightgear.clone(), hosts, world_rx, stop.clone()));

    // Source thread (and, for FlightGear's window, the view that follows the tanker camera).
    let mut view_thread = None;
    let (mut source, clock): (Box<dyn FrameSource>, FrameClock) = match opts.source {
        SourceKind::SyntheticWorld => {
            let scene = Scene { leds_m: layout.leds_m.clone(), ..Scene::default() };
            let view =
                WorldView::new(&model, scene, truth_rx, opts.frame_rate_hz, cfg.control.turbulence.seed)?;
            (Box::new(view), FrameClock::Simulated)
        }
        SourceKind::External(s) => (s, FrameClock::Arrival),
        SourceKind::FlightGearWindow(w) => {
            let mount = *world.mount();
            view_thread = Some(
                view::follow(w.view, cfg.flightgear.clone(), mount, view_world_rx, stop.clone())
                    .map_err(|source| DaemonError::Io { path: "view thread".into(), source })?,
            );
            (w.capture, FrameClock::Delayed { latency_s: w.latency_s })
        }
    };
    let frames = Arc::new(Latest::default());
    let source_thread = {
        let (frames, stop, counters) = (frames.clone(), stop.clone(), counters.clone());
        std::thread::Builder::new()
            .name("source".into())
            .spawn(move || {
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
                            frames.publish(frame);
                        }
                        Ok(None) => break,
                        Err(e) => {
                            // A camera fault is a state, not the end: report it, retry.
                            counters.camera_lost.store(true, Ordering::Relaxed);
                            frames.report_lost(e.to_string());
                            std::thread::sleep(backoff);
                            backoff = (backoff * 2).min(Duration::from_secs(2));
                        }
                    }
                }
                frames.close();
            })
            .map_err(|source| DaemonError::Io { path: "source thread".into(), source })?
    };

    // Vision thread.
    let (vision_tx, mut vision_rx) = watch::channel::<Option<VisionOut>>(None);
    if let Some(d) = &opts.debug {
        std::fs::create_dir_all(&d.dir).map_err(|source| DaemonError::Io { path: d.dir.clone(), source })?;
    }
    let vision_thread = {
        let (frames, counters) = (frames.clone(), counters.clone());
        let debug = opts.debug.clone();
        let mut debug_written = 0u64;
        let model_size = (model.width, model.height);
        std::thread::Builder::new()
            .name("vision".into())
            .spawn(move || {
                let mut seen_losses = 0;
                while let Some(h) = frames.wait(&mut seen_losses, Duration::from_millis(200)) {
                    let frame = match h {
                        Handover::Frame(f) => f,
                        Handover::Lost(reason) => {
                            warn!(reason, "camera-lost: no frames; FlightGear keeps the last state");
                            continue;
                        }
                        Handover::Timeout(_) => continue,
                    };
                    let keep_debug = debug.as_ref().is_some_and(|d| {
                        debug_written < d.max_frames && frame.seq % d.every_frames.max(1) == 0
                    });
                    pipeline.set_keep_debug(keep_debug);
                    let t0 = Instant::now();
                    let result = if (frame.width, frame.height) != (model_size.0, model_size.1) {
                        // Checked before demosaicing: a frame of the wrong size
                        // costs nothing but its error row.
                        Err(VisionError::FrameSize {
                            seq: frame.seq,
                            width: frame.width,
                            height: frame.height,
                            expected_width: model_size.0,
                            expected_height: model_size.1,
                        })
                    } else if frame.format == PixelFormat::Bgr8 {
                        pipeline.process(&frame)
                    } else {
                        crate::camera::bayer::to_bgr(&frame)
                            .map_err(|e| VisionError::Markers {
                                path: "frame".into(),
                                message: e.to_string(),
                            })
                            .and_then(|bgr| pipeline.process(&bgr))
                    };
                    let vision_ms = t0.elapsed().as_secs_f64() * 1e3;
                    counters.frames.fetch_add(1, Ordering::Relaxed);
                    if keep_debug
                        && result.is_ok()
                        && let Some(d) = &debug
                    {
                        // Written after the timing: debug frames are slow, not late.
                        let written = match frame.format {
                            PixelFormat::Bgr8 => Ok(None),
                            _ => crate::camera::bayer::to_bgr(&frame).map(Some).map_err(|e| e.to_string()),
                        }
                        .and_then(|bgr| {
                            let f = bgr.as_ref().unwrap_or(&frame);
                            crate::vision::debug::write_debug(&d.dir, f, pipeline.debug_view())
                                .map_err(|e| e.to_string())
                        });
                        match written {
                            Ok(()) => debug_written += 1,
                            Err(e) => warn!(dir = %d.dir.display(), err = e, "debug images not written"),
                        }
                    }
                    let out = match result {
                        Ok(m) => VisionOut {
                            seq: frame.seq,
                            stamp_ns: frame.stamp_ns,
                            received_at: frame.received_at,
                            vision_ms,
                            status: m.status,
                            markers: m.markers,
                            cam_from_rcv: m.cam_from_rcv,
                            error: None,
                        },
                        Err(e) => VisionOut {
                            seq: frame.seq,
                            stamp_ns: frame.stamp_ns,
                            received_at: frame.received_at,
                            vision_ms,
                            status: TrackStatus::Lost,
                            markers: 0,
                            cam_from_rcv: None,
                            error: Some(e.to_string()),
                        },
                    };
                    counters.measurements.fetch_add(1, Ordering::Relaxed);
                    if vision_tx.send(Some(out)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|source| DaemonError::Io { path: "vision thread".into(), source })?
    };

    // Telemetry thread: bounded, never blocks control.
    let (tele_tx, tele_rx) = sync_channel::<FrameRecord>(1024);
    let telemetry_thread = std::thread::Builder::new()
        .name("telemetry".into())
        .spawn(move || -> std::io::Result<()> {
            for r in tele_rx {
                csv.write(&r)?;
            }
            csv.finish().map(drop)
        })
        .map_err(|source| DaemonError::Io { path: telemetry_path.clone(), source })?;

    // Control loop (this task).
    let mut control = ControlLoop {
        truth_history: VecDeque::new(),
        latencies: LatencyHistogram::default(),
        frames_tracking: 0,
        measurements_seen: 0,
        telemetry_dropped: 0,
        k: Pinhole::of(&model),
        layout,
        use_truth: cfg.control.pose_source == PoseSource::True,
        ready_sent: false,
        clock,
    };
    let tick_s = 1.0 / cfg.world.step_rate_hz;
    let substeps = (tick_s / cfg.control.dt_s).round().max(1.0) as usize;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_s));
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let deadline = opts.duration.map(|d| tokio::time::Instant::now() + d);
    let started = Instant::now();
    let mut last_summary = Instant::now();
    let mut last_watchdog = Instant::now();
    let mut frames_at_summary = 0u64;
    info!(mode = opts.mode, hold = opts.hold, "daemon started");
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            _ = sleep_until_opt(deadline) => break,
            changed = vision_rx.changed() => {
                if changed.is_err() {
                    break; // the source ended and vision finished
                }
                let out = vision_rx.borrow_and_update().clone();
                if let Some(out) = out {
                    control.on_measurement(&mut world, &out, &tele_tx, opts.hold);
                    if !control.ready_sent {
                        notifier.ready();
                        control.ready_sent = true;
                    }
                    // The watchdog is fed only while frames are processed, so a
                    // stalled camera lets systemd restart the service.
                    if let Some(every) = notifier.watchdog_interval()
                        && last_watchdog.elapsed() >= every
                    {
                        notifier.watchdog();
                        last_watchdog = Instant::now();
                    }
                }
                continue;
            }
            _ = tick.tick() => {}
        }
        if !opts.hold {
            for _ in 0..substeps {
                if control.use_truth {
                    let m = RelativePoseMeasurement {
                        t_s: world.t_s(),
                        receptacle_in_cam_m: world.truth_receptacle_in_cam_m(),
                    };
                    world.command(Some(m));
                } else {
                    world.command(None);
                }
                world.advance();
            }
        }
        let _ = world_tx.send(world.snapshot(opts.hold));
        let truth = CameraTruth {
            t_s: world.t_s(),
            cam_from_rcv: true_cam_from_rcv(&world, &receptacle_in_receiver_m),
        };
        control.remember_truth(truth);
        let _ = truth_tx.send(truth);

        if last_summary.elapsed() >= Duration::from_secs(5) {
            let frames_now = counters.frames.load(Ordering::Relaxed);
            let fps = (frames_now - frames_at_summary) as f64 / last_summary.elapsed().as_secs_f64();
            frames_at_summary = frames_now;
            last_summary = Instant::now();
            let (p50, p99) = control.latency_percentiles();
            let state = if counters.camera_lost.load(Ordering::Relaxed) {
                "camera-lost"
            } else {
                world.scenario().phase().name()
            };
            info!(
                fps = format!("{fps:.1}"),
                frames = frames_now,
                drops = frames.dropped(),
                tracking = control.frames_tracking,
                state,
                latency_ms_p50 = format!("{p50:.2}"),
                latency_ms_p99 = format!("{p99:.2}"),
                "running"
            );
            if let Some(c) = counters.camera.lock().ok().and_then(|c| *c) {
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
            notifier.status(&format!("mode={} fps={fps:.1} state={state}", opts.mode));
        }
        if deadline.is_none() && !opts.hold && world.scenario().finished {
            info!(t_s = world.t_s(), docked = world.scenario().docked, "scenario ended");
            break;
        }
    }
    notifier.stopping();
    stop.cancel();
    drop(truth_tx);
    drop(world_tx);
    // Source and vision stop within a frame; bound the wait.
    join_within(source_thread, "source").await?;
    drop(vision_rx);
    join_within(vision_thread, "vision").await?;
    if let Some(v) = view_thread {
        join_within(v, "view").await?;
    }
    drop(tele_tx);
    match tokio::task::spawn_blocking(move || telemetry_thread.join()).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(source))) => {
            return Err(DaemonError::Io { path: opts.out_dir.join("telemetry.csv"), source });
        }
        _ => return Err(DaemonError::Hung("telemetry")),
    }
    let sender = match sender.await {
        Ok(r) => r?,
        Err(join) => std::panic::resume_unwind(join.into_panic()),
    };
    let (p50, p99) = control.latency_percentiles();
    let sc = world.scenario();
    let miss_m = world.stats.miss_at_contact_m.unwrap_or(world.truth().tip_distance_m);
    info!(elapsed_s = started.elapsed().as_secs_f64(), "daemon stopped");
    Ok(RunSummary {
        final_state: sc.phase().name().to_string(),
        docked: sc.docked,
        miss_m,
        sim_time_s: world.t_s(),
        separation_m: world.separation_m(),
        frames: counters.frames.load(Ordering::Relaxed),
        frames_tracking: control.frames_tracking,
        frames_dropped_source: frames.dropped(),
        // Handed over by vision but replaced before control took them.
        measurements_dropped: counters
            .measurements
            .load(Ordering::Relaxed)
            .saturating_sub(control.measurements_seen),
        telemetry_dropped: control.telemetry_dropped,
        latency_ms_p50: p50,
        latency_ms_p99: p99,
        sender,
        telemetry: opts.out_dir.join("telemetry.csv"),
        camera: counters.camera.lock().ok().and_then(|c| *c),
    })
}

/// Joins a stage thread, giving up (and naming it) after 2 s.
async fn join_within(handle: std::thread::JoinHandle<()>, name: &'static str) -> Result<(), DaemonError> {
    let joined = tokio::task::spawn_blocking(move || handle.join());
    match tokio::time::timeout(Duration::from_secs(2), joined).await {
        Ok(Ok(Ok(()))) => Ok(()),
        Ok(Ok(Err(panic))) => std::panic::resume_unwind(panic),
        _ => Err(DaemonError::Hung(name)),
    }
}

async fn sleep_until_opt(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

/// The control side's per-frame bookkeeping.
struct ControlLoop {
    /// Recent truths by simulation time, to score each frame against the
    /// truth it was rendered from.
    truth_history: VecDeque<CameraTruth>,
    latencies: LatencyHistogram,
    frames_tracking: u64,
    /// Measurements control took from the hand-over.
    measurements_seen: u64,
    telemetry_dropped: u64,
    k: Pinhole,
    layout: MarkerLayout,
    use_truth: bool,
    ready_sent: bool,
    clock: FrameClock,
}

impl ControlLoop {
    fn remember_truth(&mut self, t: CameraTruth) {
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
                // The world step nearest to that time (history is in time order).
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

    fn on_measurement(
        &mut self,
        world: &mut ControlWorld,
        out: &VisionOut,
        tele: &SyncSender<FrameRecord>,
        hold: bool,
    ) {
        self.measurements_seen += 1;
        let (shown_s, truth) = self.shown_at(out.stamp_ns, world.t_s());
        let measurement = match (out.status, out.cam_from_rcv) {
            (TrackStatus::Tracking, Some(p)) => {
                Some(RelativePoseMeasurement { t_s: shown_s, receptacle_in_cam_m: p.translation.vector })
            }
            _ => None,
        };
        if out.status == TrackStatus::Tracking {
            self.frames_tracking += 1;
        }
        if !self.use_truth && !hold {
            world.command(measurement);
        }
        let latency_ms = out.received_at.elapsed().as_secs_f64() * 1e3;
        self.latencies.record(latency_ms);

        let boom = world.boom_pose();
        let marker_error_px = match (truth, out.cam_from_rcv) {
            (Some(t), Some(p)) => Some(self.reprojection_gap_px(&t.cam_from_rcv, &p)),
            _ => None,
        };
        let record = FrameRecord {
            frame: out.seq,
            stamp_ns: out.stamp_ns,
            status: out.status.as_str().to_string(),
            markers: out.markers as u32,
            pose: out.cam_from_rcv.as_ref().map(rodrigues),
            true_pose: truth.as_ref().map(|t| rodrigues(&t.cam_from_rcv)),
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
            queue_ms: None,
            tanker_cmd_mps2: Some(world.tanker_command_mps2().into()),
        };
        if let Some(e) = &out.error {
            tracing::debug!(frame_seq = out.seq, err = %e, "frame not measured");
        }
        match tele.try_send(record) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => self.telemetry_dropped += 1,
        }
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

    fn latency_percentiles(&self) -> (f64, f64) {
        (self.latencies.quantile_ms(0.5), self.latencies.quantile_ms(0.99))
    }
}

/// Frame-to-command latencies in fixed 10 µs bins up to 100 ms (and one
/// overflow bin), so a run of any length keeps constant memory and still
/// gives p50/p99 to 10 µs.
struct LatencyHistogram {
    bins: Vec<u32>,
    overflow: u64,
    max_ms: f64,
    count: u64,
}

impl LatencyHistogram {
    const BIN_MS: f64 = 0.01;
    const BINS: usize = 10_000;

    fn record(&mut self, ms: f64) {
        self.count += 1;
        self.max_ms = self.max_ms.max(ms);
        let i = (ms.max(0.0) / Self::BIN_MS) as usize;
        match self.bins.get_mut(i) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// The upper edge of the bin holding quantile `q`; NaN before any sample.
    fn quantile_ms(&self, q: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = ((self.count - 1) as f64 * q).round() as u64 + 1;
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return (i + 1) as f64 * Self::BIN_MS;
            }
        }
        self.max_ms
    }
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self { bins: vec![0; Self::BINS], overflow: 0, max_ms: 0.0, count: 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_view::body_from_marker;

    /// The truth through ECEF (the FlightGear display's definition) is the
    /// control world's own level-frame truth: the receptacle where
    /// `truth_receptacle_in_cam_m` puts it, the marker axes through the
    /// level receiver body into the camera.
    #[test]
    fn truth_through_ecef_is_the_control_worlds() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
        let cfg = Config::load(&path).unwrap();
        let mut world = ControlWorld::new(&cfg.control, &cfg.world, &RunSetup::default()).unwrap();
        let rcpt = Vector3::from(cfg.control.scenario.receptacle_in_receiver_m);
        for step in 0..3000 {
            world.command(None);
            world.advance();
            if step % 500 == 0 {
                let p = true_cam_from_rcv(&world, &rcpt);
                let gap_m = (p.translation.vector - world.truth_receptacle_in_cam_m()).norm();
                assert!(gap_m < 1e-3, "t {:.1} s: {gap_m} m", world.t_s());
                // Apart by the Earth's curvature between the two aircraft
                // (about separation / radius = 35 m / 6371 km, 5e-6 rad) and
                // the world's flat-earth offsets: measured 1.3e-5 rad.
                let level = world.mount().tanker_from_cam.rotation.inverse() * body_from_marker();
                assert!(
                    p.rotation.angle_to(&level) < 5e-5,
                    "t {:.1} s: {} rad",
                    world.t_s(),
                    p.rotation.angle_to(&level)
                );
            }
        }
    }

    #[test]
    fn histogram_quantiles_to_the_bin() {
        let mut h = LatencyHistogram::default();
        assert!(h.quantile_ms(0.5).is_nan());
        for i in 1..=100 {
            h.record(f64::from(i) * 0.1); // 0.1 .. 10.0 ms
        }
        // The sample at index round((n-1)q) of the sorted values, to one bin
        // (the upper edge): 5.1 ms and 9.9 ms.
        let (p50, p99) = (h.quantile_ms(0.5), h.quantile_ms(0.99));
        assert!((5.1..=5.1 + 0.01 + 1e-9).contains(&p50), "{p50}");
        assert!((9.9..=9.9 + 0.01 + 1e-9).contains(&p99), "{p99}");
        h.record(500.0);
        assert_eq!(h.overflow, 1);
        assert_eq!(h.quantile_ms(1.0), 500.0);
    }
}
