//! Stability margins and step responses of the boom loops as implemented:
//! ZOH plant with the actuator lag, the one-sample computational delay and
//! the discrete PID (rectangular integrator) of [`super::boom_control`].
//! The LQR guarantees (60° / −6 dB..∞) hold only for continuous full-state
//! feedback; they are lost with the lag and the delay, so they are measured
//! here rather than assumed.
//!
//! Margins: the loop is broken at the controller output (actuator command),
//! L(z) = H (zI − F)⁻¹ G, evaluated on the unit circle from 1e-3 rad/s to
//! Nyquist. Step responses run the real [`BoomPlant`] and
//! [`BoomController`] (with channel coupling, limits and feed-forward).

use nalgebra::{Complex, DMatrix};

use super::boom::{BoomConfig, BoomPlant, BoomPose};
use super::boom_control::{BoomController, BoomDesign};
use super::lqr::{self, LqrError, PidGains, SecondOrderChannel};

/// Margins of one loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopMargins {
    /// Smallest gain increase to instability, dB (∞ if none).
    pub gain_margin_db: f64,
    pub phase_crossover_rps: f64,
    /// Smallest phase margin over all gain crossovers, degrees.
    pub phase_margin_deg: f64,
    pub gain_crossover_rps: f64,
    /// Extra delay the loop tolerates, s (PM / ω_c).
    pub delay_margin_s: f64,
    /// Largest closed-loop pole modulus (< 1 means stable).
    pub closed_loop_radius: f64,
}

/// A discrete state-space triple (F, G, H).
type StateSpace = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The discrete open loop (F, G, H) of one channel.
fn open_loop(ch: SecondOrderChannel, g: PidGains, lag_s: f64, dt_s: f64) -> Result<StateSpace, LqrError> {
    let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, ch.a0, ch.a1, ch.b, 0.0, 0.0, -1.0 / lag_s]);
    let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 1.0 / lag_s]);
    let (phi, gamma) = lqr::c2d_zoh(&a, &b, dt_s)?;
    // X = [x, ẋ, δ, q (the delayed command), ξ (∫e)].
    let mut f = DMatrix::zeros(5, 5);
    f.view_mut((0, 0), (3, 3)).copy_from(&phi);
    f.view_mut((0, 3), (3, 1)).copy_from(&gamma);
    f[(4, 0)] = dt_s;
    f[(4, 4)] = 1.0;
    let mut gv = DMatrix::zeros(5, 1);
    gv[(3, 0)] = 1.0;
    let h = DMatrix::from_row_slice(1, 5, &[g.kp, g.kd, 0.0, 0.0, g.ki]);
    Ok((f, gv, h))
}

/// Gain and phase margins of one channel.
pub fn channel_margins(
    ch: SecondOrderChannel,
    g: PidGains,
    lag_s: f64,
    dt_s: f64,
) -> Result<LoopMargins, LqrError> {
    let (f, gv, h) = open_loop(ch, g, lag_s, dt_s)?;
    let closed_loop_radius = lqr::spectral_radius(&(&f - &gv * &h));
    let fc: DMatrix<Complex<f64>> = f.map(|x| Complex::new(x, 0.0));
    let gc: DMatrix<Complex<f64>> = gv.map(|x| Complex::new(x, 0.0));
    let hc: DMatrix<Complex<f64>> = h.map(|x| Complex::new(x, 0.0));
    let eye = DMatrix::<Complex<f64>>::identity(5, 5);
    let nyquist = std::f64::consts::PI / dt_s;
    let n = 20_000;
    let (w0, w1) = (1e-3f64, nyquist * 0.9999);
    let mut pts = Vec::with_capacity(n);
    for i in 0..n {
        let w = w0 * (w1 / w0).powf(i as f64 / (n - 1) as f64);
        let z = Complex::from_polar(1.0, w * dt_s);
        let x = (&eye * z - &fc).lu().solve(&gc).ok_or(LqrError::Singular("zI - F on the unit circle"))?;
        let l = (&hc * x)[(0, 0)];
        pts.push((w, l.norm(), l.arg()));
    }
    // Unwrap the phase along frequency.
    let mut unwrapped = Vec::with_capacity(n);
    let mut offset = 0.0;
    let mut prev = pts[0].2;
    for &(w, mag, ph) in &pts {
        let mut d = ph - prev;
        while d > std::f64::consts::PI {
            offset -= std::f64::consts::TAU;
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            offset += std::f64::consts::TAU;
            d += std::f64::consts::TAU;
        }
        prev = ph;
        unwrapped.push((w, mag, ph + offset));
    }
    let mut pm = f64::INFINITY;
    let mut wc = f64::NAN;
    let mut gm = f64::INFINITY;
    let mut wp = f64::NAN;
    for pair in unwrapped.windows(2) {
        let ((w_a, m_a, p_a), (w_b, m_b, p_b)) = (pair[0], pair[1]);
        if (m_a - 1.0) * (m_b - 1.0) <= 0.0 && m_a != m_b {
            let t = (1.0 - m_a) / (m_b - m_a);
            let ph = p_a + t * (p_b - p_a);
            let margin = (ph.to_degrees() + 180.0).rem_euclid(360.0);
            let margin = if margin > 180.0 { margin - 360.0 } else { margin };
            if margin < pm {
                pm = margin;
                wc = w_a + t * (w_b - w_a);
            }
        }
        // Phase crossings of −180° + k·360°.
        let k_a = ((p_a + std::f64::consts::PI) / std::f64::consts::TAU).floor();
        let k_b = ((p_b + std::f64::consts::PI) / std::f64::consts::TAU).floor();
        if k_a != k_b {
            let target = k_a.max(k_b) * std::f64::consts::TAU - std::f64::consts::PI;
            let t = (target - p_a) / (p_b - p_a);
            let mag = m_a + t * (m_b - m_a);
            let margin_db = -20.0 * mag.log10();
            if margin_db > 0.0 && margin_db < gm {
                gm = margin_db;
                wp = w_a + t * (w_b - w_a);
            }
        }
    }
    Ok(LoopMargins {
        gain_margin_db: gm,
        phase_crossover_rps: wp,
        phase_margin_deg: pm,
        gain_crossover_rps: wc,
        delay_margin_s: pm.to_radians() / wc,
        closed_loop_radius,
    })
}

/// All three channels' margins for a boom config.
pub fn boom_margins(cfg: &BoomConfig, dt_s: f64) -> Result<(BoomDesign, [LoopMargins; 3]), LqrError> {
    let design = BoomDesign::from_config(cfg, dt_s)?;
    let lags = [cfg.actuator_lag_s, cfg.actuator_lag_s, cfg.telescope_lag_s];
    let mut out = [LoopMargins {
        gain_margin_db: 0.0,
        phase_crossover_rps: 0.0,
        phase_margin_deg: 0.0,
        gain_crossover_rps: 0.0,
        delay_margin_s: 0.0,
        closed_loop_radius: 0.0,
    }; 3];
    for i in 0..3 {
        out[i] = channel_margins(design.channels[i], design.gains[i], lags[i], dt_s)?;
    }
    Ok((design, out))
}

/// Figures of one step response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResponse {
    /// Step size (rad or m).
    pub step: f64,
    pub overshoot_pct: f64,
    /// 10 % to 90 % rise time, s.
    pub rise_s: f64,
    /// Last exit from the ±2 % band, s.
    pub settling_s: f64,
    /// |mean of the last second − target| as a fraction of the step.
    pub steady_state_error_pct: f64,
    /// Largest |ruddervator| (rad) or |telescope accel| (m/s²) command.
    pub peak_input: f64,
    /// Largest |coupled response| in the other two channels (rad or m).
    pub peak_cross_coupling: f64,
}

/// Steps channel `channel` (0 elevation, 1 azimuth, 2 telescope) by `step`
/// from the docking trim, in still air, for `duration_s`.
pub fn step_response(
    cfg: &BoomConfig,
    trim: BoomPose,
    airspeed_mps: f64,
    dt_s: f64,
    channel: usize,
    step: f64,
    duration_s: f64,
) -> Result<StepResponse, LqrError> {
    let design = BoomDesign::from_config(cfg, dt_s)?;
    let mut plant = BoomPlant::new(cfg, trim, airspeed_mps, trim);
    let mut ctl = BoomController::new(design, cfg);
    ctl.reset(&plant);
    let mut cmd = trim;
    match channel {
        0 => cmd.elevation_rad += step,
        1 => cmd.azimuth_rad += step,
        _ => cmd.extension_m += step,
    }
    let n = (duration_s / dt_s).round() as usize;
    let mut y = Vec::with_capacity(n);
    let mut peak_input: f64 = 0.0;
    let mut cross: f64 = 0.0;
    let still = nalgebra::Vector3::zeros();
    for _ in 0..n {
        let u = ctl.update(&cmd, &plant);
        peak_input = peak_input.max(if channel == 2 { u[2].abs() } else { u[0].abs().max(u[1].abs()) });
        plant.step(u, &still, dt_s);
        let p = plant.pose();
        let dev = [
            p.elevation_rad - trim.elevation_rad,
            p.azimuth_rad - trim.azimuth_rad,
            p.extension_m - trim.extension_m,
        ];
        y.push(dev[channel]);
        for (k, d) in dev.iter().enumerate() {
            if k != channel {
                cross = cross.max(d.abs());
            }
        }
    }
    let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let t_of = |i: usize| (i + 1) as f64 * dt_s;
    let rise_lo = y.iter().position(|&v| v >= 0.1 * step).map_or(f64::NAN, t_of);
    let rise_hi = y.iter().position(|&v| v >= 0.9 * step).map_or(f64::NAN, t_of);
    let settling = y.iter().rposition(|&v| (v - step).abs() > 0.02 * step.abs()).map_or(0.0, t_of);
    let tail = (1.0 / dt_s).round() as usize;
    let mean_tail = y[n.saturating_sub(tail)..].iter().sum::<f64>() / tail.min(n) as f64;
    Ok(StepResponse {
        step,
        overshoot_pct: ((max - step) / step * 100.0).max(0.0),
        rise_s: rise_hi - rise_lo,
        settling_s: settling,
        steady_state_error_pct: ((mean_tail - step) / step * 100.0).abs(),
        peak_input,
        peak_cross_coupling: cross,
    })
}
