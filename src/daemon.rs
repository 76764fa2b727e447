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
//! hand-overs), `running` (every stage of a run spawned with the one stop
//! token, and stopped in order), `control_loop` (a measurement to a command
//! and a telemetry record), `still_picture` (whether FlightGear's picture
//! still follows the scene it is sent), `status` (READY, the watchdog and the running
//! line), `latency` (the histogram), `telemetry_writer` (CSV, and MCAP with
//! the frames on request) and `summary` (the JSON last line). This file is
//! the wiring: [`run`] builds, spawns, flies the fixed-rate loop and sums up.

mod control_loop;
mod latency;
mod running;
pub mod stages;
mod status;
mod still_picture;
mod summary;
mod telemetry_writer;

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector3};
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::info;

use crate::calibration::CameraModel;
use crate::camera::FrameSource;
use crate::config::Config;
use crate::control::PoseSource;
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::world::{ControlWorld, RunSetup, WorldError};
use crate::flightgear::sender::SenderError;
use crate::flightgear::view::ViewDriver;
use crate::flightgear::{camera_pose, tanker_scene};
use crate::live::mcap_log::McapLogError;
use crate::synthetic::world_view::CameraTruth;
use crate::vision::camera_chain::{CameraChain, FilmedScreen};
use crate::vision::{Pipeline, VisionError};
use crate::world::WorldState;
use control_loop::{ControlLoop, FrameClock};
use running::{Running, Start, Stopped, Wiring};
use status::{Progress, Status};
pub use summary::{McapSummary, RunSummary};

/// Where frames come from: each choice carries what it needs.
pub enum FrameInput {
    /// The digital simulation: the synthetic camera renders the world's truth
    /// at this frame rate, Hz.
    SyntheticWorld { frame_rate_hz: f64 },
    /// Any other source (the Aravis camera, a replay); measurements are
    /// timed by their arrival.
    External(Box<dyn FrameSource>),
    /// Frames of what FlightGear draws: its own window, or the rig's camera
    /// filming its screen. Its view is kept at the tanker camera.
    FlightGear(FlightGearDrawn),
}

/// The hardware-in-the-loop chain: the MP packets move the scene, FlightGear
/// draws it from the tanker camera (kept there through `view`), and
/// `capture` reads what it drew (its window, or a camera filming its screen).
pub struct FlightGearDrawn {
    /// The window capture (`camera::x11::X11Capture`) or the rig's camera.
    pub capture: Box<dyn FrameSource>,
    /// Packet-to-frame latency, s: a frame shows the world as it was this
    /// long before the frame arrived.
    pub latency_s: f64,
    /// FlightGear's property server, through which its view follows the
    /// tanker camera ([`crate::flightgear::view::follow`]).
    pub view: ViewDriver,
}

/// Options beyond the config file.
pub struct DaemonOptions {
    pub input: FrameInput,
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
    /// Mode name for logs and systemd STATUS.
    pub mode: &'static str,
    /// Also write `telemetry.mcap`: the records and the camera frames.
    pub mcap: bool,
    /// Write the vision's debug images of some frames (`--debug-dir`).
    pub debug: Option<stages::DebugImages>,
    /// Serve the live view (Foxglove WebSocket) while the loop runs.
    pub live: Option<crate::live::LiveOptions>,
    /// The camera's hot sites, replaced in each frame before it is measured
    /// (`[camera] defect_map`).
    pub defects: Option<std::sync::Arc<crate::camera::defects::DefectMap>>,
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

/// Runs the loop until the scenario ends, `opts.duration` passes, or
/// `shutdown` fires: the world and the pipeline are built, the stages
/// spawned, the world stepped at its fixed rate while measurements turn into
/// commands, then the stages stopped in order and summed up.
pub async fn run(
    cfg: Config,
    opts: DaemonOptions,
    shutdown: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let (mut world, start, pipeline, model) = prepare(&cfg, &opts)?;
    let DaemonOptions { input, duration, fg_hosts, hold, out_dir, mode, mcap, debug, live, defects, .. } =
        opts;
    let (k, layout, clock) = (*pipeline.chain().pinhole(), pipeline.layout().clone(), FrameClock::of(&input));
    let stop = shutdown.child_token();
    let wiring = Wiring { input, fg_hosts, out_dir: out_dir.clone(), mcap, debug, live, defects };
    // A stage that cannot start ends the run; the ones already started stop.
    let mut running =
        Running::spawn(&cfg, wiring, &world, start, pipeline, model, &stop).inspect_err(|_| stop.cancel())?;
    let mut control = ControlLoop::new(
        k,
        layout,
        cfg.control.pose_source == PoseSource::True,
        hold,
        clock,
        world.mount().tanker_from_cam,
        running.live_states.take(),
    );
    let mut status = Status::new(mode);

    info!(mode, hold, "daemon started");
    let started = Instant::now();
    fly(&cfg, duration, &mut world, &mut control, &mut running, &mut status, &stop).await;
    status.stopping();
    stop.cancel();
    // The live view's state tap closes with control, before its server stops.
    control.close_live();
    let stopped = running.stop().await?;
    info!(elapsed_s = started.elapsed().as_secs_f64(), "daemon stopped");
    Ok(summarise(&world, &control, stopped, &out_dir))
}

/// The world and how it starts, the vision's pipeline (its camera chain and
/// marker layout, primed with the first true pose) and the camera's model.
fn prepare(
    cfg: &Config,
    opts: &DaemonOptions,
) -> Result<(ControlWorld, Start, Pipeline, CameraModel), DaemonError> {
    let setup = RunSetup { turbulence_seed: cfg.control.turbulence.seed, ..RunSetup::default() };
    let world = ControlWorld::new(&cfg.control, &cfg.world, &setup)?;
    let model = opts.model.clone().unwrap_or_else(CameraModel::nominal);
    let layout = cfg.vision.layout(None).map_err(|e| markers_error(cfg, e))?;
    let first = world.snapshot(opts.hold);
    let truth_pose = true_cam_from_rcv(&first, &world, &receptacle_in_receiver_m(cfg));
    let chain = match opts.screen.clone() {
        Some(screen) => CameraChain::through_screen(&model, screen),
        None => CameraChain::direct(&model),
    };
    let pipeline = Pipeline::with_chain(&cfg.vision, chain, layout, Some(truth_pose))
        .map_err(|e| markers_error(cfg, e))?;
    let start = Start { snapshot: first, truth: CameraTruth { t_s: world.t_s(), cam_from_rcv: truth_pose } };
    Ok((world, start, pipeline, model))
}

fn receptacle_in_receiver_m(cfg: &Config) -> Vector3<f64> {
    Vector3::from(cfg.control.scenario.receptacle_in_receiver_m)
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

/// The fixed-rate loop: each measurement becomes a command the moment it
/// arrives; at each world tick the physics takes its substeps and one
/// snapshot goes to FlightGear and the synthetic camera. Returns when the
/// scenario ends (unless a duration was given), the duration passes, the
/// vision ends, or `stop` fires.
async fn fly(
    cfg: &Config,
    duration: Option<Duration>,
    world: &mut ControlWorld,
    control: &mut ControlLoop,
    running: &mut Running,
    status: &mut Status,
    stop: &CancellationToken,
) {
    let receptacle_m = receptacle_in_receiver_m(cfg);
    let boom_geometry = cfg.control.boom.geometry();
    let tick_s = 1.0 / cfg.world.step_rate_hz;
    let substeps = (tick_s / cfg.control.dt_s).round().max(1.0) as usize;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_s));
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let deadline = duration.map(|d| tokio::time::Instant::now() + d);
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            _ = sleep_until_opt(deadline) => break,
            changed = running.measurements.changed() => {
                if changed.is_err() {
                    break; // the source ended and vision finished
                }
                let out = running.measurements.borrow_and_update().clone();
                if let Some(out) = out {
                    control.on_measurement(world, &out, &running.telemetry);
                    status.frame_measured();
                }
                continue;
            }
            _ = tick.tick() => {}
        }
        if !control.hold {
            for _ in 0..substeps {
                let truth = control.use_truth.then(|| RelativePoseMeasurement {
                    t_s: world.t_s(),
                    receptacle_in_cam_m: world.truth_receptacle_in_cam_m(),
                });
                world.command(truth);
                world.advance();
            }
        }
        // One snapshot per tick, for FlightGear and for the truth.
        let snapshot = world.snapshot(control.hold);
        let truth = CameraTruth {
            t_s: world.t_s(),
            cam_from_rcv: true_cam_from_rcv(&snapshot, world, &receptacle_m),
        };
        running.publish(snapshot, truth);
        running.tell_boom(|| {
            tanker_scene::boom_occluders(&world.boom_pose(), &boom_geometry, world.mount()).to_vec()
        });
        control.remember_truth(truth);

        if status.report_due() {
            let (latency_ms_p50, latency_ms_p99) = control.latency_percentiles();
            status.report(&Progress {
                counters: &running.counters,
                frames_dropped: running.frames.dropped(),
                frames_tracking: control.frames_tracking,
                latency_ms_p50,
                latency_ms_p99,
                phase: world.scenario().phase().name(),
            });
        }
        if deadline.is_none() && !control.hold && world.scenario().finished {
            info!(t_s = world.t_s(), docked = world.scenario().docked, "scenario ended");
            break;
        }
    }
}

/// The JSON last line: the scenario's outcome and each stage's counts.
fn summarise(world: &ControlWorld, control: &ControlLoop, stopped: Stopped, out_dir: &Path) -> RunSummary {
    let (p50, p99) = control.latency_percentiles();
    let sc = world.scenario();
    let counters = &stopped.counters;
    RunSummary {
        final_state: sc.phase().name().to_string(),
        docked: sc.docked,
        miss_m: world.stats.miss_at_contact_m.unwrap_or(world.truth().tip_distance_m),
        sim_time_s: world.t_s(),
        separation_m: world.separation_m(),
        frames: counters.frames.load(Ordering::Relaxed),
        frames_tracking: control.frames_tracking,
        frames_still: control.still.as_ref().map(|w| w.frames_still),
        frames_dropped_source: stopped.frames_dropped,
        // Handed over by vision but replaced before control took them.
        measurements_dropped: counters
            .measurements
            .load(Ordering::Relaxed)
            .saturating_sub(control.measurements_seen),
        telemetry_dropped: control.telemetry_dropped,
        latency_ms_p50: p50,
        latency_ms_p99: p99,
        sender: stopped.sender,
        telemetry: out_dir.join("telemetry.csv"),
        camera: counters.camera.lock().ok().and_then(|c| *c),
        mcap: stopped.mcap.map(|c| McapSummary {
            path: out_dir.join("telemetry.mcap"),
            records: c.records,
            images: c.images,
            images_dropped: stopped.images_dropped,
        }),
        live: stopped.live,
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
    use crate::synthetic::world_view::body_from_marker;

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
