//! The scripted approach that `aar-hil sim` flies until the control loop lands.
//!
//! Kinematics only, no dynamics: the tanker flies straight and level at the
//! configured true airspeed; the receiver starts `receiver_behind_m` behind
//! and `receiver_below_m` below the tanker (paper §II-B: 33.5 m and 8 m) and
//! closes at a constant rate until the along-track separation reaches the
//! boom-release distance (29.5 m), then holds station there. The boom stays at
//! its trail position throughout.
//!
//! "Distance" here is the along-track separation, the paper's y: the paper
//! keeps the lateral (x = 0) and vertical (z = 8 m) offsets fixed while y
//! varies (§II-B, §VII-A).

use nalgebra::Vector3;
use serde::Deserialize;

use crate::config::{Validate, Validator};
use crate::geometry::{Attitude, Geodetic};
use crate::world::{AircraftState, BoomState, WorldConfig, WorldState};

/// `[scenario]`: the refuelling geometry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Along-track distance of the receiver behind the tanker at the start, m.
    pub receiver_behind_m: f64,
    /// Height of the tanker above the receiver, m.
    pub receiver_below_m: f64,
    /// Along-track separation below which the boom is released, m.
    pub boom_release_distance_m: f64,
    /// Closure rate of the scripted approach, m/s.
    pub closing_speed_mps: f64,
    /// Boom elevation below the tanker's horizontal while trailing, degrees.
    pub boom_trail_elevation_deg: f64,
    /// Boom azimuth while trailing, degrees.
    pub boom_trail_azimuth_deg: f64,
    /// Telescope extension while trailing, m.
    pub boom_trail_extension_m: f64,
}

impl Validate for ScenarioConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("receiver_behind_m", self.receiver_behind_m);
        v.non_negative("receiver_below_m", self.receiver_below_m);
        v.positive("boom_release_distance_m", self.boom_release_distance_m);
        v.check(
            self.boom_release_distance_m <= self.receiver_behind_m,
            "boom_release_distance_m",
            self.boom_release_distance_m,
            "must not exceed receiver_behind_m (the approach would start past release)",
        );
        v.positive("closing_speed_mps", self.closing_speed_mps);
        v.in_range("boom_trail_elevation_deg", self.boom_trail_elevation_deg, 0.0, 90.0);
        v.in_range("boom_trail_azimuth_deg", self.boom_trail_azimuth_deg, -30.0, 30.0);
        v.non_negative("boom_trail_extension_m", self.boom_trail_extension_m);
    }
}

/// The scripted world: call [`ScriptedApproach::step`] at a fixed rate.
#[derive(Debug, Clone)]
pub struct ScriptedApproach {
    airspeed_mps: f64,
    closing_speed_mps: f64,
    release_m: f64,
    below_m: f64,
    /// Hold everything still (zero velocity), e.g. to compare what FlightGear
    /// displays with what was sent without interpolation in the way.
    hold: bool,
    attitude: Attitude,
    tanker_position: Geodetic,
    separation_m: f64,
    boom: BoomState,
    t_s: f64,
}

impl ScriptedApproach {
    #[must_use]
    pub fn new(world: &WorldConfig, scenario: &ScenarioConfig, hold: bool) -> Self {
        Self {
            airspeed_mps: world.airspeed_mps,
            closing_speed_mps: scenario.closing_speed_mps,
            release_m: scenario.boom_release_distance_m,
            below_m: scenario.receiver_below_m,
            hold,
            attitude: Attitude::from_degrees(world.heading_deg, 0.0, 0.0),
            tanker_position: Geodetic::from_degrees(
                world.start_lat_deg,
                world.start_lon_deg,
                world.altitude_m,
            ),
            separation_m: scenario.receiver_behind_m,
            boom: BoomState {
                elevation_rad: scenario.boom_trail_elevation_deg.to_radians(),
                azimuth_rad: scenario.boom_trail_azimuth_deg.to_radians(),
                extension_m: scenario.boom_trail_extension_m,
                contact: false,
            },
            t_s: 0.0,
        }
    }

    /// Along-track separation now, m.
    #[must_use]
    pub fn separation_m(&self) -> f64 {
        self.separation_m
    }

    /// Advances the world by `dt_s` seconds.
    pub fn step(&mut self, dt_s: f64) {
        self.t_s += dt_s;
        if self.hold {
            return;
        }
        // Straight and level along a rhumb line: dφ = V cosψ dt / (M + h),
        // dλ = V sinψ dt / ((N + h) cosφ).
        let p = &mut self.tanker_position;
        let (s, c) = self.attitude.heading_rad.sin_cos();
        let distance_m = self.airspeed_mps * dt_s;
        let m = p.meridian_radius_m();
        let n = p.prime_vertical_radius_m();
        p.lat_rad += distance_m * c / (m + p.alt_m);
        p.lon_rad += distance_m * s / ((n + p.alt_m) * p.lat_rad.cos());
        self.separation_m = (self.separation_m - self.closing_speed_mps * dt_s).max(self.release_m);
    }

    /// The receiver's closure rate right now, m/s.
    fn closure_mps(&self) -> f64 {
        if self.hold || self.separation_m <= self.release_m { 0.0 } else { self.closing_speed_mps }
    }

    /// The current snapshot.
    #[must_use]
    pub fn state(&self) -> WorldState {
        let (s, c) = self.attitude.heading_rad.sin_cos();
        let aft_ned_m = Vector3::new(-self.separation_m * c, -self.separation_m * s, self.below_m);
        let speed_mps = if self.hold { 0.0 } else { self.airspeed_mps };
        let tanker = AircraftState {
            position: self.tanker_position,
            attitude: self.attitude,
            vel_body_mps: Vector3::new(speed_mps, 0.0, 0.0),
            rates_body_rps: Vector3::zeros(),
        };
        let receiver = AircraftState {
            position: self.tanker_position.offset_ned(&aft_ned_m),
            vel_body_mps: Vector3::new(speed_mps + self.closure_mps(), 0.0, 0.0),
            ..tanker
        };
        WorldState { t_s: self.t_s, tanker, receiver, boom: self.boom }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use std::path::Path;

    fn shipped() -> Config {
        Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).unwrap()
    }

    #[test]
    fn closes_to_release_distance_and_holds_there() {
        let cfg = shipped();
        let mut w = ScriptedApproach::new(&cfg.world, &cfg.scenario, false);
        let start = w.state();
        let gap = |s: &WorldState| {
            s.tanker.position.ecef_from_ned().transpose()
                * (s.receiver.position.to_ecef() - s.tanker.position.to_ecef())
        };
        let d0 = gap(&start);
        let h = cfg.world.heading_deg.to_radians();
        let along0 = -(d0.x * h.cos() + d0.y * h.sin());
        assert!((along0 - 33.5).abs() < 1e-6, "{along0}");
        assert!((d0.z - 8.0).abs() < 1e-6);
        for _ in 0..(60 * 50) {
            w.step(0.02);
        }
        let end = w.state();
        assert!((w.separation_m() - 29.5).abs() < 1e-12);
        // 60 s at 240 m/s along the heading.
        let travelled = (end.tanker.position.to_ecef() - start.tanker.position.to_ecef()).norm();
        assert!((travelled - 14_400.0).abs() < 1.0, "{travelled}");
        assert!((end.tanker.position.alt_m - 4000.0).abs() < 1e-9);
    }

    #[test]
    fn hold_keeps_everything_still() {
        let cfg = shipped();
        let mut w = ScriptedApproach::new(&cfg.world, &cfg.scenario, true);
        let a = w.state();
        w.step(1.0);
        let b = w.state();
        assert_eq!(a.tanker.position, b.tanker.position);
        assert_eq!(b.tanker.vel_body_mps, Vector3::zeros());
        assert_eq!(b.receiver.vel_body_mps, Vector3::zeros());
    }
}
