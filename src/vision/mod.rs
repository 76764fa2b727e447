//! Visual measurement: from a frame to the receiver's pose (Duan & Zhang 2015,
//! sections III and VI-C).
//!
//! The stages, one file each and each callable alone:
//! - [`colour_registration`]: the lens's lateral colour undone (red and blue
//!   planes put back on the green one), when the calibration measured it.
//! - [`saliency`]: Itti-Koch-Niebur saliency and the region of interest (VI-C).
//! - [`leds`]: HSI colour segmentation (eq. 1-4), morphology, connected
//!   components, blob filters and intensity-weighted sub-pixel centroids.
//! - [`matching`]: Munkres assignment of blobs to LEDs (eq. 11-12), gated.
//! - [`pose`]: GLSDC (eq. 19-24) and LHM (eq. 13-18).
//! - `region_planes`: the chroma test's per-pixel planes of a region (red
//!   dominance, over-exposed pixels, the noise histogram), measured once
//!   per frame where [`leds`] searches regions that hold one another.
//! - [`block_grid`]: whether a frame shows a JPEG's 8x8 block grid, which
//!   chooses how [`leds`] places its centroids.
//! - [`spot_fit`]: a small spot's centre by a Gaussian least-squares fit,
//!   which [`leds`] uses for the luminance of LEDs on JPEG frames.
//! - [`faint_leds`]: the chroma detector's second tier on JPEG frames,
//!   LEDs whose colour the codec left too faint, found by their luminance.
//! - [`pipeline`]: the per-frame tracker that strings them together, with
//!   acquisition, tracking, hold and loss.
//! - [`camera_chain`]: raw frame pixels to the measuring camera's ideal pixels,
//!   through the screen a rig's camera films.
//! - [`markers`]: the LED layout (receiver marker frame, metres), by default
//!   the receiver's shipped LEDs (`crate::receiver`).
//! - [`config`]: the `[vision]` config section.
//! - [`shape_config`], [`shape_template`], [`shape_features`],
//!   [`snake`], [`shape_tracker`]: the other marker detectors, on the white
//!   receptacle marking (`crate::receiver::marking`): SIFT/ORB matching of a template and a greedy active
//!   contour (`[vision] marker_detector`, `docs/shape-detectors.md`).
//!
//! Conventions: pixel centres are integers (OpenCV's: pixel `i` covers
//! `[i-0.5, i+0.5]`), camera axes are OpenCV's (x right, y down, z forward),
//! and the pose is `cam_from_rcv`, marker coordinates to camera coordinates.

pub mod block_grid;
pub mod camera_chain;
pub mod colour_registration;
pub mod config;
pub mod debug;
pub mod faint_leds;
pub mod leds;
pub mod markers;
pub mod matching;
pub mod measurement;
pub mod occluder;
pub mod pipeline;
pub mod pose;
mod region_planes;
pub mod saliency;
pub mod shape_config;
pub mod shape_features;
pub mod shape_template;
pub mod shape_tracker;
pub mod snake;
pub mod spot_fit;

pub use config::VisionConfig;
pub use markers::MarkerLayout;
pub use measurement::{MarkerPoint, Measurement, TrackStatus};
pub use pipeline::Pipeline;
pub use shape_config::MarkerDetector;

/// What the vision stages can fail with. Expected misses (too few LEDs) are
/// not errors: they are a [`TrackStatus`] of the measurement.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// The frame does not have the size the camera model was calibrated for.
    #[error(
        "frame {seq}: {width}x{height} does not match the camera model's {expected_width}x{expected_height}"
    )]
    FrameSize { seq: u64, width: u32, height: u32, expected_width: u32, expected_height: u32 },
    /// The frame's pixel format is not one the pipeline can read.
    #[error("frame {seq}: pixel format {format:?} is not supported by the vision pipeline (needs Bgr8)")]
    Format { seq: u64, format: crate::camera::PixelFormat },
    /// A marker layout file could not be read or parsed.
    #[error("{path}: {message}")]
    Markers { path: String, message: String },
    /// The feature matcher's template image cannot be used (bad input).
    #[error("{path}: {message}")]
    Template { path: String, message: String },
    /// A debug image could not be written.
    #[error("{path}: cannot write debug image")]
    DebugImage { path: String },
    /// An OpenCV call failed (out of memory, bad argument): names the stage.
    #[error("{stage}: OpenCV: {source}")]
    OpenCv {
        stage: &'static str,
        #[source]
        source: opencv::Error,
    },
}

/// Attaches the stage name to an OpenCV error.
pub(crate) trait CvContext<T> {
    fn stage(self, stage: &'static str) -> Result<T, VisionError>;
}

impl<T> CvContext<T> for opencv::Result<T> {
    fn stage(self, stage: &'static str) -> Result<T, VisionError> {
        self.map_err(|source| VisionError::OpenCv { stage, source })
    }
}
