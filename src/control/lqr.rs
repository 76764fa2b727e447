//! Discrete LQR on nalgebra: the zero-order-hold discretisation, a discrete
//! algebraic Riccati equation (DARE) solver, and the "PID tuned by LQR"
//! design of paper §IV-C.
//!
//! The DARE  P = AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q  is solved by the
//! structure-preserving doubling algorithm (SDA, Chu, Fan, Lin et al.):
//! A₀ = A, G₀ = B R⁻¹ Bᵀ, H₀ = Q, W = (I + G H)⁻¹ and
//! A ← A W A, G ← G + A W G Aᵀ, H ← H + Aᵀ H W A; H converges quadratically
//! to P. The gain is the *discrete* one, K = (R + BᵀPB)⁻¹ BᵀPA (not the
//! continuous R⁻¹BᵀP).
//!
//! For a decoupled second-order channel with the integral of the error
//! appended, x = [∫e, e, ė], LQR state feedback u = −[K_i K_p K_d] x is a PID
//! law, which is how the boom's per-channel PID gains are obtained.

use nalgebra::DMatrix;

/// What can go wrong in the LQR design.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LqrError {
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    #[error("singular matrix in {0}")]
    Singular(&'static str),
    #[error("DARE did not converge in {0} doubling steps")]
    NoConvergence(usize),
    #[error("time step {0} s: must be a finite number > 0")]
    TimeStep(f64),
}

/// Zero-order-hold discretisation: exp([[A, B], [0, 0]] Δt) = [[Φ, Γ], [0, I]].
pub fn c2d_zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LqrError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(LqrError::TimeStep(dt_s));
    }
    let (n, m) = (a.nrows(), b.ncols());
    if a.ncols() != n || b.nrows() != n {
        return Err(LqrError::Dimension(format!("A is {}x{}, B is {}x{}", n, a.ncols(), b.nrows(), m)));
    }
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = big.exp();
    Ok((e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned()))
}

/// The DARE's solution and the optimal gain.
#[derive(Debug, Clone)]
pub struct DareSolution {
    /// Stabilising solution P (symmetric, positive definite for Q > 0).
    pub p: DMatrix<f64>,
    /// Optimal gain K = (R + BᵀPB)⁻¹ BᵀPA, u = −K x.
    pub k: DMatrix<f64>,
    /// Doubling steps taken.
    pub iterations: usize,
}

/// Maximum doubling steps; SDA converges quadratically, so 60 is generous.
const MAX_DOUBLING: usize = 60;

/// Solves the DARE for (A, B, Q, R) and returns P and the discrete gain.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DareSolution, LqrError> {
    let (n, m) = (a.nrows(), b.ncols());
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(LqrError::Dimension(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    let r_inv = r.clone().try_inverse().ok_or(LqrError::Singular("R"))?;
    let eye = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * r_inv * b.transpose();
    let mut hk = q.clone();
    for it in 1..=MAX_DOUBLING {
        let w = (&eye + &gk * &hk).try_inverse().ok_or(LqrError::Singular("I + G H"))?;
        let aw = &ak * &w;
        let a_next = &aw * &ak;
        let g_next = &gk + &aw * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm();
        let scale = h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if change <= 1e-13 * scale {
            let p = (&hk + hk.transpose()) * 0.5;
            let k = discrete_gain(a, b, r, &p)?;
            return Ok(DareSolution { p, k, iterations: it });
        }
    }
    Err(LqrError::NoConvergence(MAX_DOUBLING))
}

/// K = (R + BᵀPB)⁻¹ BᵀPA.
pub fn discrete_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LqrError> {
    let bt_p = b.transpose() * p;
    let s = r + &bt_p * b;
    s.lu().solve(&(&bt_p * a)).ok_or(LqrError::Singular("R + BᵀPB"))
}

/// ‖AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q‖ (Frobenius), the DARE residual.
#[must_use]
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let at_p = a.transpose() * p;
    let s = r + b.transpose() * p * b;
    let Some(s_inv) = s.try_inverse() else { return f64::INFINITY };
    (&at_p * a - p - &at_p * b * s_inv * b.transpose() * p * a + q).norm()
}

/// Spectral radius (largest eigenvalue modulus) of a square matrix.
#[must_use]
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// A decoupled second-order channel ẍ = a0 x + a1 ẋ + b u.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderChannel {
    pub a0: f64,
    pub a1: f64,
    pub b: f64,
}

/// Bryson's-rule weights: the largest acceptable value of each quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrysonWeights {
    pub int_error_max: f64,
    pub error_max: f64,
    pub rate_max: f64,
    pub input_max: f64,
}

/// PID gains u = −(K_i ∫e + K_p e + K_d ė).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    pub ki: f64,
    pub kp: f64,
    pub kd: f64,
}

/// Designs a channel's PID gains by discrete LQR on the ZOH model of the
/// integral-augmented plant x = [∫e, e, ė] at the controller period `dt_s`.
pub fn design_pid(ch: SecondOrderChannel, w: BrysonWeights, dt_s: f64) -> Result<PidGains, LqrError> {
    let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, ch.a0, ch.a1]);
    let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, ch.b]);
    let (ad, bd) = c2d_zoh(&a, &b, dt_s)?;
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        w.int_error_max.powi(-2),
        w.error_max.powi(-2),
        w.rate_max.powi(-2),
    ]));
    let r = DMatrix::from_element(1, 1, w.input_max.powi(-2));
    let sol = solve_dare(&ad, &bd, &q, &r)?;
    Ok(PidGains { ki: sol.k[(0, 0)], kp: sol.k[(0, 1)], kd: sol.k[(0, 2)] })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_the_double_integrator() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = c2d_zoh(&a, &b, 0.1).unwrap();
        assert!((ad[(0, 1)] - 0.1).abs() < 1e-14);
        assert!((bd[(0, 0)] - 0.005).abs() < 1e-14 && (bd[(1, 0)] - 0.1).abs() < 1e-14);
        assert_eq!(c2d_zoh(&a, &b, 0.0).unwrap_err(), LqrError::TimeStep(0.0));
    }
}
