//! `aar-hil replay`: the vision pipeline over a recording or an image folder,
//! one telemetry row per frame.
//!
//! The CSV's first columns are fixed by issue 5:
//! `frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz` — status `tracking`,
//! `held` or `lost`, markers the number of matched LEDs, t (m) and r (a
//! Rodrigues vector, rad) of `cam_from_rcv` (empty when lost). Then
//! `rms_px,blobs,full_frame,error`: the reprojection error, the LED
//! candidates found, whether the whole frame was searched, and the per-frame
//! error (a frame of the wrong size, an unreadable image), if any.
//!
//! Frames are read as fast as the pipeline takes them. Bayer and mono frames
//! are converted to BGR first. A frame that cannot be read or measured is a
//! `lost` row with its error, and the replay goes on; it stops after 100
//! consecutive source errors, since a source that fails that often is broken.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use crate::calibration::CameraModel;
use crate::calibration::model_file::ModelFileError;
use crate::camera::FrameSource;
use crate::camera::replay::{self, Pace, ReplayOptions};
use crate::camera::{CameraError, bayer};
use crate::vision::pose::rodrigues;
use crate::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig, VisionError};

/// What to replay and where the results go.
#[derive(Debug, Clone)]
pub struct ReplayJob {
    /// An image folder or an `.mcap` recording.
    pub source: PathBuf,
    /// Camera model file (OpenCV FileStorage or ROS YAML); `None`: the
    /// nominal 700x540, 41° model without distortion.
    pub calibration: Option<PathBuf>,
    /// LED layout CSV; `None`: the config's layout.
    pub markers: Option<PathBuf>,
    /// Rough first pose, overriding the config's `initial_pose`.
    pub initial_pose: Option<Isometry3<f64>>,
    pub telemetry: PathBuf,
    /// Debug PNGs for the first `debug_frames` frames.
    pub debug_dir: Option<PathBuf>,
    pub debug_frames: u64,
    pub vision: VisionConfig,
}

/// Counts of one replay.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReplaySummary {
    pub frames: u64,
    pub tracking: u64,
    pub held: u64,
    pub lost: u64,
    /// Frames that produced an error (counted in `lost` too).
    pub errors: u64,
}

/// Why a replay could not run. `is_bad_input` tells the CLI's exit code.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Model(#[from] ModelFileError),
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error("{0}")]
    Source(CameraError),
    #[error("{path}: {source}")]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: stopped after {count} consecutive unreadable frames (last: {last})")]
    BrokenSource { path: PathBuf, count: u32, last: String },
}

impl ReplayError {
    /// Errors the user fixes by changing arguments or files (exit 2).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            ReplayError::Model(_) | ReplayError::Source(_) | ReplayError::Vision(VisionError::Markers { .. })
        )
    }
}

/// The header of the telemetry CSV.
pub const HEADER: &str = "frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz,rms_px,blobs,full_frame,error";

/// The marker layout: `--markers`, else the config's CSV, else its inline
/// list, else the shipped default.
pub fn layout(markers: Option<&Path>, cfg: &VisionConfig) -> Result<MarkerLayout, VisionError> {
    if let Some(p) = markers.or(cfg.markers_csv.as_deref()) {
        return MarkerLayout::load_csv(p);
    }
    Ok(cfg.markers_m.as_deref().map(MarkerLayout::from_rows).unwrap_or_default())
}

fn csv_escape(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
}

/// Runs the job; `progress` is called every 100 frames with the count so far.
pub fn run(job: &ReplayJob, mut progress: impl FnMut(&ReplaySummary)) -> Result<ReplaySummary, ReplayError> {
    let model = match &job.calibration {
        Some(p) => CameraModel::load(p)?,
        None => CameraModel::from_hfov(700, 540, 41.0),
    };
    let layout = layout(job.markers.as_deref(), &job.vision)?;
    let mut pipeline = Pipeline::new(&job.vision, &model, layout, job.initial_pose)?;
    let opts = ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() };
    // Decode ahead on a second thread while this one measures (8 frames of
    // 700x540 BGR are 9 MB).
    let mut source = crate::camera::prefetch::Prefetch::new(
        replay::open(&job.source, &opts).map_err(ReplayError::Source)?,
        8,
    );
    if let Some(d) = &job.debug_dir {
        std::fs::create_dir_all(d).map_err(|source| ReplayError::Output { path: d.clone(), source })?;
    }
    let out_err = |source| ReplayError::Output { path: job.telemetry.clone(), source };
    let mut out = BufWriter::new(File::create(&job.telemetry).map_err(out_err)?);
    writeln!(out, "{HEADER}").map_err(out_err)?;
    let mut summary = ReplaySummary::default();
    let mut consecutive_errors = 0u32;
    loop {
        let next = source.next_frame();
        let row = match next {
            Ok(None) => break,
            Err(e) => {
                consecutive_errors += 1;
                if consecutive_errors >= 100 {
                    return Err(ReplayError::BrokenSource {
                        path: job.source.clone(),
                        count: consecutive_errors,
                        last: e.to_string(),
                    });
                }
                summary.errors += 1;
                summary.lost += 1;
                format!("{},,lost,0,,,,,,,,,,{}", summary.frames, csv_escape(&e.to_string()))
            }
            Ok(Some(raw)) => {
                consecutive_errors = 0;
                let keep = job.debug_dir.is_some() && summary.frames < job.debug_frames;
                pipeline.set_keep_debug(keep);
                let measured = bayer::to_bgr(&raw).map_err(|e| e.to_string()).and_then(|frame| {
                    let m = pipeline.process(&frame).map_err(|e| e.to_string())?;
                    Ok((frame, m))
                });
                match measured {
                    Err(e) => {
                        summary.errors += 1;
                        summary.lost += 1;
                        format!("{},{},lost,0,,,,,,,,,,{}", raw.seq, raw.stamp_ns, csv_escape(&e))
                    }
                    Ok((frame, m)) => {
                        if keep && let Some(d) = &job.debug_dir {
                            crate::vision::debug::write_debug(d, &frame, pipeline.debug_view())?;
                        }
                        match m.status {
                            TrackStatus::Tracking => summary.tracking += 1,
                            TrackStatus::Held => summary.held += 1,
                            TrackStatus::Lost => summary.lost += 1,
                        }
                        let pose = m.cam_from_rcv.map_or_else(
                            || ",,,,,".to_string(),
                            |p| {
                                let (t, r) = (p.translation.vector, rodrigues(&p));
                                format!("{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", t.x, t.y, t.z, r.x, r.y, r.z)
                            },
                        );
                        format!(
                            "{},{},{},{},{pose},{:.4},{},{},",
                            m.seq,
                            m.stamp_ns,
                            m.status.as_str(),
                            m.markers,
                            m.rms_px,
                            m.blobs,
                            u8::from(m.full_frame)
                        )
                    }
                }
            }
        };
        writeln!(out, "{row}").map_err(out_err)?;
        summary.frames += 1;
        if summary.frames % 100 == 0 {
            progress(&summary);
        }
    }
    out.flush().map_err(out_err)?;
    Ok(summary)
}
