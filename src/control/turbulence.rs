//! Atmospheric turbulence (paper §IV-A, eq. 25-27) and the discrete gust
//! (eq. 28).
//!
//! # Convention: MIL-F-8785C
//! The Dryden spectra here are those of MIL-F-8785C, in spatial frequency
//! Ω (rad/m), one-sided, each integrating to σ² over 0..∞:
//!
//! - Φ_u(Ω) = σ_u² (2 L_u/π) / (1 + (L_u Ω)²)
//! - Φ_v(Ω) = σ_v² (L_v/π) (1 + 3 (L_v Ω)²) / (1 + (L_v Ω)²)²   (Φ_w alike with L_w, σ_w)
//!
//! The paper's eq. (26)-(27) print a factor 2 in front of the v and w
//! spectra; with it they would integrate to 2σ², so the 8785C normalisation
//! is used. MIL-HDBK-1797 writes the v/w forms with 2L and 4(LΩ)²; the two are
//! the same spectra when L_1797 = L_8785C / 2. The trap is to put 8785C's
//! high-altitude L = 1750 ft into the 1797 formula, which doubles the
//! low-frequency level. Here one scale length `scale_length_m` (8785C,
//! 1750 ft = 533.4 m above 2000 ft, isotropic) feeds the 8785C forms only.
//!
//! # Intensities
//! Above 2000 ft, 8785C makes σ_u = σ_v = σ_w and takes σ from the
//! probability-of-exceedance chart (Fig. 7): light = 1e-2, moderate = 1e-3,
//! severe = 1e-5. The table below is that chart as tabulated in JSBSim's
//! `FGWinds.cpp`; at 4000 m linear interpolation gives 1.56 / 2.60 / 6.85 m/s.
//! The low-altitude model (below 2000 ft, driven by the 20-ft wind) is not
//! implemented; configs below 2000 ft with turbulence on are refused.
//!
//! # Discretisation
//! Each axis is the forming filter H(s) of the spectrum driven by continuous
//! white noise of intensity π (R(τ) = π δ(τ), the Dryden normalisation). The
//! filter is discretised exactly: x_{k+1} = Φ x_k + w_k with Φ = e^{A Δt} and
//! w_k ~ N(0, Q_d), Q_d = ∫₀^Δt e^{As} B π Bᵀ e^{Aᵀs} ds (Van Loan). The
//! state starts from its stationary covariance, so the output is stationary
//! with the exact variance and autocovariance at any time step; no forward
//! Euler, and no √(π/Δt) input scaling to get wrong.

use nalgebra::{DMatrix, Matrix2, Vector3};
use serde::Deserialize;

use super::noise::Gaussian;
use crate::validate::{Validate, Validator};

/// Feet to metres (exact, international foot).
pub const M_PER_FT: f64 = 0.3048;

/// 8785C high-altitude scale length, 1750 ft, in metres.
pub const SCALE_LENGTH_HIGH_ALT_M: f64 = 1750.0 * M_PER_FT;

/// Lowest altitude of the 8785C medium/high-altitude model, 2000 ft in metres.
pub const HIGH_ALT_MODEL_MIN_M: f64 = 2000.0 * M_PER_FT;

/// Altitude breakpoints of the exceedance chart, ft (MIL-F-8785C Fig. 7 as
/// tabulated in JSBSim `src/models/atmosphere/FGWinds.cpp`).
const POE_ALT_FT: [f64; 12] =
    [500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0];
/// σ (ft/s) at probability of exceedance 1e-2 ("light").
const POE_LIGHT_FPS: [f64; 12] = [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0];
/// σ (ft/s) at probability of exceedance 1e-3 ("moderate").
const POE_MODERATE_FPS: [f64; 12] = [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0];
/// σ (ft/s) at probability of exceedance 1e-5 ("severe").
const POE_SEVERE_FPS: [f64; 12] = [15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1];

/// Turbulence intensity level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceLevel {
    None,
    Light,
    Moderate,
    Severe,
}

impl TurbulenceLevel {
    /// The name used in config files and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Light => "light",
            Self::Moderate => "moderate",
            Self::Severe => "severe",
        }
    }

    /// Parses a config/CLI name.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "light" => Ok(Self::Light),
            "moderate" => Ok(Self::Moderate),
            "severe" => Ok(Self::Severe),
            _ => Err(format!("{s:?}: expected none, light, moderate or severe")),
        }
    }

    /// Isotropic σ (m/s) at `altitude_m` from the 8785C exceedance chart,
    /// linearly interpolated in altitude (constant below the first breakpoint).
    #[must_use]
    pub fn sigma_mps(self, altitude_m: f64) -> f64 {
        let row = match self {
            Self::None => return 0.0,
            Self::Light => &POE_LIGHT_FPS,
            Self::Moderate => &POE_MODERATE_FPS,
            Self::Severe => &POE_SEVERE_FPS,
        };
        let h_ft = altitude_m / M_PER_FT;
        let fps = if h_ft <= POE_ALT_FT[0] {
            row[0]
        } else if h_ft >= POE_ALT_FT[POE_ALT_FT.len() - 1] {
            row[row.len() - 1]
        } else {
            let i = POE_ALT_FT.windows(2).position(|w| h_ft < w[1]).unwrap_or(POE_ALT_FT.len() - 2);
            let f = (h_ft - POE_ALT_FT[i]) / (POE_ALT_FT[i + 1] - POE_ALT_FT[i]);
            row[i] + f * (row[i + 1] - row[i])
        };
        fps * M_PER_FT
    }
}

/// How the receiver's turbulence relates to the tanker's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldModel {
    /// Taylor's frozen field: the receiver meets the air the tanker flew
    /// through, `separation / airspeed` later (about 0.14 s at 33.5 m, 240 m/s).
    Frozen,
    /// The receiver gets its own independent stream (a pessimistic bound:
    /// at 33.5 m apart and L = 533 m the real fields are highly correlated).
    Independent,
}

/// `[control.turbulence]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceConfig {
    /// Intensity level; `none` switches turbulence off.
    pub level: TurbulenceLevel,
    /// Overrides the exceedance-chart σ (isotropic), m/s. Absent: use the chart.
    #[serde(default)]
    pub sigma_mps: Option<f64>,
    /// 8785C scale length L_u = L_v = L_w, m (1750 ft = 533.4 m above 2000 ft).
    pub scale_length_m: f64,
    /// Frozen field with delay, or independent streams for the receiver.
    pub field: FieldModel,
    /// Seed of the turbulence streams (`sim`; Monte Carlo derives one per run).
    pub seed: u64,
}

impl TurbulenceConfig {
    /// The σ in force at `altitude_m`, m/s.
    #[must_use]
    pub fn sigma_at(&self, altitude_m: f64) -> f64 {
        self.sigma_mps.unwrap_or_else(|| self.level.sigma_mps(altitude_m))
    }
}

impl Validate for TurbulenceConfig {
    fn validate(&self, v: &mut Validator) {
        if let Some(s) = self.sigma_mps {
            v.non_negative("sigma_mps", s);
        }
        v.positive("scale_length_m", self.scale_length_m);
    }
}

/// Shape of the discrete gust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GustShape {
    /// Eq. (28): a (1-cos) rise over d_m to a step of v_wm that then stays.
    Ramp,
    /// A full (1-cos) pulse: up over d_m, back to zero over the next d_m.
    Pulse,
}

/// `[control.gust]`: the discrete (1-cos) gust of eq. (28).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustConfig {
    pub enabled: bool,
    pub shape: GustShape,
    /// When the tanker meets the gust front, s after the start.
    pub start_s: f64,
    /// Build-up length d_m, m.
    pub length_m: f64,
    /// Amplitude v_wm per axis (u along track, v right, w down), m/s.
    pub amplitude_mps: [f64; 3],
}

impl Validate for GustConfig {
    fn validate(&self, v: &mut Validator) {
        v.non_negative("start_s", self.start_s);
        v.positive("length_m", self.length_m);
        for (i, a) in self.amplitude_mps.iter().enumerate() {
            v.check(a.is_finite(), &format!("amplitude_mps[{i}]"), a, "must be finite");
        }
    }
}

/// The discrete gust as a function of time at a point that meets the gust
/// front `delay_s` after the tanker does.
#[derive(Debug, Clone)]
pub struct DiscreteGust {
    shape: GustShape,
    start_s: f64,
    length_m: f64,
    amplitude_mps: Vector3<f64>,
    airspeed_mps: f64,
}

impl DiscreteGust {
    #[must_use]
    pub fn new(cfg: &GustConfig, airspeed_mps: f64) -> Option<Self> {
        cfg.enabled.then(|| Self {
            shape: cfg.shape,
            start_s: cfg.start_s,
            length_m: cfg.length_m,
            amplitude_mps: Vector3::from(cfg.amplitude_mps),
            airspeed_mps,
        })
    }

    /// Gust velocity (u, v, w), m/s, at time `t_s` for a point `delay_s` behind.
    #[must_use]
    pub fn velocity_mps(&self, t_s: f64, delay_s: f64) -> Vector3<f64> {
        let x_m = self.airspeed_mps * (t_s - delay_s - self.start_s);
        self.amplitude_mps * gust_shape(self.shape, x_m, self.length_m)
    }
}

/// The normalised gust profile at distance `x_m` flown into the gust:
/// eq. (28) for the ramp, (1-cos) up and down over 2 d_m for the pulse.
#[must_use]
pub fn gust_shape(shape: GustShape, x_m: f64, d_m: f64) -> f64 {
    use std::f64::consts::PI;
    match shape {
        GustShape::Ramp if x_m < 0.0 => 0.0,
        GustShape::Ramp if x_m <= d_m => 0.5 * (1.0 - (PI * x_m / d_m).cos()),
        GustShape::Ramp => 1.0,
        GustShape::Pulse if (0.0..=2.0 * d_m).contains(&x_m) => 0.5 * (1.0 - (PI * x_m / d_m).cos()),
        GustShape::Pulse => 0.0,
    }
}

/// Which Dryden component an axis carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// Longitudinal (first-order spectrum).
    U,
    /// Lateral or vertical (second-order spectrum with the √3 zero).
    VW,
}

/// Analytic one-sided 8785C spectrum in spatial frequency, (m/s)² per rad/m.
#[must_use]
pub fn spectrum_spatial(component: Component, sigma_mps: f64, l_m: f64, omega_rad_per_m: f64) -> f64 {
    use std::f64::consts::PI;
    let lo2 = (l_m * omega_rad_per_m).powi(2);
    match component {
        Component::U => sigma_mps.powi(2) * 2.0 * l_m / PI / (1.0 + lo2),
        Component::VW => sigma_mps.powi(2) * l_m / PI * (1.0 + 3.0 * lo2) / (1.0 + lo2).powi(2),
    }
}

/// The same spectrum as a one-sided PSD over temporal frequency in Hz, as
/// a Welch estimate reports it: P(f) = 2π Φ(2π f / V) / V, (m/s)²/Hz.
#[must_use]
pub fn psd_hz(component: Component, sigma_mps: f64, l_m: f64, airspeed_mps: f64, f_hz: f64) -> f64 {
    let omega = std::f64::consts::TAU * f_hz / airspeed_mps;
    std::f64::consts::TAU * spectrum_spatial(component, sigma_mps, l_m, omega) / airspeed_mps
}

/// One axis's forming filter, discretised exactly. At most two states; the
/// stepping uses plain arrays so it stays cheap in debug builds too.
#[derive(Debug, Clone)]
struct Axis {
    n: usize,
    phi: [[f64; 2]; 2],
    /// Lower Cholesky factor of Q_d.
    lq: [[f64; 2]; 2],
    c: [f64; 2],
    x: [f64; 2],
}

/// Errors building a turbulence generator.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TurbulenceError {
    #[error("time step {0} s: must be a finite number > 0")]
    TimeStep(f64),
    #[error("airspeed {0} m/s: must be a finite number > 0")]
    Airspeed(f64),
    #[error("axis {axis}: {what} {value}: must be a finite number {rule}")]
    Parameter { axis: usize, what: &'static str, value: f64, rule: &'static str },
}

impl Axis {
    /// Continuous state space (A, B, C) of H(s) for white noise input.
    fn continuous(
        component: Component,
        sigma: f64,
        l_m: f64,
        v: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>, [f64; 2]) {
        use std::f64::consts::PI;
        let tau = l_m / v;
        match component {
            // H_u = σ √(2L/(πV)) / (1 + τ s): ẋ = -x/τ + n, y = (σ √(2L/(πV))/τ) x.
            Component::U => (
                DMatrix::from_element(1, 1, -1.0 / tau),
                DMatrix::from_element(1, 1, 1.0),
                [sigma * (2.0 * l_m / (PI * v)).sqrt() / tau, 0.0],
            ),
            // H_v = σ √(L/(πV)) (1 + √3 τ s) / (1 + τ s)², controllable canonical form.
            Component::VW => {
                let k = sigma * (l_m / (PI * v)).sqrt() / (tau * tau);
                (
                    DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0 / (tau * tau), -2.0 / tau]),
                    DMatrix::from_column_slice(2, 1, &[0.0, 1.0]),
                    [k, k * 3f64.sqrt() * tau],
                )
            }
        }
    }

    fn new(component: Component, sigma: f64, l_m: f64, v: f64, dt: f64, g: &mut Gaussian) -> Self {
        let (a, b, c) = Self::continuous(component, sigma, l_m, v);
        let n = a.nrows();
        let q = &b * b.transpose() * std::f64::consts::PI;
        let (phi, qd) = van_loan(&a, &q, dt);
        let p = stationary_covariance(&a, &q);
        let lq = cholesky2(&qd);
        let lp = cholesky2(&p);
        let mut axis = Self { n, phi: to2(&phi), lq, c, x: [0.0; 2] };
        // Start in the stationary distribution: no warm-up transient.
        let z = [g.standard(), if n == 2 { g.standard() } else { 0.0 }];
        axis.x = mul_lower(&lp, z);
        axis
    }

    fn output(&self) -> f64 {
        self.c[0] * self.x[0] + self.c[1] * self.x[1]
    }

    fn advance(&mut self, g: &mut Gaussian) {
        let z = [g.standard(), if self.n == 2 { g.standard() } else { 0.0 }];
        let w = mul_lower(&self.lq, z);
        let x = self.x;
        self.x = [
            self.phi[0][0] * x[0] + self.phi[0][1] * x[1] + w[0],
            self.phi[1][0] * x[0] + self.phi[1][1] * x[1] + w[1],
        ];
    }
}

/// Φ = e^{AΔt} and Q_d = ∫₀^Δt e^{As} Q e^{Aᵀs} ds by Van Loan's method:
/// exp([[-A, Q], [0, Aᵀ]] Δt) = [[·, F12], [0, F22]], Φ = F22ᵀ, Q_d = Φ F12.
fn van_loan(a: &DMatrix<f64>, q: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(-a * dt));
    m.view_mut((0, n), (n, n)).copy_from(&(q * dt));
    m.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * dt));
    let e = m.exp();
    let phi = e.view((n, n), (n, n)).transpose();
    let qd = &phi * e.view((0, n), (n, n));
    // Symmetrise against round-off before the Cholesky factorisation.
    let qd = (&qd + qd.transpose()) * 0.5;
    (phi, qd)
}

/// Solves A P + P Aᵀ + Q = 0 (Kronecker form; n ≤ 2 here).
fn stationary_covariance(a: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let k = eye.kronecker(a) + a.kronecker(&eye);
    let rhs = -DMatrix::from_column_slice(n * n, 1, q.as_slice());
    let vec_p = k.lu().solve(&rhs).unwrap_or_else(|| DMatrix::zeros(n * n, 1));
    let p = DMatrix::from_column_slice(n, n, vec_p.as_slice());
    (&p + p.transpose()) * 0.5
}

fn to2(m: &DMatrix<f64>) -> [[f64; 2]; 2] {
    let mut out = [[0.0; 2]; 2];
    for (i, row) in out.iter_mut().enumerate().take(m.nrows()) {
        for (j, v) in row.iter_mut().enumerate().take(m.ncols()) {
            *v = m[(i, j)];
        }
    }
    out
}

/// Lower Cholesky factor of a 1x1 or 2x2 positive semi-definite matrix.
fn cholesky2(m: &DMatrix<f64>) -> [[f64; 2]; 2] {
    if m.nrows() == 1 {
        return [[m[(0, 0)].max(0.0).sqrt(), 0.0], [0.0, 0.0]];
    }
    let mm = Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
    let l11 = mm[(0, 0)].max(0.0).sqrt();
    let l21 = if l11 > 0.0 { mm[(1, 0)] / l11 } else { 0.0 };
    let l22 = (mm[(1, 1)] - l21 * l21).max(0.0).sqrt();
    [[l11, 0.0], [l21, l22]]
}

fn mul_lower(l: &[[f64; 2]; 2], z: [f64; 2]) -> [f64; 2] {
    [l[0][0] * z[0], l[1][0] * z[0] + l[1][1] * z[1]]
}

/// Per-axis Dryden parameters (u along track, v right, w down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    pub sigma_mps: [f64; 3],
    pub scale_length_m: [f64; 3],
    pub airspeed_mps: f64,
}

impl DrydenParams {
    /// Isotropic 8785C parameters above 2000 ft.
    #[must_use]
    pub fn isotropic(sigma_mps: f64, scale_length_m: f64, airspeed_mps: f64) -> Self {
        Self { sigma_mps: [sigma_mps; 3], scale_length_m: [scale_length_m; 3], airspeed_mps }
    }
}

/// A three-axis Dryden turbulence generator: call [`Dryden::next_mps`] once
/// per time step.
#[derive(Debug, Clone)]
pub struct Dryden {
    axes: [Axis; 3],
    noise: Gaussian,
}

impl Dryden {
    /// Builds a generator for steps of `dt_s`, seeded by `seed`.
    pub fn new(params: &DrydenParams, dt_s: f64, seed: u64) -> Result<Self, TurbulenceError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(TurbulenceError::TimeStep(dt_s));
        }
        let v = params.airspeed_mps;
        if !(v.is_finite() && v > 0.0) {
            return Err(TurbulenceError::Airspeed(v));
        }
        for axis in 0..3 {
            let s = params.sigma_mps[axis];
            if !(s.is_finite() && s >= 0.0) {
                return Err(TurbulenceError::Parameter { axis, what: "sigma", value: s, rule: ">= 0" });
            }
            let l = params.scale_length_m[axis];
            if !(l.is_finite() && l > 0.0) {
                return Err(TurbulenceError::Parameter { axis, what: "scale length", value: l, rule: "> 0" });
            }
        }
        let mut noise = Gaussian::new(seed);
        let comps = [Component::U, Component::VW, Component::VW];
        let axes = std::array::from_fn(|i| {
            Axis::new(comps[i], params.sigma_mps[i], params.scale_length_m[i], v, dt_s, &mut noise)
        });
        Ok(Self { axes, noise })
    }

    /// The turbulence velocity (u, v, w) for this step, m/s; then advances.
    pub fn next_mps(&mut self) -> Vector3<f64> {
        let out = Vector3::new(self.axes[0].output(), self.axes[1].output(), self.axes[2].output());
        for axis in &mut self.axes {
            axis.advance(&mut self.noise);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exceedance_sigmas_at_4000_m_match_the_reference_interpolation() {
        // docs/control-constants.md: 1.56 / 2.60 / 6.85 m/s at 13,123 ft.
        assert!((TurbulenceLevel::Light.sigma_mps(4000.0) - 1.5625).abs() < 2e-3);
        assert!((TurbulenceLevel::Moderate.sigma_mps(4000.0) - 2.599).abs() < 2e-3);
        assert!((TurbulenceLevel::Severe.sigma_mps(4000.0) - 6.852).abs() < 2e-3);
        assert_eq!(TurbulenceLevel::None.sigma_mps(4000.0), 0.0);
    }

    #[test]
    fn spectra_integrate_to_sigma_squared() {
        for comp in [Component::U, Component::VW] {
            // ∫ Φ dΩ over a log grid wide enough for a 1/Ω² tail to vanish.
            let (lo, hi, n) = (1e-7f64, 1e3f64, 200_000);
            let r = (hi / lo).powf(1.0 / n as f64);
            let mut sum = 0.0;
            let mut om = lo;
            for _ in 0..n {
                let om2 = om * r;
                sum += 0.5
                    * (spectrum_spatial(comp, 2.0, 533.4, om) + spectrum_spatial(comp, 2.0, 533.4, om2))
                    * (om2 - om);
                om = om2;
            }
            assert!((sum / 4.0 - 1.0).abs() < 2e-3, "{comp:?}: {sum}");
        }
    }

    #[test]
    fn gust_shapes_follow_eq_28() {
        assert_eq!(gust_shape(GustShape::Ramp, -1.0, 120.0), 0.0);
        assert!((gust_shape(GustShape::Ramp, 60.0, 120.0) - 0.5).abs() < 1e-12);
        assert_eq!(gust_shape(GustShape::Ramp, 500.0, 120.0), 1.0);
        assert!((gust_shape(GustShape::Pulse, 120.0, 120.0) - 1.0).abs() < 1e-12);
        assert!(gust_shape(GustShape::Pulse, 240.0, 120.0).abs() < 1e-12);
        assert_eq!(gust_shape(GustShape::Pulse, 241.0, 120.0), 0.0);
    }

    #[test]
    fn bad_parameters_are_refused() {
        let p = DrydenParams::isotropic(1.0, 533.4, 240.0);
        assert_eq!(Dryden::new(&p, 0.0, 1).unwrap_err(), TurbulenceError::TimeStep(0.0));
        let neg = DrydenParams::isotropic(-1.0, 533.4, 240.0);
        assert!(matches!(Dryden::new(&neg, 0.01, 1), Err(TurbulenceError::Parameter { axis: 0, .. })));
    }
}
