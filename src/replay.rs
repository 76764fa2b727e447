//! `aar-hil replay`: the vision pipeline over a recording or an image folder,
//! one telemetry row per frame.
//!
//! The CSV's first columns are fixed (`tests/vision_replay.rs` reads them):
//! `frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz` — status `tracking`,
//! `held` or `lost`, markers the number of matched LEDs, t (m) and r (a
//! Rodrigues vector, rad) of `cam_from_rcv` (empty when lost). Then
//! `rms_px,blobs,full_frame,acquire_leds,acquire_rms_px,confirming,occluded,error`:
//! the reprojection error, the LED candidates found, whether the whole frame
//! was searched, before the first lock the most LEDs acquisition matched and
//! the smallest residual it reached (why it did not lock; empty while
//! tracking), while a first lock is being confirmed the frames it has been
//! found in (`[vision] lock_confirm_frames`; empty otherwise), the LED
//! candidates taken as cut by the boom (0 unless the recording says where
//! the boom was, below), and the per-frame error (a frame of the wrong
//! size, an unreadable image), if any.
//!
//! An MCAP recording of a run on FlightGear's view keeps what the vision
//! was told of the boom in each frame ([`recorded_occluders`]); the replay
//! tells the pipeline the same on the same frames, so the recording
//! measures as it did live ([`ReplayJob::recorded_boom`]). It also keeps
//! what the run measured through besides the camera's model (carried with
//! each frame): the screen a rig's camera filmed and the camera's defect
//! map ([`recorded_chain`]); given neither, the replay takes them, so a
//! recording of the rig replays with no file of the lab it was made in.
//!
//! Frames are read as fast as the pipeline takes them (or at the recorded
//! rate, [`Pace::RealTime`]). Bayer and mono frames are converted to BGR
//! first. A frame that cannot be read or measured is a `lost` row with its
//! error, and the replay goes on; it stops after 100 consecutive source
//! errors, since a source that fails that often is broken.
//!
//! The orchestration is the daemon's ([`crate::daemon::stages`]): the source
//! thread reads (and decodes) ahead while the vision thread measures, and
//! this thread writes the rows. Unlike the live modes, the hand-overs here
//! are lossless: the source waits for the vision and the vision for the
//! writer, so every frame of the recording gets its row, in order.

pub mod recorded_camera;
pub mod recorded_chain;
pub mod recorded_occluders;
pub mod row;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, sync_channel};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use tokio_util::sync::CancellationToken;

use crate::calibration::CameraModel;
use crate::calibration::model_file::ModelFileError;
use crate::camera::defects::DefectMap;
use crate::camera::replay::{self, Pace, ReplayOptions};
use crate::camera::{CameraError, SourceFault};
use crate::daemon::stages::{
    self, DebugImages, Feed, OccluderFeed, StageCounters, VisionEvent, VisionOut, VisionStage,
};
use crate::live::mcap_log::CHAIN_TOPIC;
use crate::telemetry::chain_record::ScreenRecord;
use crate::vision::camera_chain::{CameraChain, FilmedScreen, FilmedScreenError, ScreenInput, check_fit};
use crate::vision::{Pipeline, TrackStatus, VisionConfig, VisionError};
use row::Row;

/// How often `progress` is called: often enough for a progress bar; a
/// caller that logs picks its own, longer interval.
pub const PROGRESS_EVERY: Duration = Duration::from_millis(250);
/// Measured frames the writer may lag behind the vision.
const ROW_QUEUE: usize = 8;

/// What to replay and where the results go.
#[derive(Debug, Clone)]
pub struct ReplayJob {
    /// An image folder or an `.mcap` recording.
    pub source: PathBuf,
    /// The image topic of an MCAP recording (`sensor_msgs/msg/Image` or
    /// `CompressedImage`); `None`: this program's, `/camera/image`.
    pub topic: Option<String>,
    /// Significant bits of an MCAP recording's 16-bit samples
    /// ([`ReplayOptions::sample_bits`]).
    pub sample_bits: u8,
    /// Camera model file (OpenCV FileStorage or ROS YAML); `None`: the
    /// camera info an MCAP recording carries beside its frames
    /// ([`recorded_camera`]), else the nominal 700x540, 41° model without
    /// distortion.
    pub calibration: Option<PathBuf>,
    /// The recording camera's hot photosites (`aar-hil defect-map`),
    /// replaced in each frame before it is measured; `None`: the map an
    /// MCAP recording says the run replaced ([`recorded_chain`]), else none.
    pub defect_map: Option<PathBuf>,
    /// LED layout CSV; `None`: the config's layout.
    pub markers: Option<PathBuf>,
    /// Rough first pose, overriding the config's `initial_pose`.
    pub initial_pose: Option<Isometry3<f64>>,
    pub telemetry: PathBuf,
    /// Debug PNGs for the first `debug_frames` frames.
    pub debug_dir: Option<PathBuf>,
    pub debug_frames: u64,
    pub vision: VisionConfig,
    /// As fast as possible, or at the rate the recording's timestamps say.
    pub pace: Pace,
    /// The monitor the camera filmed, on the rig: detections go through the
    /// lens model and the screen homography into FlightGear's camera, and
    /// poses are measured there, as `run` measures them.
    pub screen: ScreenChoice,
    /// Tell the pipeline where the boom was in each frame, where an MCAP
    /// recording says so ([`recorded_occluders`]); `false` measures the
    /// frames as if nothing hid the LEDs.
    pub recorded_boom: bool,
}

/// Which monitor, if any, a replay's camera filmed.
#[derive(Debug, Clone, PartialEq)]
pub enum ScreenChoice {
    /// The one an MCAP recording says the run measured through
    /// ([`recorded_chain`]); none when it says none or nothing.
    Recorded,
    /// The one a homography file describes.
    Given(ScreenInput),
    /// None: the frames are the measuring camera's own.
    Off,
}

/// Counts of one replay (the first keys of `aar-hil replay`'s summary line).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ReplaySummary {
    pub frames: u64,
    pub tracking: u64,
    pub held: u64,
    pub lost: u64,
    /// Frames that produced an error (counted in `lost` too).
    pub errors: u64,
    /// Frames the recording says the vision was told of an occluder in (the
    /// boom), told so again (0 when it says nothing or `recorded_boom` is
    /// off).
    pub told_boom: u64,
}

impl ReplaySummary {
    /// Counts one frame the vision handed over, by its state.
    fn count(&mut self, m: &VisionOut) {
        if m.error.is_some() {
            self.errors += 1;
            self.lost += 1;
            return;
        }
        match m.status {
            TrackStatus::Tracking => self.tracking += 1,
            TrackStatus::Held => self.held += 1,
            TrackStatus::Lost => self.lost += 1,
        }
    }
}

/// Why a replay could not run. `is_bad_input` tells the CLI's exit code.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Model(#[from] ModelFileError),
    #[error(transparent)]
    Defects(#[from] crate::camera::defects::DefectError),
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error(transparent)]
    Screen(#[from] FilmedScreenError),
    #[error("{0}")]
    Source(CameraError),
    #[error(transparent)]
    Live(crate::live::LiveServerError),
    #[error("{path}: {source}")]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: stopped after {count} consecutive unreadable frames (last: {last})")]
    BrokenSource { path: PathBuf, count: u32, last: SourceFault },
}

impl ReplayError {
    /// Errors the user fixes by changing arguments or files (exit 2).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            ReplayError::Model(_)
                | ReplayError::Defects(_)
                | ReplayError::Screen(_)
                | ReplayError::Source(_)
                | ReplayError::Vision(VisionError::Markers { .. } | VisionError::Template { .. })
        )
    }
}

/// The frames the job's source holds, where known before reading it
/// ([`replay::frame_count`]): a progress bar's total.
#[must_use]
pub fn expected_frames(job: &ReplayJob) -> Option<u64> {
    replay::frame_count(&job.source, &job.options())
}

impl ReplayJob {
    /// How the source is read: at the job's pace, from its topic.
    fn options(&self) -> ReplayOptions {
        let defaults = ReplayOptions::default();
        ReplayOptions {
            pace: self.pace,
            topic: self.topic.clone().unwrap_or(defaults.topic.clone()),
            sample_bits: self.sample_bits,
            ..defaults
        }
    }
}

/// Runs the job; `progress` is called every [`PROGRESS_EVERY`] with the
/// counts so far.
pub fn run(job: &ReplayJob, progress: impl FnMut(&ReplaySummary)) -> Result<ReplaySummary, ReplayError> {
    run_until(job, CancellationToken::new(), progress)
}

/// [`run`], ending early (with every row so far written and flushed) when
/// `stop` fires, e.g. on SIGINT or SIGTERM.
pub fn run_until(
    job: &ReplayJob,
    stop: CancellationToken,
    progress: impl FnMut(&ReplaySummary),
) -> Result<ReplaySummary, ReplayError> {
    run_with_live(job, None, stop, progress).map(|(s, _)| s)
}

/// [`run_until`], serving the frames, their annotations and the camera
/// calibration to the live view (`replay --foxglove`) as they are measured.
pub fn run_with_live(
    job: &ReplayJob,
    live: Option<&crate::live::LiveOptions>,
    stop: CancellationToken,
    progress: impl FnMut(&ReplaySummary),
) -> Result<(ReplaySummary, Option<crate::live::LiveCounts>), ReplayError> {
    let model = match &job.calibration {
        Some(p) => CameraModel::load(p)?,
        None => recording_model(job)?,
    };
    let recorded = if replay::is_mcap(&job.source) {
        recorded_chain::read(&job.source).map_err(ReplayError::Source)?
    } else {
        None
    };
    let origin = format!("{} {CHAIN_TOPIC}", job.source.display());
    let defects = match &job.defect_map {
        Some(p) => Some(DefectMap::load(p)?),
        None => recorded.as_ref().and_then(|c| c.defect_map(&origin)).transpose()?.inspect(|map| {
            tracing::info!(
                sites = map.sites.len(),
                "no defect map given: the one the recording was measured with"
            );
        }),
    }
    .map(Arc::new);
    let layout = job.vision.layout(job.markers.as_deref())?;
    let screen = match &job.screen {
        ScreenChoice::Given(s) => Some(s.load(&model)?),
        ScreenChoice::Off => None,
        ScreenChoice::Recorded => match recorded.as_ref().and_then(|c| c.screen.as_ref()) {
            Some(r) => Some(recorded_screen(r, &model, &origin)?),
            None => None,
        },
    };
    let chain = match screen {
        Some(s) => CameraChain::through_screen(&model, s),
        None => CameraChain::direct(&model),
    };
    let pipeline = Pipeline::with_chain(&job.vision, chain, layout, job.initial_pose)?;
    let opts = job.options();
    let source = replay::open(&job.source, &opts).map_err(ReplayError::Source)?;
    let told = if job.recorded_boom && replay::is_mcap(&job.source) {
        recorded_occluders::read(&job.source, &opts.topic).map_err(ReplayError::Source)?
    } else {
        None
    };
    if let Some(d) = &job.debug_dir {
        std::fs::create_dir_all(d).map_err(|source| ReplayError::Output { path: d.clone(), source })?;
    }
    let out_err = |source| ReplayError::Output { path: job.telemetry.clone(), source };
    let out = BufWriter::new(File::create(&job.telemetry).map_err(out_err)?);

    let spawn_err = |source| ReplayError::Output { path: "replay thread".into(), source };
    let counters = Arc::new(StageCounters::default());
    let (frames, source_thread) =
        stages::spawn_source(source, Feed::File, stop.clone(), counters.clone()).map_err(spawn_err)?;
    let mut stage = VisionStage::new(pipeline);
    stage.defects = defects;
    let told_boom = told.as_ref().map_or(0, |t| t.frames_told() as u64);
    if let Some(t) = told {
        tracing::info!(
            frames = t.per_frame.len(),
            told_boom,
            "the recording says where the boom was: the vision is told so on each frame"
        );
        stage.occluders = Some(OccluderFeed::Recorded(t.per_frame.into()));
    }
    stage.debug = job.debug_dir.clone().map(|dir| DebugImages { dir, frames: job.debug_frames, every: 1 });
    // A replay has no control: the state hand-over is dropped at once.
    let live = match live {
        Some(o) => match crate::live::LiveServer::start(o, model.clone()) {
            Ok((server, images, _states)) => {
                stage.live = Some(images);
                Some(server)
            }
            Err(e) => {
                stop.cancel();
                frames.close();
                let _ = source_thread.join();
                return Err(ReplayError::Live(e));
            }
        },
        None => None,
    };
    let (rows_tx, rows_rx) = sync_channel::<VisionEvent>(ROW_QUEUE);
    let vision_thread = match stages::spawn_vision(stage, frames.clone(), rows_tx, counters) {
        Ok(t) => t,
        Err(e) => {
            frames.close();
            let _ = source_thread.join();
            return Err(spawn_err(e));
        }
    };

    // This thread writes; when it stops early (an error), dropping the rows'
    // receiver stops the vision, which closes the hand-over and so the source.
    let written = write_rows(job, out, rows_rx, progress);
    stop.cancel();
    let vision = vision_thread.join();
    frames.close();
    let _ = source_thread.join();
    let live = live.map(crate::live::LiveServer::finish);
    let summary = ReplaySummary { told_boom, ..written? };
    match vision {
        Ok(Ok(())) => Ok((summary, live)),
        Ok(Err(e)) => Err(ReplayError::Vision(e)),
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

/// The screen a recording says its camera filmed, checked to fit `model`
/// as a homography file is.
fn recorded_screen(r: &ScreenRecord, model: &CameraModel, origin: &str) -> Result<FilmedScreen, ReplayError> {
    let screen =
        r.screen().map_err(|reason| FilmedScreenError::Record { origin: origin.to_string(), reason })?;
    check_fit(&screen.homography, model, None)
        .map_err(|source| FilmedScreenError::Fit { path: origin.into(), source })?;
    tracing::info!(
        screen_px = ?(screen.virtual_camera.width, screen.virtual_camera.height),
        field_of_view_deg = r.field_of_view_deg,
        "no screen homography given: the recording's camera filmed FlightGear's screen, and is measured through it"
    );
    Ok(screen)
}

/// The model of a job given no calibration: the camera info an MCAP
/// recording carries beside its frames ([`recorded_camera`]), else the
/// nominal 700x540, 41° camera.
fn recording_model(job: &ReplayJob) -> Result<CameraModel, ReplayError> {
    if replay::is_mcap(&job.source)
        && let Some((topic, model)) =
            recorded_camera::read(&job.source, &job.options().topic).map_err(ReplayError::Source)?
    {
        tracing::info!(
            topic,
            size = %format!("{}x{}", model.width, model.height),
            fx_px = model.fx,
            "no calibration given: the camera model the recording carries"
        );
        return Ok(model);
    }
    tracing::warn!("no calibration: using the nominal 700x540, 41 degree camera without distortion");
    Ok(CameraModel::nominal())
}

/// One CSV row per event, in source order, until the vision ends.
fn write_rows(
    job: &ReplayJob,
    mut out: BufWriter<File>,
    rows: Receiver<VisionEvent>,
    mut progress: impl FnMut(&ReplaySummary),
) -> Result<ReplaySummary, ReplayError> {
    let out_err = |source| ReplayError::Output { path: job.telemetry.clone(), source };
    writeln!(out, "{}", row::header()).map_err(out_err)?;
    let mut summary = ReplaySummary::default();
    let mut consecutive_errors = 0u32;
    let mut last_progress = Instant::now();
    for event in rows {
        let row = match event {
            VisionEvent::SourceFault(e) => {
                consecutive_errors += 1;
                if consecutive_errors >= 100 {
                    return Err(ReplayError::BrokenSource {
                        path: job.source.clone(),
                        count: consecutive_errors,
                        last: e,
                    });
                }
                summary.errors += 1;
                summary.lost += 1;
                Row::fault(summary.frames, None, e.to_string())
            }
            VisionEvent::Measured(m) => {
                consecutive_errors = 0;
                let row = Row::measured(&m);
                summary.count(&m);
                row
            }
        };
        writeln!(out, "{}", row.to_csv()).map_err(out_err)?;
        summary.frames += 1;
        if last_progress.elapsed() >= PROGRESS_EVERY {
            progress(&summary);
            last_progress = Instant::now();
        }
    }
    out.flush().map_err(out_err)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn job(dir: &Path) -> ReplayJob {
        ReplayJob {
            source: dir.join("broken.mcap"),
            topic: None,
            sample_bits: 16,
            calibration: None,
            defect_map: None,
            markers: None,
            initial_pose: None,
            telemetry: dir.join("t.csv"),
            debug_dir: None,
            debug_frames: 0,
            vision: VisionConfig::default(),
            pace: Pace::Fast,
            screen: ScreenChoice::Recorded,
            recorded_boom: true,
        }
    }

    fn lost_frame(seq: u64) -> VisionEvent {
        VisionEvent::Measured(VisionOut {
            seq,
            stamp_ns: seq * 10,
            received_at: Instant::now(),
            queue_ms: 0.0,
            vision_ms: 1.0,
            status: TrackStatus::Lost,
            markers: 0,
            cam_from_rcv: None,
            rms_px: f64::NAN,
            blobs: 2,
            full_frame: true,
            acquire_matched: 3,
            acquire_rms_px: Some(4.5),
            confirming: 0,
            occluded: 0,
            error: None,
        })
    }

    fn rows(job: &ReplayJob, events: Vec<VisionEvent>) -> Result<ReplaySummary, ReplayError> {
        let (tx, rx) = sync_channel(events.len().max(1));
        for e in events {
            tx.send(e).unwrap();
        }
        drop(tx);
        let out = BufWriter::new(File::create(&job.telemetry).unwrap());
        write_rows(job, out, rx, |_| {})
    }

    fn fault(reason: &str) -> VisionEvent {
        VisionEvent::SourceFault(SourceFault::new(CameraError::Lost {
            camera: "t".into(),
            reason: reason.into(),
        }))
    }

    #[test]
    fn source_errors_are_rows_in_order_until_100_in_a_row() {
        let dir = tempfile::tempdir().unwrap();
        let job = job(dir.path());
        // 99 errors in a row, a frame, 99 more: every one a row.
        let mut events: Vec<VisionEvent> = (0..99).map(|i| fault(&format!("e{i}"))).collect();
        events.push(lost_frame(7));
        events.extend((0..99).map(|i| fault(&format!("f{i}"))));
        let s = rows(&job, events).unwrap();
        assert_eq!((s.frames, s.errors, s.lost), (199, 198, 199));
        let text = std::fs::read_to_string(&job.telemetry).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], row::header());
        assert_eq!(lines[1], "0,,lost,0,,,,,,,,,,,,,,\"camera t: e0\"");
        assert_eq!(lines[100], "7,70,lost,0,,,,,,,NaN,2,1,3,4.5000,,0,");
        assert_eq!(lines[101], "100,,lost,0,,,,,,,,,,,,,,\"camera t: f0\"");
        // The 100th in a row stops the replay, naming the source and the last error.
        let events = (0..150).map(|i| fault(&format!("g{i}"))).collect();
        match rows(&job, events) {
            Err(ReplayError::BrokenSource { path, count: 100, last }) => {
                assert_eq!(path, job.source);
                assert_eq!(last.to_string(), "camera t: g99");
            }
            other => panic!("{other:?}"),
        }
    }
}
