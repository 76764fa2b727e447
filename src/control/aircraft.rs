//! Point-mass translational models of the tanker and the receiver, relative
//! to the nominal formation frame (moving at the formation airspeed along the
//! heading; x forward, y right, z down).
//!
//! Per axis: the aircraft's velocity relaxes towards the air mass's with the
//! gust time constant τ_g (a gust changes the flow angle, hence the lift or
//! side force, until the aircraft moves with the air), and a commanded
//! acceleration reaches it through a first-order lag τ_c:
//!
//!   ȧ = (sat(a_cmd) − a)/τ_c,   v̇ = a + (w − v)/τ_g,   ṗ = v.
//!
//! τ_g follows from the aircraft's lift (or side-force, or drag) slope: for
//! the vertical axis τ_g = m V / (q̄ S C_Lα), about 1 s for both a 12 t F-16
//! and a 100 t KC-135 at q̄ = 23.6 kPa (similar wing loadings); laterally
//! C_Yβ is smaller (a few s); along track only the drag change acts
//! (about a minute). These are order-of-magnitude assumptions, in config.
//!
//! The receiver's own autopilot (it "keeps level flight", §V) holds its
//! nominal track with a PD law of natural frequency ω and damping ζ.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// `[control.tanker]` and the dynamics part of `[control.receiver]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AircraftConfig {
    /// τ_g per axis (along track, lateral, vertical), s [assumption, see module doc].
    pub gust_time_constant_s: [f64; 3],
    /// τ_c, s [assumption].
    pub command_lag_s: f64,
    /// Track-hold natural frequency ω, rad/s (receiver only; 0 = no hold).
    #[serde(default)]
    pub hold_omega_rps: f64,
    /// Track-hold damping ratio ζ (receiver only).
    #[serde(default)]
    pub hold_zeta: f64,
    /// Track-hold acceleration limits per axis, m/s² (receiver only).
    #[serde(default)]
    pub hold_accel_limit_mps2: [f64; 3],
}

impl Validate for AircraftConfig {
    fn validate(&self, v: &mut Validator) {
        for (i, t) in self.gust_time_constant_s.iter().enumerate() {
            v.positive(&format!("gust_time_constant_s[{i}]"), *t);
        }
        v.positive("command_lag_s", self.command_lag_s);
        v.non_negative("hold_omega_rps", self.hold_omega_rps);
        v.non_negative("hold_zeta", self.hold_zeta);
        for (i, a) in self.hold_accel_limit_mps2.iter().enumerate() {
            v.non_negative(&format!("hold_accel_limit_mps2[{i}]"), *a);
        }
    }
}

/// One aircraft's translational state relative to its nominal point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    pub pos_m: Vector3<f64>,
    pub vel_mps: Vector3<f64>,
    /// Achieved commanded acceleration (the lag's state).
    pub acc_mps2: Vector3<f64>,
    tau_g: Vector3<f64>,
    tau_c: f64,
}

impl PointMass {
    #[must_use]
    pub fn new(cfg: &AircraftConfig, pos_m: Vector3<f64>) -> Self {
        Self {
            pos_m,
            vel_mps: Vector3::zeros(),
            acc_mps2: Vector3::zeros(),
            tau_g: Vector3::from(cfg.gust_time_constant_s),
            tau_c: cfg.command_lag_s,
        }
    }

    /// Starts moving with the air mass so a run begins without a transient.
    pub fn set_velocity(&mut self, vel_mps: Vector3<f64>) {
        self.vel_mps = vel_mps;
    }

    fn derivative(
        &self,
        v: &Vector3<f64>,
        a: &Vector3<f64>,
        cmd: &Vector3<f64>,
        wind: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let dv = a + (wind - v).component_div(&self.tau_g);
        let da = (cmd - a) / self.tau_c;
        (*v, dv, da)
    }

    /// RK4 step with the command and the wind held over it.
    pub fn step(&mut self, cmd: &Vector3<f64>, wind: &Vector3<f64>, dt: f64) {
        let (p0, v0, a0) = (self.pos_m, self.vel_mps, self.acc_mps2);
        let (k1p, k1v, k1a) = self.derivative(&v0, &a0, cmd, wind);
        let (k2p, k2v, k2a) = self.derivative(&(v0 + k1v * dt / 2.0), &(a0 + k1a * dt / 2.0), cmd, wind);
        let (k3p, k3v, k3a) = self.derivative(&(v0 + k2v * dt / 2.0), &(a0 + k2a * dt / 2.0), cmd, wind);
        let (k4p, k4v, k4a) = self.derivative(&(v0 + k3v * dt), &(a0 + k3a * dt), cmd, wind);
        self.pos_m = p0 + (k1p + 2.0 * k2p + 2.0 * k3p + k4p) * dt / 6.0;
        self.vel_mps = v0 + (k1v + 2.0 * k2v + 2.0 * k3v + k4v) * dt / 6.0;
        self.acc_mps2 = a0 + (k1a + 2.0 * k2a + 2.0 * k3a + k4a) * dt / 6.0;
    }
}

/// The receiver's track hold: a = −ω² p − 2ζω v, saturated.
#[must_use]
pub fn track_hold(cfg: &AircraftConfig, pm: &PointMass, nominal_m: &Vector3<f64>) -> Vector3<f64> {
    let w = cfg.hold_omega_rps;
    let raw = -(w * w) * (pm.pos_m - nominal_m) - 2.0 * cfg.hold_zeta * w * pm.vel_mps;
    Vector3::from_fn(|k, _| raw[k].clamp(-cfg.hold_accel_limit_mps2[k], cfg.hold_accel_limit_mps2[k]))
}
