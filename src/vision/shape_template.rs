//! The feature matcher's template of the receptacle marking: a grey image
//! and the marking's four corners in it. It is read from a file named in
//! `[vision.shape] template` (with `template_corners_px`), or rendered from
//! the receiver model: the synthetic camera draws the receiver at a known
//! pose ([`TEMPLATE_RANGE_M`] straight behind at the boom's 30° elevation),
//! with no sensor noise, no boom and no LEDs; the marking is cut out with
//! `context` marking sizes around it and resampled to `marking_px`, as the
//! tracker resamples the regions it searches.

use std::path::Path;
use std::time::Duration;

use nalgebra::Point2;
use opencv::core::{Mat, Rect, Size, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::{CvContext, VisionError};
use crate::calibration::CameraModel;
use crate::calibration::Pinhole;
use crate::receiver::marking;
use crate::receiver::viewing::nominal_cam_from_rcv;
use crate::synthetic::camera::{Scene, SyntheticCamera};

/// The range the template is rendered at, m: mid-approach, where the
/// fuselage around the marking looks as it does over most of it (closer,
/// the parallax of the wings and fuselage against the paint grows).
pub const TEMPLATE_RANGE_M: f64 = 20.0;

/// A template: an 8-bit grey image and the marking's corners in it (pixels,
/// the order of [`marking::CORNERS_XY_M`]).
#[derive(Debug)]
pub struct Template {
    pub gray: Mat,
    pub corners_px: [Point2<f64>; 4],
}

impl Template {
    /// Reads a template file (any format OpenCV reads, as grey). The error
    /// names the file.
    pub fn load(path: &Path, corners_px: [[f64; 2]; 4]) -> Result<Self, VisionError> {
        let err = |message: String| VisionError::Template { path: path.display().to_string(), message };
        if let Err(e) = std::fs::metadata(path) {
            return Err(err(format!("cannot read the template image: {e}")));
        }
        let gray = imgcodecs::imread(path.to_string_lossy().as_ref(), imgcodecs::IMREAD_GRAYSCALE)
            .stage("template: imread")?;
        if gray.empty() {
            return Err(err("not an image OpenCV can read (PNG, JPEG, ...)".into()));
        }
        let (w, h) = (f64::from(gray.cols()), f64::from(gray.rows()));
        if corners_px.iter().any(|c| c[0] > w || c[1] > h) {
            return Err(err(format!("template_corners_px {corners_px:?} lie outside the {w}x{h} image")));
        }
        Ok(Self { gray, corners_px: corners_px.map(|c| Point2::new(c[0], c[1])) })
    }

    /// Renders the template from the receiver model (see the module doc).
    pub fn render(marking_px: f64, context: f64) -> Result<Self, VisionError> {
        let model = CameraModel::nominal();
        let k = Pinhole::of(&model);
        let pose = nominal_cam_from_rcv(TEMPLATE_RANGE_M, 30f64.to_radians());
        // No LEDs: they look different at every range (red discs far off,
        // over-exposed white cores closer than 15 m), the paint does not.
        let scene = Scene { leds_m: Vec::new(), noise_sigma_dn: 0.0, boom: false, ..Scene::default() };
        let render_err = |e: crate::camera::CameraError| VisionError::Template {
            path: "(rendered template)".into(),
            message: e.to_string(),
        };
        let camera =
            SyntheticCamera::new(&model, scene, vec![pose], Duration::ZERO, 0).map_err(render_err)?;
        let frame = camera.render(0, &pose).map_err(render_err)?;
        let corners: Vec<Point2<f64>> =
            marking::marker_points_m().iter().filter_map(|p| k.project(&(pose * p))).collect();
        let corners: [Point2<f64>; 4] = corners.try_into().map_err(|_| VisionError::Template {
            path: "(rendered template)".into(),
            message: "the marking is not in front of the template camera".into(),
        })?;
        let (w, h) = (frame.width as i32, frame.height as i32);
        let flat = Mat::new_rows_cols_with_data(h, 3 * w, &frame.data[..]).stage("template: frame")?;
        let bgr = flat.reshape(3, h).stage("template: frame")?;
        let mut gray = Mat::default();
        imgproc::cvt_color_def(&bgr, &mut gray, imgproc::COLOR_BGR2GRAY).stage("template: grey")?;
        let rect = region_around(&corners, context, 0.0, w, h);
        let crop = Mat::roi(&gray, rect).stage("template: crop")?.try_clone().stage("template: crop")?;
        let origin = Point2::new(f64::from(rect.x), f64::from(rect.y));
        let cut = Self { gray: crop, corners_px: corners.map(|c| Point2::from(c - origin.coords)) };
        // Resampled as the tracker resamples its search regions.
        cut.scaled(marking_px / quad_size_px(&corners))
    }

    /// The template resampled by `factor` (a test of scale invariance).
    pub fn scaled(&self, factor: f64) -> Result<Self, VisionError> {
        let mut out = Mat::default();
        let size = Size::new(
            (f64::from(self.gray.cols()) * factor).round() as i32,
            (f64::from(self.gray.rows()) * factor).round() as i32,
        );
        imgproc::resize(&self.gray, &mut out, size, 0.0, 0.0, imgproc::INTER_CUBIC)
            .stage("template: resize")?;
        let corners_px =
            self.corners_px.map(|c| Point2::new((c.x + 0.5) * factor - 0.5, (c.y + 0.5) * factor - 0.5));
        Ok(Self { gray: out, corners_px })
    }

    /// Writes the image (PNG by the file name) so it can be named in
    /// `[vision.shape] template`.
    pub fn save(&self, path: &Path) -> Result<(), VisionError> {
        let ok = imgcodecs::imwrite(path.to_string_lossy().as_ref(), &self.gray, &Vector::new())
            .stage("template: imwrite")?;
        if ok { Ok(()) } else { Err(VisionError::DebugImage { path: path.display().to_string() }) }
    }

    /// The marking's size in the template: the mean length of its four edges, pixels.
    #[must_use]
    pub fn marking_size_px(&self) -> f64 {
        quad_size_px(&self.corners_px)
    }
}

/// The mean edge length of a quadrilateral, pixels.
#[must_use]
pub fn quad_size_px(c: &[Point2<f64>; 4]) -> f64 {
    (0..4).map(|i| (c[(i + 1) % 4] - c[i]).norm()).sum::<f64>() / 4.0
}

/// The box around `corners` grown on each side by `context` times the
/// quad's size plus `margin_px`, clipped to a `w` x `h` image (possibly empty).
#[must_use]
pub fn region_around(corners: &[Point2<f64>; 4], context: f64, margin_px: f64, w: i32, h: i32) -> Rect {
    let grow = context * quad_size_px(corners) + margin_px;
    let x0 = corners.iter().map(|c| c.x).fold(f64::INFINITY, f64::min) - grow;
    let y0 = corners.iter().map(|c| c.y).fold(f64::INFINITY, f64::min) - grow;
    let x1 = corners.iter().map(|c| c.x).fold(f64::NEG_INFINITY, f64::max) + grow;
    let y1 = corners.iter().map(|c| c.y).fold(f64::NEG_INFINITY, f64::max) + grow;
    let (x0, y0) = ((x0.floor() as i32).clamp(0, w), (y0.floor() as i32).clamp(0, h));
    let (x1, y1) = ((x1.ceil() as i32 + 1).clamp(0, w), (y1.ceil() as i32 + 1).clamp(0, h));
    Rect::new(x0, y0, (x1 - x0).max(0), (y1 - y0).max(0))
}
