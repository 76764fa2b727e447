//! What the tanker knows stands between its camera and the LEDs: the boom.
//!
//! Near contact the boom's nozzle reaches over the receptacle and hides
//! part of the constellation. An LED it covers entirely is simply not
//! found; one it cuts is, but its centroid is that of the part left in
//! view, several pixels from the LED's centre (3-7.5 px on the corpus,
//! `docs/vision.md`, "The boom's shadow"), and among five or six good ones
//! the test of each LED by the others does not always catch it. The image
//! alone says little about which blob was cut; the tanker says exactly
//! where its boom is: its joint angles are the boom controller's state and
//! the camera is fixed on the tanker, so the boom's axis in the camera's
//! frame follows from them. An [`Occluder`] is that axis with a radius; the
//! pipeline projects it through its camera chain into a [`Silhouette`] of
//! raw pixels and trusts less the blobs that touch it and show less of
//! themselves than the blobs clear of it
//! ([`crate::vision::Pipeline::set_occluders`]).

use nalgebra::{Point2, Point3, Vector2};

use super::camera_chain::CameraChain;

/// A blob whose extent comes nearer than this to a silhouette's edge is
/// taken as cut: the blur of the optics spreads the boom's edge and the
/// LED's over about a pixel each.
pub const TOUCH_MARGIN_PX: f64 = 2.0;

/// Points of the axis projected per occluder: a distorted lens bends a
/// straight boom, and the radius in pixels changes along it with depth.
const AXIS_SAMPLES: usize = 48;

/// Parts of the axis nearer the camera than this (m) are not projected.
const NEAR_M: f64 = 0.05;

/// A cylinder in the measuring camera's frame (metres): the boom from its
/// pivot `a_cam` to its nozzle `b_cam`, `radius_m` its radius grown by what
/// the caller does not know of its position (a kinematic error of 5 cm
/// makes a 0.175 m boom an occluder of 0.225 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    pub a_cam: Point3<f64>,
    pub b_cam: Point3<f64>,
    pub radius_m: f64,
}

/// An occluder as the camera sees it: its axis as a polyline of raw pixels,
/// each point with the radius there (px). Several runs when parts of the
/// axis do not project (behind the camera, or far outside a distorted
/// image).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Silhouette {
    pub runs: Vec<Vec<(Point2<f64>, f64)>>,
}

impl Occluder {
    /// The silhouette in the raw frames of `chain`; `None` if no two
    /// neighbouring points of the axis project.
    #[must_use]
    pub fn silhouette(&self, chain: &CameraChain) -> Option<Silhouette> {
        let axis = self.b_cam - self.a_cam;
        let mut runs: Vec<Vec<(Point2<f64>, f64)>> = Vec::new();
        let mut run = Vec::new();
        for i in 0..=AXIS_SAMPLES {
            let p = self.a_cam + axis * (i as f64 / AXIS_SAMPLES as f64);
            match self.projected(chain, &p) {
                Some(q) => run.push(q),
                None if run.len() >= 2 => runs.push(std::mem::take(&mut run)),
                None => run.clear(),
            }
        }
        if run.len() >= 2 {
            runs.push(run);
        }
        (!runs.is_empty()).then_some(Silhouette { runs })
    }

    /// A point of the axis in raw pixels, with the radius there: the image
    /// of a point `radius_m` off the axis, across the line of sight.
    fn projected(&self, chain: &CameraChain, p: &Point3<f64>) -> Option<(Point2<f64>, f64)> {
        if p.z < NEAR_M {
            return None;
        }
        let across = (self.b_cam - self.a_cam).cross(&p.coords).try_normalize(1e-12)?;
        let centre = chain.raw_from_cam(p)?;
        let edge = chain.raw_from_cam(&(p + across * self.radius_m))?;
        let r_px = (edge - centre).norm();
        (r_px.is_finite() && centre.x.abs() < 1e6 && centre.y.abs() < 1e6).then_some((centre, r_px))
    }
}

impl Silhouette {
    /// How far `p` (raw px) is outside the silhouette, px: its distance to
    /// the nearest point of the axis less the radius there (negative
    /// inside).
    #[must_use]
    pub fn clearance_px(&self, p: Point2<f64>) -> f64 {
        let mut best = f64::INFINITY;
        for run in &self.runs {
            for pair in run.windows(2) {
                let ((a, ra), (b, rb)) = (pair[0], pair[1]);
                let ab: Vector2<f64> = b - a;
                let len2 = ab.norm_squared();
                let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let d = (p - (a + ab * t)).norm() - (ra + (rb - ra) * t);
                best = best.min(d);
            }
        }
        best
    }

    /// Whether a blob centred at `centre` and reaching `extent_px` from it
    /// touches the silhouette (within [`TOUCH_MARGIN_PX`]).
    #[must_use]
    pub fn touches(&self, centre: Point2<f64>, extent_px: f64) -> bool {
        self.clearance_px(centre) < extent_px + TOUCH_MARGIN_PX
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::CameraModel;

    fn chain() -> CameraChain {
        CameraChain::direct(&CameraModel::from_hfov(700, 540, 41.0))
    }

    #[test]
    fn a_boom_across_the_view_is_as_wide_as_its_depth_says() {
        let chain = chain();
        let fx = chain.pinhole().fx;
        // A horizontal boom 10 m ahead, 0.2 m in radius: 0.2 fx / 10 px wide
        // each side of its axis, which is the image's middle row.
        let boom = Occluder {
            a_cam: Point3::new(-3.0, 0.0, 10.0),
            b_cam: Point3::new(3.0, 0.0, 10.0),
            radius_m: 0.2,
        };
        let s = boom.silhouette(&chain).expect("in view");
        let r = 0.2 * fx / 10.0;
        let (cx, cy) = (chain.pinhole().cx, chain.pinhole().cy);
        let above = |dy: f64| s.clearance_px(Point2::new(cx, cy - dy));
        assert!((above(0.0) + r).abs() < 0.05, "{} vs {}", above(0.0), -r);
        assert!((above(r + 5.0) - 5.0).abs() < 0.05, "{}", above(r + 5.0));
        assert!(s.touches(Point2::new(cx, cy - r - 3.0), 1.5));
        assert!(!s.touches(Point2::new(cx, cy - r - 6.0), 1.5));
        // Past its end, the distance is to its end's round cap.
        let end = chain.raw_from_cam(&Point3::new(3.0, 0.0, 10.0)).expect("in view");
        assert!((s.clearance_px(end + Vector2::new(20.0, 0.0)) - (20.0 - r)).abs() < 0.1);
    }

    #[test]
    fn a_boom_from_behind_the_camera_keeps_the_part_in_front() {
        let chain = chain();
        // From above and behind the camera to 8 m ahead: the part behind is
        // dropped, the nozzle's end still projects where it is.
        let boom = Occluder {
            a_cam: Point3::new(0.0, -3.0, -1.0),
            b_cam: Point3::new(0.5, 0.5, 8.0),
            radius_m: 0.175,
        };
        let s = boom.silhouette(&chain).expect("in view");
        let tip = chain.raw_from_cam(&boom.b_cam).expect("in view");
        let r_tip = 0.175 * chain.pinhole().fx / 8.0;
        assert!((s.clearance_px(tip) + r_tip).abs() < 0.5, "{}", s.clearance_px(tip));
        let behind = Occluder {
            a_cam: Point3::new(0.0, 0.0, -1.0),
            b_cam: Point3::new(1.0, 0.0, -5.0),
            radius_m: 0.2,
        };
        assert!(behind.silhouette(&chain).is_none());
    }

    #[test]
    fn a_boom_reaching_past_the_lens_field_leaves_the_far_side_of_the_image_clear() {
        // A lens whose distortion polynomial folds back past r = 0.83: the
        // boom's far end, 60° off the axis, would otherwise come back into
        // the image on the other side of the centre, over the receiver.
        let m = crate::calibration::model::tests::folding_lens();
        let chain = CameraChain::direct(&m);
        let boom = Occluder {
            a_cam: Point3::new(6.0, -4.0, 3.0),
            b_cam: Point3::new(2.4, -1.6, 8.0),
            radius_m: 0.3,
        };
        let s = boom.silhouette(&chain).unwrap();
        for (p, _) in s.runs.iter().flatten() {
            assert!(p.x > m.cx && p.y < m.cy, "a silhouette point folded to {p:?}");
        }
        assert!(s.clearance_px(Point2::new(m.cx - 200.0, m.cy + 150.0)) > 100.0);
    }
}
