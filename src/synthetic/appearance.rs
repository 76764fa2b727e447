//! How a real camera images the scene: the appearance model the synthetic
//! camera applies to what it draws, and that can be applied to any BGR frame
//! (e.g. one grabbed from FlightGear's window) to make it look filmed.
//!
//! What it models, in the order light meets it (`docs/vision.md` has the
//! corpus these make):
//! - the LED's image ([`LedProfile`]): a saturated disc, a Gaussian glow whose
//!   centre keeps some green and blue, or an over-exposed white core in a red
//!   halo (blooming);
//! - the background behind the receiver ([`Background`]): the default sky, a
//!   bright overcast, terrain (textured, partly reddish brown) or clouds;
//! - optics: defocus (Gaussian blur) and motion blur (a line kernel), and
//!   the lens's lateral colour (red imaged a little larger than green, blue a
//!   little smaller, about the optical axis);
//! - the sensor: exposure (scene radiance scale, clipped at 255), gain (which
//!   scales the noise too), an RGGB Bayer mosaic sampled and demosaiced with
//!   the noise added per photosite (and hot photosites, a fixed pattern,
//!   which a map from dark frames can replace before the demosaic),
//!   colour crosstalk (a camera filming a monitor mixes its primaries),
//!   white balance (per-channel gains after demosaicing, on clipped values,
//!   as an ISP does) and JPEG compression.
//!
//! Deterministic: the only randomness is the noise and the terrain/cloud
//! texture, both seeded by the caller.

use opencv::core::{self, Mat, Scalar, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::hot_sites;
use super::noise_bank::NoiseBank;
use crate::calibration::CameraModel;
use crate::camera::bayer::mosaic_rggb_from_bgr;
use crate::camera::defects::{DarkStack, DefectError, DefectMap, FindOptions};
use crate::camera::{CameraError, Frame, FrameCoding, PixelFormat};
use crate::control::noise::Gaussian;
use std::sync::Arc;

/// Where the sensor's noise comes from.
#[derive(Clone, Copy)]
pub enum SensorNoise<'a> {
    /// Fresh deviates of σ `sigma_dn` (before the gain) from OpenCV's RNG
    /// seeded by `seed`.
    Fresh { sigma_dn: f64, seed: u64 },
    /// Frame `seq`'s deviates from a bank made at σ × gain.
    Bank { bank: &'a NoiseBank, seq: u64 },
}

/// How each LED is imaged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LedProfile {
    /// An opaque emissive disc of fully saturated red (the paper's and
    /// FlightGear's markers), over-exposed to white closer than 15 m.
    Disc,
    /// A Gaussian glow (σ = 0.6 lens radii, at least 0.8 px) blended over the
    /// background, whose centre is `rgb` (R, G, B DN): e.g. R 255 with G and
    /// B near 100, a saturation of about 0.6.
    Glow { rgb: [f64; 3] },
    /// Blooming: a white clipped core of half the lens radius in a red halo
    /// (Gaussian, σ = 1 radius and at least 1 px, 90 % opaque at its centre).
    CoreHalo,
    /// An opaque disc of saturated red with no halo and no bloom: its edge
    /// blended over the pixel (`antialiased`), or its coverage sampled at
    /// each pixel's centre, all or nothing, as a rasteriser without
    /// multisampling draws it (FlightGear's software renderer). No camera
    /// images an LED the second way (its optics and the pixel's area always
    /// blend an edge): it is there to measure what that rendering costs.
    FlatDisc { antialiased: bool },
}

/// What is behind the receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Background {
    /// The default blue sky gradient.
    Sky,
    /// A bright overcast sky, near white.
    Overcast,
    /// Terrain below: fields of green, light and reddish brown, textured.
    Terrain,
    /// Blue sky with bright white clouds.
    Clouds,
}

/// The appearance model. [`Appearance::default`] is the plain look of the
/// synthetic camera (saturated discs, blue sky, no blur, BGR sensor, no
/// compression): frames rendered with it are the ones the camera always drew.
#[derive(Debug, Clone, PartialEq)]
pub struct Appearance {
    pub led_profile: LedProfile,
    pub background: Background,
    /// Radiance scale before clipping at 255 (1: as drawn).
    pub exposure: f64,
    /// Sensor gain: multiplies the image like exposure and the noise's σ too.
    pub gain: f64,
    /// Per-channel gains (R, G, B) after demosaicing, on clipped values.
    pub white_balance: [f64; 3],
    /// Colour crosstalk: each channel becomes (1 − c)·itself + c·the mean of
    /// the three (0: none).
    pub crosstalk: f64,
    /// Defocus: Gaussian blur σ, px (0: none).
    pub defocus_sigma_px: f64,
    /// Motion blur: length of the smear, px (0: none), and its direction.
    pub motion_blur_px: f64,
    pub motion_blur_deg: f64,
    /// Sample through an RGGB mosaic (noise per photosite), then demosaic.
    pub bayer: bool,
    /// JPEG quality 1-100 (`None`: no compression).
    pub jpeg_quality: Option<u8>,
    /// Extend the receptacle's white paint forward to the LED of this index,
    /// so that it sits on the paint's edge.
    pub paint_to_led: Option<usize>,
    /// Near contact (below 14 m) the boom's nozzle reaches over the
    /// receptacle and hides part of the constellation.
    pub boom_occlusion: bool,
    /// Lateral colour (lateral chromatic aberration): the lens images red
    /// magnified by 1 + this about the optical axis, relative to green, and
    /// blue by 1 − this (0: none). Imatest grades the red-to-blue spread as
    /// a share of the centre-to-corner distance: under 0.04 % insignificant,
    /// 0.08-0.15 % moderate, over 0.15 % serious (`docs/vision.md`, "Lateral
    /// colour"), i.e. this at 0.0002, 0.0004-0.00075 and over 0.00075.
    pub lateral_colour: f64,
    /// Hot photosites of the Bayer sensor (with `bayer` only): this many
    /// sites, the same ones in every frame (a sensor's fixed pattern), each
    /// reading at least a level of its own between 120 and 255 DN after
    /// the noise, whatever light falls on it; the demosaic spreads each over
    /// its neighbours. A quarter fall on red sites.
    pub hot_pixels: u32,
    /// A map of the hot sites (`aar-hil defect-map`, made from this
    /// sensor's dark frames by [`Self::dark_frame_map`]) whose sites are
    /// replaced on the mosaic before demosaicing, as the vision does
    /// (with `bayer` only; `None`: not corrected).
    pub defect_map: Option<Arc<DefectMap>>,
    /// An auto-exposure loop that hunts: frame n is exposed 2^(this ·
    /// sin(2π n / [`EXPOSURE_HUNT_PERIOD_FRAMES`])) times `exposure`, this
    /// many stops either way (0: a fixed exposure).
    pub exposure_hunt_ev: f64,
}

/// Frames of one cycle of [`Appearance::exposure_hunt_ev`]: 1.3 s at 30 fps,
/// as slow as an auto-exposure loop that overshoots and swings back.
pub const EXPOSURE_HUNT_PERIOD_FRAMES: f64 = 40.0;

impl Default for Appearance {
    fn default() -> Self {
        Self {
            led_profile: LedProfile::Disc,
            background: Background::Sky,
            exposure: 1.0,
            gain: 1.0,
            white_balance: [1.0, 1.0, 1.0],
            crosstalk: 0.0,
            defocus_sigma_px: 0.0,
            motion_blur_px: 0.0,
            motion_blur_deg: 0.0,
            bayer: false,
            jpeg_quality: None,
            paint_to_led: None,
            boom_occlusion: false,
            lateral_colour: 0.0,
            hot_pixels: 0,
            defect_map: None,
            exposure_hunt_ev: 0.0,
        }
    }
}

fn cv(e: opencv::Error) -> CameraError {
    CameraError::Io { path: "appearance model".into(), source: std::io::Error::other(e.to_string()) }
}

impl Appearance {
    /// The map `aar-hil defect-map` would make of this sensor: `frames`
    /// dark mosaics of `width` × `height` (the lens capped: no light, the
    /// noise's σ `noise_sigma_dn` × gain clipped at 0, the hot sites)
    /// through [`DarkStack`] with its defaults. Deterministic for `seed`.
    pub fn dark_frame_map(
        &self,
        width: u32,
        height: u32,
        noise_sigma_dn: f64,
        frames: u32,
        seed: u64,
    ) -> Result<DefectMap, DefectError> {
        let mut g = Gaussian::new(seed);
        let sigma = noise_sigma_dn * self.gain;
        let mut stack = DarkStack::new();
        for seq in 0..u64::from(frames) {
            let mut px: Vec<u8> = (0..width as usize * height as usize)
                .map(|_| (sigma * g.standard()).round().clamp(0.0, 255.0) as u8)
                .collect();
            hot_sites::plant(&mut px, width, height, self.hot_pixels);
            let frame = Frame::new(seq, width, height, PixelFormat::BayerRg8, px, 0)
                .map_err(|e| DefectError::Parse { path: "dark frame".into(), reason: e.to_string() })?;
            stack.push(&frame)?;
        }
        stack.map(FindOptions::default())
    }

    /// This appearance as frame `seq` is taken: the exposure the hunting
    /// auto-exposure set for it ([`Self::exposure_hunt_ev`]).
    #[must_use]
    pub fn at_frame(&self, seq: u64) -> Self {
        if self.exposure_hunt_ev == 0.0 {
            return self.clone();
        }
        let phase = std::f64::consts::TAU * seq as f64 / EXPOSURE_HUNT_PERIOD_FRAMES;
        Self { exposure: self.exposure * (self.exposure_hunt_ev * phase.sin()).exp2(), ..self.clone() }
    }

    /// Whether any optics stage (defocus, motion blur, lateral colour) is on.
    #[must_use]
    pub fn has_optics(&self) -> bool {
        self.defocus_sigma_px > 0.0 || self.motion_blur_px > 0.0 || self.lateral_colour != 0.0
    }

    /// The lens's lateral colour on an 8-bit BGR image already through the
    /// lens's distortion: red resampled magnified by 1 + `lateral_colour`
    /// about `axis_px` (the principal point), blue by 1 − it, green as it
    /// is. Being a plain magnification of the distorted image, the red
    /// plane is then exactly the image of a camera whose focal lengths are
    /// 1 + `lateral_colour` times the green one's ([`Self::red_plane_model`]).
    pub fn lateral_colour(&self, img: &Mat, axis_px: (f64, f64)) -> Result<Mat, CameraError> {
        if self.lateral_colour == 0.0 {
            return img.try_clone().map_err(cv);
        }
        let mut planes = Vector::<Mat>::new();
        core::split(img, &mut planes).map_err(cv)?;
        // BGR order: blue shrinks, red grows.
        for (k, s) in [(0usize, 1.0 - self.lateral_colour), (2, 1.0 + self.lateral_colour)] {
            // Forward map p' = s·p + (1 − s)·axis (warpAffine inverts it).
            let m = Mat::from_slice_2d(&[[s, 0.0, (1.0 - s) * axis_px.0], [0.0, s, (1.0 - s) * axis_px.1]])
                .map_err(cv)?;
            let src = planes.get(k).map_err(cv)?;
            let mut dst = Mat::default();
            imgproc::warp_affine(
                &src,
                &mut dst,
                &m,
                src.size().map_err(cv)?,
                imgproc::INTER_LINEAR,
                core::BORDER_REPLICATE,
                Scalar::default(),
            )
            .map_err(cv)?;
            planes.set(k, dst).map_err(cv)?;
        }
        let mut out = Mat::default();
        core::merge(&planes, &mut out).map_err(cv)?;
        Ok(out)
    }

    /// The model a calibration on the red plane gives of a camera whose
    /// green plane is `green`: focal lengths × (1 + `lateral_colour`), the
    /// principal point and distortion as they are (the magnification is
    /// about the principal point).
    #[must_use]
    pub fn red_plane_model(&self, green: &CameraModel) -> CameraModel {
        green.magnified(1.0 + self.lateral_colour)
    }

    /// Defocus, then motion blur, of an 8-bit BGR image.
    pub fn optics(&self, img: &Mat) -> Result<Mat, CameraError> {
        let mut out = img.try_clone().map_err(cv)?;
        if self.defocus_sigma_px > 0.0 {
            let mut d = Mat::default();
            imgproc::gaussian_blur(
                &out,
                &mut d,
                core::Size::new(0, 0),
                self.defocus_sigma_px,
                self.defocus_sigma_px,
                core::BORDER_REPLICATE,
            )
            .map_err(cv)?;
            out = d;
        }
        if self.motion_blur_px > 0.0 {
            let kernel = line_kernel(self.motion_blur_px, self.motion_blur_deg)?;
            let mut d = Mat::default();
            imgproc::filter_2d(
                &out,
                &mut d,
                -1,
                &kernel,
                core::Point::new(-1, -1),
                0.0,
                core::BORDER_REPLICATE,
            )
            .map_err(cv)?;
            out = d;
        }
        Ok(out)
    }

    /// Whether the sensor is exposure, gain and noise alone (no mosaic,
    /// colour processing or compression).
    #[must_use]
    pub fn plain_sensor(&self) -> bool {
        !self.bayer
            && self.crosstalk <= 0.0
            && self.white_balance == [1.0, 1.0, 1.0]
            && self.jpeg_quality.is_none()
    }

    /// The coding of the frames this appearance gives: JPEG when it
    /// compresses them, so the vision knows as it would from a JPEG file.
    #[must_use]
    pub fn coding(&self) -> FrameCoding {
        if self.jpeg_quality.is_some() { FrameCoding::Jpeg } else { FrameCoding::Uncoded }
    }

    /// The sensor and its processing: exposure × gain, noise (σ × gain, per
    /// photosite through the mosaic when `bayer`), demosaicing, crosstalk,
    /// white balance, JPEG. `seed` fixes the noise.
    pub fn sensor(&self, img: &Mat, noise_sigma_dn: f64, seed: u64) -> Result<Mat, CameraError> {
        self.sensor_with(img, SensorNoise::Fresh { sigma_dn: noise_sigma_dn, seed })
    }

    /// [`Self::sensor`] with its noise from `noise`.
    pub fn sensor_with(&self, img: &Mat, noise: SensorNoise<'_>) -> Result<Mat, CameraError> {
        let scale = self.exposure * self.gain;
        let mut out = if (scale - 1.0).abs() > 1e-12 {
            let mut d = Mat::default();
            img.convert_to(&mut d, core::CV_8U, scale, 0.0).map_err(cv)?;
            d
        } else {
            img.try_clone().map_err(cv)?
        };
        let mut noise = NoiseStream::of(noise, self.gain)?;
        if self.bayer {
            let (w, h) = (out.cols(), out.rows());
            let raw = mosaic_rggb_from_bgr(out.data_bytes().map_err(cv)?, w as usize, h as usize);
            let raw = Mat::new_rows_cols_with_data(h, w, &raw).map_err(cv)?.try_clone().map_err(cv)?;
            let mut raw = noise.add(&raw, core::CV_16SC1)?;
            let px = raw.data_bytes_mut().map_err(cv)?;
            if self.hot_pixels > 0 {
                hot_sites::plant(px, w as u32, h as u32, self.hot_pixels);
            }
            if let Some(map) = &self.defect_map {
                map.fits(0, w as u32, h as u32, PixelFormat::BayerRg8)?;
                map.correct_in_place(px);
            }
            let mut bgr = Mat::default();
            imgproc::cvt_color_def(&raw, &mut bgr, crate::camera::bayer::CV_RGGB_TO_BGR).map_err(cv)?;
            out = bgr;
        } else {
            out = noise.add(&out, core::CV_16SC3)?;
        }
        if self.crosstalk > 0.0 || self.white_balance != [1.0, 1.0, 1.0] {
            // One 3x3 colour matrix on BGR: white balance after crosstalk.
            let c = self.crosstalk;
            let [wr, wg, wb] = self.white_balance;
            let gains = [wb, wg, wr];
            let mut m = [0.0f32; 9];
            for (row, g) in gains.iter().enumerate() {
                for col in 0..3 {
                    let mix = if row == col { 1.0 - c + c / 3.0 } else { c / 3.0 };
                    m[row * 3 + col] = (g * mix) as f32;
                }
            }
            let m = Mat::new_rows_cols_with_data(3, 3, &m).map_err(cv)?;
            let mut d = Mat::default();
            core::transform(&out, &mut d, &m).map_err(cv)?;
            out = d;
        }
        if let Some(q) = self.jpeg_quality {
            let mut buf = Vector::<u8>::new();
            let params =
                Vector::<i32>::from_iter([imgcodecs::IMWRITE_JPEG_QUALITY, i32::from(q.clamp(1, 100))]);
            imgcodecs::imencode(".jpg", &out, &mut buf, &params).map_err(cv)?;
            out = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_COLOR).map_err(cv)?;
        }
        Ok(out)
    }

    /// A BGR frame someone else drew (FlightGear's window, a recording) as
    /// this camera would film it: optics (lateral colour about the frame's
    /// centre, the filming camera's axis), then the sensor with noise of σ
    /// `noise_sigma_dn` seeded by `seed`. The LED profile, background, paint
    /// and boom belong to the scene and are not applied. The frame keeps its
    /// sequence number and times.
    pub fn film(&self, frame: &Frame, noise_sigma_dn: f64, seed: u64) -> Result<Frame, CameraError> {
        if frame.format != PixelFormat::Bgr8 {
            return Err(CameraError::BadFrame {
                seq: frame.seq,
                width: frame.width,
                height: frame.height,
                format: frame.format,
                len: frame.data.len(),
            });
        }
        let (w, h) = (frame.width as i32, frame.height as i32);
        let img = Mat::new_rows_cols_with_data(h, w * 3, &frame.data[..]).map_err(cv)?;
        let img = img.reshape(3, h).map_err(cv)?.try_clone().map_err(cv)?;
        let img = if self.has_optics() { self.optics(&img)? } else { img };
        let centre = ((f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0);
        let img = if self.lateral_colour != 0.0 { self.lateral_colour(&img, centre)? } else { img };
        let out = self.sensor(&img, noise_sigma_dn, seed)?;
        let data: Vec<u8> = out.data_bytes().map_err(cv)?.to_vec();
        let mut filmed =
            Frame::new(frame.seq, frame.width, frame.height, PixelFormat::Bgr8, data, frame.stamp_ns)?;
        filmed.received_at = frame.received_at;
        Ok(filmed.coded(self.coding()))
    }

    /// The background image for a `width`×`height` frame, 8-bit BGR;
    /// `seed` fixes the texture of terrain and clouds.
    pub fn background_image(&self, width: i32, height: i32, seed: u64) -> Result<Mat, CameraError> {
        let (w, h) = (width as usize, height as usize);
        let mut img =
            Mat::new_rows_cols_with_default(height, width, core::CV_8UC3, Scalar::all(0.0)).map_err(cv)?;
        let noise = |cells: i32, salt: u64| smooth_noise(width, height, cells, seed ^ salt);
        match self.background {
            Background::Sky | Background::Overcast => {
                let overcast = self.background == Background::Overcast;
                let data = img.data_bytes_mut().map_err(cv)?;
                for y in 0..h {
                    let f = y as f64 / h as f64;
                    let px = if overcast {
                        [(236.0 - 12.0 * f) as u8, (232.0 - 12.0 * f) as u8, (228.0 - 12.0 * f) as u8]
                    } else {
                        [(225.0 - 25.0 * f) as u8, (185.0 - 20.0 * f) as u8, (150.0 - 20.0 * f) as u8]
                    };
                    for x in 0..w {
                        data[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&px);
                    }
                }
            }
            Background::Terrain => {
                // Field pattern (coarse) modulated by texture (fine).
                let fields = noise(6, 0x7e11)?;
                let tex = noise(60, 0x7e12)?;
                let shade = noise(20, 0x7e13)?;
                let data = img.data_bytes_mut().map_err(cv)?;
                // (B, G, R): green crop, light dry field, reddish-brown soil.
                let palette = [[50.0, 95.0, 70.0], [115.0, 150.0, 170.0], [60.0, 85.0, 135.0]];
                for i in 0..w * h {
                    let k = ((fields[i] * 3.0) as usize).min(2);
                    let m = 0.75 + 0.35 * tex[i] + 0.2 * (shade[i] - 0.5);
                    for c in 0..3 {
                        data[3 * i + c] = (palette[k][c] * m).round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            Background::Clouds => {
                let clouds = noise(5, 0xc10d)?;
                let detail = noise(25, 0xc10e)?;
                let data = img.data_bytes_mut().map_err(cv)?;
                for y in 0..h {
                    let f = y as f64 / h as f64;
                    let sky = [225.0 - 25.0 * f, 185.0 - 20.0 * f, 150.0 - 20.0 * f];
                    for x in 0..w {
                        let i = y * w + x;
                        let a = ((clouds[i] + 0.25 * detail[i] - 0.55) * 4.0).clamp(0.0, 1.0);
                        for c in 0..3 {
                            let v = sky[c] * (1.0 - a) + (246.0 - 6.0 * detail[i]) * a;
                            data[3 * i + c] = v.round().clamp(0.0, 255.0) as u8;
                        }
                    }
                }
            }
        }
        Ok(img)
    }
}

/// A [`SensorNoise`] ready to add: OpenCV's seeded RNG or a bank.
enum NoiseStream<'a> {
    Fresh { sigma: f64, rng: core::RNG },
    Bank { bank: &'a NoiseBank, seq: u64 },
}

impl<'a> NoiseStream<'a> {
    fn of(noise: SensorNoise<'a>, gain: f64) -> Result<Self, CameraError> {
        Ok(match noise {
            SensorNoise::Fresh { sigma_dn, seed } => {
                Self::Fresh { sigma: sigma_dn * gain, rng: core::RNG::new(seed).map_err(cv)? }
            }
            SensorNoise::Bank { bank, seq } => Self::Bank { bank, seq },
        })
    }

    /// `img` (8-bit, continuous) with the noise added, saturated; `ty` is
    /// the 16-bit type of the fresh noise image.
    fn add(&mut self, img: &Mat, ty: i32) -> Result<Mat, CameraError> {
        match self {
            Self::Fresh { sigma, rng } => add_noise(img, *sigma, rng, ty),
            Self::Bank { bank, seq } => {
                let mut out = img.try_clone().map_err(cv)?;
                bank.add(*seq, img.data_bytes().map_err(cv)?, out.data_bytes_mut().map_err(cv)?);
                Ok(out)
            }
        }
    }
}

/// Adds seeded Gaussian noise of σ DN, saturating to 8 bits.
fn add_noise(img: &Mat, sigma: f64, rng: &mut core::RNG, ty: i32) -> Result<Mat, CameraError> {
    if sigma <= 0.0 {
        return img.try_clone().map_err(cv);
    }
    let mut noise =
        Mat::new_rows_cols_with_default(img.rows(), img.cols(), ty, Scalar::all(0.0)).map_err(cv)?;
    rng.fill(&mut noise, core::RNG_NORMAL, &Scalar::all(0.0), &Scalar::all(sigma), false).map_err(cv)?;
    let mut noisy = Mat::default();
    core::add(img, &noise, &mut noisy, &core::no_array(), core::CV_8U).map_err(cv)?;
    Ok(noisy)
}

/// A normalised line of `length` px at `deg` degrees, for motion blur.
fn line_kernel(length: f64, deg: f64) -> Result<Mat, CameraError> {
    let n = (length.ceil() as i32 | 1).max(3);
    let mut k = Mat::new_rows_cols_with_default(n, n, core::CV_32FC1, Scalar::all(0.0)).map_err(cv)?;
    let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
    let half = f64::from(n - 1) / 2.0;
    let steps = (4.0 * length).ceil() as i32;
    let mut total = 0.0f32;
    for i in 0..=steps {
        let t = (f64::from(i) / f64::from(steps) - 0.5) * length;
        let (x, y) = ((half + t * c).round() as i32, (half + t * s).round() as i32);
        if (0..n).contains(&x) && (0..n).contains(&y) {
            *k.at_2d_mut::<f32>(y, x).map_err(cv)? += 1.0;
            total += 1.0;
        }
    }
    let mut out = Mat::default();
    k.convert_to(&mut out, core::CV_32F, 1.0 / f64::from(total.max(1.0)), 0.0).map_err(cv)?;
    Ok(out)
}

/// Value noise in [0, 1]: `cells`×`cells·h/w` uniform random values, seeded,
/// interpolated (bicubic) up to the frame and stretched to the full range.
fn smooth_noise(width: i32, height: i32, cells: i32, seed: u64) -> Result<Vec<f64>, CameraError> {
    let cw = cells.max(2);
    let ch = (cells * height / width.max(1)).max(2);
    let mut small = Mat::new_rows_cols_with_default(ch, cw, core::CV_32FC1, Scalar::all(0.0)).map_err(cv)?;
    let mut rng = core::RNG::new(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1).map_err(cv)?;
    rng.fill(&mut small, core::RNG_UNIFORM, &Scalar::all(0.0), &Scalar::all(1.0), false).map_err(cv)?;
    let mut big = Mat::default();
    imgproc::resize(&small, &mut big, core::Size::new(width, height), 0.0, 0.0, imgproc::INTER_CUBIC)
        .map_err(cv)?;
    let v: Vec<f64> = big.data_typed::<f32>().map_err(cv)?.iter().map(|x| f64::from(*x)).collect();
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
    let span = (hi - lo).max(1e-9);
    Ok(v.into_iter().map(|x| (x - lo) / span).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: i32, h: i32, bgr: [f64; 3]) -> Mat {
        Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::new(bgr[0], bgr[1], bgr[2], 0.0))
            .unwrap()
    }

    #[test]
    fn the_default_sensor_changes_nothing_without_noise() {
        let img = flat(32, 24, [30.0, 12.0, 255.0]);
        let out = Appearance::default().sensor(&img, 0.0, 1).unwrap();
        assert_eq!(out.data_bytes().unwrap(), img.data_bytes().unwrap());
    }

    #[test]
    fn a_frame_drawn_elsewhere_is_filmed_with_its_identity_kept() {
        let mut data = vec![0u8; 8 * 6 * 3];
        for px in data.chunks_exact_mut(3) {
            px.copy_from_slice(&[40, 80, 200]);
        }
        let frame = Frame::new(7, 8, 6, PixelFormat::Bgr8, data, 1234).unwrap();
        let a = Appearance { white_balance: [1.2, 1.0, 0.5], ..Appearance::default() };
        let filmed = a.film(&frame, 0.0, 1).unwrap();
        assert_eq!((filmed.seq, filmed.stamp_ns, filmed.received_at), (7, 1234, frame.received_at));
        assert_eq!(&filmed.data[..3], &[20, 80, 240]);
        let mono = Frame::new(7, 8, 6, PixelFormat::Mono8, vec![0u8; 48], 0).unwrap();
        assert!(a.film(&mono, 0.0, 1).is_err());
    }

    #[test]
    fn white_balance_and_crosstalk_act_on_the_right_channels() {
        let img = flat(16, 16, [40.0, 80.0, 200.0]);
        let a = Appearance { white_balance: [1.2, 1.0, 0.5], ..Appearance::default() };
        let p = a.sensor(&img, 0.0, 1).unwrap().at_2d::<core::Vec3b>(8, 8).unwrap().0;
        assert_eq!(p, [20, 80, 240]);
        let a = Appearance { crosstalk: 0.3, ..Appearance::default() };
        let p = a.sensor(&img, 0.0, 1).unwrap().at_2d::<core::Vec3b>(8, 8).unwrap().0;
        // Mean 106.7: R 0.7·200 + 0.3·106.7 = 172.
        assert_eq!(p, [60, 88, 172]);
    }

    #[test]
    fn bayer_jpeg_and_blur_are_deterministic_for_a_seed() {
        let mut img = flat(64, 48, [120.0, 120.0, 120.0]);
        imgproc::circle(&mut img, core::Point::new(30, 20), 3, Scalar::new(30.0, 12.0, 255.0, 0.0), -1, 8, 0)
            .unwrap();
        let a = Appearance {
            defocus_sigma_px: 1.0,
            motion_blur_px: 4.0,
            motion_blur_deg: 30.0,
            bayer: true,
            jpeg_quality: Some(70),
            ..Appearance::default()
        };
        let run =
            |seed| a.sensor(&a.optics(&img).unwrap(), 2.0, seed).unwrap().data_bytes().unwrap().to_vec();
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
        // The blurred LED is still red-dominant at its centre.
        let out = a.sensor(&a.optics(&img).unwrap(), 0.0, 1).unwrap();
        let p = out.at_2d::<core::Vec3b>(20, 30).unwrap().0;
        assert!(i32::from(p[2]) - i32::from(p[1].max(p[0])) > 40, "{p:?}");
    }

    #[test]
    fn lateral_colour_magnifies_red_and_shrinks_blue_about_the_axis() {
        // A white dot 100 px right of the axis: its red centroid moves out
        // by 100·ε, its blue in by as much, its green stays.
        let mut img = flat(240, 120, [0.0, 0.0, 0.0]);
        imgproc::circle(&mut img, core::Point::new(160, 60), 4, Scalar::all(255.0), -1, imgproc::LINE_AA, 0)
            .unwrap();
        let eps = 0.01;
        let a = Appearance { lateral_colour: eps, ..Appearance::default() };
        let out = a.lateral_colour(&img, (60.0, 60.0)).unwrap();
        let centroid_x = |plane: usize| {
            let (mut sw, mut sx) = (0.0, 0.0);
            for y in 0..120 {
                for x in 0..240 {
                    let v = f64::from(out.at_2d::<core::Vec3b>(y, x).unwrap().0[plane]);
                    sw += v;
                    sx += v * f64::from(x);
                }
            }
            sx / sw
        };
        assert!((centroid_x(1) - 160.0).abs() < 0.02, "green {}", centroid_x(1));
        assert!((centroid_x(2) - (160.0 + 100.0 * eps)).abs() < 0.05, "red {}", centroid_x(2));
        assert!((centroid_x(0) - (160.0 - 100.0 * eps)).abs() < 0.05, "blue {}", centroid_x(0));
        let m = a.red_plane_model(&CameraModel::from_hfov(240, 120, 40.0));
        assert!((m.fx / CameraModel::from_hfov(240, 120, 40.0).fx - (1.0 + eps)).abs() < 1e-12);
    }

    #[test]
    fn a_hunting_auto_exposure_swings_a_stop_each_way() {
        let a = Appearance { exposure: 0.8, exposure_hunt_ev: 1.0, ..Appearance::default() };
        let e: Vec<f64> = (0..40).map(|n| a.at_frame(n).exposure).collect();
        assert!((e[0] - 0.8).abs() < 1e-12 && (e[10] - 1.6).abs() < 1e-9 && (e[30] - 0.4).abs() < 1e-9);
        assert_eq!(Appearance::default().at_frame(7), Appearance::default());
    }

    #[test]
    fn hot_pixels_are_a_fixed_pattern_of_the_sensor() {
        let a = Appearance { bayer: true, hot_pixels: 200, ..Appearance::default() };
        let img = flat(160, 120, [40.0, 40.0, 40.0]);
        let run = |seed| a.sensor(&img, 1.0, seed).unwrap();
        // Red sites (RGGB: even row, even column) that read far redder than
        // the grey around them: the hot ones, the same in every frame
        // whatever the noise.
        let red_spots = |m: &Mat| -> Vec<(i32, i32)> {
            let mut v = Vec::new();
            for y in (0..120).step_by(2) {
                for x in (0..160).step_by(2) {
                    let p = m.at_2d::<core::Vec3b>(y, x).unwrap().0;
                    if i32::from(p[2]) - i32::from(p[1].max(p[0])) > 60 {
                        v.push((x, y));
                    }
                }
            }
            v
        };
        let (one, two) = (red_spots(&run(1)), red_spots(&run(2)));
        assert_eq!(one, two);
        // About a quarter of the 200 sites are red ones.
        assert!((30..=70).contains(&one.len()), "{} red hot sites", one.len());
        let none = Appearance { hot_pixels: 0, ..a.clone() };
        assert!(red_spots(&none.sensor(&img, 1.0, 1).unwrap()).is_empty());
        // A map made from this sensor's dark frames finds every site, and
        // with it applied before the demosaic no red spot is left.
        let map = a.dark_frame_map(160, 120, 1.0, 30, 5).unwrap();
        let planted = hot_sites::distinct_positions(160, 120, 200);
        let found: Vec<(u32, u32)> = map.sites.iter().map(|s| (s.x, s.y)).collect();
        assert_eq!(found, planted, "sites found in the dark frames");
        let mapped = Appearance { defect_map: Some(Arc::new(map)), ..a.clone() };
        assert!(red_spots(&mapped.sensor(&img, 1.0, 1).unwrap()).is_empty());
        let wrong =
            Appearance { defect_map: Some(Arc::new(a.dark_frame_map(80, 60, 1.0, 30, 5).unwrap())), ..a };
        assert!(wrong.sensor(&img, 1.0, 1).is_err(), "a map of another sensor is refused");
    }

    #[test]
    fn backgrounds_are_seeded_and_terrain_is_textured() {
        let a = Appearance { background: Background::Terrain, ..Appearance::default() };
        let t1 = a.background_image(80, 60, 3).unwrap();
        let t2 = a.background_image(80, 60, 3).unwrap();
        let t3 = a.background_image(80, 60, 4).unwrap();
        assert_eq!(t1.data_bytes().unwrap(), t2.data_bytes().unwrap());
        assert_ne!(t1.data_bytes().unwrap(), t3.data_bytes().unwrap());
        let mut mean = Mat::default();
        let mut sd = Mat::default();
        core::mean_std_dev(&t1, &mut mean, &mut sd, &core::no_array()).unwrap();
        assert!(*sd.at::<f64>(1).unwrap() > 8.0, "terrain must be textured");
    }
}
