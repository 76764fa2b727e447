//! The tanker's APF stationkeeping controller, paper §V, eq. (38)-(42).
//!
//! The receiver is the "virtual guider": per axis k, with the separation
//! Δ_k = x_t,k − x_u,k (tanker minus receptacle) and its magnitude r_k = |Δ_k|,
//! the field of eq. (41) is a spring about the docking standoff R0_k:
//!
//!   F_k = −ξ (r_k − R0_k)   for r_k ≥ R0_k   (attractive: the tanker slows down)
//!   F_k = −η (r_k − R0_k)   for r_k < R0_k   (repulsive: it speeds up and away)
//!
//! which is eq. (41) written without the absolute values (there F is
//! −ξ|r−R0| outside and +η|r−R0| inside, the same thing), acting along
//! sgn(Δ_k). It is continuous at R0, so there is no jump in the command.
//!
//! Eq. (42) feeds F straight into the control inputs. On the tanker, which is
//! a mass, a pure gradient force oscillates for ever, so the law adds the
//! damping it needs: a_k = sgn(Δ_k) F_k − k_v Δ̇_k. With the energy
//! V = ½|Δ̇|² + U, V̇ = −k_v |Δ̇|² ≤ 0 (receiver unaccelerated), and about
//! the station ω_n = √ξ and ζ = k_v / (2√ξ) (on the attractive side). The
//! command is then saturated per axis before it goes to the tanker's
//! thrust/attitude loops.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::validate::{Validate, Validator};

/// `[control.stationkeeping]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationkeepingConfig {
    /// Attractive gain ξ, s⁻² (ω_n = √ξ) [assumption: ω_n = 0.3 rad/s].
    pub xi_per_s2: f64,
    /// Repulsive gain η, s⁻² [assumption].
    pub eta_per_s2: f64,
    /// Damping k_v, s⁻¹ [assumption: ζ = k_v / (2√ξ) ≈ 0.8].
    pub damping_per_s: f64,
    /// Acceleration limits (along track, lateral, vertical), m/s² [assumption: 0.05 g, 0.05 g, 0.1 g].
    pub accel_limit_mps2: [f64; 3],
}

impl Validate for StationkeepingConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("xi_per_s2", self.xi_per_s2);
        v.positive("eta_per_s2", self.eta_per_s2);
        v.positive("damping_per_s", self.damping_per_s);
        for (i, a) in self.accel_limit_mps2.iter().enumerate() {
            v.positive(&format!("accel_limit_mps2[{i}]"), *a);
        }
    }
}

/// The APF law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Apf {
    pub xi: f64,
    pub eta: f64,
    pub kv: f64,
    pub limit: Vector3<f64>,
    /// Standoff R0 per axis, m (non-negative).
    pub r0_m: Vector3<f64>,
}

impl Apf {
    #[must_use]
    pub fn new(cfg: &StationkeepingConfig, r0_m: Vector3<f64>) -> Self {
        Self {
            xi: cfg.xi_per_s2,
            eta: cfg.eta_per_s2,
            kv: cfg.damping_per_s,
            limit: Vector3::from(cfg.accel_limit_mps2),
            r0_m: r0_m.abs(),
        }
    }

    /// The potential U of eq. (39), per axis summed, for the energy check.
    #[must_use]
    pub fn potential(&self, delta_m: &Vector3<f64>) -> f64 {
        (0..3)
            .map(|k| {
                let e = delta_m[k].abs() - self.r0_m[k];
                let gain = if e >= 0.0 { self.xi } else { self.eta };
                0.5 * gain * e * e
            })
            .sum()
    }

    /// Field force of eq. (41) along each axis (before damping), m/s².
    #[must_use]
    pub fn field(&self, delta_m: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|k, _| {
            let e = delta_m[k].abs() - self.r0_m[k];
            let f = if e >= 0.0 { -self.xi * e } else { -self.eta * e };
            // sgn(0) = +1 keeps a lateral R0 = 0 axis continuous (F = 0 there).
            f * if delta_m[k] >= 0.0 { 1.0 } else { -1.0 }
        })
    }

    /// The tanker's acceleration command from the separation Δ = x_t − x_u
    /// and its rate, saturated.
    #[must_use]
    pub fn command(&self, delta_m: &Vector3<f64>, delta_rate_mps: &Vector3<f64>) -> Vector3<f64> {
        let raw = self.field(delta_m) - self.kv * delta_rate_mps;
        Vector3::from_fn(|k, _| raw[k].clamp(-self.limit[k], self.limit[k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apf() -> Apf {
        Apf {
            xi: 0.09,
            eta: 0.18,
            kv: 0.5,
            limit: Vector3::repeat(100.0),
            r0_m: Vector3::new(27.5, 0.0, 8.0),
        }
    }

    #[test]
    fn field_is_continuous_at_the_standoff_and_points_home() {
        let a = apf();
        let f = a.field(&Vector3::new(27.5, 0.0, -8.0));
        assert!(f.norm() < 1e-12);
        // Too far behind: pull the tanker back (reduce Δx).
        assert!(a.field(&Vector3::new(33.5, 0.0, -8.0)).x < 0.0);
        // Too close: push it forward.
        assert!(a.field(&Vector3::new(25.0, 0.0, -8.0)).x > 0.0);
        // Lateral offset to the right (tanker right of receiver): move left.
        assert!(a.field(&Vector3::new(27.5, 1.0, -8.0)).y < 0.0);
        // Tanker too high above the receiver (Δz = −9): come down (+z).
        assert!(a.field(&Vector3::new(27.5, 0.0, -9.0)).z > 0.0);
    }

    #[test]
    fn energy_never_increases_on_a_double_integrator() {
        // Δ̈ = a (receiver unaccelerated), semi-implicit Euler, small steps.
        let a = apf();
        let mut d = Vector3::new(32.5, -4.0, -3.0);
        let mut v = Vector3::new(0.0, 1.0, 0.0);
        let dt = 1e-3;
        let mut energy = 0.5 * v.norm_squared() + a.potential(&d);
        for _ in 0..60_000 {
            v += a.command(&d, &v) * dt;
            d += v * dt;
            let e = 0.5 * v.norm_squared() + a.potential(&d);
            assert!(e <= energy + 1e-6, "{e} > {energy}");
            energy = e;
        }
        assert!((d - Vector3::new(27.5, 0.0, -8.0)).norm() < 0.05, "{d:?}");
    }
}
