//! Calibration views from a stream of frames (a camera, or a recording of
//! one) instead of a folder of photographs: each frame is searched for the
//! board, and a frame is kept only when its corners differ from those of
//! every view kept so far (the operator holds the board at a new pose), so
//! a board held still for seconds gives one view, not ninety. Kept views are
//! written as PNG images into a folder, which `calibrate --images` (or
//! `calibrate-screen --images`) then reads: the views of a calibration stay
//! on disk for the record.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

use super::chessboard::{self, Board, SubPixWindow};
use crate::camera::{CameraError, Frame, FrameSource, bayer};

/// Why views could not be collected.
#[derive(Debug, thiserror::Error)]
pub enum LiveViewsError {
    #[error("{0}")]
    Source(#[from] CameraError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot write the view")]
    Write { path: PathBuf },
    #[error("OpenCV failed while {doing}: {source}")]
    OpenCv {
        doing: &'static str,
        #[source]
        source: opencv::Error,
    },
}

fn cv(doing: &'static str) -> impl FnOnce(opencv::Error) -> LiveViewsError {
    move |source| LiveViewsError::OpenCv { doing, source }
}

/// When to stop and what counts as a new view.
#[derive(Debug, Clone, Copy)]
pub struct PickOptions {
    /// Stop after this many views.
    pub views: usize,
    /// A view is new when its corners are on average at least this far
    /// (pixels) from those of every kept view.
    pub min_shift_px: f64,
    /// Stop after this long even with fewer views.
    pub timeout: Duration,
}

/// What the stream gave.
#[derive(Debug, Clone, Default)]
pub struct Picked {
    pub frames: u64,
    pub with_board: u64,
    pub kept: Vec<PathBuf>,
    /// Errors from the source (frames lost), which do not end the collection.
    pub source_errors: u64,
}

/// A frame as 8-bit BGR (Bayer demosaiced) and grey images.
fn bgr_and_grey(frame: &Frame) -> Result<(Mat, Mat), LiveViewsError> {
    let bgr = bayer::to_bgr(frame)?;
    let rows = i32::try_from(bgr.height).unwrap_or(i32::MAX);
    let flat =
        Mat::new_rows_cols_with_data::<u8>(rows, i32::try_from(bgr.width * 3).unwrap_or(i32::MAX), &bgr.data)
            .map_err(cv("wrapping the frame"))?;
    let img = flat.reshape(3, rows).and_then(|m| m.try_clone()).map_err(cv("wrapping the frame"))?;
    let mut grey = Mat::default();
    imgproc::cvt_color_def(&img, &mut grey, imgproc::COLOR_BGR2GRAY).map_err(cv("converting to grey"))?;
    Ok((img, grey))
}

fn mean_shift(a: &Vector<Point2f>, b: &Vector<Point2f>) -> f64 {
    let n = a.len().min(b.len()).max(1);
    a.iter().zip(b.iter()).map(|(p, q)| f64::from((p.x - q.x).hypot(p.y - q.y))).sum::<f64>() / n as f64
}

fn write_png(path: &Path, img: &Mat) -> Result<(), LiveViewsError> {
    if imgcodecs::imwrite_def(path, img).unwrap_or(false) {
        Ok(())
    } else {
        Err(LiveViewsError::Write { path: path.to_owned() })
    }
}

/// Reads frames until `opts.views` distinct views of `board` are kept (or
/// the source ends, the timeout passes, or `stop` says so); writes each as
/// `DIR/view-NNN.png`.
pub fn pick_board_views(
    source: &mut dyn FrameSource,
    board: &Board,
    opts: PickOptions,
    dir: &Path,
    stop: &tokio_util::sync::CancellationToken,
    mut progress: impl FnMut(&Picked),
) -> Result<Picked, LiveViewsError> {
    std::fs::create_dir_all(dir).map_err(|source| LiveViewsError::Io { path: dir.to_owned(), source })?;
    let t0 = Instant::now();
    let mut picked = Picked::default();
    let mut kept_corners: Vec<Vector<Point2f>> = Vec::new();
    while picked.kept.len() < opts.views && t0.elapsed() < opts.timeout && !stop.is_cancelled() {
        let frame = match next_counted(source, &mut picked) {
            Some(Some(f)) => f,
            Some(None) => continue,
            None => break,
        };
        let (bgr, grey) = bgr_and_grey(&frame)?;
        // The quick pass only: a frame is refined (and kept) only when new.
        let det = chessboard::detect(&grey, board, SubPixWindow::Adaptive)
            .map_err(cv("detecting the chessboard"))?;
        if !det.found {
            continue;
        }
        picked.with_board += 1;
        if kept_corners.iter().any(|k| mean_shift(k, &det.corners) < opts.min_shift_px) {
            continue;
        }
        let path = dir.join(format!("view-{:03}.png", picked.kept.len()));
        write_png(&path, &bgr)?;
        kept_corners.push(det.corners);
        picked.kept.push(path);
        progress(&picked);
    }
    Ok(picked)
}

/// The source's next frame, counted in `picked`: `None` when the source has
/// ended, `Some(None)` for a frame it could not deliver (counted as a source
/// error; the caller tries the next one).
fn next_counted(source: &mut dyn FrameSource, picked: &mut Picked) -> Option<Option<Frame>> {
    match source.next_frame() {
        Ok(Some(f)) => {
            picked.frames += 1;
            Some(Some(f))
        }
        Ok(None) => None,
        Err(e) => {
            picked.source_errors += 1;
            tracing::debug!(error = %e, "no frame");
            Some(None)
        }
    }
}

/// Writes the next `count` frames of the source (after skipping `skip`, so
/// that a pattern just put on screen is shown) as `DIR/frame-NNN.png`.
pub fn save_frames(
    source: &mut dyn FrameSource,
    count: usize,
    skip: usize,
    dir: &Path,
    timeout: Duration,
) -> Result<Picked, LiveViewsError> {
    std::fs::create_dir_all(dir).map_err(|source| LiveViewsError::Io { path: dir.to_owned(), source })?;
    let t0 = Instant::now();
    let mut picked = Picked::default();
    while picked.kept.len() < count && t0.elapsed() < timeout {
        let frame = match next_counted(source, &mut picked) {
            Some(Some(f)) => f,
            Some(None) => continue,
            None => break,
        };
        if picked.frames as usize <= skip {
            continue;
        }
        let (bgr, _) = bgr_and_grey(&frame)?;
        let path = dir.join(format!("frame-{:03}.png", picked.kept.len()));
        write_png(&path, &bgr)?;
        picked.kept.push(path);
    }
    Ok(picked)
}
