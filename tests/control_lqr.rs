//! The DARE solver against known solutions (`docs/control-constants.md`,
//! computed with SciPy) and on random stabilisable systems.

use aar_hil::control::lqr::{c2d_zoh, dare_residual, solve_dare, spectral_radius};
use aar_hil::control::noise::Gaussian;
use nalgebra::DMatrix;

#[test]
fn double_integrator_zoh_regression() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
    let (ad, bd) = c2d_zoh(&a, &b, 0.1).unwrap();
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::identity(1, 1);
    let sol = solve_dare(&ad, &bd, &q, &r).unwrap();
    let p_ref = [[17.83493, 10.01249], [10.01249, 17.85659]];
    for (i, row) in p_ref.iter().enumerate() {
        for (j, want) in row.iter().enumerate() {
            assert!((sol.p[(i, j)] - want).abs() < 1e-4, "P[{i}{j}] = {}", sol.p[(i, j)]);
        }
    }
    // The discrete gain, not the continuous R⁻¹BᵀP = [1.0904, 1.8357].
    assert!((sol.k[(0, 0)] - 0.917075).abs() < 1e-5 && (sol.k[(0, 1)] - 1.635596).abs() < 1e-5, "{}", sol.k);
    let rho = spectral_radius(&(&ad - &bd * &sol.k));
    assert!((rho - 0.917075).abs() < 1e-3, "{rho}");
    assert!(sol.iterations < 20, "{} doubling steps", sol.iterations);
}

#[test]
fn scalar_closed_form() {
    // b² P² + (r(1 − a²) − q b²) P − q r = 0, positive root.
    for (a, b, q, r) in [(1.2f64, 0.5f64, 2.0f64, 0.3f64), (0.5, 1.0, 1.0, 1.0), (-1.5, 2.0, 0.1, 5.0)] {
        let bb = r * (1.0 - a * a) - q * b * b;
        let p = (-bb + (bb * bb + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let m = |x: f64| DMatrix::from_element(1, 1, x);
        let sol = solve_dare(&m(a), &m(b), &m(q), &m(r)).unwrap();
        assert!((sol.p[(0, 0)] - p).abs() < 1e-9 * p.max(1.0), "{a} {b}: {} vs {p}", sol.p[(0, 0)]);
    }
}

#[test]
fn random_nine_by_three_systems() {
    let mut g = Gaussian::new(42);
    for case in 0..20 {
        let a = DMatrix::from_fn(9, 9, |_, _| 0.4 * g.standard());
        let b = DMatrix::from_fn(9, 3, |_, _| g.standard());
        let qh = DMatrix::from_fn(9, 9, |_, _| g.standard());
        let q = &qh * qh.transpose() + DMatrix::identity(9, 9) * 0.1;
        let r = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(3, |_, _| 0.5 + g.uniform()));
        let sol = solve_dare(&a, &b, &q, &r).unwrap();
        let res = dare_residual(&a, &b, &q, &r, &sol.p);
        assert!(res <= 1e-9 * sol.p.norm(), "case {case}: residual {res}");
        assert!((&sol.p - sol.p.transpose()).norm() <= 1e-9 * sol.p.norm(), "case {case}: P not symmetric");
        assert!(sol.p.clone().cholesky().is_some(), "case {case}: P not positive definite");
        let rho = spectral_radius(&(&a - &b * &sol.k));
        assert!(rho < 1.0, "case {case}: closed loop radius {rho}");
    }
}
