//! Where FlightGear's own aircraft must sit so that its cockpit view is the
//! tanker camera, and what that camera truly sees of the receptacle.
//!
//! Frames. The camera frame is OpenCV's (x right in the image, y down, z the
//! optical axis), mounted on the tanker by [`CameraMount`] (tanker body
//! x forward, y right, z down). FlightGear's cockpit view, with zero view
//! offsets, looks along the own aircraft's body x with body y to the image
//! right and body z to the image bottom. So the own aircraft's body axes in
//! camera axes are (x, y, z)_fg = (z, x, y)_cam, and
//! `ned_from_fg = ned_from_tanker · tanker_from_cam · cam_from_fg`.
//!
//! The receiver's vision frame ("rcv", the marker frame of
//! `config/markers.csv`) is x right wing, y forward, z up with its origin at
//! the receptacle, which sits at `receptacle_in_receiver_m` in the receiver
//! body frame (x forward, y right, z down).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::aircraft::relative_to;
use super::config::{DisplayFrame, FlightGearConfig};
use crate::control::measurement::CameraMount;
use crate::geometry::{Attitude, Geodetic};
use crate::synthetic::world_view::body_from_marker;
use crate::world::{AircraftState, WorldState};

/// The own aircraft's body axes (x fwd, y right, z down) in camera axes:
/// columns are body x = cam z, body y = cam x, body z = cam y.
#[must_use]
pub fn cam_from_fg_body() -> UnitQuaternion<f64> {
    let m = Matrix3::from_columns(&[Vector3::z(), Vector3::x(), Vector3::y()]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// The pose FlightGear's own aircraft needs for its cockpit view to be the
/// camera on `tanker` (the tanker as FlightGear shows it).
#[must_use]
pub fn camera_pose(tanker: &AircraftState, mount: &CameraMount) -> (Geodetic, Attitude) {
    let ned_from_tanker = tanker.attitude.ned_from_body();
    let cam_in_tanker_m = mount.tanker_from_cam.translation.vector;
    let at = tanker.position.offset_ned(&(ned_from_tanker * cam_in_tanker_m));
    // Through ECEF, not the tanker's NED: the camera's own local level
    // differs from the tanker's by its distance over the Earth's radius.
    let ecef_from_fg = tanker.attitude.ecef_from_body(&tanker.position)
        * mount.tanker_from_cam.rotation
        * cam_from_fg_body();
    let attitude = Attitude::from_ecef(&ecef_from_fg, &at);
    (at, attitude)
}

/// The camera pose for the tanker where FlightGear draws it: at the world's
/// position (`earth`) or pinned at `anchor` (`formation`), the same rule as
/// the MP packets of [`super::aircraft::packets`].
#[must_use]
pub fn displayed_camera_pose(
    cfg: &FlightGearConfig,
    world: &WorldState,
    anchor: &Geodetic,
    mount: &CameraMount,
) -> (Geodetic, Attitude) {
    let tanker = match cfg.display_frame {
        DisplayFrame::Earth => world.tanker,
        DisplayFrame::Formation => relative_to(&world.tanker, &world.tanker, anchor),
    };
    camera_pose(&tanker, mount)
}

/// ECEF pose of an aircraft's body frame.
fn ecef_from_body(state: &AircraftState) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(state.position.to_ecef()),
        state.attitude.ecef_from_body(&state.position),
    )
}

/// The true `cam_from_rcv` of a world snapshot: the receiver's marker frame
/// in the tanker camera frame, what the vision measures.
#[must_use]
pub fn true_cam_from_rcv(
    world: &WorldState,
    mount: &CameraMount,
    receptacle_in_receiver_m: &Vector3<f64>,
) -> Isometry3<f64> {
    let ecef_from_cam = ecef_from_body(&world.tanker) * mount.tanker_from_cam;
    let body_from_rcv =
        Isometry3::from_parts(Translation3::from(*receptacle_in_receiver_m), body_from_marker());
    let ecef_from_rcv = ecef_from_body(&world.receiver) * body_from_rcv;
    ecef_from_cam.inverse() * ecef_from_rcv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::measurement::CameraMountConfig;
    use nalgebra::Point3;

    fn state(at: Geodetic, att: Attitude) -> AircraftState {
        AircraftState {
            position: at,
            attitude: att,
            vel_body_mps: Vector3::zeros(),
            rates_body_rps: Vector3::zeros(),
        }
    }

    fn mount(pos: [f64; 3], az: f64, dep: f64) -> CameraMount {
        CameraMount::new(&CameraMountConfig {
            position_in_tanker_m: pos,
            boresight_azimuth_deg: az,
            boresight_depression_deg: dep,
        })
    }

    /// ECEF direction of an own-aircraft body axis for a FlightGear pose.
    fn fg_axis(at: &Geodetic, att: &Attitude, axis: Vector3<f64>) -> Vector3<f64> {
        att.ecef_from_body(at) * axis
    }

    #[test]
    fn view_axes_are_the_camera_axes() {
        let anchor = Geodetic::from_degrees(63.5, -22.0, 4000.0);
        // A tanker heading east, pitched up 3 deg and rolled 10 deg, camera aft and down.
        let tanker = state(anchor, Attitude::from_degrees(90.0, 3.0, 10.0));
        let m = mount([-25.0, 1.5, 3.0], 185.0, 30.0);
        let (at, att) = camera_pose(&tanker, &m);
        let ecef_from_cam = ecef_from_body(&tanker) * m.tanker_from_cam;
        // The viewpoint is the camera centre.
        assert!((at.to_ecef() - ecef_from_cam.translation.vector).norm() < 1e-6);
        // View forward = optical axis, image right = body y, image down = body z.
        for (fg, cam) in
            [(Vector3::x(), Vector3::z()), (Vector3::y(), Vector3::x()), (Vector3::z(), Vector3::y())]
        {
            let d = fg_axis(&at, &att, fg) - ecef_from_cam.rotation * cam;
            assert!(d.norm() < 1e-9, "{fg:?}: {d}");
        }
    }

    #[test]
    fn aft_looking_camera_on_a_level_tanker() {
        // Level tanker heading north: a camera looking straight aft and 30 deg
        // down has heading 180, pitch -30, roll 0 (image rows level), to the
        // 1.5e-4 deg by which the local level 16.5 m south differs.
        let tanker = state(Geodetic::from_degrees(10.0, 20.0, 3000.0), Attitude::from_degrees(0.0, 0.0, 0.0));
        let (at, att) = camera_pose(&tanker, &mount([-16.5, 0.0, 2.2], 180.0, 30.0));
        assert!((att.heading_rad.to_degrees() - 180.0).abs() < 1e-3, "{att:?}");
        assert!((att.pitch_rad.to_degrees() + 30.0).abs() < 1e-3, "{att:?}");
        assert!(att.roll_rad.to_degrees().abs() < 1e-3, "{att:?}");
        // 16.5 m south of and 2.2 m below the tanker.
        let ned = tanker.position.ecef_from_ned().transpose() * (at.to_ecef() - tanker.position.to_ecef());
        assert!((ned - Vector3::new(-16.5, 0.0, 2.2)).norm() < 1e-6, "{ned}");
    }

    #[test]
    fn true_pose_sees_the_receptacle_where_the_geometry_puts_it() {
        let anchor = Geodetic::from_degrees(63.5, -22.0, 4000.0);
        let att = Attitude::from_degrees(90.0, 0.0, 0.0);
        let tanker = state(anchor, att);
        // Receiver reference 30 m behind (west) and 9 m below; receptacle 2.5 m
        // ahead of it and 1 m up: 27.5 m behind and 8 m below the tanker.
        let receiver = state(anchor.offset_ned(&Vector3::new(0.0, -30.0, 9.0)), att);
        let world = WorldState { t_s: 0.0, tanker, receiver, boom: Default::default() };
        let m = mount([-16.5, 0.0, 2.2], 180.0, 27.0);
        let p = true_cam_from_rcv(&world, &m, &Vector3::new(2.5, 0.0, -1.0));
        let expect = m.to_cam(&Vector3::new(-27.5, 0.0, 8.0));
        assert!((p.translation.vector - expect).norm() < 1e-4, "{} vs {expect}", p.translation.vector);
        // A LED 0.9 m forward on the marker frame is 0.9 m closer to the tanker.
        let led = p * Point3::new(0.0, 0.9, 0.0);
        assert!((led.coords - m.to_cam(&Vector3::new(-26.6, 0.0, 8.0))).norm() < 1e-4);
        // The right wing (marker x) points south, as the tanker's y does (to
        // 30 m over the Earth's radius, 5e-6 rad, between their local levels).
        let wing = p.rotation * Vector3::x();
        assert!((wing - m.to_cam(&Vector3::new(0.0, 1.0, 0.0)) + m.to_cam(&Vector3::zeros())).norm() < 1e-5);
    }
}
