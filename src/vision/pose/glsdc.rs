//! Gaussian least-squares differential correction (Duan & Zhang 2015,
//! eq. 19-24): weighted Gauss-Newton on the reprojection error.
//!
//! State and parameterisation. The estimate X is the pose `cam_from_rcv`,
//! stored as a rotation R and a translation t. Each iteration solves for a
//! 6-vector δX = (δω, δt): δω is a small rotation vector in camera axes,
//! applied on the left (R ← exp([δω]×) R, so the attitude never meets a
//! singularity), and δt is added to t. The published pose is reported as a
//! Rodrigues vector of R.
//!
//! One iteration, with G(X) the stacked projections [ū₁, v̄₁, …, v̄ₘ] (eq. 19)
//! and G₀ the measured pixels (eq. 21):
//! - ΔG = G₀ − G(X)                                  (eq. 20)
//! - A = ∂G/∂X at X: per LED, A_j = D_j [−[R p_j]×, I₃], D_j the 2x3
//!   derivative of the pinhole projection at P_c = R p_j + t      (eq. 24)
//! - R_i = Aᵀ W A (the normal matrix; W = diag of per-LED 1/σ²)  (eq. 23)
//! - δX = R_i⁻¹ Aᵀ W ΔG                              (eq. 22)
//!
//! Convergence: the loop stops when the step is negligible,
//! ‖δω‖ + ‖δt‖/‖t‖ < `tolerance` (a relative measure, dimensionless), or at
//! `max_iterations`. A step that increases the weighted cost ΔGᵀWΔG is halved
//! (at most 10 times): far from the solution a full Gauss-Newton step can
//! overshoot, and halving keeps the iteration descending without changing
//! the fixed point.

use nalgebra::{Isometry3, Matrix2, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector3, Vector6};

use super::{PoseError, PoseEstimate, skew};
use crate::calibration::Pinhole;

/// Iteration controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlsdcSettings {
    pub max_iterations: usize,
    /// Relative step size below which the iteration has converged.
    pub tolerance: f64,
}

impl Default for GlsdcSettings {
    fn default() -> Self {
        Self { max_iterations: 50, tolerance: 1e-10 }
    }
}

/// The result of GLSDC: the pose and the covariance of its 6 parameters
/// (δω rad, δt m), P = (AᵀWA)⁻¹ at the solution. With W in 1/px², P is in
/// rad² / m² and gives 1-σ bounds directly.
#[derive(Debug, Clone, PartialEq)]
pub struct GlsdcResult {
    pub estimate: PoseEstimate,
    pub covariance: Matrix6<f64>,
}

/// The projection of model point `p` at `pose` and its Jacobian: the rows
/// d(u)/dx and d(v)/dx for the 6 parameters x = (δω rad, δt m) of [`apply`];
/// `None` at or behind the camera.
fn project_with_jacobian(
    k: &Pinhole,
    pose: &Isometry3<f64>,
    p: &Point3<f64>,
) -> Option<(Point2<f64>, [Vector6<f64>; 2])> {
    let rp = pose.rotation * p.coords;
    let pc = rp + pose.translation.vector;
    if pc.z <= 1e-6 {
        return None;
    }
    let inv_z = 1.0 / pc.z;
    let px = Point2::new(k.fx * pc.x * inv_z + k.cx, k.fy * pc.y * inv_z + k.cy);
    // D_j: rows d(u)/dPc and d(v)/dPc.
    let du = Vector3::new(k.fx * inv_z, 0.0, -k.fx * pc.x * inv_z * inv_z);
    let dv = Vector3::new(0.0, k.fy * inv_z, -k.fy * pc.y * inv_z * inv_z);
    let minus_skew = -skew(&rp);
    let row = |d: &Vector3<f64>| {
        let a_rot = minus_skew.transpose() * d; // (d^T (−[Rp]×))^T
        Vector6::new(a_rot.x, a_rot.y, a_rot.z, d.x, d.y, d.z)
    };
    Some((px, [row(&du), row(&dv)]))
}

/// Weighted cost ΔGᵀWΔG and the normal equations at `pose`.
fn linearise(
    k: &Pinhole,
    pose: &Isometry3<f64>,
    objects: &[Point3<f64>],
    images: &[Point2<f64>],
    weights: &[f64],
) -> Result<(f64, Matrix6<f64>, Vector6<f64>), PoseError> {
    let mut normal = Matrix6::zeros();
    let mut rhs = Vector6::zeros();
    let mut cost = 0.0;
    for (j, ((p, g0), &w)) in objects.iter().zip(images).zip(weights).enumerate() {
        let (g, rows) = project_with_jacobian(k, pose, p).ok_or(PoseError::BehindCamera { index: j })?;
        let dg = g0 - g;
        cost += w * dg.norm_squared();
        for (a, d) in rows.iter().zip([dg.x, dg.y]) {
            normal += w * a * a.transpose();
            rhs += w * d * a;
        }
    }
    Ok((cost, normal, rhs))
}

/// Where a solved pose puts model point `p` and the covariance of that
/// pixel, px²: the pose's covariance carried through the projection
/// (J P Jᵀ). `None` at or behind the camera.
#[must_use]
pub fn predict_pixel(
    k: &Pinhole,
    result: &GlsdcResult,
    p: &Point3<f64>,
) -> Option<(Point2<f64>, Matrix2<f64>)> {
    let (px, [a_u, a_v]) = project_with_jacobian(k, &result.estimate.cam_from_rcv, p)?;
    let (pa_u, pa_v) = (result.covariance * a_u, result.covariance * a_v);
    let cov = Matrix2::new(a_u.dot(&pa_u), a_u.dot(&pa_v), a_v.dot(&pa_u), a_v.dot(&pa_v));
    Some((px, cov))
}

fn apply(pose: &Isometry3<f64>, dx: &Vector6<f64>) -> Isometry3<f64> {
    let d_omega = Vector3::new(dx[0], dx[1], dx[2]);
    let rotation = UnitQuaternion::from_scaled_axis(d_omega) * pose.rotation;
    let t = pose.translation.vector + Vector3::new(dx[3], dx[4], dx[5]);
    Isometry3::from_parts(Translation3::from(t), rotation)
}

/// Refines `initial` to the weighted least-squares pose. `weights` are per
/// LED, 1/σ² in 1/px² (the same for u and v); `images` are undistorted pixels.
pub fn solve(
    k: &Pinhole,
    objects: &[Point3<f64>],
    images: &[Point2<f64>],
    weights: &[f64],
    initial: &Isometry3<f64>,
    settings: &GlsdcSettings,
) -> Result<GlsdcResult, PoseError> {
    if objects.len() != images.len() || objects.len() != weights.len() {
        return Err(PoseError::Mismatch { objects: objects.len(), images: images.len() });
    }
    if objects.len() < 3 {
        return Err(PoseError::TooFewPoints { given: objects.len(), needed: 3 });
    }
    let mut pose = *initial;
    let (mut cost, mut normal, mut rhs) = linearise(k, &pose, objects, images, weights)?;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < k_max(settings) {
        iterations += 1;
        let Some(inv) = normal.try_inverse() else {
            return Err(PoseError::Singular);
        };
        let mut dx = inv * rhs;
        if !dx.iter().all(|v| v.is_finite()) {
            return Err(PoseError::NonFinite);
        }
        // Halve a step that does not descend (or leaves the camera's front).
        let mut accepted = None;
        for _ in 0..10 {
            let trial = apply(&pose, &dx);
            if let Ok(lin) = linearise(k, &trial, objects, images, weights)
                && lin.0 <= cost * (1.0 + 1e-12) + 1e-300
            {
                accepted = Some((trial, lin));
                break;
            }
            dx *= 0.5;
        }
        let Some((trial, lin)) = accepted else {
            // No descent direction left: we are at the minimum to numerical precision.
            converged = true;
            break;
        };
        pose = trial;
        (cost, normal, rhs) = lin;
        let t_norm = pose.translation.vector.norm().max(1e-3);
        let step =
            Vector3::new(dx[0], dx[1], dx[2]).norm() + Vector3::new(dx[3], dx[4], dx[5]).norm() / t_norm;
        if step < settings.tolerance {
            converged = true;
            break;
        }
    }
    if !super::is_finite(&pose) {
        return Err(PoseError::NonFinite);
    }
    let covariance = normal.try_inverse().ok_or(PoseError::Singular)?;
    let rms_px = super::rms_reprojection_px(k, &pose, objects, images);
    Ok(GlsdcResult {
        estimate: PoseEstimate { cam_from_rcv: pose, iterations, converged, rms_px },
        covariance,
    })
}

fn k_max(s: &GlsdcSettings) -> usize {
    s.max_iterations.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::receiver::viewing::nominal_cam_from_rcv;
    use crate::vision::markers::MarkerLayout;
    use crate::vision::pose::from_rodrigues;

    fn k() -> Pinhole {
        Pinhole { fx: 936.1, fy: 936.1, cx: 349.5, cy: 269.5 }
    }

    #[test]
    fn noise_free_points_give_the_exact_pose_from_a_rough_start() {
        let leds = MarkerLayout::default().leds_m;
        let truth = nominal_cam_from_rcv(20.0, 0.5) * from_rodrigues([0.0; 3], [0.02, -0.03, 0.01]);
        let truth = Isometry3::from_parts(Translation3::new(0.7, -0.4, 20.0), truth.rotation);
        let images: Vec<_> = leds.iter().map(|p| k().project(&(truth * p)).unwrap()).collect();
        // 20 degrees of attitude and 25 % of range off.
        let start = Isometry3::from_parts(
            Translation3::new(0.5, -0.3, 25.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.2, 0.15)) * truth.rotation,
        );
        let w = vec![1.0; leds.len()];
        let r = solve(&k(), &leds, &images, &w, &start, &GlsdcSettings::default()).unwrap();
        let e = r.estimate;
        assert!(e.converged);
        assert!((e.cam_from_rcv.translation.vector - truth.translation.vector).norm() < 1e-8);
        assert!(e.cam_from_rcv.rotation.angle_to(&truth.rotation) < 1e-9);
        assert!(e.rms_px < 1e-8, "{}", e.rms_px);
    }

    #[test]
    fn too_few_or_mismatched_points_are_errors() {
        let leds = MarkerLayout::default().leds_m;
        let img = vec![Point2::new(0.0, 0.0); 2];
        let start = nominal_cam_from_rcv(20.0, 0.5);
        let e = solve(&k(), &leds[..2], &img, &[1.0, 1.0], &start, &GlsdcSettings::default());
        assert_eq!(e.unwrap_err(), PoseError::TooFewPoints { given: 2, needed: 3 });
        let e = solve(&k(), &leds, &img, &[1.0, 1.0], &start, &GlsdcSettings::default());
        assert!(matches!(e, Err(PoseError::Mismatch { .. })));
    }

    /// The predicted pixel's covariance is the scatter that pixel has: the
    /// pose solved from four LEDs with 0.3 px of noise, 400 times, puts the
    /// fifth LED where the covariance says (the RMS of its scatter within
    /// 15 % of √trace, averaged over the trials; measured 0.70 px against
    /// 0.71 px).
    #[test]
    fn a_left_out_leds_predicted_pixel_scatters_as_its_covariance_says() {
        let leds = MarkerLayout::default().leds_m;
        let truth = nominal_cam_from_rcv(12.0, 0.15);
        let (used, left_out) = (&leds[2..6], leds[6]);
        let exact = k().project(&(truth * left_out)).unwrap();
        let sigma_px = 0.3;
        let w = vec![1.0 / (sigma_px * sigma_px); used.len()];
        let mut g = crate::control::noise::Gaussian::new(11);
        let (mut scatter, mut predicted) = (0.0, 0.0);
        let trials = 400;
        for _ in 0..trials {
            let images: Vec<_> = used
                .iter()
                .map(|p| {
                    k().project(&(truth * p)).unwrap()
                        + nalgebra::Vector2::new(sigma_px * g.standard(), sigma_px * g.standard())
                })
                .collect();
            let r = solve(&k(), used, &images, &w, &truth, &GlsdcSettings::default()).unwrap();
            let (q, cov) = predict_pixel(&k(), &r, &left_out).unwrap();
            scatter += (q - exact).norm_squared();
            predicted += cov.trace();
        }
        let (scatter_px, predicted_px) =
            ((scatter / trials as f64).sqrt(), (predicted / trials as f64).sqrt());
        assert!(predicted_px > 0.3, "a pose from four LEDs predicts a fifth loosely: {predicted_px} px");
        assert!(
            (scatter_px / predicted_px - 1.0).abs() < 0.15,
            "scatter {scatter_px} px, predicted {predicted_px} px"
        );
    }
}
