//! A synthetic tanker camera: renders what the boom operator's camera sees of
//! the receiver, for tests and the digital simulation.
//!
//! The scene, back to front: a sky gradient; the receiver's wings and
//! fuselage (a 0.8 m-radius cylinder with a nose cone, drawn as the convex
//! hull of its projected sections); the white receptacle marking and its
//! dark slot; the seven LEDs; the boom hanging from the tanker above the
//! camera; optional distractors (a red beacon on the receiver's spine, which
//! looks exactly like an LED, and a sun glint fixed in the image).
//!
//! LEDs. Each LED is drawn as its lit lens, an opaque emissive disk of
//! `led_radius_m` (at least 0.7 px) with a blurred edge, in saturated red
//! with a blue tint ([`LED_RGB`]: its hue wraps past 360°, the segmentation's
//! wraparound trap), plus a faint red halo. Like the paper's FlightGear
//! markers it is an object in the scene, not additive light: additive light
//! over a grey fuselage could never reach the paper's saturation threshold
//! of 0.9. Closer than 15 m the sensor over-exposes the centre into white
//! (`led_bloom_dn`), leaving a red ring.
//!
//! Sensor. The scene is drawn for an ideal pinhole camera, blurred by the
//! optics of the appearance model (defocus, motion blur; none by default),
//! then warped by the camera model's lens distortion (for each output pixel,
//! the ideal pixel it came from, by `undistort_pixel`), then goes through the
//! appearance model's sensor: exposure and gain, Gaussian noise of
//! `noise_sigma_dn` per channel (per photosite with a Bayer mosaic),
//! saturated to 8 bits, crosstalk, white balance and JPEG as configured.
//! Noise and textures are seeded by (seed, frame sequence number), so a frame
//! depends only on the seed, its number and its pose: the source is
//! deterministic.
//!
//! Appearance. [`Scene::appearance`] ([`super::appearance`]) also chooses the
//! LEDs' profile (the disc above, a desaturated Gaussian glow, or a white
//! core in a red halo), the background (sky, overcast, terrain, clouds), an
//! LED on the edge of the white receptacle paint, and the boom's nozzle over
//! the receptacle near contact, hiding part of the constellation.

use std::time::Duration;

use nalgebra::{Isometry3, Point2, Point3, Vector3};
use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::appearance::{Appearance, LedProfile};
use super::{CameraError, Frame, FrameSource, PixelFormat};
use crate::calibration::CameraModel;
use crate::vision::markers::MarkerLayout;
use crate::vision::marking;
use crate::vision::pose::{Pinhole, nominal_cam_from_rcv};

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// LED positions, receiver marker frame, m.
    pub leds_m: Vec<Point3<f64>>,
    /// Radius of an LED's lit lens, m.
    pub led_radius_m: f64,
    /// Red halo around each LED, DN at its centre.
    pub led_glow_dn: f64,
    /// Over-exposure of the LED's core, DN added at 7.5 m (0 beyond 15 m).
    pub led_bloom_dn: f64,
    /// Sensor noise, 1 σ in DN per channel.
    pub noise_sigma_dn: f64,
    /// A red beacon on the spine, 3.3 m behind the receptacle: same colour
    /// and size as an LED.
    pub red_beacon: bool,
    /// A sun glint: a bright warm-white spot fixed at this pixel.
    pub sun_glint_px: Option<Point2<f64>>,
    /// Draw the boom.
    pub boom: bool,
    /// How the camera images all this ([`Appearance::default`]: as drawn).
    pub appearance: Appearance,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            leds_m: MarkerLayout::default().leds_m,
            led_radius_m: 0.06,
            led_glow_dn: 40.0,
            led_bloom_dn: 300.0,
            noise_sigma_dn: 2.0,
            red_beacon: false,
            sun_glint_px: None,
            boom: true,
            appearance: Appearance::default(),
        }
    }
}

impl Scene {
    /// The default scene with both distractors: the red beacon and a sun
    /// glint in the upper right of a 700x540 frame.
    #[must_use]
    pub fn with_distractors() -> Self {
        Self { red_beacon: true, sun_glint_px: Some(Point2::new(560.0, 95.0)), ..Self::default() }
    }
}

/// An LED's colour at full coverage, (R, G, B) DN: saturated red with a blue
/// tint (B > G, so its hue is ≈ 354°, across the wraparound at red).
pub const LED_RGB: [f64; 3] = [255.0, 12.0, 30.0];

/// The red beacon's position, marker frame.
pub const BEACON_M: [f64; 3] = [0.0, -3.3, 0.05];

/// A camera that renders a pose sequence. Frames are stamped at `period`.
pub struct SyntheticCamera {
    model: CameraModel,
    k: Pinhole,
    scene: Scene,
    poses: Vec<Isometry3<f64>>,
    period: Duration,
    next: usize,
    seed: u64,
    background: Mat,
    /// For each output pixel, the ideal-image pixel it shows (None: no distortion).
    distortion_maps: Option<(Mat, Mat)>,
}

fn cv(e: opencv::Error) -> CameraError {
    CameraError::Io { path: "synthetic camera".into(), source: std::io::Error::other(e.to_string()) }
}

impl SyntheticCamera {
    /// A camera for `model` (its size and distortion are used) flying
    /// through `poses` (`cam_from_rcv`, one per frame).
    pub fn new(
        model: &CameraModel,
        scene: Scene,
        poses: Vec<Isometry3<f64>>,
        period: Duration,
        seed: u64,
    ) -> Result<Self, CameraError> {
        let (w, h) = (model.width as i32, model.height as i32);
        let background = scene.appearance.background_image(w, h, seed)?;
        let distortion_maps = if model.dist.iter().any(|d| *d != 0.0) {
            let mut mx =
                Mat::new_rows_cols_with_default(h, w, core::CV_32FC1, Scalar::all(0.0)).map_err(cv)?;
            let mut my =
                Mat::new_rows_cols_with_default(h, w, core::CV_32FC1, Scalar::all(0.0)).map_err(cv)?;
            let (dx, dy) = (mx.data_typed_mut::<f32>().map_err(cv)?, my.data_typed_mut::<f32>().map_err(cv)?);
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let src = model.undistort_pixel(Point2::new(x as f64, y as f64));
                    dx[y * w as usize + x] = src.x as f32;
                    dy[y * w as usize + x] = src.y as f32;
                }
            }
            Some((mx, my))
        } else {
            None
        };
        Ok(Self {
            model: model.clone(),
            k: Pinhole::of(model),
            scene,
            poses,
            period,
            next: 0,
            seed,
            background,
            distortion_maps,
        })
    }

    /// The true pose of frame `seq`.
    #[must_use]
    pub fn truth(&self, seq: u64) -> Option<Isometry3<f64>> {
        self.poses.get(usize::try_from(seq).ok()?).copied()
    }

    /// Number of frames in the sequence.
    #[must_use]
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    fn to_px(&self, p_cam: &Vector3<f64>) -> Option<Point> {
        // 4 fractional bits for the anti-aliased polygon drawing.
        self.k.project(&Point3::from(*p_cam)).and_then(|q| {
            let (x, y) = (q.x * 16.0, q.y * 16.0);
            (x.abs() < 1e8 && y.abs() < 1e8).then(|| Point::new(x.round() as i32, y.round() as i32))
        })
    }

    fn fill(
        &self,
        img: &mut Mat,
        pts_cam: &[Vector3<f64>],
        colour: Scalar,
        hull: bool,
    ) -> Result<(), CameraError> {
        let pts: Vec<Point> = pts_cam.iter().filter(|p| p.z > 0.3).filter_map(|p| self.to_px(p)).collect();
        if pts.len() < 3 {
            return Ok(());
        }
        let pts = Vector::<Point>::from_iter(pts);
        let poly = if hull {
            let mut h = Vector::<Point>::new();
            imgproc::convex_hull(&pts, &mut h, false, true).map_err(cv)?;
            h
        } else {
            pts
        };
        imgproc::fill_convex_poly(img, &poly, colour, imgproc::LINE_AA, 4).map_err(cv)
    }

    /// Renders the scene at `cam_from_rcv` as frame `seq`.
    pub fn render(&self, seq: u64, cam_from_rcv: &Isometry3<f64>) -> Result<Frame, CameraError> {
        let mut img = self.background.try_clone().map_err(cv)?;
        let to_cam =
            |x: f64, y: f64, z: f64| -> Vector3<f64> { (cam_from_rcv * Point3::new(x, y, z)).coords };
        // Wings (two convex quads), then the fuselage hull.
        for side in [-1.0, 1.0] {
            let quad = [
                to_cam(side * 0.7, -2.6, -0.9),
                to_cam(side * 5.2, -5.6, -0.95),
                to_cam(side * 5.2, -6.6, -0.95),
                to_cam(side * 0.7, -6.4, -0.9),
            ];
            self.fill(&mut img, &quad, Scalar::new(96.0, 100.0, 104.0, 0.0), false)?;
        }
        let mut body = Vec::new();
        let sections =
            [(-9.0, 0.8), (-5.0, 0.8), (-1.0, 0.8), (1.5, 0.78), (3.0, 0.6), (4.2, 0.3), (4.8, 0.05)];
        for (y, r) in sections {
            for k in 0..24 {
                let a = f64::from(k) * std::f64::consts::TAU / 24.0;
                body.push(to_cam(r * a.cos(), y, -0.8 + r * a.sin()));
            }
        }
        self.fill(&mut img, &body, Scalar::new(116.0, 112.0, 108.0, 0.0), true)?;
        // The receptacle marking on the curved top, and its slot.
        // Optionally the paint reaches forward to one LED, which then sits on its edge.
        let front = self
            .scene
            .appearance
            .paint_to_led
            .and_then(|i| self.scene.leds_m.get(i))
            .map_or(marking::FORE_M, |p| p.y.max(marking::FORE_M));
        // The one model of it the shape detectors also use (`vision::marking`).
        let paint: Vec<_> = marking::corners_m(front).iter().map(|p| to_cam(p.x, p.y, p.z)).collect();
        self.fill(&mut img, &paint, Scalar::all(marking::PAINT_DN), false)?;
        let slot: Vec<_> = marking::slot_corners_m().iter().map(|p| to_cam(p.x, p.y, p.z)).collect();
        self.fill(&mut img, &slot, Scalar::all(marking::SLOT_DN), false)?;
        // LEDs and the beacon.
        let mut lights: Vec<Vector3<f64>> =
            self.scene.leds_m.iter().map(|p| (cam_from_rcv * p).coords).collect();
        if self.scene.red_beacon {
            lights.push(to_cam(BEACON_M[0], BEACON_M[1], BEACON_M[2]));
        }
        for p in &lights {
            if let Some(c) = self.k.project(&Point3::from(*p)) {
                let radius = (self.scene.led_radius_m * self.k.fx / p.z).max(0.7);
                match self.scene.appearance.led_profile {
                    LedProfile::Disc => {
                        // Closer than 15 m the sensor over-exposes the LED's centre.
                        let bloom = self.scene.led_bloom_dn * (15.0 / p.z - 1.0).max(0.0);
                        self.draw_light(&mut img, c, radius, LED_RGB, self.scene.led_glow_dn, bloom)?;
                    }
                    LedProfile::Glow { rgb } => {
                        draw_blend(&mut img, c, (0.6 * radius).max(0.8), 1.0, rgb, None)?;
                    }
                    LedProfile::CoreHalo => {
                        draw_blend(
                            &mut img,
                            c,
                            radius.max(1.0),
                            0.9,
                            [255.0, 40.0, 50.0],
                            Some(0.5 * radius),
                        )?;
                    }
                }
            }
        }
        // The boom: from above and just behind the camera to a nozzle 3 m
        // short of the receiver and 1.6 m above its line of sight.
        if self.scene.boom {
            let rcv = cam_from_rcv.translation.vector;
            // Near contact the nozzle may reach over the receptacle, beside
            // the front LED: in the nominal view it hides two LEDs.
            let tip = if self.scene.appearance.boom_occlusion && rcv.z < 14.0 {
                to_cam(0.3, 0.9, 0.15)
            } else {
                rcv + Vector3::new(0.0, -1.6, -3.0)
            };
            let pivot = Vector3::new(0.0, -3.0, 0.6);
            if tip.z > 1.0 {
                let thickness = (0.35 * self.k.fx / tip.z).clamp(1.0, 200.0);
                let (a, b) = (self.to_px(&pivot), self.to_px(&tip));
                if let (Some(a), Some(b)) = (a, b) {
                    imgproc::line(
                        &mut img,
                        a,
                        b,
                        Scalar::new(72.0, 70.0, 70.0, 0.0),
                        thickness as i32,
                        imgproc::LINE_AA,
                        4,
                    )
                    .map_err(cv)?;
                }
            }
        }
        if let Some(g) = self.scene.sun_glint_px {
            self.draw_light(&mut img, g, 10.0, [255.0, 250.0, 235.0], 0.0, 400.0)?;
        }
        // Optics, lens distortion, then the sensor.
        let app = &self.scene.appearance;
        if app.has_optics() {
            img = app.optics(&img)?;
        }
        let distorted = match &self.distortion_maps {
            Some((mx, my)) => {
                let mut d = Mat::default();
                imgproc::remap(
                    &img,
                    &mut d,
                    mx,
                    my,
                    imgproc::INTER_LINEAR,
                    core::BORDER_REPLICATE,
                    Scalar::default(),
                )
                .map_err(cv)?;
                d
            }
            None => img,
        };
        let noise_seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seq.wrapping_add(1);
        let out = app.sensor(&distorted, self.scene.noise_sigma_dn, noise_seed)?;
        let data = out.data_bytes().map_err(cv)?.to_vec();
        let stamp_ns = u64::try_from(self.period.as_nanos()).unwrap_or(u64::MAX).saturating_mul(seq);
        Frame::new(seq, self.model.width, self.model.height, PixelFormat::Bgr8, data, stamp_ns)
    }

    /// An emissive disk of `radius` px seen through the optics' blur: it
    /// covers the background with α(r) = Φ((radius − r)/0.5 px) (a blurred
    /// edge; Φ by the logistic approximation 1/(1+e^(−1.702x))) and emits
    /// `rgb` (DN). `glow` adds a red halo (DN at the centre, Gaussian of 1.5
    /// radii) and `bloom` a white over-exposed core (DN added to every
    /// channel, over a blurred disk of half the radius).
    fn draw_light(
        &self,
        img: &mut Mat,
        c: Point2<f64>,
        radius: f64,
        rgb: [f64; 3],
        glow: f64,
        bloom: f64,
    ) -> Result<(), CameraError> {
        let (w, h) = (img.cols() as i64, img.rows() as i64);
        let reach = (3.0 * radius + 3.0).ceil() as i64;
        let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
        let s_glow = 1.5 * radius;
        let data = img.data_bytes_mut().map_err(cv)?;
        for y in (cy - reach).max(0)..=(cy + reach).min(h - 1) {
            for x in (cx - reach).max(0)..=(cx + reach).min(w - 1) {
                let r2 = (x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2);
                let r = r2.sqrt();
                let alpha = 1.0 / (1.0 + (1.702 * (r - radius) / 0.5).exp());
                let halo = glow * (-r2 / (2.0 * s_glow * s_glow)).exp();
                let white = bloom / (1.0 + (1.702 * (r - 0.5 * radius) / 0.5).exp());
                let i = 3 * (y * w + x) as usize;
                let emit = [rgb[2], rgb[1], rgb[0]]; // B, G, R
                for k in 0..3 {
                    let mut v = (1.0 - alpha) * f64::from(data[i + k]) + alpha * emit[k] + white;
                    if k == 2 {
                        v += halo;
                    }
                    data[i + k] = v.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        Ok(())
    }
}

/// A light blended over the background: coverage α(r) = `peak`·exp(−r²/2σ²)
/// of colour `rgb` (R, G, B DN), then optionally a clipped white core of
/// radius `core` px with a 0.5 px blurred edge.
fn draw_blend(
    img: &mut Mat,
    c: Point2<f64>,
    sigma: f64,
    peak: f64,
    rgb: [f64; 3],
    core: Option<f64>,
) -> Result<(), CameraError> {
    let (w, h) = (img.cols() as i64, img.rows() as i64);
    let reach = (3.5 * sigma + 2.0).ceil() as i64;
    let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
    let data = img.data_bytes_mut().map_err(cv)?;
    let emit = [rgb[2], rgb[1], rgb[0]]; // B, G, R
    for y in (cy - reach).max(0)..=(cy + reach).min(h - 1) {
        for x in (cx - reach).max(0)..=(cx + reach).min(w - 1) {
            let r2 = (x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2);
            let alpha = peak * (-r2 / (2.0 * sigma * sigma)).exp();
            let white = core.map_or(0.0, |rc| 1.0 / (1.0 + (1.702 * (r2.sqrt() - rc) / 0.5).exp()));
            let i = 3 * (y * w + x) as usize;
            for k in 0..3 {
                let v = (1.0 - alpha) * f64::from(data[i + k]) + alpha * emit[k];
                let v = (1.0 - white) * v + white * 255.0;
                data[i + k] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    Ok(())
}

impl FrameSource for SyntheticCamera {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        let Some(pose) = self.poses.get(self.next).copied() else {
            return Ok(None);
        };
        let seq = self.next as u64;
        self.next += 1;
        self.render(seq, &pose).map(Some)
    }

    fn describe(&self) -> String {
        format!(
            "synthetic {}x{} ({} poses, seed {})",
            self.model.width,
            self.model.height,
            self.poses.len(),
            self.seed
        )
    }
}

/// Approach footage: `n` poses from `from_m` down to `to_m` of range, with a
/// smooth lateral and vertical wander (±0.5 m, ±0.3 m) and attitude wobble
/// (±2° roll, ±1.5° pitch and yaw) around the nominal 30° viewing geometry.
/// The path is a function of the fraction travelled, so fewer frames sample
/// the same approach more coarsely.
#[must_use]
pub fn approach_poses(n: usize, from_m: f64, to_m: f64) -> Vec<Isometry3<f64>> {
    let n = n.max(1);
    (0..n)
        .map(|i| {
            let s = if n == 1 { 0.0 } else { i as f64 / (n - 1) as f64 };
            let range = from_m + (to_m - from_m) * s;
            let base = nominal_cam_from_rcv(range, 30f64.to_radians());
            let tau = std::f64::consts::TAU;
            let wobble = nalgebra::UnitQuaternion::from_euler_angles(
                1.5f64.to_radians() * (tau * 1.3 * s).sin(),
                1.5f64.to_radians() * (tau * 0.8 * s + 1.0).sin(),
                2.0f64.to_radians() * (tau * 1.1 * s + 2.0).sin(),
            );
            let t = Vector3::new(0.5 * (tau * 0.9 * s).sin(), 0.3 * (tau * 1.2 * s + 0.5).sin(), range);
            Isometry3::from_parts(t.into(), wobble * base.rotation)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rendering_is_deterministic_for_a_seed() {
        let model = CameraModel::from_hfov(160, 120, 41.0);
        let poses = approach_poses(2, 20.0, 10.0);
        let a = SyntheticCamera::new(&model, Scene::default(), poses.clone(), Duration::from_millis(33), 7)
            .unwrap();
        let b = SyntheticCamera::new(&model, Scene::default(), poses.clone(), Duration::from_millis(33), 7)
            .unwrap();
        let c = SyntheticCamera::new(&model, Scene::default(), poses, Duration::from_millis(33), 8).unwrap();
        let fa = a.render(1, &a.truth(1).unwrap()).unwrap();
        let fb = b.render(1, &b.truth(1).unwrap()).unwrap();
        let fc = c.render(1, &c.truth(1).unwrap()).unwrap();
        assert_eq!(fa.data, fb.data);
        assert_ne!(fa.data, fc.data);
        assert_eq!(fa.stamp_ns, 33_000_000);
    }

    #[test]
    fn source_ends_cleanly() {
        let model = CameraModel::from_hfov(64, 48, 41.0);
        let mut cam =
            SyntheticCamera::new(&model, Scene::default(), approach_poses(2, 20.0, 10.0), Duration::ZERO, 1)
                .unwrap();
        assert!(cam.next_frame().unwrap().is_some());
        assert!(cam.next_frame().unwrap().is_some());
        assert!(cam.next_frame().unwrap().is_none());
        assert!(cam.describe().contains("64x48"));
    }
}
