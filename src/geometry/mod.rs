//! Reference frames and the conversions between them.
//!
//! - [`wgs84`]: geodetic latitude/longitude/altitude and earth-centred,
//!   earth-fixed (ECEF) coordinates on the WGS84 ellipsoid.
//! - [`attitude`]: aircraft attitude (heading, pitch, roll) relative to the
//!   local north-east-down frame, and its ECEF angle-axis form as FlightGear's
//!   multiplayer protocol carries it.
//!
//! SI units throughout: metres, radians, seconds. Degrees appear only in
//! names that say so (`lat_deg`).

pub mod attitude;
pub mod wgs84;

pub use attitude::Attitude;
pub use wgs84::Geodetic;
