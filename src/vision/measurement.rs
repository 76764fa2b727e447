//! What the vision says about one frame: the track state, the pose, and
//! the marker points it was solved from. Every detector (the LEDs, the
//! shape trackers) reports in these types, and everything downstream
//! (control, telemetry, the live view) reads them.

use nalgebra::{Isometry3, Matrix6, Point2, Point3};
use opencv::core::Rect;

use crate::camera::Frame;

/// The state a measurement reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    /// A pose was measured in this frame.
    Tracking,
    /// Too few LEDs (or a rejected pose): the last pose is repeated.
    Held,
    /// No pose: never locked, or held for too long.
    Lost,
}

impl TrackStatus {
    /// The telemetry spelling: `tracking`, `held`, `lost`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            TrackStatus::Tracking => "tracking",
            TrackStatus::Held => "held",
            TrackStatus::Lost => "lost",
        }
    }
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub seq: u64,
    pub stamp_ns: u64,
    pub status: TrackStatus,
    /// LEDs matched and used for the pose in this frame (0 when held or lost).
    pub markers: usize,
    /// `cam_from_rcv`: measured (tracking) or repeated (held); `None` when lost.
    pub cam_from_rcv: Option<Isometry3<f64>>,
    /// RMS reprojection error of the pose over the LEDs used, pixels.
    pub rms_px: f64,
    /// Covariance of (δω rad, δt m) from GLSDC, when tracking.
    pub covariance: Option<Matrix6<f64>>,
    /// LED candidates found by the search whose pose (or, with none, whose
    /// attempt: the last) this is.
    pub blobs: usize,
    /// The saliency ROI (`None`: flat map, saliency off, or not computed:
    /// a frame tracked in the predicted window needs no map).
    pub roi: Option<Rect>,
    /// Whether that search was of the whole frame.
    pub full_frame: bool,
    /// GLSDC iterations of this frame's pose.
    pub iterations: usize,
    /// Acquisition only (0 / `None` while tracking): the most LEDs any
    /// acquisition seed matched, and the smallest RMS reprojection residual
    /// any seed's pose reached, px. Why a frame did not lock.
    pub acquire_matched: usize,
    pub acquire_rms_px: Option<f64>,
    /// A first lock being confirmed (status `lost`, no pose yet): the
    /// consecutive frames it has been found in so far, of
    /// `[vision] lock_confirm_frames`; 0 otherwise. `acquire_matched` and
    /// `acquire_rms_px` are then the candidate's.
    pub confirming: u32,
    /// Blobs taken as cut and trusted less, in the search whose pose this
    /// is: they touch the silhouette of something the pipeline was told
    /// hides LEDs (the boom, `vision::occluder`) and are smaller than the
    /// blobs clear of it.
    pub occluded: usize,
    /// The marker points the pose used: each one's model point and its
    /// detected, undistorted pixel (what eq. 43's detection error compares
    /// with the true projection). Empty when held or lost.
    pub marker_points: Vec<MarkerPoint>,
    /// When held or lost: why this frame gave no pose.
    pub hold_reason: Option<String>,
}

impl Measurement {
    /// Frame `frame` with nothing measured: lost, no markers, no pose.
    #[must_use]
    pub fn lost(frame: &Frame) -> Self {
        Self {
            seq: frame.seq,
            stamp_ns: frame.stamp_ns,
            status: TrackStatus::Lost,
            markers: 0,
            cam_from_rcv: None,
            rms_px: 0.0,
            covariance: None,
            blobs: 0,
            roi: None,
            full_frame: false,
            iterations: 0,
            acquire_matched: 0,
            acquire_rms_px: None,
            confirming: 0,
            occluded: 0,
            marker_points: Vec::new(),
            hold_reason: None,
        }
    }
}

/// One detected marker point: an LED's centroid or a corner of the painted marking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerPoint {
    /// Where it is on the receiver, marker frame, m.
    pub model_m: Point3<f64>,
    /// Where it was detected, ideal (undistorted) pixels of the measuring camera.
    pub ideal_px: Point2<f64>,
}
