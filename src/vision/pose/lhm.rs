//! Lu-Hager-Mjolsness orthogonal iteration (Lu, Hager & Mjolsness, PAMI
//! 22(6), 2000; Duan & Zhang 2015 eq. 13-18): minimises the object-space
//! collinearity error
//!
//! E(R, t) = Σ_j ‖(I − V_j)(R p_j + t)‖²                        (eq. 14, 16)
//!
//! with V_j = h_j h_jᵀ / (h_jᵀ h_j) the projector onto the line of sight
//! h_j = (x'_j, y'_j, 1) of LED j (eq. 13, 15; the normalised image ray of
//! its undistorted pixel). Each iteration alternates:
//! 1. t(R) in closed form: t = (1/n)(I − (1/n) Σ V_j)⁻¹ Σ (V_j − I) R p_j;
//! 2. the projections q_j = V_j (R p_j + t) onto the rays (eq. 17-18), then R
//!    from absolute orientation p → q (SVD of Σ (q_j − q̄)(p_j − p̄)ᵀ, with
//!    the determinant fixed to +1).
//!
//! E never increases. The loop stops when the relative decrease of E falls
//! below `tolerance` or at `max_iterations`. On the refuelling geometry (a
//! ~2 m constellation at 9-31 m, close to weak perspective) it converges
//! slowly, hundreds of iterations to 1e-12 (docs/vision-measurements.md), which
//! is why the pipeline uses it only to initialise GLSDC at acquisition.

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::{PoseError, PoseEstimate};
use crate::calibration::Pinhole;

/// Iteration controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LhmSettings {
    pub max_iterations: usize,
    /// Relative decrease of E below which the iteration has converged.
    pub tolerance: f64,
}

impl Default for LhmSettings {
    fn default() -> Self {
        Self { max_iterations: 500, tolerance: 1e-12 }
    }
}

/// The rotation of the absolute-orientation problem p → q (both centred).
fn absolute_orientation(p: &[Vector3<f64>], q: &[Vector3<f64>]) -> Matrix3<f64> {
    let q_bar: Vector3<f64> = q.iter().sum::<Vector3<f64>>() / q.len() as f64;
    let mut m = Matrix3::zeros();
    for (pi, qi) in p.iter().zip(q) {
        m += (qi - q_bar) * pi.transpose();
    }
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// Solves the pose from undistorted pixels. `initial_rotation` is the
/// previous or predicted attitude; `None` starts from the weak-perspective
/// guess (all LEDs on their rays at depth 1).
pub fn solve(
    k: &Pinhole,
    objects: &[Point3<f64>],
    images: &[Point2<f64>],
    initial_rotation: Option<&UnitQuaternion<f64>>,
    settings: &LhmSettings,
) -> Result<PoseEstimate, PoseError> {
    let n = objects.len();
    if n != images.len() {
        return Err(PoseError::Mismatch { objects: n, images: images.len() });
    }
    if n < 3 {
        return Err(PoseError::TooFewPoints { given: n, needed: 3 });
    }
    let nf = n as f64;
    // Centre the object points; t is recovered for the original origin at the end.
    let p_bar: Vector3<f64> = objects.iter().map(|p| p.coords).sum::<Vector3<f64>>() / nf;
    let p: Vec<Vector3<f64>> = objects.iter().map(|o| o.coords - p_bar).collect();
    let v: Vec<Matrix3<f64>> = images
        .iter()
        .map(|px| {
            let h = k.ray(px);
            h * h.transpose() / h.norm_squared()
        })
        .collect();
    let v_sum: Matrix3<f64> = v.iter().sum();
    let g = (Matrix3::identity() - v_sum / nf).try_inverse().ok_or(PoseError::Singular)? / nf;
    let t_of = |r: &Matrix3<f64>| -> Vector3<f64> {
        let s: Vector3<f64> = p.iter().zip(&v).map(|(pi, vi)| (vi - Matrix3::identity()) * (r * pi)).sum();
        g * s
    };
    let error = |r: &Matrix3<f64>, t: &Vector3<f64>| -> f64 {
        p.iter().zip(&v).map(|(pi, vi)| ((Matrix3::identity() - vi) * (r * pi + t)).norm_squared()).sum()
    };
    let mut r = match initial_rotation {
        Some(q) => *q.to_rotation_matrix().matrix(),
        None => {
            let rays: Vec<Vector3<f64>> = images.iter().map(|px| k.ray(px)).collect();
            absolute_orientation(&p, &rays)
        }
    };
    let mut t = t_of(&r);
    let mut e = error(&r, &t);
    let mut iterations = 0;
    let mut converged = false;
    while iterations < settings.max_iterations.max(1) {
        iterations += 1;
        let q: Vec<Vector3<f64>> = p.iter().zip(&v).map(|(pi, vi)| vi * (r * pi + t)).collect();
        r = absolute_orientation(&p, &q);
        t = t_of(&r);
        let e_new = error(&r, &t);
        let decrease = (e - e_new).abs();
        e = e_new;
        if decrease <= settings.tolerance * e.max(1e-300) || e < 1e-30 {
            converged = true;
            break;
        }
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t_final = t - rotation * p_bar;
    let pose = Isometry3::from_parts(Translation3::from(t_final), rotation);
    if !super::is_finite(&pose) {
        return Err(PoseError::NonFinite);
    }
    let rms_px = super::rms_reprojection_px(k, &pose, objects, images);
    Ok(PoseEstimate { cam_from_rcv: pose, iterations, converged, rms_px })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::receiver::viewing::nominal_cam_from_rcv;
    use crate::vision::markers::MarkerLayout;

    #[test]
    fn noise_free_converges_to_the_truth() {
        let k = Pinhole { fx: 936.1, fy: 936.1, cx: 349.5, cy: 269.5 };
        let leds = MarkerLayout::default().leds_m;
        let mut truth = nominal_cam_from_rcv(15.0, 0.5);
        truth.translation.vector += Vector3::new(0.4, -0.2, 0.0);
        let images: Vec<_> = leds.iter().map(|p| k.project(&(truth * p)).unwrap()).collect();
        let s = LhmSettings { max_iterations: 5000, tolerance: 1e-15 };
        let e = solve(&k, &leds, &images, None, &s).unwrap();
        let dt = (e.cam_from_rcv.translation.vector - truth.translation.vector).norm();
        assert!(dt < 1e-4, "dt {dt} m after {} iterations", e.iterations);
        assert!(e.cam_from_rcv.rotation.angle_to(&truth.rotation) < 1e-5);
    }
}
