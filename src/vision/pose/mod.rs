//! Pose from matched LEDs: `cam_from_rcv`, marker coordinates to camera
//! coordinates (OpenCV camera axes).
//!
//! - [`glsdc`]: the paper's estimator, Gaussian least-squares differential
//!   correction (eq. 19-24), a weighted Gauss-Newton on pixel residuals.
//! - [`lhm`]: Lu-Hager-Mjolsness orthogonal iteration (eq. 13-18), the
//!   comparison, and the initialiser at acquisition.
//!
//! Both take *undistorted* pixel coordinates: the pipeline removes the lens
//! distortion from the centroids first, so the solvers see an ideal pinhole
//! camera ([`Pinhole`]).

pub mod glsdc;
pub mod lhm;

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

use crate::calibration::Pinhole;

/// A solved pose and how the solver got there.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    pub cam_from_rcv: Isometry3<f64>,
    /// Iterations used.
    pub iterations: usize,
    /// Whether the convergence test (not the iteration cap) ended the loop.
    pub converged: bool,
    /// RMS reprojection error over the points used, pixels.
    pub rms_px: f64,
}

/// Why a pose could not be computed. Never a NaN pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("{given} point(s) given; the pose needs at least {needed}")]
    TooFewPoints { given: usize, needed: usize },
    #[error("object and image point counts differ ({objects} vs {images})")]
    Mismatch { objects: usize, images: usize },
    #[error("the normal matrix is singular (degenerate point layout)")]
    Singular,
    #[error("the estimate put LED {index} behind the camera")]
    BehindCamera { index: usize },
    #[error("the estimate is not finite")]
    NonFinite,
}

/// RMS reprojection error of `cam_from_rcv` over the point pairs, pixels.
/// Points behind the camera count as 1e6 px.
#[must_use]
pub fn rms_reprojection_px(
    k: &Pinhole,
    cam_from_rcv: &Isometry3<f64>,
    objects: &[Point3<f64>],
    images: &[Point2<f64>],
) -> f64 {
    if objects.is_empty() {
        return 0.0;
    }
    let sum: f64 = objects
        .iter()
        .zip(images)
        .map(|(p, q)| k.project(&(cam_from_rcv * p)).map_or(1e12, |r| (r - q).norm_squared()))
        .sum();
    (sum / objects.len() as f64).sqrt()
}

/// A pose from a translation (m) and a Rodrigues rotation vector (rad).
#[must_use]
pub fn from_rodrigues(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2])),
    )
}

/// The Rodrigues vector (axis times angle, rad) of a pose's rotation, as
/// OpenCV's `rvec`.
#[must_use]
pub fn rodrigues(cam_from_rcv: &Isometry3<f64>) -> Vector3<f64> {
    cam_from_rcv.rotation.scaled_axis()
}

/// Checks that every number of a pose is finite.
#[must_use]
pub fn is_finite(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite()) && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[must_use]
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::receiver::viewing::nominal_cam_from_rcv;

    #[test]
    fn rodrigues_round_trips_the_nominal_pose() {
        let p = nominal_cam_from_rcv(20.0, 30f64.to_radians());
        let back = from_rodrigues(p.translation.vector.into(), rodrigues(&p).into());
        assert!((back.rotation.angle_to(&p.rotation)) < 1e-12);
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
    }
}
