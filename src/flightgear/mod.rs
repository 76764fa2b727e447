//! The last stage: FlightGear multiplayer output.
//!
//! - [`mp`]: the wire format of `mpmessages.hxx`, pure encode/decode.
//! - [`properties`]: FlightGear's property-id table (types and wire forms).
//! - [`aircraft`]: which properties each aircraft carries, from a world snapshot.
//! - [`scene`]: the receiver model with LEDs that FlightGear draws for the rig.
//! - [`tanker_scene`]: the KC-135 with its boom moved by the boom state sent.
//! - [`sender`]: the tokio task that owns the sockets, the rate and the errors.
//! - [`view`]: FlightGear's own viewpoint driven to the tanker camera pose.
//! - [`camera_pose`]: the tanker camera as FlightGear's own-aircraft pose, and the true `cam_from_rcv`.
//! - [`config`]: the `[flightgear]` config section.

pub mod aircraft;
pub mod camera_pose;
pub mod config;
pub mod mp;
pub mod properties;
pub mod scene;
pub mod sender;
pub mod tanker_scene;
pub mod view;

pub use config::FlightGearConfig;
