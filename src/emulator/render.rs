//! The emulated camera's image formation, as a pure function of what it
//! looks at: a plane's radiance (a texture laid on the plane) → optics
//! (perspective through the lens model, distortion, defocus, lateral
//! colour: the red and blue sites see through their own rays) → sensor
//! (exposure, gain, shot and read noise, 8-bit quantisation) → the RGGB
//! Bayer mosaic a GenICam `BayerRG8` camera sends.
//!
//! Each colour site of the mosaic samples only its own colour plane, so the
//! renderer keeps four quarter-size maps (R, G on R rows, G on B rows, B),
//! each taking a sensor site to the texel it sees, and remaps the matching
//! colour plane through them: a quarter of the work of rendering a full
//! colour image and then throwing two thirds of it away.
//!
//! The optics and the pixel's area act before the sampling, as they do in
//! a camera: the texture is blurred by the defocus (a Gaussian point spread
//! of `defocus_sigma_px` sensor pixels) and by the pixel's own aperture (a
//! box one pixel wide, taken as the Gaussian of the same variance, 1/12
//! px²), both carried into texels by the view's scale at the image centre,
//! and only then sampled at the sites. Blurring after the sampling instead
//! cannot undo what the sampling aliased: a monitor's LED of three screen
//! pixels, filmed at 0.6 camera pixels per screen pixel, falls between two
//! red sites (2 camera pixels apart) or on one, and its centroid jumps with
//! it (`docs/rig-chain.md`, "The camera's pixels").
//!
//! The noise's unit-normal deviates come from a bank made once
//! ([`super::noise`]): drawing 1.25 M fresh ones per frame cost more than
//! the rest of the frame (`benches/emulator.rs`).

use nalgebra::{Isometry3, Matrix3};
use opencv::core::{self, Mat, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use std::sync::Mutex;

use super::noise::{BANK_LEN, NoiseBank};
use super::scene::{self, PlaneGrid, Rays};
use crate::calibration::CameraModel;
use crate::camera::{CameraError, Frame, PixelFormat};
use crate::synthetic::hot_sites::hot_sites;

/// The sensor and lens settings that are not the camera model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Output of a target of relative radiance 1 (full display white, or
    /// white paper under the room's light) at `reference_exposure_us` and
    /// 0 dB gain, DN above the black level.
    pub white_dn: f64,
    pub reference_exposure_us: f64,
    /// Electrons that fill a pixel (the 8-bit range spans this at 0 dB).
    pub full_well_e: f64,
    /// Read noise, electrons RMS.
    pub read_noise_e: f64,
    /// Offset added to every pixel, DN.
    pub black_level_dn: f64,
    /// Defocus: σ of the Gaussian point spread, sensor pixels.
    pub defocus_sigma_px: f64,
    /// Lateral colour: the lens images red magnified by 1 + this about the
    /// principal point, relative to green, and blue by 1 − this (0: none).
    pub lateral_colour: f64,
    /// Hot photosites: this many sites (a fixed pattern,
    /// [`crate::synthetic::hot_sites`]) whose dark current adds their level
    /// (120-255 DN at `reference_exposure_us` and 0 dB) scaled by the
    /// exposure and the gain, as dark current accumulates (0: none).
    pub hot_sites: u32,
}

/// What a plane looks like: linear-light radiance planes (R, G, B, relative
/// to white = 1) laid on the plane by `grid`, and the radiance of whatever
/// the camera sees around the plane.
pub struct Texture {
    /// R, G, B, CV_32FC1 each, all one size.
    pub planes: [Mat; 3],
    pub grid: PlaneGrid,
    pub surround: f32,
}

/// Where a display pixel's light comes from within the pixel's square.
///
/// A camera that films a monitor sees its subpixels: on an LCD each pixel
/// is three vertical stripes, each a third of its width behind one colour
/// filter (`docs/rig-chain.md`, "The monitor's pixels"). A pure red pixel
/// therefore lights only one third of its square, a third of a pixel off
/// its centre, while a grey one (the patterns a screen calibration films)
/// is centred.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PixelLayout {
    /// Each pixel emits its colour evenly over its whole square.
    #[default]
    Uniform,
    /// Red, green and blue stripes from left to right: most LCD panels.
    RgbStripes,
    /// Blue, green and red from left to right (some panels, and an RGB
    /// panel turned upside down).
    BgrStripes,
}

impl PixelLayout {
    /// Texels per screen pixel along a row, and the colour plane (0 R,
    /// 1 G, 2 B) of each.
    fn columns(self) -> &'static [usize] {
        match self {
            PixelLayout::Uniform => &[],
            PixelLayout::RgbStripes => &[0, 1, 2],
            PixelLayout::BgrStripes => &[2, 1, 0],
        }
    }

    fn texels_per_px(self) -> usize {
        self.columns().len().max(1)
    }

    /// The grid of the texture that draws a screen of `screen` pixels in
    /// this layout: each pixel's row cut into its stripes, the stripes'
    /// centres a third of a pixel apart about the pixel's centre.
    #[must_use]
    pub fn texture_grid(self, screen: PlaneGrid) -> PlaneGrid {
        let n = self.texels_per_px() as f64;
        let pitch = screen.texel_m.0;
        PlaneGrid {
            origin_m: (screen.origin_m.0 - pitch * (n - 1.0) / (2.0 * n), screen.origin_m.1),
            texel_m: (pitch / n, screen.texel_m.1),
        }
    }

    /// Homogeneous screen pixels to texels of [`Self::texture_grid`]: the
    /// centre of pixel u is texel n·u + (n − 1)/2.
    #[must_use]
    pub fn texel_from_screen(self) -> Matrix3<f64> {
        let n = self.texels_per_px() as f64;
        Matrix3::new(n, 0.0, (n - 1.0) / 2.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    }
}

impl Texture {
    /// A display showing an 8-bit BGR image: each value v emits (v/255)^γ
    /// (the display's gamma), times `brightness`, over the part of its
    /// pixel `layout` gives its colour (a stripe a third of a pixel wide
    /// emits three times a whole pixel's radiance, so the pixel's light is
    /// the same in every layout). `grid` is the screen's pixels on the
    /// plane; the texture's own is [`PixelLayout::texture_grid`] of it.
    #[allow(clippy::too_many_arguments)]
    pub fn from_display(
        bgr: &[u8],
        width: u32,
        height: u32,
        gamma: f64,
        brightness: f64,
        layout: PixelLayout,
        grid: PlaneGrid,
        surround: f32,
    ) -> Result<Self, CameraError> {
        let lut: Vec<f32> =
            (0..256).map(|v| (brightness * (f64::from(v) / 255.0).powf(gamma)) as f32).collect();
        let n = width as usize * height as usize;
        if bgr.len() != n * 3 {
            return Err(CameraError::BadFrame {
                seq: 0,
                width,
                height,
                format: PixelFormat::Bgr8,
                len: bgr.len(),
            });
        }
        let n = layout.texels_per_px();
        let (rows, cols) =
            (size_i32(height, "too tall")?, size_i32(width.saturating_mul(n as u32), "too wide")?);
        let zero = || {
            Mat::new_rows_cols_with_default(rows, cols, core::CV_32FC1, Scalar::all(0.0))
                .map_err(cv_err("texture"))
        };
        let (mut r, mut g, mut b) = (zero()?, zero()?, zero()?);
        {
            let (rd, gd, bd) = (
                r.data_typed_mut::<f32>().map_err(cv_err("texture"))?,
                g.data_typed_mut::<f32>().map_err(cv_err("texture"))?,
                b.data_typed_mut::<f32>().map_err(cv_err("texture"))?,
            );
            let columns = layout.columns();
            if columns.is_empty() {
                for (((px, r), g), b) in bgr.chunks_exact(3).zip(rd).zip(gd).zip(bd) {
                    *r = lut[usize::from(px[2])];
                    *g = lut[usize::from(px[1])];
                    *b = lut[usize::from(px[0])];
                }
            } else {
                // Texel k of a pixel is its stripe k: only that stripe's
                // colour plane is lit there, n times as bright.
                let scale = n as f32;
                let planes = [rd, gd, bd];
                for (i, px) in bgr.chunks_exact(3).enumerate() {
                    let value = [px[2], px[1], px[0]];
                    for (k, &c) in columns.iter().enumerate() {
                        planes[c][i * n + k] = scale * lut[usize::from(value[c])];
                    }
                }
            }
        }
        Ok(Self { planes: [r, g, b], grid: layout.texture_grid(grid), surround })
    }

    /// A grey target: one radiance plane used for all three colours.
    pub fn grey(
        values: &[f32],
        width: u32,
        height: u32,
        grid: PlaneGrid,
        surround: f32,
    ) -> Result<Self, CameraError> {
        let m = mat_f32(values, width, height)?;
        Ok(Self { planes: [m.clone(), m.clone(), m], grid, surround })
    }
}

fn cv_err(op: &'static str) -> impl FnOnce(opencv::Error) -> CameraError {
    move |e| CameraError::OpenCv { seq: 0, op, reason: e.to_string() }
}

fn size_i32(v: u32, what: &'static str) -> Result<i32, CameraError> {
    i32::try_from(v).map_err(|_| cv_err("size")(opencv::Error::new(0, what)))
}

fn mat_f32(values: &[f32], width: u32, height: u32) -> Result<Mat, CameraError> {
    let (rows, cols) = (size_i32(height, "too tall")?, size_i32(width, "too wide")?);
    Mat::new_rows_cols_with_data::<f32>(rows, cols, values)
        .and_then(|m| m.try_clone())
        .map_err(cv_err("texture"))
}

/// A plane at a pose, as the sensor sites see it: the four colour-site maps.
pub struct View {
    pub cam_from_plane: Isometry3<f64>,
    pub grid: PlaneGrid,
    /// How far one sensor pixel reaches on the texture at the image centre,
    /// texels along u and along v: the root of the diagonal of J·Jᵀ, J the
    /// Jacobian of texel coordinates by sensor pixel. A point spread of σ
    /// sensor pixels is one of σ times these in texels (the cross term of a
    /// view rolled on the plane is left out).
    pub texels_per_px: (f64, f64),
    /// (width/2)x(height/2), R sites, G sites on R rows, G sites on B rows,
    /// B sites: the texel each site sees, as OpenCV's fixed-point remap
    /// pair (CV_16SC2 whole texels, CV_16UC1 1/32 fractions).
    site_maps: [(Mat, Mat); 4],
}

/// Which colour plane each site samples, and its offset in the 2x2 cell.
const SITES: [(usize, usize, usize); 4] = [(0, 0, 0), (1, 1, 0), (1, 0, 1), (2, 1, 1)];

/// The camera: its model (the "true" intrinsics and lens) and sensor.
pub struct Renderer {
    model: CameraModel,
    sensor: Sensor,
    rays: Rays,
    /// With lateral colour: the rays of the red and of the blue sites, those
    /// of a camera whose focal lengths are 1 ± `lateral_colour` times the
    /// model's (the distorted image magnified about the principal point).
    colour_rays: Option<[Rays; 2]>,
    /// The shot and read noise's deviates (`super::noise`); a lock so that
    /// rendering stays `&self`.
    noise: Mutex<NoiseBank>,
}

/// The noise bank's seed: the frames of a run are reproducible.
const NOISE_SEED: u64 = 0x5eed_0f5e_4504;

/// The variance of a box one pixel wide, px²: a pixel collects the light
/// over its whole area [assumption: a fill factor near 1, as the on-chip
/// microlenses of an interline CCD such as the Manta's ICX445 give].
const PIXEL_APERTURE_VARIANCE_PX2: f64 = 1.0 / 12.0;

/// Below this σ in texels a blur changes no sample by a visible amount.
const MIN_BLUR_TEXELS: f64 = 0.05;

/// [`View::texels_per_px`] from the texel each sensor pixel sees: central
/// differences at the image centre (a pixel that misses the plane gives 0,
/// so no blur rather than a wrong one).
fn centre_scale(texels: &[[f32; 2]], w: usize, h: usize) -> (f64, f64) {
    let (cx, cy) = (w / 2, h / 2);
    if w < 3 || h < 3 {
        return (0.0, 0.0);
    }
    let at = |x: usize, y: usize| {
        let t = texels[y * w + x];
        (f64::from(t[0]), f64::from(t[1]))
    };
    let (l, r, u, d) = (at(cx - 1, cy), at(cx + 1, cy), at(cx, cy - 1), at(cx, cy + 1));
    if [l, r, u, d].iter().any(|p| p.0 < -1e5) {
        return (0.0, 0.0);
    }
    // J's columns: texel change per sensor pixel along x and along y.
    let jx = ((r.0 - l.0) / 2.0, (r.1 - l.1) / 2.0);
    let jy = ((d.0 - u.0) / 2.0, (d.1 - u.1) / 2.0);
    ((jx.0 * jx.0 + jy.0 * jy.0).sqrt(), (jx.1 * jx.1 + jy.1 * jy.1).sqrt())
}

impl Renderer {
    /// Precomputes the undistorted ray of every sensor pixel. The sensor
    /// must have an even width and height (whole 2x2 Bayer cells).
    pub fn new(model: CameraModel, sensor: Sensor) -> Result<Self, CameraError> {
        if !model.width.is_multiple_of(2)
            || !model.height.is_multiple_of(2)
            || model.width == 0
            || model.height == 0
        {
            return Err(CameraError::Config {
                key: "lens".into(),
                reason: format!("a Bayer sensor needs an even size, not {}x{}", model.width, model.height),
            });
        }
        let rays = Rays::of(&model);
        let colour_rays = (sensor.lateral_colour != 0.0).then(|| {
            let e = sensor.lateral_colour;
            [Rays::of(&model.magnified(1.0 + e)), Rays::of(&model.magnified(1.0 - e))]
        });
        let site_len = model.width as usize / 2 * (model.height as usize / 2);
        let noise = Mutex::new(NoiseBank::new(BANK_LEN.max(4 * site_len), NOISE_SEED));
        Ok(Self { model, sensor, rays, colour_rays, noise })
    }

    #[must_use]
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    #[must_use]
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// Builds the site maps of a plane at `cam_from_plane` carrying `grid`.
    pub fn view(&self, cam_from_plane: Isometry3<f64>, grid: PlaneGrid) -> Result<View, CameraError> {
        let texels = self.rays.texels(&cam_from_plane, &grid);
        // Red and blue sites see through their own rays when the lens has
        // lateral colour.
        let colour_texels = self
            .colour_rays
            .as_ref()
            .map(|[red, blue]| [red.texels(&cam_from_plane, &grid), blue.texels(&cam_from_plane, &grid)]);
        let (w, h) = (self.model.width as usize, self.model.height as usize);
        let (hw, hh) = (w / 2, h / 2);
        let mut site_maps = Vec::with_capacity(4);
        for &(plane, dy, dx) in &SITES {
            let seen = match (&colour_texels, plane) {
                (Some([red, _]), 0) => red,
                (Some([_, blue]), 2) => blue,
                _ => &texels,
            };
            let mut flat = Vec::with_capacity(hw * hh * 2);
            for j in 0..hh {
                for i in 0..hw {
                    let t = seen[(2 * j + dy) * w + 2 * i + dx];
                    flat.extend_from_slice(&t);
                }
            }
            let m = Mat::new_rows_cols_with_data::<f32>(hh as i32, (hw * 2) as i32, &flat)
                .and_then(|m| m.reshape(2, hh as i32).and_then(|r| r.try_clone()))
                .map_err(cv_err("site map"))?;
            // `remap` with INTER_LINEAR turns float maps into this fixed-point
            // pair (1/32 px) on every call; converted once here, the frames
            // are the same and each remap skips that pass.
            let (mut xy, mut frac) = (Mat::default(), Mat::default());
            imgproc::convert_maps(&m, &core::no_array(), &mut xy, &mut frac, core::CV_16SC2, false)
                .map_err(cv_err("site map"))?;
            site_maps.push((xy, frac));
        }
        let site_maps: [(Mat, Mat); 4] =
            site_maps.try_into().map_err(|_| cv_err("site map")(opencv::Error::new(0, "count")))?;
        let texels_per_px = centre_scale(&texels, w, h);
        Ok(View { cam_from_plane, grid, texels_per_px, site_maps })
    }

    /// The homography from the view's texels to ideal (undistorted) pixels
    /// of the camera model.
    #[must_use]
    pub fn camera_from_texel(&self, view: &View) -> Matrix3<f64> {
        scene::camera_from_texel(&self.model, &view.cam_from_plane, &view.grid)
    }

    /// The texture's planes as the sensor's surface receives them: blurred
    /// by the defocus and the pixel's aperture, in texels of this view.
    fn through_optics(&self, view: &View, texture: &Texture) -> Result<[Mat; 3], CameraError> {
        // Variances add: the lens's Gaussian and the box of the pixel.
        let sigma_px = (self.sensor.defocus_sigma_px.powi(2) + PIXEL_APERTURE_VARIANCE_PX2).sqrt();
        let (su, sv) = (sigma_px * view.texels_per_px.0, sigma_px * view.texels_per_px.1);
        let blur = |m: &Mat| -> Result<Mat, CameraError> {
            if su.max(sv) < MIN_BLUR_TEXELS {
                return Ok(m.clone());
            }
            let mut out = Mat::default();
            imgproc::gaussian_blur(m, &mut out, Size::new(0, 0), su, sv, core::BORDER_REPLICATE)
                .map_err(cv_err("optics"))?;
            Ok(out)
        };
        let [r, g, b] = &texture.planes;
        Ok([blur(r)?, blur(g)?, blur(b)?])
    }

    /// One exposure of `texture` through `view`: a BayerRG8 frame of the
    /// sensor's size. `exposure_us` and `gain_db` are what the camera's
    /// client set; `seq` and `stamp_ns` label the frame.
    pub fn render(
        &self,
        view: &View,
        texture: &Texture,
        exposure_us: f64,
        gain_db: f64,
        seq: u64,
        stamp_ns: u64,
    ) -> Result<Frame, CameraError> {
        let s = &self.sensor;
        let (w, h) = (self.model.width as usize, self.model.height as usize);
        let hw = w / 2;
        let gain = 10f64.powf(gain_db / 20.0);
        // Electrons per unit radiance at this exposure, DN per electron at this gain.
        let e_per_radiance = s.white_dn / 255.0 * s.full_well_e * exposure_us / s.reference_exposure_us;
        let dn_per_e = 255.0 / s.full_well_e * gain;
        let mut mosaic = vec![0u8; w * h];
        let planes = self.through_optics(view, texture)?;
        let mut sampled = Mat::default();
        let mut noise = self.noise.lock().map_err(|_| cv_err("noise")(opencv::Error::new(0, "poisoned")))?;
        for (site, &(plane, dy, dx)) in SITES.iter().enumerate() {
            imgproc::remap(
                &planes[plane],
                &mut sampled,
                &view.site_maps[site].0,
                &view.site_maps[site].1,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                Scalar::all(f64::from(texture.surround)),
            )
            .map_err(cv_err("remap"))?;
            let lum = sampled.data_typed::<f32>().map_err(cv_err("data"))?;
            let z = noise.draw(lum.len());
            // f32 per pixel: the noise is far above its rounding.
            let (epr, full, read2, black, dpe) = (
                e_per_radiance as f32,
                s.full_well_e as f32,
                (s.read_noise_e * s.read_noise_e) as f32,
                s.black_level_dn as f32,
                dn_per_e as f32,
            );
            for (j, (lrow, zrow)) in lum.chunks_exact(hw).zip(z.chunks_exact(hw)).enumerate() {
                let row = &mut mosaic[(2 * j + dy) * w..(2 * j + dy + 1) * w];
                for (i, (&l, &n)) in lrow.iter().zip(zrow).enumerate() {
                    let e = (l.max(0.0) * epr).min(full);
                    let e_noisy = (e + n * (e + read2).sqrt()).clamp(0.0, full);
                    row[2 * i + dx] = (black + e_noisy * dpe).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        // The hot sites' dark current, in proportion to the exposure and the gain.
        let dark_scale = exposure_us / s.reference_exposure_us * gain;
        for site in hot_sites(self.model.width, self.model.height, s.hot_sites) {
            let at = site.y as usize * w + site.x as usize;
            let v = f64::from(mosaic[at]) + f64::from(site.level_dn) * dark_scale;
            mosaic[at] = v.round().clamp(0.0, 255.0) as u8;
        }
        Frame::new(seq, self.model.width, self.model.height, PixelFormat::BayerRg8, mosaic, stamp_ns)
    }
}
