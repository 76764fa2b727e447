//! The boom controller of paper §IV-C (Fig. 2): three independent PID
//! channels (elevation, azimuth, telescope) whose gains come from a discrete
//! LQR design on each channel's integral-augmented model ([`super::lqr`]).
//!
//! Each channel runs at the world step `dt_s` and, like a real flight
//! computer, applies its output one sample after it computed it (the margins
//! in [`super::margins`] include that delay and the actuator lag). Beyond
//! the PID, a static feed-forward cancels the aerodynamic spring at the
//! commanded angle (u_ff = −a0 x_cmd / b), which leaves the loop itself
//! untouched; the integrators stop while an actuator is saturated
//! (conditional integration, so no wind-up). The command passes a
//! first-order prefilter (`command_filter_s`) first: a PID on the raw step
//! overshoots through its integrator, and the prefilter keeps the error, and
//! so the integral, small without touching the loop (its margins). On the
//! two angle channels the derivative acts on θ̇ − ṙ_f, the rate of the
//! filtered command, so a moving receptacle is tracked without the rate lag
//! of a derivative on the measurement alone; the telescope keeps the
//! derivative on its measured rate (its command ramps slowly while docking,
//! and a rate kick would saturate its actuator).

use super::boom::{BoomConfig, BoomPlant, BoomPose};
use super::lqr::{self, BrysonWeights, LqrError, PidGains, SecondOrderChannel};

/// The channels' design models and gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoomDesign {
    /// Elevation, azimuth, telescope.
    pub channels: [SecondOrderChannel; 3],
    pub gains: [PidGains; 3],
    pub dt_s: f64,
}

impl BoomDesign {
    /// Runs the three LQR designs for the configured boom.
    pub fn from_config(cfg: &BoomConfig, dt_s: f64) -> Result<Self, LqrError> {
        let (bt, bp) = cfg.channel_input_gains();
        let channels = [
            SecondOrderChannel { a0: cfg.a21_per_s2, a1: cfg.a22_per_s, b: bt },
            SecondOrderChannel { a0: cfg.a43_per_s2, a1: cfg.a44_per_s, b: bp },
            SecondOrderChannel { a0: 0.0, a1: 0.0, b: 1.0 },
        ];
        let deg = |w: &super::boom::AngleWeightsConfig| BrysonWeights {
            int_error_max: w.int_error_max_deg_s.to_radians(),
            error_max: w.error_max_deg.to_radians(),
            rate_max: w.rate_max_deg_per_s.to_radians(),
            input_max: w.input_max_deg.to_radians(),
        };
        let t = &cfg.lqr.telescope;
        let weights = [
            deg(&cfg.lqr.elevation),
            deg(&cfg.lqr.azimuth),
            BrysonWeights {
                int_error_max: t.int_error_max_m_s,
                error_max: t.error_max_m,
                rate_max: t.rate_max_mps,
                input_max: t.input_max_mps2,
            },
        ];
        let mut gains = [PidGains { ki: 0.0, kp: 0.0, kd: 0.0 }; 3];
        for i in 0..3 {
            gains[i] = lqr::design_pid(channels[i], weights[i], dt_s)?;
        }
        Ok(Self { channels, gains, dt_s })
    }
}

/// The running controller.
#[derive(Debug, Clone)]
pub struct BoomController {
    design: BoomDesign,
    /// Inverse of the 2x2 ruddervator input matrix [[B21, B22], [B41, B42]].
    mix_inv: [[f64; 2]; 2],
    integral: [f64; 3],
    /// The output computed last step, applied this step.
    pending: [f64; 3],
    /// Prefiltered command (absolute), per channel.
    filtered: Option<[f64; 3]>,
    /// Prefilter blend per step, 1 − e^{−Δt/τ}.
    filter_gain: f64,
}

impl BoomController {
    #[must_use]
    pub fn new(design: BoomDesign, cfg: &BoomConfig) -> Self {
        let (a, b, c, d) = (cfg.b21_per_s2, cfg.b22_per_s2, cfg.b41_per_s2, cfg.b42_per_s2);
        let det = a * d - b * c;
        let mix_inv = [[d / det, -b / det], [-c / det, a / det]];
        let filter_gain =
            if cfg.command_filter_s > 0.0 { 1.0 - (-design.dt_s / cfg.command_filter_s).exp() } else { 1.0 };
        Self { design, mix_inv, integral: [0.0; 3], pending: [0.0; 3], filtered: None, filter_gain }
    }

    #[must_use]
    pub fn design(&self) -> &BoomDesign {
        &self.design
    }

    /// Starts from a plant at rest: the pending output holds it there.
    pub fn reset(&mut self, plant: &BoomPlant) {
        self.integral = [0.0; 3];
        self.pending = plant.state.actuator;
        let p = plant.pose();
        self.filtered = Some([p.elevation_rad, p.azimuth_rad, p.extension_m]);
    }

    /// Computes the next output for the absolute command `cmd` and returns
    /// the one to apply now (computed the step before).
    pub fn update(&mut self, cmd: &BoomPose, plant: &BoomPlant) -> [f64; 3] {
        let raw_cmd = [cmd.elevation_rad, cmd.azimuth_rad, cmd.extension_m];
        let f = self.filtered.get_or_insert(raw_cmd);
        let mut ref_rate = [0.0; 3];
        for i in 0..3 {
            let step = self.filter_gain * (raw_cmd[i] - f[i]);
            f[i] += step;
            // Reference-rate feed-through on the angle channels only (module doc).
            ref_rate[i] = if i < 2 { step / self.design.dt_s } else { 0.0 };
        }
        let cmd = &BoomPose { elevation_rad: f[0], azimuth_rad: f[1], extension_m: f[2] };
        let trim = plant.trim();
        let pose = plant.pose();
        let rates = plant.rates();
        let err = [
            pose.elevation_rad - cmd.elevation_rad,
            pose.azimuth_rad - cmd.azimuth_rad,
            pose.extension_m - cmd.extension_m,
        ];
        let cmd_dev = [
            cmd.elevation_rad - trim.elevation_rad,
            cmd.azimuth_rad - trim.azimuth_rad,
            cmd.extension_m - trim.extension_m,
        ];
        let rate = [rates.elevation_rad, rates.azimuth_rad, rates.extension_m];
        let mut u = [0.0; 3];
        for i in 0..3 {
            let ch = &self.design.channels[i];
            let g = &self.design.gains[i];
            let ff = -ch.a0 * cmd_dev[i] / ch.b;
            u[i] = ff - (g.ki * self.integral[i] + g.kp * err[i] + g.kd * (rate[i] - ref_rate[i]));
        }
        let (bt, bp) = (self.design.channels[0].b, self.design.channels[1].b);
        let (rt, rp) = (bt * u[0], bp * u[1]);
        let raw = [
            self.mix_inv[0][0] * rt + self.mix_inv[0][1] * rp,
            self.mix_inv[1][0] * rt + self.mix_inv[1][1] * rp,
            u[2],
        ];
        let limited = plant.limit_command(raw);
        let angles_saturated = limited[0] != raw[0] || limited[1] != raw[1];
        let dt = self.design.dt_s;
        if !angles_saturated {
            self.integral[0] += dt * err[0];
            self.integral[1] += dt * err[1];
        }
        if limited[2] == raw[2] {
            self.integral[2] += dt * err[2];
        }
        std::mem::replace(&mut self.pending, limited)
    }
}
