//! The first stage: where frames come from.
//!
//! Everything downstream sees a [`FrameSource`]; the GigE camera, a replay of
//! recorded footage, FlightGear's window and the synthetic renderer
//! ([`crate::synthetic`]) implement it. The trait is
//! blocking on purpose: Aravis objects are `Send` but not `Sync`, so one
//! thread owns a camera, and the other sources are simplest as plain loops.
//!
//! - [`frame`]: `Frame` and `PixelFormat`.
//! - [`bayer`]: Bayer mosaic to BGR with OpenCV (the conversion code OpenCV names the other way round).
//! - [`aravis`]: the GigE Vision camera through Aravis, with reconnects and counters.
//! - [`latest`]: the latest-frame hand-over between threads.
//! - [`replay`]: image folders and MCAP recordings as sources, paced and looped.
//! - [`recorder`]: recordings in MCAP (ROS 2 `sensor_msgs/msg/Image` in CDR).
//! - [`ros2`]: the CDR encoding of the ROS 2 messages recordings hold.
//! - [`defects`]: hot photosites found in dark frames and replaced before demosaicing.
//! - [`config`]: the `[camera]` config section.

pub mod aravis;
pub mod bayer;
pub mod config;
pub mod defects;
pub mod frame;
pub mod latest;
pub mod recorder;
pub mod replay;
pub mod ros2;
pub mod stream_counters;
pub mod x11;

use std::path::PathBuf;

pub use frame::{Frame, FrameCoding, PixelFormat, exposure_age_ms};
pub use stream_counters::StreamCounters;

/// A source of frames.
pub trait FrameSource: Send {
    /// The next frame. `Ok(None)` is a clean end (a recording finished);
    /// `Err` is a fault the caller may log and retry after.
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError>;

    /// A short human-readable name for logs, e.g. `aravis 192.168.1.20`.
    fn describe(&self) -> String;

    /// The stream's health counters, for sources that have them (the GigE
    /// camera: completed, failed and underrun buffers, missing and resent
    /// packets, frames dropped downstream).
    fn counters(&self) -> Option<StreamCounters> {
        None
    }
}

/// What a frame source can fail with. Each variant names what is at fault:
/// the file and, where it applies, the frame index (0-based, in source order).
/// Why a source has no frames, as handed over to everyone downstream: one
/// [`CameraError`] shared, since a hand-over may give it to several readers
/// and the error itself (holding an I/O error) cannot be copied.
#[derive(Debug, Clone)]
pub struct SourceFault(std::sync::Arc<CameraError>);

impl SourceFault {
    #[must_use]
    pub fn new(e: CameraError) -> Self {
        Self(std::sync::Arc::new(e))
    }

    /// The source's error.
    #[must_use]
    pub fn error(&self) -> &CameraError {
        &self.0
    }
}

impl std::fmt::Display for SourceFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for SourceFault {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A frame whose buffer does not match its width, height and format.
    #[error("frame {seq}: {len} bytes do not hold {width}x{height} {format:?}")]
    BadFrame { seq: u64, width: u32, height: u32, format: PixelFormat, len: usize },
    /// An I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// An image folder without a single PNG or JPEG file.
    #[error("{}: no PNG or JPEG images in this folder", path.display())]
    EmptyFolder { path: PathBuf },
    /// An image in a folder whose size differs from the folder's first image.
    #[error(
        "{} (frame {frame}): {width}x{height} differs from the first image's {first_width}x{first_height}",
        path.display()
    )]
    SizeMismatch { path: PathBuf, frame: u64, width: u32, height: u32, first_width: u32, first_height: u32 },
    /// A file that could not be decoded as an image.
    #[error("{} (frame {frame}): {reason}", path.display())]
    Decode { path: PathBuf, frame: u64, reason: String },
    /// A malformed side file, e.g. `timestamps.csv` (`line` is 1-based).
    #[error("{}:{line}: {reason}", path.display())]
    BadSideFile { path: PathBuf, line: usize, reason: String },
    /// A truncated or corrupt MCAP file, or one without usable images.
    /// `frame` is the index of the image message at fault, when there is one.
    #[error("{}{}: {reason}", path.display(), frame.map(|f| format!(" (frame {f})")).unwrap_or_default())]
    Mcap { path: PathBuf, frame: Option<u64>, reason: String },
    /// An image message whose `encoding` this program cannot turn into a [`PixelFormat`].
    #[error(
        "{} (frame {frame}): unsupported image encoding {encoding:?} (read: {})",
        path.display(),
        crate::camera::ros2::read_encodings()
    )]
    UnsupportedEncoding { path: PathBuf, frame: u64, encoding: String },
    /// The camera is lost or cannot be opened; the source keeps retrying.
    #[error("camera {camera}: {reason}")]
    Lost { camera: String, reason: String },
    /// A bad `[camera]` setting (the key is named).
    #[error("{key}: {reason}")]
    Config { key: String, reason: String },
    /// An OpenCV call failed on a frame.
    #[error("frame {seq}: OpenCV {op}: {reason}")]
    OpenCv { seq: u64, op: &'static str, reason: String },
}
