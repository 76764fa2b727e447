//! The camera filming a monitor: the pure half of `aar-hil screen-camera`.
//! A screen image goes in, the Bayer frame the camera would deliver comes
//! out; the true homography and the camera model used are there to compare
//! a calibration with.

use nalgebra::Matrix3;

use super::render::{PixelLayout, Renderer, Sensor, Texture, View};
use super::scene::{Monitor, StandOff};
use crate::calibration::CameraModel;
use crate::calibration::screen::ScreenHomography;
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
    /// Where each pixel's colours lie within it (a panel's stripes).
    pub layout: PixelLayout,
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
        let view = renderer.view(standoff.cam_from_plane(), display.layout.texture_grid(monitor.grid()))?;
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
    /// (what `calibrate-screen` measures: a pixel's centre, where the
    /// centroid of a grey pattern's pixel lies in any layout).
    #[must_use]
    pub fn camera_from_screen(&self) -> Matrix3<f64> {
        self.renderer.camera_from_texel(&self.view) * self.display.layout.texel_from_screen()
    }

    /// [`Self::camera_from_screen`] as the file `calibrate-screen` writes:
    /// the truth a measured homography is compared with, or the chain a
    /// test measures the emulator's frames through.
    #[must_use]
    pub fn true_homography(&self) -> ScreenHomography {
        let model = self.model();
        ScreenHomography {
            camera_from_screen: self.camera_from_screen(),
            screen_width: self.monitor.width_px,
            screen_height: self.monitor.height_px,
            camera_width: model.width,
            camera_height: model.height,
            rms_px: 0.0,
            views: 1,
        }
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
            d.layout,
            self.monitor.grid(),
            d.surround,
        )?;
        self.renderer.render(&self.view, &texture, exposure_us, gain_db, seq, stamp_ns)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point2, Vector3};

    use super::*;
    use crate::camera::bayer;

    /// The rig as the shipped nominal files describe it: the Manta's
    /// 1292x964 pixels behind 8 mm (2133.3 px) square-on 1.0 m before a
    /// 24-inch 16:9 monitor of 1920x1080, about 0.59 camera pixels per
    /// screen pixel; shot noise made negligible (a deep well), so what is
    /// measured is the image formation.
    fn nominal_rig(defocus_sigma_px: f64, layout: PixelLayout) -> ScreenCamera {
        let model = CameraModel::from_hfov(1292, 964, 2.0 * (646.0f64 / 2133.333).atan().to_degrees());
        let sensor = Sensor {
            white_dn: 230.0,
            reference_exposure_us: 8000.0,
            full_well_e: 1e7,
            read_noise_e: 0.0,
            black_level_dn: 0.0,
            defocus_sigma_px,
            lateral_colour: 0.0,
            hot_sites: 0,
        };
        let monitor = Monitor { width_m: 0.5313, height_m: 0.2989, width_px: 1920, height_px: 1080 };
        let standoff = StandOff::square_on(1.0);
        let display = Display { gamma: 2.2, brightness: 1.0, surround: 0.0, layout };
        ScreenCamera::new(model, sensor, monitor, standoff, display).unwrap()
    }

    /// The red-weighted centroid of the demosaiced frame in a window
    /// around `near`, camera pixels.
    fn red_centroid(frame: &Frame, near: Point2<f64>) -> Point2<f64> {
        channel_centroid(frame, near, 2)
    }

    /// The centroid weighted by BGR channel `c`, as [`red_centroid`].
    fn channel_centroid(frame: &Frame, near: Point2<f64>, c: usize) -> Point2<f64> {
        let bgr = bayer::to_bgr(frame).unwrap();
        let w = bgr.width as usize;
        let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
        let (x0, y0) = (near.x.round() as usize, near.y.round() as usize);
        for y in y0 - 8..=y0 + 8 {
            for x in x0 - 8..=x0 + 8 {
                let r = f64::from(bgr.data[3 * (y * w + x) + c]);
                s += r;
                sx += r * x as f64;
                sy += r * y as f64;
            }
        }
        Point2::new(sx / s, sy / s)
    }

    /// An LED FlightGear draws without antialiasing, 3x3 screen pixels of
    /// full red, stepped a screen pixel at a time near the monitor's centre,
    /// filmed through the shipped emulator's defocus (σ 0.8 px): the camera
    /// must image it where it is, not where the red sites (2 camera pixels
    /// apart, 3.4 screen pixels) happen to fall. Measured: 0.048 px RMS,
    /// worst 0.067; with the optics applied after the sampling, as the
    /// renderer did before, 0.670 px RMS, worst 1.091; with a sharp lens
    /// (σ 0, only the pixel's aperture) 0.496 px, as a real Bayer sensor
    /// behind a perfect lens would alias too.
    #[test]
    fn a_small_led_on_a_fine_screen_is_imaged_where_it_is() {
        let cam = nominal_rig(0.8, PixelLayout::Uniform);
        let h = cam.camera_from_screen();
        let (mut sq, mut worst) = (0.0, 0.0f64);
        const STEPS: u32 = 12;
        for k in 0..STEPS {
            let (x0, y0) = (955 + k, 535 + (k * 5) % 7);
            let mut bgr = vec![0u8; 1920 * 1080 * 3];
            for y in y0..y0 + 3 {
                for x in x0..x0 + 3 {
                    bgr[3 * (y as usize * 1920 + x as usize) + 2] = 255;
                }
            }
            let screen = Frame::new(0, 1920, 1080, PixelFormat::Bgr8, bgr, 0).unwrap();
            let frame = cam.render(&screen, 8000.0, 0.0, 0, 0).unwrap();
            let p = h * Vector3::new(f64::from(x0) + 1.0, f64::from(y0) + 1.0, 1.0);
            let truth = Point2::new(p.x / p.z, p.y / p.z);
            let e = (red_centroid(&frame, truth) - truth).norm();
            sq += e * e;
            worst = worst.max(e);
        }
        let rms = (sq / f64::from(STEPS)).sqrt();
        eprintln!("LED centroid off by {rms:.3} px RMS, worst {worst:.3}");
        assert!(rms < 0.1 && worst < 0.15, "LED imaged {rms:.3} px RMS (worst {worst:.3}) from where it is");
    }

    /// A 3x3-pixel LED of one primary on a striped panel, stepped a pixel
    /// at a time and filmed as above, lies where that primary's stripes
    /// are: a red LED a third of a screen pixel left of its pixels' centre
    /// on an RGB panel, right on a BGR one; a green one centred, as is a
    /// red one on evenly lit pixels. Measured in screen pixels (through the
    /// true homography, which maps pixel centres): red −0.328 (RGB) and
    /// +0.333 (BGR), green +0.002, evenly lit +0.001; y within 0.02, the
    /// steps' spread 0.013-0.067 px RMS.
    #[test]
    fn an_led_on_a_striped_panel_lies_on_its_colour_stripes() {
        let cases = [
            (PixelLayout::Uniform, 2usize, 0.0),
            (PixelLayout::RgbStripes, 2, -1.0 / 3.0),
            (PixelLayout::BgrStripes, 2, 1.0 / 3.0),
            (PixelLayout::RgbStripes, 1, 0.0),
        ];
        for (layout, channel, expected_dx) in cases {
            let cam = nominal_rig(0.8, layout);
            let h = cam.camera_from_screen();
            let h_inv = h.try_inverse().unwrap();
            const STEPS: u32 = 12;
            let mut offsets = Vec::new();
            for k in 0..STEPS {
                let (x0, y0) = (955 + k, 535 + (k * 5) % 7);
                let mut bgr = vec![0u8; 1920 * 1080 * 3];
                for y in y0..y0 + 3 {
                    for x in x0..x0 + 3 {
                        bgr[3 * (y as usize * 1920 + x as usize) + channel] = 255;
                    }
                }
                let screen = Frame::new(0, 1920, 1080, PixelFormat::Bgr8, bgr, 0).unwrap();
                let frame = cam.render(&screen, 8000.0, 0.0, 0, 0).unwrap();
                let centre = Vector3::new(f64::from(x0) + 1.0, f64::from(y0) + 1.0, 1.0);
                let p = h * centre;
                let c = channel_centroid(&frame, Point2::new(p.x / p.z, p.y / p.z), channel);
                let q = h_inv * Vector3::new(c.x, c.y, 1.0);
                offsets.push((q.x / q.z - centre.x, q.y / q.z - centre.y));
            }
            let n = f64::from(STEPS);
            let mean = offsets.iter().fold((0.0, 0.0), |a, o| (a.0 + o.0 / n, a.1 + o.1 / n));
            let spread = (offsets.iter().map(|o| (o.0 - mean.0).powi(2)).sum::<f64>() / n).sqrt();
            eprintln!(
                "{layout:?}, channel {channel}: offset {:+.3}, {:+.3} screen px, x spread {spread:.3} px RMS",
                mean.0, mean.1
            );
            assert!(
                (mean.0 - expected_dx).abs() < 0.03 && mean.1.abs() < 0.03 && spread < 0.12,
                "{layout:?}, channel {channel}: the LED imaged {:+.3}, {:+.3} px from its pixels' centre \
                 (spread {spread:.3}), expected {expected_dx:+.3}, 0",
                mean.0,
                mean.1
            );
        }
    }
}
