//! The camera's intrinsic model: what a pixel means.
//!
//! - [`model`]: the pinhole model with Brown-Conrady distortion (OpenCV's
//!   k1, k2, p1, p2, k3), projection and point undistortion.
//! - [`model_file`]: the model on disk, as OpenCV FileStorage YAML or ROS
//!   `camera_info` YAML.

pub mod model;
pub mod model_file;

pub use model::CameraModel;
pub use model_file::{ModelFileError, ModelFormat, StoredModel};
