//! The camera's intrinsic model: what a pixel means.
//!
//! - [`model`]: the pinhole model with Brown-Conrady distortion (OpenCV's
//!   k1, k2, p1, p2, k3), projection and point undistortion.

pub mod model;

pub use model::CameraModel;
