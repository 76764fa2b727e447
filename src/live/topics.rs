//! The channels' topic names, the same in the live view (`--foxglove`) and
//! in `telemetry.mcap`, so a layout made for one opens the other.

pub const IMAGE_TOPIC: &str = "/camera/image/compressed";
pub const CALIBRATION_TOPIC: &str = "/camera/calibration";
pub const ANNOTATIONS_TOPIC: &str = "/camera/annotations";
pub const TF_TOPIC: &str = "/tf";
pub const POSE_MEASURED_TOPIC: &str = "/receiver/pose_measured";
pub const POSE_TRUE_TOPIC: &str = "/receiver/pose_true";
/// The telemetry record as JSON (scenario state, boom and its commands,
/// latencies), the schema of `telemetry.mcap`'s record channel.
pub const STATE_TOPIC: &str = "/aar_hil/telemetry";
