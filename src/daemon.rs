//! The closed loop: frame source → vision → control → FlightGear, as one
//! process that keeps running through the faults a rig has.
//!
//! ```text
//!  source thread ──Latest<Frame>──▶ vision thread ──watch<VisionOut>──▶ control task ──watch<WorldState>──▶ sender task
//!  (camera, replay,                 (Pipeline::process)                 (ControlWorld: command on each       (MP packets)
//!   synthetic world view)                                               measurement, physics at a fixed rate)
//!        ▲                                                                   │
//!        └──────────────── watch<CameraTruth> (digital simulation only) ◀────┘
//!                                                       every frame ──▶ telemetry thread (bounded, CSV;
//!                               vision: each frame, with --mcap ───────▶   and MCAP with the frames)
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
//!
//! The parts, one file each under `src/daemon/`: [`stages`] (the source and
//! vision threads, which `aar-hil replay` runs too, with lossless
//! hand-overs), `control_loop` (a measurement to a command and a telemetry
//! record), `latency` (the histogram), `telemetry_writer` (CSV, and MCAP
//! with the frames on request) and `summary` (the JSON last line). This file
//! wires them together and runs the fixed-rate loop.

mod control_loop;
mod latency;
pub mod stages;
mod summary;
mod telemetry_writer;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector3};
use tokio::sync::watch;
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::info;

use crate::calibration::CameraModel;
use crate::camera::FrameSource;
use crate::camera::synthetic::Scene;
use crate::camera::world_view::{CameraTruth, WorldView};
use crate::config::Config;
use crate::control::PoseSource;
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::world::{ControlWorld, RunSetup, WorldError};
use crate::flightgear::camera_pose;
use crate::flightgear::sender::{self, SenderError};
use crate::flightgear::view::{self, ViewDriver};
use crate::notify::Notifier;
use crate::telemetry::mcap_log::McapLogError;
use crate::vision::camera_chain::{CameraChain, FilmedScreen};
use crate::vision::{Pipeline, VisionError};
use crate::world::WorldState;
use control_loop::{ControlLoop, FrameClock};
use latency::LatencyHistogram;
use stages::{Feed, FrameTap, StageCounters, VisionOut, VisionStage};
pub use summary::{McapSummary, RunSummary};
use telemetry_writer::TelemetryFiles;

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
/// ([`DaemonOptions::view`]), and its window is read as the camera.
pub struct FlightGearWindow {
    /// The window capture (`camera::x11::X11Capture`).
    pub capture: Box<dyn FrameSource>,
    /// Packet-to-frame latency, s: a frame shows the world as it was this
    /// long before the frame arrived.
    pub latency_s: f64,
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
    /// Model of the camera that takes the frames; `None`: the nominal
    /// 700x540, 41° camera.
    pub model: Option<CameraModel>,
    /// The screen that camera films (the rig): poses are then measured in
    /// the screen's virtual camera, FlightGear's tanker camera.
    pub screen: Option<FilmedScreen>,
    /// Camera frame rate of the synthetic camera, Hz.
    pub frame_rate_hz: f64,
    /// Mode name for logs and systemd STATUS.
    pub mode: &'static str,
    /// Also write `telemetry.mcap`: the records and the camera frames.
    pub mcap: bool,
    /// Write the vision's debug images of some frames (`--debug-dir`).
    pub debug: Option<stages::DebugImages>,
    /// Serve the live view (Foxglove WebSocket) while the loop runs.
    pub live: Option<crate::live::LiveOptions>,
    /// Keep FlightGear's view at the tanker camera through this property
    /// server ([`view::follow`]): for the loop through FlightGear's window,
    /// and for the rig, whose camera films FlightGear's screen.
    pub view: Option<ViewDriver>,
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
    /// A marker layout the config names that cannot be used (bad input).
    #[error("{key} = {file}: {message}")]
    Markers { key: &'static str, file: String, message: String },
    #[error(transparent)]
    Mcap(#[from] McapLogError),
    #[error(transparent)]
    Live(#[from] crate::live::LiveServerError),
    #[error("a stage did not stop within 2 s: {0}")]
    Hung(&'static str),
}

impl DaemonError {
    /// Errors the user fixes by changing a file or an argument (exit 2).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(self, DaemonError::Markers { .. })
    }
}

/// A marker layout error, naming the config key and the file it points to.
fn markers_error(cfg: &Config, e: VisionError) -> DaemonError {
    match e {
        VisionError::Markers { message, .. } => match &cfg.vision.markers_csv {
            Some(p) => {
                DaemonError::Markers { key: "vision.markers_csv", file: p.display().to_string(), message }
            }
            None => DaemonError::Markers { key: "vision.markers_m", file: "(inline)".into(), message },
        },
        VisionError::Template { path, message } => {
            DaemonError::Markers { key: "vision.shape.template", file: path, message }
        }
        other => DaemonError::Vision(other),
    }
}

/// The true `cam_from_rcv` of the world's snapshot (the one FlightGear is
/// sent): the one definition the synthetic camera renders, FlightGear is
/// shown and the telemetry scores against ([`camera_pose::true_cam_from_rcv`]).
fn true_cam_from_rcv(
    snapshot: &WorldState,
    world: &ControlWorld,
    receptacle_in_receiver_m: &Vector3<f64>,
) -> Isometry3<f64> {
    camera_pose::true_cam_from_rcv(snapshot, world.mount(), receptacle_in_receiver_m)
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
    let layout = crate::replay::layout(None, &cfg.vision).map_err(|e| markers_error(&cfg, e))?;
    let receptacle_in_receiver_m = Vector3::from(cfg.control.scenario.receptacle_in_receiver_m);
    let first = world.snapshot(opts.hold);
    let truth_pose = true_cam_from_rcv(&first, &world, &receptacle_in_receiver_m);
    let chain = match opts.screen.clone() {
        Some(screen) => CameraChain::through_screen(&model, screen),
        None => CameraChain::direct(&model),
    };
    let k = *chain.pinhole();
    let pipeline = Pipeline::with_chain(&cfg.vision, chain, layout.clone(), Some(truth_pose))
        .map_err(|e| markers_error(&cfg, e))?;

    let files = TelemetryFiles::create(&opts.out_dir, opts.mcap.then_some(&model))?;

    let stop = shutdown.child_token();
    let counters = Arc::new(StageCounters::default());

    // World snapshots for FlightGear, truth for the synthetic camera.
    let (world_tx, world_rx) = watch::channel(first);
    let (truth_tx, truth_rx) = watch::channel(CameraTruth { t_s: world.t_s(), cam_from_rcv: truth_pose });
    let view_world_rx = world_rx.clone();
    // One anchor for the MP packets and the view: the formation display frame
    // pins the tanker there, and the two must agree to the millimetre.
    let anchor = first.tanker.position;
    let sender = tokio::spawn(sender::run(cfg.flightgear.clone(), hosts, anchor, world_rx, stop.clone()));

    // Source thread (and, for FlightGear's window, the view that follows the tanker camera).
    let view_thread = match opts.view {
        Some(driver) => Some(
            view::follow(driver, cfg.flightgear.clone(), *world.mount(), anchor, view_world_rx, stop.clone())
                .map_err(|source| DaemonError::Io { path: "view thread".into(), source })?,
        ),
        None => None,
    };
    let (source, clock): (Box<dyn FrameSource>, FrameClock) = match opts.source {
        SourceKind::SyntheticWorld => {
            let scene = Scene { leds_m: layout.leds_m.clone(), ..Scene::default() };
            let view =
                WorldView::new(&model, scene, truth_rx, opts.frame_rate_hz, cfg.control.turbulence.seed)?;
            (Box::new(view), FrameClock::Simulated)
        }
        SourceKind::External(s) => (s, FrameClock::Arrival),
        SourceKind::FlightGearWindow(w) => (w.capture, FrameClock::Delayed { latency_s: w.latency_s }),
    };
    let (frames, source_thread) = stages::spawn_source(source, Feed::Live, stop.clone(), counters.clone())
        .map_err(|source| DaemonError::Io { path: "source thread".into(), source })?;

    // Vision thread, with a copy of each frame for the MCAP file on request.
    let (vision_tx, mut vision_rx) = watch::channel::<Option<VisionOut>>(None);
    let mut stage = VisionStage::new(pipeline);
    if let Some(d) = &opts.debug {
        std::fs::create_dir_all(&d.dir).map_err(|source| DaemonError::Io { path: d.dir.clone(), source })?;
        stage.debug = Some(d.clone());
    }
    let (live, live_states) = match &opts.live {
        Some(o) => {
            let (server, images, states) = crate::live::LiveServer::start(o, model.clone())?;
            stage.live = Some(images);
            (Some(server), Some(states))
        }
        None => (None, None),
    };
    let images_dropped = Arc::new(AtomicU64::new(0));
    let mcap_frames = opts.mcap.then(|| {
        let (tx, rx) = sync_channel(telemetry_writer::MCAP_FRAME_QUEUE);
        stage.tap = Some(FrameTap { tx, dropped: images_dropped.clone() });
        rx
    });
    let vision_thread = stages::spawn_vision(stage, frames.clone(), vision_tx, counters.clone())
        .map_err(|source| DaemonError::Io { path: "vision thread".into(), source })?;

    // Telemetry thread: bounded, never blocks control.
    let (tele_tx, tele_rx) = sync_channel::<crate::live::LiveState>(1024);
    let telemetry_thread = telemetry_writer::spawn(files, tele_rx, mcap_frames)
        .map_err(|source| DaemonError::Io { path: "telemetry thread".into(), source })?;

    // Control loop (this task).
    let mut control = ControlLoop {
        truth_history: VecDeque::new(),
        latencies: LatencyHistogram::default(),
        frames_tracking: 0,
        measurements_seen: 0,
        telemetry_dropped: 0,
        k,
        layout,
        use_truth: cfg.control.pose_source == PoseSource::True,
        ready_sent: false,
        clock,
        live: live_states,
        tanker_from_cam: world.mount().tanker_from_cam,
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
        // One snapshot per tick, for FlightGear and for the truth.
        let snapshot = world.snapshot(opts.hold);
        let truth = CameraTruth {
            t_s: world.t_s(),
            cam_from_rcv: true_cam_from_rcv(&snapshot, &world, &receptacle_in_receiver_m),
        };
        let _ = world_tx.send(snapshot);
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
    join_within(vision_thread, "vision").await??;
    if let Some(v) = view_thread {
        join_within(v, "view").await?;
    }
    drop(tele_tx);
    control.live = None;
    let live = match live {
        Some(server) => match tokio::task::spawn_blocking(move || server.finish()).await {
            Ok(c) => Some(c),
            Err(_) => return Err(DaemonError::Hung("live")),
        },
        None => None,
    };
    let written = match tokio::task::spawn_blocking(move || telemetry_thread.join()).await {
        Ok(Ok(r)) => r?,
        _ => return Err(DaemonError::Hung("telemetry")),
    };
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
        mcap: written.mcap.map(|c| McapSummary {
            path: opts.out_dir.join("telemetry.mcap"),
            records: c.records,
            images: c.images,
            images_dropped: images_dropped.load(Ordering::Relaxed),
        }),
        live,
    })
}

/// Joins a stage thread, giving up (and naming it) after 2 s.
async fn join_within<T: Send + 'static>(
    handle: std::thread::JoinHandle<T>,
    name: &'static str,
) -> Result<T, DaemonError> {
    let joined = tokio::task::spawn_blocking(move || handle.join());
    match tokio::time::timeout(Duration::from_secs(2), joined).await {
        Ok(Ok(Ok(r))) => Ok(r),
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
                let p = true_cam_from_rcv(&world.snapshot(false), &world, &rcpt);
                let gap_m = (p.translation.vector - world.truth_receptacle_in_cam_m()).norm();
                assert!(gap_m < 1e-3, "t {:.1} s: {gap_m} m", world.t_s());
                // Apart by the Earth's curvature between the two aircraft
                // (about separation / radius = 35 m / 6371 km, 5e-6 rad) and
                // the world's flat-earth offsets: measured 1.3e-5 rad.
                let level = world.mount().tanker_from_cam.rotation.inverse() * body_from_marker();
                let angle = p.rotation.angle_to(&level);
                assert!(angle < 5e-5, "t {:.1} s: {angle} rad", world.t_s());
            }
        }
    }
}
