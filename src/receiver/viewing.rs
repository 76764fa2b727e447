//! The refuelling geometry as the tanker's camera sees it: the nominal pose
//! of the receiver marker frame in OpenCV camera axes (x right, y down,
//! z forward), which renderers, templates and tests start from.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The refuelling geometry seen from the tanker's camera: the receiver
/// `range_m` straight ahead of the camera, below and behind the camera by
/// the elevation angle `elevation_rad` (the boom's 30° in the paper), wings
/// level and flying the tanker's heading.
///
/// Camera axes from the receiver's (x right wing, y forward, z up): the line
/// of sight from the receiver to the camera is `cos(e) y + sin(e) z`; the
/// image's "up" points aft and up, so the receiver's right wing shows on the
/// image's left.
#[must_use]
pub fn nominal_cam_from_rcv(range_m: f64, elevation_rad: f64) -> Isometry3<f64> {
    let (s, c) = elevation_rad.sin_cos();
    let x_cam = Vector3::new(-1.0, 0.0, 0.0);
    let y_cam = Vector3::new(0.0, s, -c);
    let z_cam = Vector3::new(0.0, -c, -s);
    let r = Matrix3::from_rows(&[x_cam.transpose(), y_cam.transpose(), z_cam.transpose()]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(0.0, 0.0, range_m), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_pose_is_a_proper_rotation_facing_the_camera() {
        let p = nominal_cam_from_rcv(20.0, 30f64.to_radians());
        let r = p.rotation.to_rotation_matrix();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        // The receiver's up axis points towards the camera (negative z_cam).
        let up_cam = p.rotation * Vector3::z();
        assert!(up_cam.z < -0.4, "{up_cam}");
        // Its right wing shows on the image's left.
        assert!((p.rotation * Vector3::x()).x < -0.99);
        assert!((p.translation.vector.z - 20.0).abs() < 1e-12);
    }
}
