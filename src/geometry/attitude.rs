//! Aircraft attitude and its ECEF angle-axis form.
//!
//! FlightGear's multiplayer position message carries orientation as an
//! angle-axis vector of the rotation from the ECEF frame to the body frame
//! (`docs/flightgear-mp.md`, "Orientation", from `multiplaymgr.cxx` `Send()` and
//! SimGear's `SGQuat`). The derivation, in Hamilton quaternions:
//!
//! 1. q_ec2hl = Rz(λ) · Ry(−π/2 − φ): ECEF to the local horizontal frame
//!    (x north, y east, z down), with λ the longitude and φ the latitude;
//! 2. q_hl = Rz(ψ) · Ry(θ) · Rx(ϕ): heading, pitch and roll (Z-Y-X);
//! 3. q = q_ec2hl · q_hl, and the vector is axis · angle with
//!    angle = 2·acos(w) ∈ [0, 2π] — *not* folded to [0, π], because FlightGear
//!    does not force w ≥ 0 and we want to send what it would send.

use nalgebra::{Quaternion, Unit, UnitQuaternion, Vector3};

use super::Geodetic;

/// Heading, pitch and roll of an aircraft in radians, relative to local
/// north-east-down. Heading is measured clockwise from true north.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Attitude {
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
}

impl Attitude {
    #[must_use]
    pub fn from_degrees(heading_deg: f64, pitch_deg: f64, roll_deg: f64) -> Self {
        Self {
            heading_rad: heading_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: roll_deg.to_radians(),
        }
    }

    /// q_hl = Rz(ψ) · Ry(θ) · Rx(ϕ): body axes in the local NED frame.
    #[must_use]
    pub fn ned_from_body(&self) -> UnitQuaternion<f64> {
        rot(Vector3::z_axis(), self.heading_rad)
            * rot(Vector3::y_axis(), self.pitch_rad)
            * rot(Vector3::x_axis(), self.roll_rad)
    }

    /// q = q_ec2hl(λ, φ) · q_hl: body axes in ECEF at position `at`.
    #[must_use]
    pub fn ecef_from_body(&self, at: &Geodetic) -> UnitQuaternion<f64> {
        ecef_from_ned(at) * self.ned_from_body()
    }

    /// Recovers heading, pitch and roll from an ECEF orientation at `at`, as the
    /// FlightGear receiver does (conj(q_ec2hl) · q, then Z-Y-X Euler angles).
    #[must_use]
    pub fn from_ecef(q: &UnitQuaternion<f64>, at: &Geodetic) -> Self {
        let q_hl = ecef_from_ned(at).inverse() * q;
        let (roll_rad, pitch_rad, yaw_rad) = q_hl.euler_angles();
        // rem_euclid of a tiny negative angle rounds to exactly 2π; keep [0, 2π).
        let heading_rad = yaw_rad.rem_euclid(std::f64::consts::TAU);
        Self {
            heading_rad: if heading_rad >= std::f64::consts::TAU { 0.0 } else { heading_rad },
            pitch_rad,
            roll_rad,
        }
    }
}

/// q_ec2hl = Rz(λ) · Ry(−π/2 − φ) (SimGear `SGQuat::fromLonLatRad`).
#[must_use]
pub fn ecef_from_ned(at: &Geodetic) -> UnitQuaternion<f64> {
    rot(Vector3::z_axis(), at.lon_rad) * rot(Vector3::y_axis(), -std::f64::consts::FRAC_PI_2 - at.lat_rad)
}

fn rot(axis: Unit<Vector3<f64>>, angle_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&axis, angle_rad)
}

/// The angle-axis vector of `q` exactly as FlightGear forms it: angle in
/// [0, 2π] from w without sign folding; axis (1, 0, 0) when sin(angle/2) ≈ 0.
#[must_use]
pub fn angle_axis(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = q.quaternion();
    let norm = q.norm();
    if norm < 1e-12 {
        return Vector3::zeros();
    }
    let angle = 2.0 * (q.w / norm).clamp(-1.0, 1.0).acos();
    let s = (angle / 2.0).sin();
    if s.abs() < 1e-12 {
        return Vector3::new(angle, 0.0, 0.0);
    }
    q.imag() / (norm * s) * angle
}

/// The receiver's inverse of [`angle_axis`]: (cos(|v|/2), sin(|v|/2)·v/|v|).
#[must_use]
pub fn from_angle_axis(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    let angle = v.norm();
    if angle < 1e-12 {
        return UnitQuaternion::identity();
    }
    let (s, c) = (angle / 2.0).sin_cos();
    UnitQuaternion::new_normalize(Quaternion::from_parts(c, v / angle * s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `docs/flightgear-mp.md`, "Orientation": position, heading/pitch/roll, and the
    /// angle-axis vector FlightGear sends (printed there to 1e-6 rad).
    /// (lat°, lon°, alt m, [heading, pitch, roll]°, expected angle-axis rad)
    type Vector = (f64, f64, f64, [f64; 3], [f64; 3]);
    #[allow(clippy::approx_constant)] // -1.570796 is the reference's printed value, not π/2
    const VECTORS: [Vector; 4] = [
        (0.0, 0.0, 0.0, [0.0, 0.0, 0.0], [0.0, -1.570796, 0.0]),
        (0.0, 0.0, 0.0, [90.0, 0.0, 0.0], [-1.209200, -1.209200, 1.209200]),
        (37.6189, -122.375, 3048.0, [90.0, 5.0, 10.0], [-1.986819, 0.616712, -0.446102]),
        (51.4775, 0.0, 1000.0, [270.0, 0.0, 0.0], [-2.479807, 2.479807, 0.866534]),
    ];

    #[test]
    fn reference_angle_axis_vectors() {
        for (lat, lon, alt, [h, p, r], expected) in VECTORS {
            let at = Geodetic::from_degrees(lat, lon, alt);
            let v = angle_axis(&Attitude::from_degrees(h, p, r).ecef_from_body(&at));
            // The reference rounds to 1e-6; allow one unit in the last place.
            assert_relative_eq!(v, Vector3::from(expected), epsilon = 1.5e-6);
        }
    }

    #[test]
    fn attitude_survives_the_wire_form() {
        let at = Geodetic::from_degrees(64.1, -22.3, 4000.0);
        for (h, p, r) in [(0.0, 0.0, 0.0), (90.0, 3.0, -2.0), (181.0, -10.0, 30.0), (359.0, 1.0, 0.0)] {
            let att = Attitude::from_degrees(h, p, r);
            let q = from_angle_axis(&angle_axis(&att.ecef_from_body(&at)));
            let back = Attitude::from_ecef(&q, &at);
            let dh = (back.heading_rad.to_degrees() - h + 180.0).rem_euclid(360.0) - 180.0;
            assert!(dh.abs() < 1e-9, "heading {h}: {}", back.heading_rad.to_degrees());
            assert_relative_eq!(back.pitch_rad.to_degrees(), p, epsilon = 1e-9);
            assert_relative_eq!(back.roll_rad.to_degrees(), r, epsilon = 1e-9);
        }
    }
}
