//! From a world snapshot to the two MP entries FlightGear shows.
//!
//! Each aircraft always carries the same property set, in the same order:
//! FlightGear only interpolates properties between packets whose id lists
//! match (`reference/flightgear-mp.md` §4.3).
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

use super::config::{AircraftConfig, FlightGearConfig};
use super::mp::{Position, PositionPacket, Property, Value};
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

/// Both packets for one send tick: tanker first, then receiver.
#[must_use]
pub fn packets(cfg: &FlightGearConfig, world: &WorldState, time_s: f64) -> [PositionPacket; 2] {
    let lag_s = 1.0 / cfg.rate_hz;
    [
        packet(&cfg.tanker, &world.tanker, time_s, lag_s, tanker_properties(&world.boom)),
        packet(&cfg.receiver, &world.receiver, time_s, lag_s, Vec::new()),
    ]
}
