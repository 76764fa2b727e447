//! The flying boom: its geometry, the KC-135 envelope, and the linear model
//! of paper eq. (34) with actuators.
//!
//! # Frames and angles
//! Tanker frame: x forward, y right, z down, origin at the tanker reference
//! point. The boom hinges at `pivot_in_tanker_m`; elevation θ is the angle
//! below the horizontal, azimuth ψ positive to the right, and the boom's
//! length is l1 + d (retracted length plus telescope extension). The tip is
//!
//!   tip = pivot + (l1 + d) (−cos θ cos ψ, cos θ sin ψ, sin θ).
//!
//! The inverse, from a target Δ = target − pivot, is eq. (35)-(37):
//! θ_m = asin(Δz/|Δ|), ψ_m = atan2(Δy, −Δx) (atan2, not atan, so the
//! quadrant is right), d_m = |Δ| − l1.
//!
//! # Eq. (34)
//! State x = [θ, θ̇, ψ, ψ̇, d, ḋ] as deviations from the trim (θ0, 0, d0) at
//! the docking point, inputs δ1, δ2 (the two ruddervators, rad) and δd
//! (telescope acceleration, m/s²), disturbances w_g, v_g (m/s):
//!
//!   θ̈ = A21 θ + A22 θ̇ + A25 d + B21 δ1 + B22 δ2 + (H21/V) w_g
//!   ψ̈ = A41 θ + A43 ψ + A44 ψ̇ + B41 δ1 + B42 δ2 − (H42/V) v_g
//!   d̈ = δd
//!
//! A22 and A44 (aerodynamic damping) are not in the paper's matrix, which
//! has zeros there; they are kept as parameters (0 reproduces the paper).
//! Every coefficient is an order-of-magnitude assumption from assumed boom
//! geometry (`docs/control-constants.md`): the paper gives the symbolic
//! form only. The actuators are first-order lags with rate and position
//! limits; the telescope has a speed limit and its stroke.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// `[control.boom.envelope]`: the contact/disconnect envelope.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeConfig {
    pub elevation_min_deg: f64,
    pub elevation_max_deg: f64,
    /// Azimuth limit either side, degrees.
    pub azimuth_limit_deg: f64,
    pub extension_min_m: f64,
    pub extension_max_m: f64,
}

/// `[control.boom.lqr.elevation]` and `.azimuth`: Bryson's-rule maxima of
/// an angle channel, whose input is the ruddervators' deflection.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleWeightsConfig {
    /// Largest acceptable integral of the error, deg·s.
    pub int_error_max_deg_s: f64,
    /// Largest acceptable error, deg.
    pub error_max_deg: f64,
    /// Largest acceptable rate, deg/s.
    pub rate_max_deg_per_s: f64,
    /// Largest acceptable ruddervator deflection, deg.
    pub input_max_deg: f64,
}

/// `[control.boom.lqr.telescope]`: Bryson's-rule maxima of the telescope,
/// whose input is its acceleration.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelescopeWeightsConfig {
    /// Largest acceptable integral of the error, m·s.
    pub int_error_max_m_s: f64,
    /// Largest acceptable error, m.
    pub error_max_m: f64,
    /// Largest acceptable rate, m/s.
    pub rate_max_mps: f64,
    /// Largest acceptable acceleration, m/s².
    pub input_max_mps2: f64,
}

/// `[control.boom.lqr]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrConfig {
    pub elevation: AngleWeightsConfig,
    pub azimuth: AngleWeightsConfig,
    pub telescope: TelescopeWeightsConfig,
}

/// `[control.boom]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoomConfig {
    /// Boom hinge in the tanker frame, m [assumption: about 17 m aft, 1.9 m below].
    pub pivot_in_tanker_m: [f64; 3],
    /// l1, the retracted length: 28 ft = 8.53 m (AMC Museum, KC-135 boom).
    pub retracted_length_m: f64,
    /// Telescope stroke: 48 ft − 28 ft = 6.1 m (AMC Museum).
    pub stroke_m: f64,
    pub a21_per_s2: f64,
    pub a22_per_s: f64,
    pub a25_per_s2_m: f64,
    pub a41_per_s2: f64,
    pub a43_per_s2: f64,
    pub a44_per_s: f64,
    pub b21_per_s2: f64,
    pub b22_per_s2: f64,
    pub b41_per_s2: f64,
    pub b42_per_s2: f64,
    /// H21 of eq. (34), s⁻²: θ̈ gets H21 · w_g / V.
    pub h21_per_s2: f64,
    /// H42 of eq. (34), s⁻²: ψ̈ gets −H42 · v_g / V.
    pub h42_per_s2: f64,
    /// Ruddervator actuator time constant, s.
    pub actuator_lag_s: f64,
    /// Telescope actuator time constant, s.
    pub telescope_lag_s: f64,
    pub ruddervator_limit_deg: f64,
    pub ruddervator_rate_limit_dps: f64,
    pub telescope_accel_limit_mps2: f64,
    pub telescope_speed_limit_mps: f64,
    /// Time constant of the first-order command prefilter of the controller
    /// (two-degree-of-freedom PID: the loop's margins are unchanged), s.
    pub command_filter_s: f64,
    pub envelope: EnvelopeConfig,
    pub lqr: LqrConfig,
}

impl Validate for BoomConfig {
    fn validate(&self, v: &mut Validator) {
        for (i, p) in self.pivot_in_tanker_m.iter().enumerate() {
            v.check(p.is_finite(), &format!("pivot_in_tanker_m[{i}]"), p, "must be finite");
        }
        v.positive("retracted_length_m", self.retracted_length_m);
        v.positive("stroke_m", self.stroke_m);
        for (k, x) in [
            ("a21_per_s2", self.a21_per_s2),
            ("a22_per_s", self.a22_per_s),
            ("a25_per_s2_m", self.a25_per_s2_m),
            ("a41_per_s2", self.a41_per_s2),
            ("a43_per_s2", self.a43_per_s2),
            ("a44_per_s", self.a44_per_s),
            ("h21_per_s2", self.h21_per_s2),
            ("h42_per_s2", self.h42_per_s2),
        ] {
            v.check(x.is_finite(), k, x, "must be finite");
        }
        let (bt, bp) = self.channel_input_gains();
        v.check(bt.is_finite() && bt.abs() > 1e-9, "b21_per_s2", self.b21_per_s2, "b21 + b22 must not be 0");
        v.check(bp.is_finite() && bp.abs() > 1e-9, "b41_per_s2", self.b41_per_s2, "b41 - b42 must not be 0");
        v.positive("actuator_lag_s", self.actuator_lag_s);
        v.positive("telescope_lag_s", self.telescope_lag_s);
        v.in_range("ruddervator_limit_deg", self.ruddervator_limit_deg, 0.1, 45.0);
        v.positive("ruddervator_rate_limit_dps", self.ruddervator_rate_limit_dps);
        v.positive("telescope_accel_limit_mps2", self.telescope_accel_limit_mps2);
        v.positive("telescope_speed_limit_mps", self.telescope_speed_limit_mps);
        v.non_negative("command_filter_s", self.command_filter_s);
        v.section("envelope", |v| {
            let e = &self.envelope;
            v.in_range("elevation_min_deg", e.elevation_min_deg, 0.0, 90.0);
            v.in_range("elevation_max_deg", e.elevation_max_deg, 0.0, 90.0);
            v.check(
                e.elevation_min_deg < e.elevation_max_deg,
                "elevation_max_deg",
                e.elevation_max_deg,
                "must exceed elevation_min_deg",
            );
            v.in_range("azimuth_limit_deg", e.azimuth_limit_deg, 0.0, 60.0);
            v.non_negative("extension_min_m", e.extension_min_m);
            v.check(
                e.extension_min_m < e.extension_max_m && e.extension_max_m <= self.stroke_m,
                "extension_max_m",
                e.extension_max_m,
                "must exceed extension_min_m and not exceed stroke_m",
            );
        });
        v.section("lqr", |v| {
            for (name, c) in [("elevation", &self.lqr.elevation), ("azimuth", &self.lqr.azimuth)] {
                v.section(name, |v| {
                    v.positive("int_error_max_deg_s", c.int_error_max_deg_s);
                    v.positive("error_max_deg", c.error_max_deg);
                    v.positive("rate_max_deg_per_s", c.rate_max_deg_per_s);
                    v.positive("input_max_deg", c.input_max_deg);
                });
            }
            let t = &self.lqr.telescope;
            v.section("telescope", |v| {
                v.positive("int_error_max_m_s", t.int_error_max_m_s);
                v.positive("error_max_m", t.error_max_m);
                v.positive("rate_max_mps", t.rate_max_mps);
                v.positive("input_max_mps2", t.input_max_mps2);
            });
        });
    }
}

impl BoomConfig {
    /// θ̈ per rad of symmetric deflection (δ1 = δ2 = u_θ) and ψ̈ per rad of
    /// differential deflection (δ1 = −δ2 = u_ψ).
    #[must_use]
    pub fn channel_input_gains(&self) -> (f64, f64) {
        (self.b21_per_s2 + self.b22_per_s2, self.b41_per_s2 - self.b42_per_s2)
    }

    #[must_use]
    pub fn geometry(&self) -> BoomGeometry {
        BoomGeometry { pivot_m: Vector3::from(self.pivot_in_tanker_m), l1_m: self.retracted_length_m }
    }

    #[must_use]
    pub fn envelope(&self) -> Envelope {
        let e = &self.envelope;
        Envelope {
            elevation_min_rad: e.elevation_min_deg.to_radians(),
            elevation_max_rad: e.elevation_max_deg.to_radians(),
            azimuth_limit_rad: e.azimuth_limit_deg.to_radians(),
            extension_min_m: e.extension_min_m,
            extension_max_m: e.extension_max_m,
        }
    }
}

/// Boom attitude and extension in absolute terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoomPose {
    pub elevation_rad: f64,
    pub azimuth_rad: f64,
    pub extension_m: f64,
}

/// Where the boom hinges and how long it is retracted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoomGeometry {
    pub pivot_m: Vector3<f64>,
    pub l1_m: f64,
}

impl BoomGeometry {
    /// Unit vector from the pivot along the boom.
    #[must_use]
    pub fn axis(elevation_rad: f64, azimuth_rad: f64) -> Vector3<f64> {
        let (st, ct) = elevation_rad.sin_cos();
        let (sp, cp) = azimuth_rad.sin_cos();
        Vector3::new(-ct * cp, ct * sp, st)
    }

    /// Tip position in the tanker frame.
    #[must_use]
    pub fn tip_m(&self, pose: &BoomPose) -> Vector3<f64> {
        self.pivot_m + (self.l1_m + pose.extension_m) * Self::axis(pose.elevation_rad, pose.azimuth_rad)
    }

    /// Eq. (35)-(37): the pose whose tip reaches `target_m` (tanker frame).
    /// The extension may come out negative (target inside l1).
    #[must_use]
    pub fn pose_to_reach(&self, target_m: &Vector3<f64>) -> BoomPose {
        let d = target_m - self.pivot_m;
        let r = d.norm().max(1e-9);
        BoomPose {
            elevation_rad: (d.z / r).clamp(-1.0, 1.0).asin(),
            azimuth_rad: d.y.atan2(-d.x),
            extension_m: r - self.l1_m,
        }
    }
}

/// The contact envelope: leaving it while in contact disconnects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    pub elevation_min_rad: f64,
    pub elevation_max_rad: f64,
    pub azimuth_limit_rad: f64,
    pub extension_min_m: f64,
    pub extension_max_m: f64,
}

impl Envelope {
    #[must_use]
    pub fn contains(&self, p: &BoomPose) -> bool {
        (self.elevation_min_rad..=self.elevation_max_rad).contains(&p.elevation_rad)
            && p.azimuth_rad.abs() <= self.azimuth_limit_rad
            && (self.extension_min_m..=self.extension_max_m).contains(&p.extension_m)
    }

    /// Which limit `p` violates, for logs; `None` inside.
    #[must_use]
    pub fn violation(&self, p: &BoomPose) -> Option<&'static str> {
        if p.elevation_rad < self.elevation_min_rad {
            Some("elevation below minimum")
        } else if p.elevation_rad > self.elevation_max_rad {
            Some("elevation above maximum")
        } else if p.azimuth_rad.abs() > self.azimuth_limit_rad {
            Some("azimuth beyond limit")
        } else if p.extension_m < self.extension_min_m {
            Some("extension below minimum")
        } else if p.extension_m > self.extension_max_m {
            Some("extension beyond maximum")
        } else {
            None
        }
    }

    /// Clamps the angles into the envelope (the extension is left alone).
    #[must_use]
    pub fn clamp_angles(&self, p: &BoomPose) -> BoomPose {
        BoomPose {
            elevation_rad: p.elevation_rad.clamp(self.elevation_min_rad, self.elevation_max_rad),
            azimuth_rad: p.azimuth_rad.clamp(-self.azimuth_limit_rad, self.azimuth_limit_rad),
            extension_m: p.extension_m,
        }
    }
}

/// The boom's dynamic state: eq. (34) states as deviations from the trim,
/// plus the three actuator states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoomPlantState {
    /// [θ, θ̇, ψ, ψ̇, d, ḋ] deviations from the trim.
    pub x: [f64; 6],
    /// Achieved [δ1, δ2, δd].
    pub actuator: [f64; 3],
}

/// Eq. (34) with actuators, about a trim pose.
#[derive(Debug, Clone)]
pub struct BoomPlant {
    cfg: BoomConfig,
    trim: BoomPose,
    airspeed_mps: f64,
    pub state: BoomPlantState,
}

impl BoomPlant {
    /// A boom at rest at `pose`, linearised about `trim` (the docking pose).
    #[must_use]
    pub fn new(cfg: &BoomConfig, trim: BoomPose, airspeed_mps: f64, pose: BoomPose) -> Self {
        let mut plant = Self {
            cfg: cfg.clone(),
            trim,
            airspeed_mps,
            state: BoomPlantState { x: [0.0; 6], actuator: [0.0; 3] },
        };
        plant.set_pose(&pose, &BoomPose::default());
        plant.state.actuator = plant.hold_inputs();
        plant
    }

    #[must_use]
    pub fn trim(&self) -> BoomPose {
        self.trim
    }

    /// The absolute pose.
    #[must_use]
    pub fn pose(&self) -> BoomPose {
        BoomPose {
            elevation_rad: self.trim.elevation_rad + self.state.x[0],
            azimuth_rad: self.trim.azimuth_rad + self.state.x[2],
            extension_m: self.trim.extension_m + self.state.x[4],
        }
    }

    /// Rates (θ̇, ψ̇, ḋ).
    #[must_use]
    pub fn rates(&self) -> BoomPose {
        BoomPose {
            elevation_rad: self.state.x[1],
            azimuth_rad: self.state.x[3],
            extension_m: self.state.x[5],
        }
    }

    /// Places the boom kinematically (used while latched in the receptacle).
    pub fn set_pose(&mut self, pose: &BoomPose, rates: &BoomPose) {
        self.state.x = [
            pose.elevation_rad - self.trim.elevation_rad,
            rates.elevation_rad,
            pose.azimuth_rad - self.trim.azimuth_rad,
            rates.azimuth_rad,
            pose.extension_m - self.trim.extension_m,
            rates.extension_m,
        ];
    }

    /// The ruddervator deflections that hold the current pose in still air.
    fn hold_inputs(&self) -> [f64; 3] {
        let c = &self.cfg;
        let x = &self.state.x;
        let (bt, bp) = c.channel_input_gains();
        let u_t = -(c.a21_per_s2 * x[0] + c.a25_per_s2_m * x[4]) / bt;
        let u_p = -(c.a41_per_s2 * x[0] + c.a43_per_s2 * x[2]) / bp;
        [u_t + u_p, u_t - u_p, 0.0]
    }

    fn derivative(
        &self,
        x: &[f64; 6],
        act: &[f64; 3],
        cmd: &[f64; 3],
        wind: &Vector3<f64>,
    ) -> ([f64; 6], [f64; 3]) {
        let c = &self.cfg;
        let v = self.airspeed_mps;
        let ddt = c.a21_per_s2 * x[0]
            + c.a22_per_s * x[1]
            + c.a25_per_s2_m * x[4]
            + c.b21_per_s2 * act[0]
            + c.b22_per_s2 * act[1]
            + c.h21_per_s2 * wind.z / v;
        let ddp = c.a41_per_s2 * x[0]
            + c.a43_per_s2 * x[2]
            + c.a44_per_s * x[3]
            + c.b41_per_s2 * act[0]
            + c.b42_per_s2 * act[1]
            - c.h42_per_s2 * wind.y / v;
        let rate_lim = c.ruddervator_rate_limit_dps.to_radians();
        let dact = [
            ((cmd[0] - act[0]) / c.actuator_lag_s).clamp(-rate_lim, rate_lim),
            ((cmd[1] - act[1]) / c.actuator_lag_s).clamp(-rate_lim, rate_lim),
            (cmd[2] - act[2]) / c.telescope_lag_s,
        ];
        ([x[1], ddt, x[3], ddp, x[5], act[2]], dact)
    }

    /// Clamps an input command to the actuator limits.
    #[must_use]
    pub fn limit_command(&self, cmd: [f64; 3]) -> [f64; 3] {
        let dl = self.cfg.ruddervator_limit_deg.to_radians();
        let al = self.cfg.telescope_accel_limit_mps2;
        [cmd[0].clamp(-dl, dl), cmd[1].clamp(-dl, dl), cmd[2].clamp(-al, al)]
    }

    /// Advances by `dt_s` (RK4) with the input command and wind at the boom
    /// held over the step, then applies the hard limits.
    pub fn step(&mut self, cmd: [f64; 3], wind: &Vector3<f64>, dt_s: f64) {
        let cmd = self.limit_command(cmd);
        let (x0, a0) = (self.state.x, self.state.actuator);
        let add = |x: &[f64; 6], a: &[f64; 3], dx: &[f64; 6], da: &[f64; 3], h: f64| {
            (
                std::array::from_fn::<f64, 6, _>(|i| x[i] + h * dx[i]),
                std::array::from_fn::<f64, 3, _>(|i| a[i] + h * da[i]),
            )
        };
        let (k1x, k1a) = self.derivative(&x0, &a0, &cmd, wind);
        let (x1, a1) = add(&x0, &a0, &k1x, &k1a, 0.5 * dt_s);
        let (k2x, k2a) = self.derivative(&x1, &a1, &cmd, wind);
        let (x2, a2) = add(&x0, &a0, &k2x, &k2a, 0.5 * dt_s);
        let (k3x, k3a) = self.derivative(&x2, &a2, &cmd, wind);
        let (x3, a3) = add(&x0, &a0, &k3x, &k3a, dt_s);
        let (k4x, k4a) = self.derivative(&x3, &a3, &cmd, wind);
        let mut x: [f64; 6] =
            std::array::from_fn(|i| x0[i] + dt_s / 6.0 * (k1x[i] + 2.0 * k2x[i] + 2.0 * k3x[i] + k4x[i]));
        let mut a: [f64; 3] =
            std::array::from_fn(|i| a0[i] + dt_s / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]));
        let dl = self.cfg.ruddervator_limit_deg.to_radians();
        a[0] = a[0].clamp(-dl, dl);
        a[1] = a[1].clamp(-dl, dl);
        let vmax = self.cfg.telescope_speed_limit_mps;
        x[5] = x[5].clamp(-vmax, vmax);
        // The telescope stops hard at both ends of its stroke.
        let d_abs = self.trim.extension_m + x[4];
        if d_abs < 0.0 || d_abs > self.cfg.stroke_m {
            x[4] = d_abs.clamp(0.0, self.cfg.stroke_m) - self.trim.extension_m;
            x[5] = 0.0;
        }
        self.state = BoomPlantState { x, actuator: a };
    }

    #[must_use]
    pub fn config(&self) -> &BoomConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom() -> BoomGeometry {
        BoomGeometry { pivot_m: Vector3::new(-17.0, 0.0, 1.9), l1_m: 8.53 }
    }

    #[test]
    fn inverse_kinematics_reaches_the_target() {
        let g = geom();
        for target in
            [Vector3::new(-27.5, 0.0, 8.0), Vector3::new(-26.0, 1.5, 7.0), Vector3::new(-29.0, -2.0, 9.5)]
        {
            let pose = g.pose_to_reach(&target);
            assert!((g.tip_m(&pose) - target).norm() < 1e-12, "{target:?}");
        }
        let right = g.pose_to_reach(&Vector3::new(-27.0, 1.0, 8.0));
        assert!(right.azimuth_rad > 0.0, "positive azimuth is to the right");
    }
}
