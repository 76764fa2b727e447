//! The camera filming a monitor: the pure half of `aar-hil screen-camera`.
//! A screen image goes in, the Bayer frame the camera would deliver comes
//! out; the true homography and the camera model used are there to compare
//! a calibration with.

use nalgebra::Matrix3;

use super::render::{Renderer, Sensor, Texture, View};
use super::scene::{Monitor, StandOff};
use crate::calibration::CameraModel;
use crate::camera::{CameraError, Frame, PixelFormat};

/// How the monitor turns pixel values into light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Display {
    /// Emitted radiance ∝ (v/255)^gamma (sRGB displays: about 2.2).
    pub gamma: f64,
    /// Radiance of full white relative to the sensor's reference white.
    pub brightness: f64,
    /// Radiance of the bezel and room around the screen.
    pub surround: f32,
}

/// A camera at a stand-off before a monitor.
pub struct ScreenCamera {
    renderer: Renderer,
    monitor: Monitor,
    standoff: StandOff,
    display: Display,
    view: View,
}

impl ScreenCamera {
    pub fn new(
        model: CameraModel,
        sensor: Sensor,
        monitor: Monitor,
        standoff: StandOff,
        display: Display,
    ) -> Result<Self, CameraError> {
        let renderer = Renderer::new(model, sensor)?;
        let view = renderer.view(standoff.cam_from_plane(), monitor.grid())?;
        Ok(Self { renderer, monitor, standoff, display, view })
    }

    /// The camera model the frames are made with (the truth a calibration should find).
    #[must_use]
    pub fn model(&self) -> &CameraModel {
        self.renderer.model()
    }

    #[must_use]
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    #[must_use]
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    #[must_use]
    pub fn display(&self) -> Display {
        self.display
    }

    #[must_use]
    pub fn standoff(&self) -> &StandOff {
        &self.standoff
    }

    /// The true H: screen pixels to undistorted pixels of [`Self::model`]
    /// (what `calibrate-screen` measures).
    #[must_use]
    pub fn camera_from_screen(&self) -> Matrix3<f64> {
        self.renderer.camera_from_texel(&self.view)
    }

    /// The frame the camera delivers while the monitor shows `screen` (BGR8
    /// of the monitor's resolution).
    pub fn render(
        &self,
        screen: &Frame,
        exposure_us: f64,
        gain_db: f64,
        seq: u64,
        stamp_ns: u64,
    ) -> Result<Frame, CameraError> {
        if screen.format != PixelFormat::Bgr8
            || (screen.width, screen.height) != (self.monitor.width_px, self.monitor.height_px)
        {
            return Err(CameraError::Config {
                key: "monitor".into(),
                reason: format!(
                    "the screen image is {}x{} {:?}; the monitor is {}x{} (BGR8)",
                    screen.width, screen.height, screen.format, self.monitor.width_px, self.monitor.height_px
                ),
            });
        }
        let d = self.display;
        let texture = Texture::from_display(
            &screen.data,
            screen.width,
            screen.height,
            d.gamma,
            d.brightness,
            self.view.grid,
            d.surround,
        )?;
        self.renderer.render(&self.view, &texture, exposure_us, gain_db, seq, stamp_ns)
    }
}
