//! The relative-position estimator between the vision and the controllers:
//! an α-β tracker per tanker-frame axis that honours each measurement's time
//! of validity (the estimate is propagated from the exposure time, not the
//! arrival time, so latency does not become lag) and coasts on its velocity
//! through short dropouts. Its age tells the controllers when to stop
//! trusting it.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// `[control.estimator]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Position gain α (0 < α ≤ 1).
    pub alpha: f64,
    /// Velocity gain β (0 < β < 4 − 2α for stability).
    pub beta: f64,
}

impl Validate for EstimatorConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(self.alpha > 0.0 && self.alpha <= 1.0, "alpha", self.alpha, "must be in (0, 1]");
        v.check(
            self.beta > 0.0 && self.beta < 4.0 - 2.0 * self.alpha,
            "beta",
            self.beta,
            "must be in (0, 4 - 2 alpha) for a stable alpha-beta filter",
        );
    }
}

/// The tracker.
#[derive(Debug, Clone)]
pub struct AlphaBeta {
    alpha: f64,
    beta: f64,
    /// Estimate at `t_s`.
    pos_m: Vector3<f64>,
    vel_mps: Vector3<f64>,
    t_s: Option<f64>,
}

impl AlphaBeta {
    #[must_use]
    pub fn new(alpha: f64, beta: f64) -> Self {
        Self { alpha, beta, pos_m: Vector3::zeros(), vel_mps: Vector3::zeros(), t_s: None }
    }

    /// Takes a position measured at `t_s`. Measurements older than the
    /// estimate are ignored.
    pub fn update(&mut self, t_s: f64, z_m: &Vector3<f64>) {
        match self.t_s {
            None => {
                self.pos_m = *z_m;
                self.t_s = Some(t_s);
            }
            Some(t0) if t_s > t0 => {
                let dt = t_s - t0;
                let pred = self.pos_m + self.vel_mps * dt;
                let r = z_m - pred;
                self.pos_m = pred + self.alpha * r;
                self.vel_mps += self.beta / dt * r;
                self.t_s = Some(t_s);
            }
            Some(_) => {}
        }
    }

    /// Position and velocity predicted to `t_s`, if any measurement arrived.
    #[must_use]
    pub fn predict(&self, t_s: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.t_s.map(|t0| (self.pos_m + self.vel_mps * (t_s - t0), self.vel_mps))
    }

    /// Time since the last measurement's time of validity.
    #[must_use]
    pub fn age_s(&self, t_s: f64) -> Option<f64> {
        self.t_s.map(|t0| t_s - t0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_a_ramp_without_lag_and_alpha_one_is_exact() {
        let mut f = AlphaBeta::new(0.4, 0.1);
        let v = Vector3::new(0.5, -0.2, 0.1);
        for k in 0..300 {
            let t = k as f64 / 30.0;
            f.update(t, &(v * t));
        }
        let (p, vel) = f.predict(10.0).unwrap();
        assert!((vel - v).norm() < 1e-6 && (p - v * 10.0).norm() < 1e-5, "{p:?} {vel:?}");
        let mut exact = AlphaBeta::new(1.0, 1.0);
        exact.update(0.0, &Vector3::zeros());
        exact.update(0.1, &Vector3::new(0.1, 0.0, 0.0));
        let (p, vel) = exact.predict(0.1).unwrap();
        assert!((p.x - 0.1).abs() < 1e-15 && (vel.x - 1.0).abs() < 1e-12);
    }
}
