//! The pinhole camera with Brown-Conrady distortion, as OpenCV defines it
//! (`calib3d` documentation, "Detailed description"):
//!
//! x' = X/Z, y' = Y/Z, r² = x'² + y'²
//! x'' = x'(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x'y' + p2 (r² + 2x'²)
//! y'' = y'(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y'²) + 2 p2 x'y'
//! u = fx x'' + cx, v = fy y'' + cy
//!
//! Camera axes are OpenCV's: x right, y down, z forward.

use nalgebra::{Point2, Point3, Vector3};

use crate::camera::ros2::CameraInfo;

/// Intrinsics and distortion of one camera at one image size.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1, k2, p1, p2, k3 (OpenCV order).
    pub dist: [f64; 5],
}

impl CameraModel {
    /// The nominal camera of the design: 700x540 pixels with the paper's 41°
    /// horizontal field of view (section VI), no distortion.
    #[must_use]
    pub fn nominal() -> Self {
        Self::from_hfov(700, 540, 41.0)
    }

    /// The horizontal field of view, degrees.
    #[must_use]
    pub fn hfov_deg(&self) -> f64 {
        2.0 * (f64::from(self.width) / (2.0 * self.fx)).atan().to_degrees()
    }

    /// The model as a ROS `CameraInfo` message carries it (K and
    /// `plumb_bob` distortion), for recordings.
    #[must_use]
    pub fn camera_info(&self) -> CameraInfo {
        CameraInfo {
            width: self.width,
            height: self.height,
            k: [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0],
            d: self.dist,
        }
    }

    /// The model of a `width` x `height` camera with the intrinsic matrix
    /// `k` (row-major, pixels) and the distortion `dist` (k1 k2 p1 p2 k3);
    /// the error says what is not a pinhole of zero skew with positive,
    /// finite focal lengths.
    pub fn from_k(width: u32, height: u32, k: &[f64; 9], dist: [f64; 5]) -> Result<Self, String> {
        if k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
            return Err(format!("expected [fx 0 cx; 0 fy cy; 0 0 1] (zero skew), got {k:?}"));
        }
        let (fx, fy, cx, cy) = (k[0], k[4], k[2], k[5]);
        if !(fx > 0.0 && fy > 0.0 && fx.is_finite() && fy.is_finite() && cx.is_finite() && cy.is_finite()) {
            return Err(format!("fx, fy must be positive and finite, got {fx}, {fy}"));
        }
        if width == 0 || height == 0 {
            return Err(format!("an image of {width}x{height} pixels"));
        }
        if dist.iter().any(|d| !d.is_finite()) {
            return Err(format!("distortion {dist:?} is not finite"));
        }
        Ok(Self { width, height, fx, fy, cx, cy, dist })
    }

    /// The model a ROS `CameraInfo` carries ([`Self::from_k`]).
    pub fn from_camera_info(info: &CameraInfo) -> Result<Self, String> {
        Self::from_k(info.width, info.height, &info.k, info.d)
    }

    /// An undistorted camera with a given horizontal field of view, centred
    /// principal point and square pixels.
    #[must_use]
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let fx = f64::from(width) / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
            dist: [0.0; 5],
        }
    }

    /// The same lens imaging `s` times larger about the principal point:
    /// focal lengths × `s`, the principal point and distortion as they
    /// are. A magnification of the distorted image is exactly this, which
    /// is how a lens's lateral colour images red and blue.
    #[must_use]
    pub fn magnified(&self, s: f64) -> Self {
        Self { fx: self.fx * s, fy: self.fy * s, ..self.clone() }
    }

    /// Applies the distortion polynomial to normalised coordinates (x', y').
    #[must_use]
    pub fn distort_normalised(&self, p: Point2<f64>) -> Point2<f64> {
        let [k1, k2, p1, p2, k3] = self.dist;
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        Point2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Whether the radial distortion still images a larger angle farther
    /// out at normalised radius² `r2`: r·(1 + k1 r² + k2 r⁴ + k3 r⁶) grows
    /// on [0, r] exactly when its derivative g(s) = 1 + 3 k1 s + 5 k2 s² +
    /// 7 k3 s³ (s = r²) stays positive on [0, `r2`]. Past the first radius
    /// where it stops, the polynomial folds the field back: a direction far
    /// outside what the lens was calibrated on comes out inside the image
    /// (with a negative k3, about 50° off the axis of a 34° lens lands a
    /// few hundred pixels from the centre on the other side). g is checked
    /// at `r2` and at its minima inside (0, `r2`), the roots of g'(s) = 3 k1
    /// + 10 k2 s + 21 k3 s², so the test is a handful of operations.
    #[must_use]
    pub fn images_radius2(&self, r2: f64) -> bool {
        let [k1, k2, _, _, k3] = self.dist;
        let g = |s: f64| 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3));
        // A NaN radius is not imaged either.
        if g(r2).is_nan() || g(r2) <= 0.0 {
            return false;
        }
        let (a, b, c) = (21.0 * k3, 10.0 * k2, 3.0 * k1);
        let roots = if a.abs() > 1e-15 {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                [f64::NAN; 2]
            } else {
                let q = disc.sqrt();
                [(-b + q) / (2.0 * a), (-b - q) / (2.0 * a)]
            }
        } else if b.abs() > 1e-15 {
            [-c / b, f64::NAN]
        } else {
            [f64::NAN; 2]
        };
        roots.iter().all(|&s| !(s > 0.0 && s < r2) || g(s) > 0.0)
    }

    /// The normalised radius at which the radial distortion turns back
    /// ([`Self::images_radius2`]), to within 1e-6; `None` when it does not
    /// within 84° of the axis (r = 10).
    #[must_use]
    pub fn fold_radius(&self) -> Option<f64> {
        const FAR_R2: f64 = 100.0;
        if self.images_radius2(FAR_R2) {
            return None;
        }
        // Imaged up to the fold and not past it: bisect on r².
        let (mut lo, mut hi) = (0.0, FAR_R2);
        while hi - lo > 1e-6 {
            let mid = 0.5 * (lo + hi);
            if self.images_radius2(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(lo.sqrt())
    }

    /// The undistorted normalised radius of the image's farthest corner.
    #[must_use]
    pub fn corner_radius(&self) -> f64 {
        let (w, h) = (f64::from(self.width) - 0.5, f64::from(self.height) - 0.5);
        [(-0.5, -0.5), (w, -0.5), (-0.5, h), (w, h)]
            .iter()
            .map(|&(x, y)| self.undistort_to_normalised(Point2::new(x, y)).coords.norm())
            .fold(0.0, f64::max)
    }

    /// Projects a point in camera coordinates to pixels; `None` behind the
    /// camera, or so far off the axis that the distortion polynomial no
    /// longer images it ([`Self::images_radius2`]).
    #[must_use]
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        if p_cam.z <= 1e-9 {
            return None;
        }
        let n = Point2::new(p_cam.x / p_cam.z, p_cam.y / p_cam.z);
        if !self.images_radius2(n.x * n.x + n.y * n.y) {
            return None;
        }
        let d = self.distort_normalised(n);
        Some(Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy))
    }

    /// Inverts the distortion for one pixel, giving normalised undistorted
    /// coordinates (x', y'). Fixed-point iteration as in OpenCV's
    /// `undistortPoints` (x' ← (x'' − Δtangential) / radial), capped at 20
    /// rounds; converges for the moderate distortion of real lenses.
    #[must_use]
    pub fn undistort_to_normalised(&self, px: Point2<f64>) -> Point2<f64> {
        let xd = (px.x - self.cx) / self.fx;
        let yd = (px.y - self.cy) / self.fy;
        let [k1, k2, p1, p2, k3] = self.dist;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            let (nx, ny) = ((xd - dx) / radial, (yd - dy) / radial);
            let done = (nx - x).abs() < 1e-12 && (ny - y).abs() < 1e-12;
            (x, y) = (nx, ny);
            if done {
                break;
            }
        }
        Point2::new(x, y)
    }

    /// Undistorts a pixel into the ideal pinhole image of the same intrinsics.
    #[must_use]
    pub fn undistort_pixel(&self, px: Point2<f64>) -> Point2<f64> {
        let n = self.undistort_to_normalised(px);
        Point2::new(self.fx * n.x + self.cx, self.fy * n.y + self.cy)
    }
}

/// The ideal pinhole part of a camera model (no distortion), pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Pinhole {
    /// The intrinsics of a camera model, without its distortion.
    #[must_use]
    pub fn of(model: &CameraModel) -> Self {
        Self { fx: model.fx, fy: model.fy, cx: model.cx, cy: model.cy }
    }

    /// Projects camera-frame metres to pixels; `None` at or behind the camera.
    #[must_use]
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        (p_cam.z > 1e-6).then(|| {
            Point2::new(self.fx * p_cam.x / p_cam.z + self.cx, self.fy * p_cam.y / p_cam.z + self.cy)
        })
    }

    /// The normalised image ray (x', y', 1) of a pixel.
    #[must_use]
    pub fn ray(&self, px: &Point2<f64>) -> Vector3<f64> {
        Vector3::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy, 1.0)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// What `calibrate --camera` made of the rig test's emulated Manta in
    /// one of its runs (16 chessboard views): k3 negative, which the views
    /// near the image's corners leave loose.
    pub(crate) fn folding_lens() -> CameraModel {
        CameraModel {
            width: 1292,
            height: 964,
            fx: 2133.34,
            fy: 2132.24,
            cx: 651.15,
            cy: 479.06,
            dist: [-0.174885, 0.076797, 0.000417, -0.000356, -0.342428],
        }
    }

    #[test]
    fn a_direction_the_distortion_folds_back_into_the_image_is_not_imaged() {
        let m = folding_lens();
        // In the field (the image's corner is at r = 0.38): imaged as before.
        let corner = Point3::new(0.30, -0.22, 1.0);
        let d = m.distort_normalised(Point2::new(corner.x, corner.y));
        assert_eq!(m.project(&corner), Some(Point2::new(m.fx * d.x + m.cx, m.fy * d.y + m.cy)));
        // 50° off the axis (r = 1.2) the polynomial alone puts the point
        // inside the image, on the other side of the centre.
        let far = Point3::new(1.0, -0.663, 1.0);
        let folded = m.distort_normalised(Point2::new(far.x, far.y));
        let at = Point2::new(m.fx * folded.x + m.cx, m.fy * folded.y + m.cy);
        assert!(at.x > 0.0 && at.x < m.cx && at.y > m.cy && at.y < 964.0, "{at:?}");
        assert_eq!(m.project(&far), None);
        // The radius where the fold starts, and a lens that does not fold.
        assert!(m.images_radius2(0.8 * 0.8) && !m.images_radius2(0.86 * 0.86));
        let fold = m.fold_radius().unwrap();
        assert!(fold > 0.8 && fold < 0.86, "{fold}");
        assert!(m.corner_radius() > 0.35 && m.corner_radius() < 0.4, "{}", m.corner_radius());
        let plain = CameraModel { dist: [-0.174, 0.018, 0.0, 0.0, 0.558], ..m.clone() };
        assert!(plain.images_radius2(100.0));
        assert_eq!(plain.fold_radius(), None);
        assert!(CameraModel::from_hfov(700, 540, 41.0).images_radius2(1e6));
    }

    #[test]
    fn hfov_gives_the_focal_length() {
        // 700 px over 41° (the paper's field of view): fx = 350 / tan(20.5°).
        let m = CameraModel::from_hfov(700, 540, 41.0);
        assert!((m.fx - 350.0 / 20.5f64.to_radians().tan()).abs() < 1e-9);
        assert!((m.fx - 936.12).abs() < 0.01, "{}", m.fx);
    }

    #[test]
    fn undistort_inverts_project() {
        let mut m = CameraModel::from_hfov(700, 540, 41.0);
        m.dist = [-0.25, 0.08, 0.001, -0.0005, 0.0];
        for &(x, y) in &[(0.0, 0.0), (0.15, -0.1), (-0.3, 0.2), (0.33, 0.26)] {
            let px = m.project(&Point3::new(x, y, 1.0)).unwrap();
            let n = m.undistort_to_normalised(px);
            assert!((n.x - x).abs() < 1e-9 && (n.y - y).abs() < 1e-9, "{x},{y}: {n:?}");
        }
    }
}
