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
//! the ideal pixel it came from, by `undistort_pixel`), its red and blue
//! planes magnified about the principal point by the lens's lateral colour
//! (none by default), then goes through the appearance model's sensor:
//! exposure and gain, Gaussian noise of `noise_sigma_dn` per channel (per
//! photosite with a Bayer mosaic), saturated to 8 bits, crosstalk, white
//! balance and JPEG as configured.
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

use super::appearance::{Appearance, LedProfile, SensorNoise};
use super::noise_bank::NoiseBank;
use crate::calibration::CameraModel;
use crate::calibration::Pinhole;
use crate::camera::{CameraError, Frame, FrameSource, PixelFormat};
use crate::receiver::leds::DEFAULT_LEDS_M;
use crate::receiver::marking;
use crate::receiver::viewing::nominal_cam_from_rcv;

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
            leds_m: DEFAULT_LEDS_M.iter().map(|&[x, y, z]| Point3::new(x, y, z)).collect(),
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

/// The boom's radius as drawn, m (the corpus's boom, not a measured one).
pub const BOOM_RADIUS_M: f64 = 0.175;

/// The boom as the synthetic camera draws it, camera frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnBoom {
    pub pivot_cam: Point3<f64>,
    pub nozzle_cam: Point3<f64>,
    pub radius_m: f64,
}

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
    /// [`Self::render_into`]'s drawing buffer, kept from frame to frame.
    canvas: Mat,
    /// Where the canvas differs from the background (None: unknown).
    canvas_dirty: Option<Dirty>,
    /// [`Self::render_into`]'s noise, made at its first frame.
    bank: Option<std::sync::Arc<NoiseBank>>,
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
            canvas: Mat::default(),
            canvas_dirty: None,
            bank: None,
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
        dirty: &mut Dirty,
        pts_cam: &[Vector3<f64>],
        colour: Scalar,
        hull: bool,
    ) -> Result<(), CameraError> {
        let pts: Vec<Point> = pts_cam.iter().filter(|p| p.z > 0.3).filter_map(|p| self.to_px(p)).collect();
        if pts.len() < 3 {
            return Ok(());
        }
        // 4 fractional bits; the anti-aliased edge reaches a pixel out.
        dirty.add_points(pts.iter().map(|p| (f64::from(p.x) / 16.0, f64::from(p.y) / 16.0)), 2.0);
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

    /// Renders the scene at `cam_from_rcv` as frame `seq`, with fresh
    /// noise (OpenCV's RNG seeded by the camera's seed and `seq`) and new
    /// buffers: the reference for [`Self::render_into`].
    pub fn render(&self, seq: u64, cam_from_rcv: &Isometry3<f64>) -> Result<Frame, CameraError> {
        let mut img = self.background.try_clone().map_err(cv)?;
        self.draw_scene(&mut img, &mut Dirty::default(), cam_from_rcv)?;
        // Optics, lens distortion, then the sensor.
        let app = &self.scene.appearance.at_frame(seq);
        let distorted = self.optics_and_lens(img)?;
        let noise_seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seq.wrapping_add(1);
        let out = app.sensor(&distorted, self.scene.noise_sigma_dn, noise_seed)?;
        let data = out.data_bytes().map_err(cv)?.to_vec();
        Frame::new(seq, self.model.width, self.model.height, PixelFormat::Bgr8, data, self.stamp_ns(seq))
            .map(|f| f.coded(app.coding()))
    }

    fn stamp_ns(&self, seq: u64) -> u64 {
        u64::try_from(self.period.as_nanos()).unwrap_or(u64::MAX).saturating_mul(seq)
    }

    /// The appearance model's optics, then the lens distortion, then the
    /// lens's lateral colour about the principal point (a magnification of
    /// the distorted image, so the red plane is the image of a camera with
    /// longer focal lengths and the same distortion).
    fn optics_and_lens(&self, img: Mat) -> Result<Mat, CameraError> {
        let app = &self.scene.appearance;
        let img = if app.has_optics() { app.optics(&img)? } else { img };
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
        if app.lateral_colour == 0.0 {
            return Ok(distorted);
        }
        app.lateral_colour(&distorted, (self.model.cx, self.model.cy))
    }

    /// Renders the scene at `cam_from_rcv` as frame `seq` into `frame`, the
    /// batch simulation's renderer: the same drawing as [`Self::render`],
    /// over the background made once, into buffers kept from frame to frame
    /// (`frame`'s pixels are overwritten in place when nothing else holds
    /// them), with the sensor noise read from the camera's bank
    /// ([`super::noise_bank`]). With the plain sensor (no optics, lens
    /// distortion, mosaic, colour processing or JPEG) exposure and noise are
    /// one pass from the drawn image into the frame. Every pixel of the
    /// frame is formed anew: only the noise's source differs from
    /// [`Self::render`], and with no noise the two frames are identical.
    pub fn render_into(
        &mut self,
        seq: u64,
        cam_from_rcv: &Isometry3<f64>,
        frame: &mut Frame,
    ) -> Result<(), CameraError> {
        let bank = match &self.bank {
            Some(b) => b.clone(),
            None => {
                let sigma = self.scene.noise_sigma_dn * self.scene.appearance.gain;
                let b = std::sync::Arc::new(NoiseBank::new(sigma, self.seed));
                self.bank = Some(b.clone());
                b
            }
        };
        // The canvas is the background but for what the last frame drew:
        // put the background back there (all of it the first time, or
        // after a failure), then draw this frame.
        let mut canvas = std::mem::take(&mut self.canvas);
        match self.canvas_dirty.take() {
            Some(d) if canvas.size().ok() == self.background.size().ok() => self.restore(&mut canvas, &d)?,
            _ => self.background.copy_to(&mut canvas).map_err(cv)?,
        }
        let mut dirty = Dirty::default();
        let drawn = self.draw_scene(&mut canvas, &mut dirty, cam_from_rcv);
        let result = drawn.and_then(|()| self.form_into(&canvas, &bank, seq, frame));
        self.canvas = canvas;
        result?;
        self.canvas_dirty = Some(dirty);
        frame.seq = seq;
        frame.stamp_ns = self.stamp_ns(seq);
        frame.received_at = std::time::Instant::now();
        Ok(())
    }

    /// Copies the background's pixels in `dirty` over `canvas`.
    fn restore(&self, canvas: &mut Mat, dirty: &Dirty) -> Result<(), CameraError> {
        let (w, h) = (i64::from(self.background.cols()), i64::from(self.background.rows()));
        let stride = 3 * w as usize;
        let bg = self.background.data_bytes().map_err(cv)?;
        let out = canvas.data_bytes_mut().map_err(cv)?;
        for (x0, y0, x1, y1) in dirty.within(w, h) {
            for y in y0..y1 {
                let row = y * stride;
                out[row + 3 * x0..row + 3 * x1].copy_from_slice(&bg[row + 3 * x0..row + 3 * x1]);
            }
        }
        Ok(())
    }

    /// The drawn `canvas` through the optics, lens and sensor into `frame`.
    fn form_into(
        &self,
        canvas: &Mat,
        bank: &NoiseBank,
        seq: u64,
        frame: &mut Frame,
    ) -> Result<(), CameraError> {
        let (w, h) = (self.model.width, self.model.height);
        let len = w as usize * h as usize * 3;
        let fresh = frame.width != w
            || frame.height != h
            || frame.format != PixelFormat::Bgr8
            || frame.data.len() != len
            || std::sync::Arc::get_mut(&mut frame.data).is_none();
        if fresh {
            *frame = Frame::new(seq, w, h, PixelFormat::Bgr8, vec![0u8; len], 0)?;
        }
        let Some(out) = std::sync::Arc::get_mut(&mut frame.data) else {
            return Err(cv(opencv::Error::new(core::StsError, "frame buffer is shared")));
        };
        let app = &self.scene.appearance.at_frame(seq);
        frame.coding = app.coding();
        if app.has_optics() || self.distortion_maps.is_some() || !app.plain_sensor() {
            let distorted = self.optics_and_lens(canvas.try_clone().map_err(cv)?)?;
            let img = app.sensor_with(&distorted, SensorNoise::Bank { bank, seq })?;
            out.copy_from_slice(img.data_bytes().map_err(cv)?);
            return Ok(());
        }
        let src = canvas.data_bytes().map_err(cv)?;
        let scale = app.exposure * app.gain;
        if (scale - 1.0).abs() > 1e-12 {
            bank.add_exposed(seq, src, scale, out);
        } else {
            bank.add(seq, src, out);
        }
        Ok(())
    }

    /// Draws the scene at `cam_from_rcv` over `img` (the background).
    fn draw_scene(
        &self,
        img: &mut Mat,
        dirty: &mut Dirty,
        cam_from_rcv: &Isometry3<f64>,
    ) -> Result<(), CameraError> {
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
            self.fill(img, dirty, &quad, Scalar::new(96.0, 100.0, 104.0, 0.0), false)?;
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
        self.fill(img, dirty, &body, Scalar::new(116.0, 112.0, 108.0, 0.0), true)?;
        // The receptacle marking on the curved top, and its slot.
        // Optionally the paint reaches forward to one LED, which then sits on its edge.
        let front = self
            .scene
            .appearance
            .paint_to_led
            .and_then(|i| self.scene.leds_m.get(i))
            .map_or(marking::FORE_M, |p| p.y.max(marking::FORE_M));
        // The one model of it the shape detectors also use (`receiver::marking`).
        let paint: Vec<_> = marking::corners_m(front).iter().map(|p| to_cam(p.x, p.y, p.z)).collect();
        self.fill(img, dirty, &paint, Scalar::all(marking::PAINT_DN), false)?;
        let slot: Vec<_> = marking::slot_corners_m().iter().map(|p| to_cam(p.x, p.y, p.z)).collect();
        self.fill(img, dirty, &slot, Scalar::all(marking::SLOT_DN), false)?;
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
                        Self::draw_light(img, dirty, c, radius, LED_RGB, self.scene.led_glow_dn, bloom)?;
                    }
                    LedProfile::Glow { rgb } => {
                        draw_blend(img, dirty, c, (0.6 * radius).max(0.8), 1.0, rgb, None)?;
                    }
                    LedProfile::FlatDisc { antialiased: true } => {
                        Self::draw_light(img, dirty, c, radius, LED_RGB, 0.0, 0.0)?;
                    }
                    LedProfile::FlatDisc { antialiased: false } => {
                        draw_aliased(img, dirty, c, radius, LED_RGB)?
                    }
                    LedProfile::CoreHalo => {
                        draw_blend(
                            img,
                            dirty,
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
        // The boom (`Self::boom`), drawn with the nozzle's width.
        if let Some(DrawnBoom { pivot_cam, nozzle_cam, radius_m }) = self.boom(cam_from_rcv) {
            let (pivot, tip) = (pivot_cam.coords, nozzle_cam.coords);
            if tip.z > 1.0 {
                let thickness = (2.0 * radius_m * self.k.fx / tip.z).clamp(1.0, 200.0);
                let (a, b) = (self.to_px(&pivot), self.to_px(&tip));
                if let (Some(a), Some(b)) = (a, b) {
                    let ends = [a, b].map(|p| (f64::from(p.x) / 16.0, f64::from(p.y) / 16.0));
                    dirty.add_points(ends.into_iter(), thickness / 2.0 + 2.0);
                    imgproc::line(
                        img,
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
            Self::draw_light(img, dirty, g, 10.0, [255.0, 250.0, 235.0], 0.0, 400.0)?;
        }
        Ok(())
    }

    /// The boom as this camera draws it for the receiver at `cam_from_rcv`:
    /// from 3 m above the camera and 0.6 m ahead of it to a nozzle 3 m
    /// short of the receiver and 1.6 m above its line of sight,
    /// [`BOOM_RADIUS_M`] in radius; `None` in a scene without it. This is
    /// what the tanker's kinematics tell the pipeline (`vision::occluder`).
    /// The drawing keeps the nozzle's width along the whole boom, which a
    /// cylinder's silhouette, in perspective, exceeds towards the pivot.
    #[must_use]
    pub fn boom(&self, cam_from_rcv: &Isometry3<f64>) -> Option<DrawnBoom> {
        if !self.scene.boom {
            return None;
        }
        let rcv = cam_from_rcv.translation.vector;
        // Near contact the nozzle may reach over the receptacle, beside the
        // front LED: in the nominal view it hides two LEDs.
        let tip = if self.scene.appearance.boom_occlusion && rcv.z < 14.0 {
            cam_from_rcv * Point3::new(0.3, 0.9, 0.15)
        } else {
            Point3::from(rcv + Vector3::new(0.0, -1.6, -3.0))
        };
        Some(DrawnBoom { pivot_cam: Point3::new(0.0, -3.0, 0.6), nozzle_cam: tip, radius_m: BOOM_RADIUS_M })
    }

    /// An emissive disk of `radius` px seen through the optics' blur: it
    /// covers the background with α(r) = Φ((radius − r)/0.5 px) (a blurred
    /// edge; Φ by the logistic approximation 1/(1+e^(−1.702x))) and emits
    /// `rgb` (DN). `glow` adds a red halo (DN at the centre, Gaussian of 1.5
    /// radii) and `bloom` a white over-exposed core (DN added to every
    /// channel, over a blurred disk of half the radius).
    ///
    /// Cost. The halo is a product of a row and a column Gaussian (made once
    /// per light, not one `exp` per pixel), and the two logistic edges are
    /// evaluated only where they can add more than [`NEGLIGIBLE_DN`] (a few
    /// pixels beyond their edge); further out they are taken as 0.
    fn draw_light(
        img: &mut Mat,
        dirty: &mut Dirty,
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
        let (x0, x1) = ((cx - reach).max(0), (cx + reach).min(w - 1));
        let (y0, y1) = ((cy - reach).max(0), (cy + reach).min(h - 1));
        if x0 > x1 || y0 > y1 {
            return Ok(());
        }
        dirty.add_box(x0, y0, x1, y1);
        // The halo's row and column factors: exp(−r²/2s²) = gx·gy.
        let gauss = |d: f64| (-d * d / (2.0 * s_glow * s_glow)).exp();
        let gx: Vec<f64> = (x0..=x1).map(|x| glow * gauss(x as f64 - c.x)).collect();
        // A logistic edge k/(1+e^(1.702(r−edge)/0.5)) is below NEGLIGIBLE_DN
        // beyond edge + 0.5·ln(k/NEGLIGIBLE_DN)/1.702.
        let cut = |k: f64, edge: f64| edge + 0.5 * (k / NEGLIGIBLE_DN).max(1.0).ln() / 1.702;
        let alpha_cut = cut(255.0, radius);
        let white_cut = if bloom > 0.0 { cut(bloom, 0.5 * radius) } else { f64::NEG_INFINITY };
        let data = img.data_bytes_mut().map_err(cv)?;
        let emit = [rgb[2], rgb[1], rgb[0]]; // B, G, R
        for y in y0..=y1 {
            let dy = y as f64 - c.y;
            let gy = gauss(dy);
            for (x, gx) in (x0..=x1).zip(&gx) {
                let r2 = (x as f64 - c.x).powi(2) + dy * dy;
                let r = r2.sqrt();
                let alpha =
                    if r < alpha_cut { 1.0 / (1.0 + (1.702 * (r - radius) / 0.5).exp()) } else { 0.0 };
                let halo = gx * gy;
                let white = if r < white_cut {
                    bloom / (1.0 + (1.702 * (r - 0.5 * radius) / 0.5).exp())
                } else {
                    0.0
                };
                let i = 3 * (y * w + x) as usize;
                for k in 0..3 {
                    let mut v = (1.0 - alpha) * f64::from(data[i + k]) + alpha * emit[k] + white;
                    if k == 2 {
                        v += halo;
                    }
                    data[i + k] = to_dn(v);
                }
            }
        }
        Ok(())
    }
}

/// The pixels a frame's drawing may have changed: one box per thing drawn
/// (x0, y0, x1, y1 in pixels, inclusive), so that a long thin boom and a
/// wide wing do not make one box of most of the frame.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct Dirty(Vec<[i64; 4]>);

impl Dirty {
    fn add_box(&mut self, x0: i64, y0: i64, x1: i64, y1: i64) {
        if x0 <= x1 && y0 <= y1 {
            self.0.push([x0, y0, x1, y1]);
        }
    }

    /// The box around `points` (px) and everything within `margin` px.
    fn add_points(&mut self, points: impl Iterator<Item = (f64, f64)>, margin: f64) {
        let (mut x0, mut y0, mut x1, mut y1) =
            (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (x, y) in points {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        let c = |v: f64| v.clamp(-1e9, 1e9) as i64;
        if x0 <= x1 && y0 <= y1 {
            self.add_box(
                c((x0 - margin).floor()),
                c((y0 - margin).floor()),
                c((x1 + margin).ceil()),
                c((y1 + margin).ceil()),
            );
        }
    }

    /// The boxes within a `w`×`h` image: (x0, y0, x1, y1), exclusive ends.
    fn within(&self, w: i64, h: i64) -> impl Iterator<Item = (usize, usize, usize, usize)> + '_ {
        self.0.iter().filter_map(move |&[x0, y0, x1, y1]| {
            let (x0, y0) = (x0.max(0), y0.max(0));
            let (x1, y1) = (x1.saturating_add(1).min(w), y1.saturating_add(1).min(h));
            (x0 < x1 && y0 < y1).then_some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
        })
    }
}

/// What a light's logistic edge may leave out of a pixel, DN: far below the
/// 8-bit step and the sensor noise.
const NEGLIGIBLE_DN: f64 = 1e-3;

/// A drawn value as an 8-bit DN: rounded half up, saturated. (Adding ½ and
/// truncating is what `f64::round` then `as u8` gives for every value in
/// range but those less than 10⁻¹⁶ below ½, and it is inlined where
/// `round` is a library call.)
#[inline]
fn to_dn(v: f64) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

/// A light blended over the background: coverage α(r) = `peak`·exp(−r²/2σ²)
/// of colour `rgb` (R, G, B DN), then optionally a clipped white core of
/// radius `core` px with a 0.5 px blurred edge.
fn draw_blend(
    img: &mut Mat,
    dirty: &mut Dirty,
    c: Point2<f64>,
    sigma: f64,
    peak: f64,
    rgb: [f64; 3],
    core: Option<f64>,
) -> Result<(), CameraError> {
    let (w, h) = (img.cols() as i64, img.rows() as i64);
    let reach = (3.5 * sigma + 2.0).ceil() as i64;
    let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
    dirty.add_box(cx - reach, cy - reach, cx + reach, cy + reach);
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
                data[i + k] = to_dn(v);
            }
        }
    }
    Ok(())
}

/// A disc of colour `rgb` (R, G, B DN) and `radius` px drawn the way a
/// rasteriser without multisampling draws it: each pixel whose centre lies
/// inside takes the colour, every other keeps the background.
fn draw_aliased(
    img: &mut Mat,
    dirty: &mut Dirty,
    c: Point2<f64>,
    radius: f64,
    rgb: [f64; 3],
) -> Result<(), CameraError> {
    let (w, h) = (img.cols() as i64, img.rows() as i64);
    let reach = radius.ceil() as i64 + 1;
    let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
    dirty.add_box(cx - reach, cy - reach, cx + reach, cy + reach);
    let data = img.data_bytes_mut().map_err(cv)?;
    let emit = [rgb[2], rgb[1], rgb[0]].map(to_dn); // B, G, R
    for y in (cy - reach).max(0)..=(cy + reach).min(h - 1) {
        for x in (cx - reach).max(0)..=(cx + reach).min(w - 1) {
            if (x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2) < radius * radius {
                let i = 3 * (y * w + x) as usize;
                data[i..i + 3].copy_from_slice(&emit);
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

    /// The batch renderer against the reference over an approach: with no
    /// noise every frame is the same image (so the background put back
    /// where the last frame drew is all of it), and with noise each differs
    /// from it by deviates of σ.
    fn batch_matches_reference(scene: Scene) {
        let model = CameraModel::nominal();
        let poses = approach_poses(12, 32.0, 8.0);
        let quiet = Scene { noise_sigma_dn: 0.0, ..scene.clone() };
        let reference =
            SyntheticCamera::new(&model, quiet.clone(), poses.clone(), Duration::from_millis(33), 5).unwrap();
        let mut batch =
            SyntheticCamera::new(&model, quiet, poses.clone(), Duration::from_millis(33), 5).unwrap();
        let mut noisy =
            SyntheticCamera::new(&model, scene, poses.clone(), Duration::from_millis(33), 5).unwrap();
        let mut frame = Frame::new(0, 1, 1, PixelFormat::Bgr8, vec![0u8; 3], 0).unwrap();
        let mut noisy_frame = frame.clone();
        // Forwards and back: large views followed by small ones.
        for (n, i) in (0..poses.len()).chain((0..poses.len()).rev()).enumerate() {
            let seq = n as u64;
            let want = reference.render(seq, &poses[i]).unwrap();
            batch.render_into(seq, &poses[i], &mut frame).unwrap();
            assert_eq!((frame.seq, frame.stamp_ns, frame.width), (want.seq, want.stamp_ns, want.width));
            assert!(frame.data == want.data, "frame {n} (pose {i}) differs from the reference");
            noisy.render_into(seq, &poses[i], &mut noisy_frame).unwrap();
            // Away from saturation, where the noise is not clipped.
            let d: Vec<f64> = noisy_frame
                .data
                .iter()
                .zip(want.data.iter())
                .filter(|&(_, &b)| (10..=245).contains(&b))
                .map(|(&a, &b)| f64::from(a) - f64::from(b))
                .collect();
            let saturated = want.data.iter().filter(|&&b| !(10..=245).contains(&b)).count();
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
            assert!(
                mean.abs() < 0.05 && (sd - 2.0).abs() < 0.15,
                "frame {n}: noise mean {mean}, σ {sd} ({saturated} values near saturation)"
            );
        }
    }

    #[test]
    fn the_batch_renderer_draws_what_the_reference_draws() {
        batch_matches_reference(Scene::default());
        let bright = Appearance { exposure: 1.3, boom_occlusion: true, ..Appearance::default() };
        batch_matches_reference(Scene { appearance: bright, ..Scene::with_distractors() });
    }

    #[test]
    fn the_batch_renderer_takes_the_full_sensor_path_too() {
        let filmed = Appearance {
            led_profile: LedProfile::CoreHalo,
            defocus_sigma_px: 0.8,
            bayer: true,
            white_balance: [1.1, 1.0, 0.9],
            ..Appearance::default()
        };
        let model = CameraModel::nominal();
        let poses = approach_poses(4, 25.0, 10.0);
        let scene = Scene { noise_sigma_dn: 0.0, appearance: filmed, ..Scene::default() };
        let reference =
            SyntheticCamera::new(&model, scene.clone(), poses.clone(), Duration::ZERO, 2).unwrap();
        let mut batch = SyntheticCamera::new(&model, scene, poses.clone(), Duration::ZERO, 2).unwrap();
        let mut frame = Frame::new(0, 1, 1, PixelFormat::Bgr8, vec![0u8; 3], 0).unwrap();
        for (i, p) in poses.iter().enumerate() {
            batch.render_into(i as u64, p, &mut frame).unwrap();
            assert!(frame.data == reference.render(i as u64, p).unwrap().data, "frame {i}");
        }
    }

    /// Drawn without antialiasing, a disc's pixels are all LED or all
    /// background: exactly the pixels whose centres lie inside, no blend.
    #[test]
    fn an_aliased_disc_takes_exactly_the_pixels_whose_centres_it_covers() {
        let bg = [40u8, 90, 160];
        let mut img = Mat::new_rows_cols_with_default(
            20,
            20,
            opencv::core::CV_8UC3,
            Scalar::new(40.0, 90.0, 160.0, 0.0),
        )
        .unwrap();
        let mut dirty = Dirty::default();
        let (c, radius) = (Point2::new(9.3, 10.6), 1.7);
        draw_aliased(&mut img, &mut dirty, c, radius, LED_RGB).unwrap();
        let led = [LED_RGB[2], LED_RGB[1], LED_RGB[0]].map(to_dn);
        let data = img.data_bytes().unwrap();
        let mut inside = 0;
        for y in 0..20 {
            for x in 0..20 {
                let i = 3 * (y * 20 + x);
                let px = [data[i], data[i + 1], data[i + 2]];
                let covered = (x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2) < radius * radius;
                assert_eq!(px, if covered { led } else { bg }, "pixel ({x}, {y})");
                inside += usize::from(covered);
            }
        }
        assert!(
            (7..=11).contains(&inside),
            "{inside} pixels for a disc of {} px²",
            std::f64::consts::PI * radius * radius
        );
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
