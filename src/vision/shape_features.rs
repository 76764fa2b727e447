//! Feature matching of the receptacle marking against its template: the
//! paper's SURF detector (section III-B-2), with SIFT in its place.
//!
//! SURF is in OpenCV's contrib module `xfeatures2d` among the non-free
//! algorithms; Debian builds OpenCV 4.6 without them (no `xfeatures2d`
//! headers, `OPENCV_ENABLE_NONFREE` undefined), so the scale-invariant
//! detector here is SIFT (in the main `features2d` module since OpenCV 4.4,
//! its patent expired in 2020). ORB (FAST corners, rotated BRIEF, Hamming
//! distance) is the fast variant.
//!
//! Per frame: keypoints and descriptors of the (resampled) search region;
//! for each, its two nearest template descriptors, kept if the nearest is
//! closer than `ratio` times the second (Lowe's ratio test); a homography
//! from template to region by RANSAC (`ransac_px`); the template's corners
//! mapped through it are the marker points. With fewer than `min_matches`
//! inliers the frame gives no marker points and the tracker holds the last
//! pose, as the paper does with fewer than four interest points.
//!
//! Descriptors are computed *upright* (every keypoint's orientation set to
//! 0 before the descriptor), as SURF's "U-SURF" variant does: the marking is
//! a rectangle, and rotation-invariant descriptors of its four corners are
//! nearly the same, so the ratio test would reject them all. The receiver
//! never rolls more than a few tens of degrees in the camera, which upright
//! descriptors tolerate.

use nalgebra::Point2;
use opencv::core::{self, DMatch, KeyPoint, Mat, Ptr, Vector};
use opencv::features2d::{BFMatcher, Feature2D, ORB, ORB_ScoreType, SIFT};
use opencv::prelude::*;

use super::shape_config::ShapeConfig;
use super::shape_template::Template;
use super::{CvContext, VisionError};

/// The Gaussian (σ, pixels of the resampled images) both the template and
/// each region are smoothed with before the keypoints.
pub const SMOOTH_PX: f64 = 1.5;

/// Which keypoints and descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureKind {
    Sift,
    Orb,
}

/// What one search found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Located {
    /// The template's corners in the searched image, when the homography held.
    pub corners_px: Option<[Point2<f64>; 4]>,
    /// Keypoints in the searched image, matches after the ratio test, RANSAC inliers.
    pub keypoints: usize,
    pub matches: usize,
    pub inliers: usize,
}

/// A template's keypoints and descriptors, and a matcher for them.
pub struct FeatureMatcher {
    detector: Ptr<Feature2D>,
    matcher: BFMatcher,
    template_keypoints: Vector<KeyPoint>,
    template_descriptors: Mat,
    template_corners: [Point2<f64>; 4],
    ratio: f32,
    min_matches: usize,
}

impl FeatureMatcher {
    /// Detects the template's features once.
    pub fn new(kind: FeatureKind, template: &Template, cfg: &ShapeConfig) -> Result<Self, VisionError> {
        let n = cfg.max_features as i32;
        let (detector, norm): (Ptr<Feature2D>, i32) = match kind {
            FeatureKind::Sift => {
                // Contrast threshold 0.01 (OpenCV's default 0.04 leaves a
                // dozen keypoints on the plain marking), edge threshold 20.
                (SIFT::create(n, 5, 0.01, 20.0, 1.6).stage("SIFT: create")?.into(), core::NORM_L2)
            }
            FeatureKind::Orb => (
                // Small patches: the region is a few hundred pixels across.
                ORB::create(n, 1.2, 8, 15, 0, 2, ORB_ScoreType::HARRIS_SCORE, 15, 10)
                    .stage("ORB: create")?
                    .into(),
                core::NORM_HAMMING,
            ),
        };
        let mut m = Self {
            detector,
            matcher: BFMatcher::new(norm, false).stage("features: matcher")?,
            template_keypoints: Vector::new(),
            template_descriptors: Mat::default(),
            template_corners: template.corners_px,
            ratio: cfg.ratio as f32,
            min_matches: cfg.min_matches,
        };
        let (kp, desc) = m.features(&template.gray)?;
        if kp.len() < cfg.min_matches {
            return Err(VisionError::Template {
                path: "template".into(),
                message: format!(
                    "only {} {kind:?} keypoints in the template; at least {} are needed",
                    kp.len(),
                    cfg.min_matches
                ),
            });
        }
        m.template_keypoints = kp;
        m.template_descriptors = desc;
        Ok(m)
    }

    /// The matching mask (query x template, 8-bit): which pairs the
    /// predicted homography puts within `radius_px` of each other.
    fn guide(
        &self,
        kp: &Vector<KeyPoint>,
        predicted: &[Point2<f64>; 4],
        radius_px: f64,
    ) -> Result<Mat, VisionError> {
        let f = |p: &Point2<f64>| core::Point2f::new(p.x as f32, p.y as f32);
        let h = opencv::imgproc::get_perspective_transform_slice_def(
            self.template_corners.map(|c| f(&c)),
            predicted.map(|c| f(&c)),
        )
        .stage("features: predicted homography")?;
        let hm = homography_values(&h)?;
        let expected: Vec<Option<Point2<f64>>> = self
            .template_keypoints
            .iter()
            .map(|k| apply(&hm, &Point2::new(f64::from(k.pt().x), f64::from(k.pt().y))))
            .collect();
        let (rows, cols) = (kp.len() as i32, expected.len() as i32);
        let mut mask = Mat::new_rows_cols_with_default(rows, cols, core::CV_8UC1, core::Scalar::all(0.0))
            .stage("features: mask")?;
        let data = mask.data_bytes_mut().stage("features: mask")?;
        for (i, q) in kp.iter().enumerate() {
            let q = Point2::new(f64::from(q.pt().x), f64::from(q.pt().y));
            for (j, e) in expected.iter().enumerate() {
                if e.is_some_and(|e| (e - q).norm() <= radius_px) {
                    data[i * cols as usize + j] = 1;
                }
            }
        }
        Ok(mask)
    }

    /// Keypoints in the template.
    #[must_use]
    pub fn template_keypoints(&self) -> usize {
        self.template_keypoints.len()
    }

    /// Upright keypoints and descriptors of an 8-bit grey image.
    fn features(&mut self, gray: &Mat) -> Result<(Vector<KeyPoint>, Mat), VisionError> {
        // The same smoothing of template and region: their edges come blurred
        // by different resampling factors (x1.6 at 10 m, x4.6 at 30 m), and
        // the sensor noise is resampled into blobs.
        let mut smooth = Mat::default();
        opencv::imgproc::gaussian_blur_def(gray, &mut smooth, core::Size::new(0, 0), SMOOTH_PX)
            .stage("features: smooth")?;
        let gray = &smooth;
        let mut kp = Vector::<KeyPoint>::new();
        self.detector.detect(gray, &mut kp, &core::no_array()).stage("features: detect")?;
        // SIFT gives a point one keypoint per dominant orientation; upright,
        // they would be copies, each the other's nearest neighbour, and the
        // ratio test would reject them all: keep one.
        let mut upright = Vector::<KeyPoint>::with_capacity(kp.len());
        let mut seen: Vec<(f32, f32, f32)> = Vec::with_capacity(kp.len());
        for mut k in kp {
            let key = (k.pt().x, k.pt().y, k.size());
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            k.set_angle(0.0);
            upright.push(k);
        }
        let mut desc = Mat::default();
        self.detector.compute(gray, &mut upright, &mut desc).stage("features: compute")?;
        Ok((upright, desc))
    }

    /// Finds the template in `gray` (8-bit grey). With `predicted` (where
    /// the template's corners should land in `gray`), matching is guided: a
    /// keypoint is only compared with the template keypoints the predicted
    /// homography puts within `radius_px` of it.
    /// `ransac_px` is RANSAC's threshold in pixels of `gray`.
    pub fn locate(
        &mut self,
        gray: &Mat,
        predicted: Option<&[Point2<f64>; 4]>,
        radius_px: f64,
        ransac_px: f64,
    ) -> Result<Located, VisionError> {
        let (kp, desc) = self.features(gray)?;
        let mut found = Located { keypoints: kp.len(), ..Located::default() };
        if kp.is_empty() || desc.empty() {
            return Ok(found);
        }
        let mask = match predicted {
            Some(p) => self.guide(&kp, p, radius_px)?,
            None => Mat::default(),
        };
        let mut knn = Vector::<Vector<DMatch>>::new();
        self.matcher
            .knn_train_match(&desc, &self.template_descriptors, &mut knn, 2, &mask, true)
            .stage("features: match")?;
        // Lowe's ratio test; with a guide, whose candidates are few and
        // already near, a lone candidate passes. Then each template
        // keypoint keeps only its best query (one-to-one).
        let mut best: Vec<Option<(f32, usize)>> = vec![None; self.template_keypoints.len()];
        for pair in &knn {
            if pair.is_empty() {
                continue;
            }
            let a = pair.get(0).stage("match")?;
            let unique = pair.len() < 2 || a.distance < self.ratio * pair.get(1).stage("match")?.distance;
            let t = a.train_idx as usize;
            if unique && t < best.len() && best[t].is_none_or(|(d, _)| a.distance < d) {
                best[t] = Some((a.distance, a.query_idx as usize));
            }
        }
        let mut src = Vector::<core::Point2f>::new();
        let mut dst = Vector::<core::Point2f>::new();
        for (t, b) in best.iter().enumerate() {
            if let Some((_, q)) = b {
                src.push(self.template_keypoints.get(t).stage("match")?.pt());
                dst.push(kp.get(*q).stage("match")?.pt());
            }
        }
        found.matches = src.len();
        if src.len() < self.min_matches {
            return Ok(found);
        }
        let mut mask = Mat::default();
        let h = opencv::calib3d::find_homography(&src, &dst, &mut mask, opencv::calib3d::RANSAC, ransac_px)
            .stage("features: homography")?;
        if h.empty() {
            return Ok(found);
        }
        found.inliers = core::count_non_zero(&mask).stage("features: inliers")? as usize;
        if found.inliers < self.min_matches {
            return Ok(found);
        }
        let hm = homography_values(&h)?;
        let mapped: Vec<Point2<f64>> = self.template_corners.iter().filter_map(|p| apply(&hm, p)).collect();
        found.corners_px = mapped.try_into().ok().filter(|c: &[Point2<f64>; 4]| is_convex(c));
        Ok(found)
    }
}

/// A 3x3 CV_64F matrix's values, row-major.
fn homography_values(h: &Mat) -> Result<[f64; 9], VisionError> {
    let mut v = [0.0; 9];
    for (i, x) in v.iter_mut().enumerate() {
        *x = *h.at_2d::<f64>(i as i32 / 3, i as i32 % 3).stage("features: homography")?;
    }
    Ok(v)
}

/// A point through the homography `h`; `None` at infinity.
fn apply(h: &[f64; 9], p: &Point2<f64>) -> Option<Point2<f64>> {
    let w = h[6] * p.x + h[7] * p.y + h[8];
    (w.abs() > 1e-12)
        .then(|| Point2::new((h[0] * p.x + h[1] * p.y + h[2]) / w, (h[3] * p.x + h[4] * p.y + h[5]) / w))
}

/// Whether the quadrilateral turns the same way at every corner (a
/// homography that folds the template over itself does not).
#[must_use]
pub fn is_convex(c: &[Point2<f64>; 4]) -> bool {
    let cross = |i: usize| {
        let (a, b, d) = (c[i], c[(i + 1) % 4], c[(i + 2) % 4]);
        (b - a).perp(&(d - b))
    };
    let s: Vec<f64> = (0..4).map(cross).collect();
    s.iter().all(|v| *v > 0.0) || s.iter().all(|v| *v < 0.0)
}

/// The name features2d gives the norm of a kind (for reports).
#[must_use]
pub fn describe(kind: FeatureKind) -> &'static str {
    match kind {
        FeatureKind::Sift => "SIFT (upright, L2; stands in for SURF, absent from this OpenCV build)",
        FeatureKind::Orb => "ORB (upright, Hamming)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_is_found_in_itself() {
        let cfg = ShapeConfig::default();
        let t = Template::render(cfg.marking_px, cfg.context).unwrap();
        for kind in [FeatureKind::Sift, FeatureKind::Orb] {
            let mut m = FeatureMatcher::new(kind, &t, &cfg).unwrap();
            let found = m.locate(&t.gray, None, 0.0, 2.0).unwrap();
            eprintln!("{kind:?}: {} template keypoints, {found:?}", m.template_keypoints());
            let c = found.corners_px.unwrap_or_else(|| panic!("{kind:?}: {found:?}"));
            for (a, b) in c.iter().zip(&t.corners_px) {
                assert!((a - b).norm() < 0.5, "{kind:?}: {a} vs {b}");
            }
        }
    }
}
