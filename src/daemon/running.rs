//! Every stage of a run, spawned with the one stop token and stopped in the
//! order the data flows: the source first (its hand-over closes), then the
//! vision behind it, FlightGear's view, the live view, the telemetry writer
//! once control has let go of its channel, and the MP sender last, so the
//! packets go on until the end.
//!
//! Each stage is a thread or a task that ends by itself when `stop` fires or
//! the hand-over feeding it closes; stopping one means waiting for that,
//! bounded, and reporting what it returned.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::time::Duration;

use tokio::sync::watch;
use tokio_util::sync::CancellationToken;

use super::stages::{self, Feed, FrameTap, StageCounters, VisionOut, VisionStage};
use super::telemetry_writer::{self, TelemetryCounts, TelemetryFiles};
use super::{DaemonError, FrameInput};
use crate::calibration::CameraModel;
use crate::camera::FrameSource;
use crate::camera::latest::Latest;
use crate::config::Config;
use crate::control::world::ControlWorld;
use crate::flightgear::sender::{self, SenderError, SenderStats};
use crate::flightgear::view;
use crate::live::mcap_log::McapCounts;
use crate::live::{LiveCounts, LiveServer, LiveState, StateTap};
use crate::stage::Stage;
use crate::synthetic::camera::Scene;
use crate::synthetic::world_view::{CameraTruth, WorldView};
use crate::telemetry::chain_record::ChainRecord;
use crate::vision::occluder::Occluder;
use crate::vision::{Pipeline, VisionError};
use crate::world::WorldState;

/// Records the telemetry channel holds before control counts one dropped.
const TELEMETRY_QUEUE: usize = 1024;

/// How long a stage may take to stop once asked.
const STOP_WITHIN: Duration = Duration::from_secs(2);

/// What the stages are built from, beyond the config.
pub(super) struct Wiring {
    pub(super) input: FrameInput,
    /// Replaces `flightgear.hosts` when not empty.
    pub(super) fg_hosts: Vec<String>,
    pub(super) out_dir: PathBuf,
    pub(super) mcap: bool,
    pub(super) debug: Option<stages::DebugImages>,
    pub(super) live: Option<crate::live::LiveOptions>,
    pub(super) defects: Option<Arc<crate::camera::defects::DefectMap>>,
}

/// The stages of a running loop and control's ends of their hand-overs.
pub(super) struct Running {
    /// World snapshots, for the MP sender and FlightGear's view.
    world_tx: watch::Sender<WorldState>,
    /// The truth, for the synthetic camera.
    truth_tx: watch::Sender<CameraTruth>,
    /// The boom FlightGear draws, for the vision (frames of FlightGear's
    /// view only: the synthetic camera draws its own boom, clear of the
    /// LEDs, and an external camera need not be filming this boom).
    occluders_tx: Option<watch::Sender<Vec<Occluder>>>,
    /// The vision's latest measurement.
    pub(super) measurements: watch::Receiver<Option<VisionOut>>,
    /// Telemetry records: bounded, never blocks control.
    pub(super) telemetry: SyncSender<LiveState>,
    /// The source's hand-over (for its drop count).
    pub(super) frames: Arc<Latest>,
    pub(super) counters: Arc<StageCounters>,
    /// The live view's state tap, for control to take.
    pub(super) live_states: Option<StateTap>,
    images_dropped: Arc<AtomicU64>,
    sender: tokio::task::JoinHandle<Result<SenderStats, SenderError>>,
    view: Option<Stage<()>>,
    source: Stage<()>,
    vision: Stage<Result<(), VisionError>>,
    live: Option<LiveServer>,
    telemetry_writer: Stage<Result<TelemetryCounts, DaemonError>>,
}

/// The world as the run starts: the snapshot FlightGear is sent first and
/// the true pose it shows, which the synthetic camera renders first.
pub(super) struct Start {
    pub(super) snapshot: WorldState,
    pub(super) truth: CameraTruth,
}

/// What the stages returned when stopped.
pub(super) struct Stopped {
    pub(super) counters: Arc<StageCounters>,
    pub(super) frames_dropped: u64,
    pub(super) sender: SenderStats,
    pub(super) mcap: Option<McapCounts>,
    pub(super) images_dropped: u64,
    pub(super) live: Option<LiveCounts>,
}

/// A stage that failed to start, named.
fn spawn_error(what: &str) -> impl FnOnce(std::io::Error) -> DaemonError + '_ {
    move |source| DaemonError::Io { path: format!("{what} thread").into(), source }
}

impl Running {
    /// Spawns every stage for `world` at its `start`, each handed `stop`.
    pub(super) fn spawn(
        cfg: &Config,
        w: Wiring,
        world: &ControlWorld,
        start: Start,
        pipeline: Pipeline,
        model: CameraModel,
        stop: &CancellationToken,
    ) -> Result<Self, DaemonError> {
        let drawn_by_flightgear = matches!(w.input, FrameInput::FlightGear(_));
        let chain = ChainRecord::of(pipeline.chain().screen(), w.defects.as_deref());
        let mcap = w.mcap.then_some((&model, &chain));
        let files = TelemetryFiles::create(&w.out_dir, mcap, drawn_by_flightgear)?;
        let counters = Arc::new(StageCounters::default());
        let (world_tx, world_rx) = watch::channel(start.snapshot);
        let (truth_tx, truth_rx) = watch::channel(start.truth);
        // One anchor for the MP packets and the view: the formation display
        // frame pins the tanker there, and the two must agree to the millimetre.
        let anchor = start.snapshot.tanker.position;
        let hosts = if w.fg_hosts.is_empty() { cfg.flightgear.hosts.clone() } else { w.fg_hosts };
        let sender =
            tokio::spawn(sender::run(cfg.flightgear.clone(), hosts, anchor, world_rx.clone(), stop.clone()));

        let (source, view): (Box<dyn FrameSource>, _) = match w.input {
            FrameInput::SyntheticWorld { frame_rate_hz } => {
                let scene = Scene { leds_m: pipeline.layout().leds_m.clone(), ..Scene::default() };
                let v = WorldView::new(&model, scene, truth_rx, frame_rate_hz, cfg.control.turbulence.seed)?;
                (Box::new(v), None)
            }
            FrameInput::External(s) => (s, None),
            FrameInput::FlightGear(drawn) => {
                let follow = view::follow(
                    drawn.view,
                    cfg.flightgear.clone(),
                    *world.mount(),
                    anchor,
                    world_rx,
                    stop.clone(),
                )
                .map_err(spawn_error("view"))?;
                (drawn.capture, Some(follow))
            }
        };
        let (frames, source) = stages::spawn_source(source, Feed::Live, stop.clone(), counters.clone())
            .map_err(spawn_error("source"))?;

        // The vision, with a copy of each frame for the MCAP file on request.
        let mut stage = VisionStage::new(pipeline);
        stage.defects = w.defects.clone();
        let occluders_tx = drawn_by_flightgear.then(|| {
            let (tx, rx) = watch::channel(Vec::new());
            stage.occluders = Some(stages::OccluderFeed::Latest(rx));
            tx
        });
        if let Some(d) = w.debug {
            std::fs::create_dir_all(&d.dir)
                .map_err(|source| DaemonError::Io { path: d.dir.clone(), source })?;
            stage.debug = Some(d);
        }
        let (live, live_states) = match &w.live {
            Some(o) => {
                let (server, images, states) = LiveServer::start(o, model.clone())?;
                stage.live = Some(images);
                (Some(server), Some(states))
            }
            None => (None, None),
        };
        let images_dropped = Arc::new(AtomicU64::new(0));
        let mcap_frames = w.mcap.then(|| {
            let (tx, rx) = sync_channel(telemetry_writer::MCAP_FRAME_QUEUE);
            stage.tap = Some(FrameTap { tx, dropped: images_dropped.clone() });
            rx
        });
        let (vision_tx, measurements) = watch::channel::<Option<VisionOut>>(None);
        let vision = stages::spawn_vision(stage, frames.clone(), vision_tx, counters.clone())
            .map_err(spawn_error("vision"))?;

        let (telemetry, records) = sync_channel::<LiveState>(TELEMETRY_QUEUE);
        let telemetry_writer =
            telemetry_writer::spawn(files, records, mcap_frames).map_err(spawn_error("telemetry"))?;
        Ok(Self {
            world_tx,
            truth_tx,
            occluders_tx,
            measurements,
            telemetry,
            frames,
            counters,
            live_states,
            images_dropped,
            sender,
            view,
            source,
            vision,
            live,
            telemetry_writer,
        })
    }

    /// Hands one world tick's snapshot to FlightGear and its truth to the
    /// synthetic camera.
    pub(super) fn publish(&self, snapshot: WorldState, truth: CameraTruth) {
        // A receiver gone is a stage that ended; stopping reports it.
        let _ = self.world_tx.send(snapshot);
        let _ = self.truth_tx.send(truth);
    }

    /// Tells the vision where the boom FlightGear draws is, when its frames
    /// are FlightGear's view (`boom` is not called otherwise).
    pub(super) fn tell_boom(&self, boom: impl FnOnce() -> Vec<Occluder>) {
        if let Some(tx) = &self.occluders_tx {
            let _ = tx.send(boom());
        }
    }

    /// Stops the stages in order (`stop` has fired) and collects what they
    /// returned; a stage that does not stop within [`STOP_WITHIN`] is named.
    pub(super) async fn stop(self) -> Result<Stopped, DaemonError> {
        drop(self.truth_tx);
        drop(self.world_tx);
        // Source and vision stop within a frame.
        join_within(self.source).await?;
        drop(self.measurements);
        join_within(self.vision).await??;
        if let Some(v) = self.view {
            join_within(v).await?;
        }
        drop(self.telemetry);
        drop(self.live_states);
        let live = match self.live {
            Some(server) => match tokio::task::spawn_blocking(move || server.finish()).await {
                Ok(c) => Some(c),
                Err(_) => return Err(DaemonError::Hung("live")),
            },
            None => None,
        };
        let telemetry_writer = self.telemetry_writer;
        let written = match tokio::task::spawn_blocking(move || telemetry_writer.join()).await {
            Ok(Ok(r)) => r?,
            _ => return Err(DaemonError::Hung("telemetry")),
        };
        let sender = match self.sender.await {
            Ok(r) => r?,
            Err(join) => std::panic::resume_unwind(join.into_panic()),
        };
        Ok(Stopped {
            counters: self.counters,
            frames_dropped: self.frames.dropped(),
            sender,
            mcap: written.mcap,
            images_dropped: self.images_dropped.load(Ordering::Relaxed),
            live,
        })
    }
}

/// Joins a stage, giving up (and naming it) after [`STOP_WITHIN`].
async fn join_within<T: Send + 'static>(stage: Stage<T>) -> Result<T, DaemonError> {
    stage.join_within(STOP_WITHIN).await.map_err(|hung| DaemonError::Hung(hung.name))
}
