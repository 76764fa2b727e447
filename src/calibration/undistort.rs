//! Undistortion, two ways that agree.
//!
//! - **Full frame**, where frames are shown or recorded undistorted: an
//!   [`Undistorter`] builds OpenCV's remap tables once for a model and image
//!   size (`initUndistortRectifyMap`, fixed-point `CV_16SC2` maps, which
//!   `remap` reads faster than float maps) and then only looks pixels up.
//! - **Points**, for the pose estimator: [`undistort_points`] inverts the
//!   distortion of a few LED centroids ([`CameraModel::undistort_pixel`]),
//!   which costs far less than undistorting the frame (see
//!   `benches/undistort.rs`).
//!
//! Both map into the ideal pinhole image with the model's own K (fx, fy, cx,
//! cy), so a point undistorted alone lands where the same image feature lands
//! in the remapped frame.

use std::sync::Arc;

use nalgebra::Point2;
use opencv::core::{self, Mat, Scalar, Size};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};

use super::CameraModel;
use crate::camera::{Frame, PixelFormat};

/// Why a frame could not be undistorted.
#[derive(Debug, thiserror::Error)]
pub enum UndistortError {
    #[error("frame {seq} is {width}x{height} but the camera model is for {model_width}x{model_height}")]
    SizeMismatch { seq: u64, width: u32, height: u32, model_width: u32, model_height: u32 },
    #[error("frame {seq}: {format:?} cannot be undistorted as it is (debayer it first)")]
    Format { seq: u64, format: PixelFormat },
    #[error("OpenCV failed while {doing}: {source}")]
    OpenCv {
        doing: &'static str,
        #[source]
        source: opencv::Error,
    },
}

fn cv(doing: &'static str) -> impl FnOnce(opencv::Error) -> UndistortError {
    move |source| UndistortError::OpenCv { doing, source }
}

/// The model's K as an OpenCV matrix.
pub fn camera_matrix(m: &CameraModel) -> opencv::Result<Mat> {
    Mat::from_slice_2d(&[[m.fx, 0.0, m.cx], [0.0, m.fy, m.cy], [0.0, 0.0, 1.0]])
}

/// The model's k1, k2, p1, p2, k3 as an OpenCV 1x5 matrix.
pub fn distortion_coefficients(m: &CameraModel) -> opencv::Result<Mat> {
    Mat::from_slice(&m.dist)?.try_clone()
}

/// Full-frame undistortion with remap tables built once.
pub struct Undistorter {
    model: CameraModel,
    /// Integer source coordinates (CV_16SC2) ...
    map_xy: Mat,
    /// ... and their 1/32-pixel fractions as interpolation-table indices (CV_16UC1).
    map_frac: Mat,
    /// Output of the last remap, reused so frames allocate once.
    scratch: Mat,
}

impl Undistorter {
    /// Builds the remap tables for `model` at its own image size.
    pub fn new(model: &CameraModel) -> Result<Self, UndistortError> {
        let k = camera_matrix(model).map_err(cv("building K"))?;
        let d = distortion_coefficients(model).map_err(cv("building the distortion vector"))?;
        let size = Size::new(
            i32::try_from(model.width).unwrap_or(i32::MAX),
            i32::try_from(model.height).unwrap_or(i32::MAX),
        );
        let (mut map_xy, mut map_frac) = (Mat::default(), Mat::default());
        calib3d::init_undistort_rectify_map(
            &k,
            &d,
            &core::no_array(),
            &k,
            size,
            core::CV_16SC2,
            &mut map_xy,
            &mut map_frac,
        )
        .map_err(cv("building the undistortion maps"))?;
        Ok(Self { model: model.clone(), map_xy, map_frac, scratch: Mat::default() })
    }

    #[must_use]
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// Undistorts an OpenCV image of the model's size (any channel count)
    /// into `dst`. Pixels that map from outside the source are black.
    pub fn remap(&self, src: &impl core::ToInputArray, dst: &mut Mat) -> Result<(), UndistortError> {
        imgproc::remap(
            src,
            dst,
            &self.map_xy,
            &self.map_frac,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::default(),
        )
        .map_err(cv("remapping"))
    }

    /// Undistorts a Mono8 or Bgr8 frame; the result keeps the frame's
    /// sequence number and timestamps.
    pub fn undistort_frame(&mut self, frame: &Frame) -> Result<Frame, UndistortError> {
        if (frame.width, frame.height) != (self.model.width, self.model.height) {
            return Err(UndistortError::SizeMismatch {
                seq: frame.seq,
                width: frame.width,
                height: frame.height,
                model_width: self.model.width,
                model_height: self.model.height,
            });
        }
        let channels = match frame.format {
            PixelFormat::Mono8 => 1,
            PixelFormat::Bgr8 => 3,
            PixelFormat::BayerRg8 | PixelFormat::BayerGr8 | PixelFormat::BayerGb8 | PixelFormat::BayerBg8 => {
                return Err(UndistortError::Format { seq: frame.seq, format: frame.format });
            }
        };
        let rows = i32::try_from(frame.height).unwrap_or(i32::MAX);
        let row_bytes = i32::try_from(frame.width as usize * channels).unwrap_or(i32::MAX);
        let flat = Mat::new_rows_cols_with_data::<u8>(rows, row_bytes, &frame.data)
            .map_err(cv("wrapping the frame"))?;
        let src =
            flat.reshape(i32::try_from(channels).unwrap_or(1), rows).map_err(cv("wrapping the frame"))?;
        let mut dst = std::mem::take(&mut self.scratch);
        let result = self.remap(&src, &mut dst);
        let data =
            result.and_then(|()| dst.data_bytes().map(Arc::<[u8]>::from).map_err(cv("reading the result")));
        self.scratch = dst;
        Ok(Frame { data: data?, ..frame.clone() })
    }
}

/// Undistorts pixel positions into the ideal pinhole image of the same K
/// (the point path; see the module doc).
#[must_use]
pub fn undistort_points(model: &CameraModel, px: &[Point2<f64>]) -> Vec<Point2<f64>> {
    px.iter().map(|&p| model.undistort_pixel(p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use opencv::core::{Point2d, Vector};

    fn model() -> CameraModel {
        // Stronger than the rig's lens, so that a wrong path shows.
        let mut m = CameraModel::from_hfov(700, 540, 41.0);
        m.cx = 356.2;
        m.cy = 262.8;
        m.fy = m.fx * 1.003;
        m.dist = [-0.32, 0.11, 0.0012, -0.0009, 0.02];
        m
    }

    /// Ideal (undistorted) pixel positions across the frame, corners included.
    fn ideal_points() -> Vec<Point2<f64>> {
        let mut v = Vec::new();
        for &u in &[40.0, 180.5, 349.25, 520.75, 660.0] {
            for &w in &[35.0, 150.5, 270.25, 400.75, 505.0] {
                v.push(Point2::new(u, w));
            }
        }
        v
    }

    fn distort(m: &CameraModel, q: Point2<f64>) -> Point2<f64> {
        let n = Point3::new((q.x - m.cx) / m.fx, (q.y - m.cy) / m.fy, 1.0);
        m.project(&n).unwrap_or(q)
    }

    #[test]
    fn points_agree_with_opencv_undistort_points() {
        let m = model();
        let distorted: Vec<Point2<f64>> = ideal_points().iter().map(|&q| distort(&m, q)).collect();
        let ours = undistort_points(&m, &distorted);
        let src: Vector<Point2d> = distorted.iter().map(|p| Point2d::new(p.x, p.y)).collect();
        let mut dst = Vector::<Point2d>::new();
        let k = camera_matrix(&m).unwrap();
        let d = distortion_coefficients(&m).unwrap();
        calib3d::undistort_points(&src, &mut dst, &k, &d, &core::no_array(), &k).unwrap();
        for ((q, o), c) in ideal_points().iter().zip(&ours).zip(dst.iter()) {
            // Ours iterates to 1e-12; OpenCV's plain undistortPoints stops after 5 rounds.
            assert!((o - q).norm() < 1e-6, "ours {o} vs truth {q}");
            assert!(((c.x - q.x).powi(2) + (c.y - q.y).powi(2)).sqrt() < 0.05, "opencv {c:?} vs truth {q}");
        }
    }

    /// A Mono8 frame of round Gaussian spots whose *undistorted* centres are
    /// `ideal`: each distorted pixel is mapped to the ideal image and the spot
    /// is evaluated there, so the remapped frame holds true round spots.
    fn distorted_spots(m: &CameraModel, ideal: &[Point2<f64>], sigma_px: f64) -> Frame {
        let (w, h) = (m.width as usize, m.height as usize);
        let mut data = vec![0u8; w * h];
        for &q in ideal {
            let p = distort(m, q);
            let (u0, v0) = (p.x.round() as i64, p.y.round() as i64);
            for v in (v0 - 12).max(0)..(v0 + 13).min(h as i64) {
                for u in (u0 - 12).max(0)..(u0 + 13).min(w as i64) {
                    let r = m.undistort_pixel(Point2::new(u as f64, v as f64)) - q;
                    let val = 250.0 * (-r.norm_squared() / (2.0 * sigma_px * sigma_px)).exp();
                    let i = v as usize * w + u as usize;
                    data[i] = data[i].max(val.round() as u8);
                }
            }
        }
        Frame::new(7, m.width, m.height, PixelFormat::Mono8, data, 123).unwrap()
    }

    /// Intensity-weighted centroid in a window around `near`.
    fn centroid(f: &Frame, near: Point2<f64>) -> Point2<f64> {
        let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
        let (u0, v0) = (near.x.round() as i64, near.y.round() as i64);
        for v in (v0 - 8).max(0)..(v0 + 9).min(i64::from(f.height)) {
            for u in (u0 - 8).max(0)..(u0 + 9).min(i64::from(f.width)) {
                let val = f64::from(f.data[v as usize * f.width as usize + u as usize]);
                s += val;
                su += val * u as f64;
                sv += val * v as f64;
            }
        }
        Point2::new(su / s, sv / s)
    }

    #[test]
    fn remapped_frame_and_undistorted_points_agree() {
        let m = model();
        let ideal = ideal_points();
        let frame = distorted_spots(&m, &ideal, 1.5);
        let mut und = Undistorter::new(&m).unwrap();
        let out = und.undistort_frame(&frame).unwrap();
        assert_eq!((out.seq, out.stamp_ns, out.width, out.format), (7, 123, 700, PixelFormat::Mono8));
        let distorted: Vec<Point2<f64>> = ideal.iter().map(|&q| distort(&m, q)).collect();
        let by_points = undistort_points(&m, &distorted);
        let mut worst = 0.0f64;
        for (q, p) in ideal.iter().zip(&by_points) {
            let c = centroid(&out, *q);
            worst = worst.max((c - p).norm());
        }
        // The lens moves the corner spots by tens of pixels, so a remap that
        // did nothing (or the wrong thing) could not pass.
        let shift = ideal.iter().map(|&q| (distort(&m, q) - q).norm()).fold(0.0, f64::max);
        assert!(shift > 20.0, "{shift}");
        println!(
            "image and point paths differ by up to {worst:.4} px; the lens moves points by up to {shift:.1} px"
        );
        assert!(worst < 0.05, "image and point paths differ by up to {worst:.4} px");
    }

    #[test]
    fn bgr_frames_keep_their_channels_and_size_is_checked() {
        let m = model();
        let mut und = Undistorter::new(&m).unwrap();
        let mut data = vec![0u8; 700 * 540 * 3];
        for px in data.chunks_exact_mut(3) {
            px.copy_from_slice(&[10, 20, 200]);
        }
        let f = Frame::new(1, 700, 540, PixelFormat::Bgr8, data, 0).unwrap();
        let out = und.undistort_frame(&f).unwrap();
        let c = (270 * 700 + 350) * 3;
        assert_eq!(&out.data[c..c + 3], &[10, 20, 200]);
        let small = Frame::new(2, 70, 54, PixelFormat::Bgr8, vec![0u8; 70 * 54 * 3], 0).unwrap();
        let e = und.undistort_frame(&small).unwrap_err().to_string();
        assert_eq!(e, "frame 2 is 70x54 but the camera model is for 700x540");
        let bayer = Frame::new(3, 700, 540, PixelFormat::BayerRg8, vec![0u8; 700 * 540], 0).unwrap();
        assert!(matches!(und.undistort_frame(&bayer), Err(UndistortError::Format { .. })));
    }
}
