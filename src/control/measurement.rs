//! What the control side consumes from the vision: the receptacle's position
//! relative to the tanker's camera, with its time of validity, and the
//! camera mount that takes it into the tanker frame (paper §VI: "the
//! relative pose of CRF-URF is transformed to TRF-URF pose").
//!
//! Camera frame (CRF) is OpenCV's: x right in the image, y down, z along the
//! optical axis. The mount gives the camera's position in the tanker frame
//! (x forward, y right, z down) and its boresight as an azimuth (0 = ahead,
//! 180 = straight aft) and a depression below the horizontal; the image rows
//! stay level (no roll).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// One vision measurement. `None` in its place means "no pose this step"
/// (no frame, or the pipeline found no valid pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativePoseMeasurement {
    /// Time of validity: when the frame was exposed, simulation seconds.
    pub t_s: f64,
    /// The receptacle in the camera frame, m.
    pub receptacle_in_cam_m: Vector3<f64>,
}

impl RelativePoseMeasurement {
    /// The receptacle in the tanker frame.
    #[must_use]
    pub fn receptacle_in_tanker_m(&self, mount: &CameraMount) -> Vector3<f64> {
        mount.tanker_from_cam.transform_point(&self.receptacle_in_cam_m.into()).coords
    }
}

/// `[control.camera]`: where the camera sits on the tanker ("below the tail",
/// paper §II-A) [assumption: position and angles are not given in the paper].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMountConfig {
    pub position_in_tanker_m: [f64; 3],
    /// Boresight azimuth, degrees clockwise from straight ahead (180 = aft).
    pub boresight_azimuth_deg: f64,
    /// Boresight depression below the tanker's horizontal, degrees.
    pub boresight_depression_deg: f64,
}

impl Validate for CameraMountConfig {
    fn validate(&self, v: &mut Validator) {
        for (i, p) in self.position_in_tanker_m.iter().enumerate() {
            v.check(p.is_finite(), &format!("position_in_tanker_m[{i}]"), p, "must be finite");
        }
        v.in_range("boresight_azimuth_deg", self.boresight_azimuth_deg, -360.0, 360.0);
        v.in_range("boresight_depression_deg", self.boresight_depression_deg, -89.0, 89.0);
    }
}

/// The camera mount as a rigid transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMount {
    /// Maps camera-frame points into the tanker frame.
    pub tanker_from_cam: Isometry3<f64>,
}

impl CameraMount {
    #[must_use]
    pub fn new(cfg: &CameraMountConfig) -> Self {
        let (az, el) = (cfg.boresight_azimuth_deg.to_radians(), cfg.boresight_depression_deg.to_radians());
        let z_c = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        // Image x is horizontal: perpendicular to both "down" and the boresight.
        let x_c = Vector3::z().cross(&z_c).normalize();
        let y_c = z_c.cross(&x_c);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_c, y_c, z_c]));
        let t = Vector3::from(cfg.position_in_tanker_m);
        Self {
            tanker_from_cam: Isometry3::from_parts(
                Translation3::from(t),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }

    /// A tanker-frame point in the camera frame.
    #[must_use]
    pub fn to_cam(&self, p_tanker_m: &Vector3<f64>) -> Vector3<f64> {
        self.tanker_from_cam.inverse_transform_point(&(*p_tanker_m).into()).coords
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aft_looking_camera_axes() {
        let m = CameraMount::new(&CameraMountConfig {
            position_in_tanker_m: [-16.0, 0.0, 2.0],
            boresight_azimuth_deg: 180.0,
            boresight_depression_deg: 0.0,
        });
        // A point straight aft of the camera lies on the optical axis.
        let p = m.to_cam(&Vector3::new(-26.0, 0.0, 2.0));
        assert!((p - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-12, "{p:?}");
        // Looking aft, the tanker's left wing (−y) is image right (+x).
        assert!(m.to_cam(&Vector3::new(-26.0, -1.0, 2.0)).x > 0.0);
        // Below is image down.
        assert!(m.to_cam(&Vector3::new(-26.0, 0.0, 3.0)).y > 0.0);
        let meas = RelativePoseMeasurement { t_s: 0.0, receptacle_in_cam_m: p };
        assert!((meas.receptacle_in_tanker_m(&m) - Vector3::new(-26.0, 0.0, 2.0)).norm() < 1e-12);
    }
}
