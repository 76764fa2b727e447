//! The simulated world's state as the rest of the program sees it: where the
//! tanker and the receiver are, how they move, and what the boom does.
//!
//! A [`WorldState`] is a snapshot, published through a `watch` channel by
//! whatever flies the world (the simulated world of
//! [`crate::control::world`]) and read by the FlightGear sender.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::geometry::{Attitude, Geodetic};
use crate::validate::{Validate, Validator};

/// `[world]`: the flight condition (paper §II-B: 240 m/s true airspeed at
/// 4000 m) and where on Earth the formation starts.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Tanker reference point at the start, geodetic latitude in degrees.
    pub start_lat_deg: f64,
    /// Tanker reference point at the start, longitude in degrees (east positive).
    pub start_lon_deg: f64,
    /// True heading of the formation, degrees clockwise from north.
    pub heading_deg: f64,
    /// Altitude above the WGS84 ellipsoid, metres.
    pub altitude_m: f64,
    /// True airspeed of the formation, m/s.
    pub airspeed_mps: f64,
    /// Rate at which the world is stepped and published, Hz.
    pub step_rate_hz: f64,
}

impl Validate for WorldConfig {
    fn validate(&self, v: &mut Validator) {
        v.in_range("start_lat_deg", self.start_lat_deg, -89.0, 89.0);
        v.in_range("start_lon_deg", self.start_lon_deg, -180.0, 180.0);
        v.in_range("heading_deg", self.heading_deg, 0.0, 360.0);
        v.in_range("altitude_m", self.altitude_m, 0.0, 20_000.0);
        v.in_range("airspeed_mps", self.airspeed_mps, 1.0, 400.0);
        v.positive("step_rate_hz", self.step_rate_hz);
        v.check(self.step_rate_hz <= 1000.0, "step_rate_hz", self.step_rate_hz, "must be at most 1000");
    }
}

/// The motion state of one aircraft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AircraftState {
    /// Reference point of the aircraft.
    pub position: Geodetic,
    /// Heading, pitch and roll relative to local NED.
    pub attitude: Attitude,
    /// Velocity in body axes (u forward, v right, w down), m/s.
    pub vel_body_mps: Vector3<f64>,
    /// Body rates p, q, r, rad/s.
    pub rates_body_rps: Vector3<f64>,
}

/// The refuelling boom as the tanker's model animates it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoomState {
    /// Elevation below the tanker's horizontal, radians (KC-135 nominal trail 30°).
    pub elevation_rad: f64,
    /// Azimuth, positive to the right, radians.
    pub azimuth_rad: f64,
    /// Telescope extension beyond the retracted length, metres.
    pub extension_m: f64,
    /// Whether the boom tip is in contact with the receptacle.
    pub contact: bool,
}

/// One snapshot of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldState {
    /// Simulation time since the start, seconds.
    pub t_s: f64,
    pub tanker: AircraftState,
    pub receiver: AircraftState,
    pub boom: BoomState,
}
