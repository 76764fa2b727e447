//! From a world snapshot to the two MP entries FlightGear shows.
//!
//! Each aircraft always carries the same property set, in the same order:
//! FlightGear only interpolates properties between packets whose id lists
//! match (`docs/flightgear-mp.md`, "Time and lag").
//!
//! The tanker's boom travels in generic slots (documented in
//! `flightgear/README.md`, the one place a FlightGear-side model reads them):
//!
//! | id | path | meaning |
//! |---|---|---|
//! | 1300 | `tanker` | 1: FlightGear flags the entry as a tanker |
//! | 10200 | `sim/multiplay/generic/float[0]` | boom elevation below horizontal, degrees |
//! | 10201 | `sim/multiplay/generic/float[1]` | boom azimuth, positive right, degrees |
//! | 10202 | `sim/multiplay/generic/float[2]` | telescope extension, metres |
//! | 10300 | `sim/multiplay/generic/int[0]` | boom contact: 1 in contact, else 0 |

use super::config::{AircraftConfig, DisplayFrame, FlightGearConfig};
use super::mp::{Position, PositionPacket, Property, Value};
use crate::geometry::Geodetic;
use crate::geometry::attitude::angle_axis;
use crate::world::{AircraftState, BoomState, WorldState};

/// Property id of `tanker`.
pub const TANKER_FLAG_ID: u32 = 1300;
/// `sim/multiplay/generic/float[0]`: boom elevation, degrees.
pub const BOOM_ELEVATION_DEG_ID: u32 = 10200;
/// `sim/multiplay/generic/float[1]`: boom azimuth, degrees.
pub const BOOM_AZIMUTH_DEG_ID: u32 = 10201;
/// `sim/multiplay/generic/float[2]`: telescope extension, metres.
pub const BOOM_EXTENSION_M_ID: u32 = 10202;
/// `sim/multiplay/generic/int[0]`: contact flag.
pub const BOOM_CONTACT_ID: u32 = 10300;

/// The motion part of a packet for one aircraft.
#[must_use]
pub fn position_of(state: &AircraftState, model: &str, time_s: f64, lag_s: f64) -> Position {
    let q = state.attitude.ecef_from_body(&state.position);
    let aa = angle_axis(&q);
    let f = |v: nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    let p = state.position.to_ecef();
    Position {
        model: model.to_string(),
        time_s,
        lag_s,
        position_ecef_m: [p.x, p.y, p.z],
        orientation_aa_rad: f(aa),
        linear_vel_body_mps: f(state.vel_body_mps),
        angular_vel_body_rps: f(state.rates_body_rps),
        linear_accel_body_mps2: [0.0; 3],
        angular_accel_body_rps2: [0.0; 3],
    }
}

/// The tanker's fixed property set.
#[must_use]
pub fn tanker_properties(boom: &BoomState) -> Vec<Property> {
    vec![
        Property::new(TANKER_FLAG_ID, Value::Int(1)),
        Property::new(BOOM_ELEVATION_DEG_ID, Value::Float(boom.elevation_rad.to_degrees() as f32)),
        Property::new(BOOM_AZIMUTH_DEG_ID, Value::Float(boom.azimuth_rad.to_degrees() as f32)),
        Property::new(BOOM_EXTENSION_M_ID, Value::Float(boom.extension_m as f32)),
        Property::new(BOOM_CONTACT_ID, Value::Int(i32::from(boom.contact))),
    ]
}

fn packet(
    ac: &AircraftConfig,
    state: &AircraftState,
    time_s: f64,
    lag_s: f64,
    props: Vec<Property>,
) -> PositionPacket {
    PositionPacket {
        callsign: ac.callsign.clone(),
        position: position_of(state, &ac.model, time_s, lag_s),
        properties: props,
    }
}

/// Both packets for one send tick: tanker first, then receiver. `anchor` is
/// the tanker's start position, used by the formation display frame.
#[must_use]
pub fn packets(
    cfg: &FlightGearConfig,
    world: &WorldState,
    anchor: &Geodetic,
    time_s: f64,
) -> [PositionPacket; 2] {
    let lag_s = 1.0 / cfg.rate_hz;
    let (tanker, receiver) = match cfg.display_frame {
        DisplayFrame::Earth => (world.tanker, world.receiver),
        DisplayFrame::Formation => (
            relative_to(&world.tanker, &world.tanker, anchor),
            relative_to(&world.receiver, &world.tanker, anchor),
        ),
    };
    [
        packet(&cfg.tanker, &tanker, time_s, lag_s, tanker_properties(&world.boom)),
        packet(&cfg.receiver, &receiver, time_s, lag_s, Vec::new()),
    ]
}

/// `state` as seen in a frame that moves with `tanker` and is pinned at
/// `anchor`: the same NED offset from the anchor as from the tanker, the
/// same attitude, and the velocity relative to the tanker's.
#[must_use]
pub fn relative_to(state: &AircraftState, tanker: &AircraftState, anchor: &Geodetic) -> AircraftState {
    let ned_from_ecef = tanker.position.ecef_from_ned().transpose();
    let offset_ned_m = ned_from_ecef * (state.position.to_ecef() - tanker.position.to_ecef());
    let vel_ned = |s: &AircraftState| s.attitude.ned_from_body() * s.vel_body_mps;
    let rel_vel_ned = vel_ned(state) - vel_ned(tanker);
    AircraftState {
        position: anchor.offset_ned(&offset_ned_m),
        attitude: state.attitude,
        vel_body_mps: state.attitude.ned_from_body().inverse() * rel_vel_ned,
        rates_body_rps: state.rates_body_rps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Attitude;
    use nalgebra::Vector3;

    fn flying(at: Geodetic, speed_mps: f64) -> AircraftState {
        AircraftState {
            position: at,
            attitude: Attitude::from_degrees(90.0, 0.0, 0.0),
            vel_body_mps: Vector3::new(speed_mps, 0.0, 0.0),
            rates_body_rps: Vector3::zeros(),
        }
    }

    #[test]
    fn formation_frame_pins_the_tanker_and_keeps_offsets() {
        let anchor = Geodetic::from_degrees(63.5, -22.0, 4000.0);
        // 50 km further east, the receiver 30 m behind and 8 m below, closing at 1 m/s.
        let tanker = flying(anchor.offset_ned(&Vector3::new(0.0, 50_000.0, 0.0)), 240.0);
        let receiver = flying(tanker.position.offset_ned(&Vector3::new(0.0, -30.0, 8.0)), 241.0);
        let t = relative_to(&tanker, &tanker, &anchor);
        let r = relative_to(&receiver, &tanker, &anchor);
        assert!((t.position.to_ecef() - anchor.to_ecef()).norm() < 1e-6);
        assert!(t.vel_body_mps.norm() < 1e-9);
        let off = anchor.ecef_from_ned().transpose() * (r.position.to_ecef() - anchor.to_ecef());
        assert!((off - Vector3::new(0.0, -30.0, 8.0)).norm() < 1e-3, "{off}");
        assert!((r.vel_body_mps - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-6, "{}", r.vel_body_mps);
    }
}
