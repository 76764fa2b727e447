//! The digital simulation's camera: the synthetic renderer looking at the
//! simulated world's *true* state, as a [`FrameSource`].
//!
//! The control task publishes the true `cam_from_rcv` with its simulation
//! time through a `watch` channel; this source renders the latest one at a
//! fixed frame rate on its own thread. Each frame is stamped with the
//! simulation time it shows (`stamp_ns`), so a measurement made from it
//! carries the right time of validity, and its truth can be looked up later.

use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion};
use tokio::sync::watch;

use super::camera::{Scene, SyntheticCamera};
use crate::calibration::CameraModel;
use crate::camera::{CameraError, Frame, FrameSource};

/// What the camera should see now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraTruth {
    /// Simulation time, s.
    pub t_s: f64,
    /// Receiver marker frame → camera frame.
    pub cam_from_rcv: Isometry3<f64>,
}

/// Receiver marker frame (x right wing, y forward, z up) to receiver body
/// frame (x forward, y right, z down): body = (y_m, x_m, −z_m).
#[must_use]
pub fn body_from_marker() -> UnitQuaternion<f64> {
    let m = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// Renders the latest [`CameraTruth`] at `rate_hz`.
pub struct WorldView {
    camera: SyntheticCamera,
    truth: watch::Receiver<CameraTruth>,
    period: Duration,
    next_due: Instant,
    seq: u64,
}

impl WorldView {
    pub fn new(
        model: &CameraModel,
        scene: Scene,
        truth: watch::Receiver<CameraTruth>,
        rate_hz: f64,
        seed: u64,
    ) -> Result<Self, CameraError> {
        let period = Duration::from_secs_f64(1.0 / rate_hz.max(1e-3));
        let camera = SyntheticCamera::new(model, scene, Vec::new(), period, seed)?;
        Ok(Self { camera, truth, period, next_due: Instant::now(), seq: 0 })
    }
}

impl FrameSource for WorldView {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        let now = Instant::now();
        if self.next_due > now {
            std::thread::sleep(self.next_due - now);
        }
        self.next_due = (self.next_due + self.period).max(Instant::now());
        if self.truth.has_changed().is_err() {
            return Ok(None); // the world has ended
        }
        let truth = *self.truth.borrow_and_update();
        let mut frame = self.camera.render(self.seq, &truth.cam_from_rcv)?;
        frame.stamp_ns = (truth.t_s.max(0.0) * 1e9).round() as u64;
        frame.received_at = Instant::now();
        self.seq += 1;
        Ok(Some(frame))
    }

    fn describe(&self) -> String {
        "synthetic camera on the simulated world".into()
    }
}
