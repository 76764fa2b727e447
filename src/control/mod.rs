//! Control and simulation: the paper's §IV-V as a simulated world the daemon
//! closes the loop on.
//!
//! - [`turbulence`]: Dryden turbulence (MIL-F-8785C, exact discretisation) and the 1-cos gust.
//! - [`boom`]: boom geometry, the KC-135 envelope, the linear model of eq. (34) with actuators.
//! - [`lqr`]: ZOH discretisation, the DARE solver, PID gains by LQR.
//! - [`boom_control`]: the three PID channels of the boom (eq. 35-37 commands).
//! - [`margins`]: gain/phase margins and step responses of the implemented boom loops.
//! - [`stationkeeping`]: the tanker's APF law, eq. (38)-(42), with damping.
//! - [`aircraft`]: point-mass tanker and receiver in turbulence; the receiver's track hold.
//! - [`measurement`]: the pose the vision hands over, and the camera mount.
//! - [`vision_model`]: noise and dropouts standing in for the vision pipeline.
//! - [`estimator`]: α-β tracking of the measured receptacle.
//! - [`scenario`]: docking geometry and the state machine.
//! - [`world`]: the simulated world that ties them together, stepped at `dt_s`.
//! - [`episode`]: one docking run with its measurement source, to the end.
//! - [`appearance_draw`]: the camera's look drawn per Monte Carlo run (`[control.montecarlo.appearance]`).
//! - [`noise`]: the seeded Gaussian streams.

pub mod aircraft;
pub mod appearance_draw;
pub mod boom;
pub mod boom_control;
pub mod episode;
pub mod estimator;
pub mod lqr;
pub mod margins;
pub mod measurement;
pub mod noise;
pub mod scenario;
pub mod stationkeeping;
pub mod turbulence;
pub mod vision_model;
pub mod world;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::validate::{Validate, Validator};
use crate::world::WorldConfig;

/// Which pose the controllers act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoseSource {
    /// The vision measurement (today: the measurement model).
    Measured,
    /// The true pose every step, for comparison.
    True,
}

/// `[control.montecarlo]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloConfig {
    /// Initial receptacle offsets are drawn uniformly within ± this per axis, m.
    pub initial_offset_m: [f64; 3],
    /// `[control.montecarlo.appearance]`: the camera's look drawn per run
    /// with the pipeline in the loop (none drawn when absent).
    #[serde(default)]
    pub appearance: appearance_draw::AppearanceDistribution,
}

/// `[control]`: everything the simulated world needs beyond `[world]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Integration and controller step, s.
    pub dt_s: f64,
    pub pose_source: PoseSource,
    pub scenario: scenario::ScenarioConfig,
    pub turbulence: turbulence::TurbulenceConfig,
    pub gust: turbulence::GustConfig,
    pub boom: boom::BoomConfig,
    pub stationkeeping: stationkeeping::StationkeepingConfig,
    pub tanker: aircraft::AircraftConfig,
    pub receiver: aircraft::AircraftConfig,
    pub camera: measurement::CameraMountConfig,
    pub vision_model: vision_model::VisionModelConfig,
    pub estimator: estimator::EstimatorConfig,
    pub montecarlo: MonteCarloConfig,
}

impl ControlConfig {
    /// The docking point: the receptacle in the tanker frame, m.
    #[must_use]
    pub fn docking_point_m(&self) -> Vector3<f64> {
        Vector3::new(-self.scenario.docking_behind_m, 0.0, self.scenario.docking_below_m)
    }

    /// The receptacle's start in the tanker frame, m.
    #[must_use]
    pub fn start_point_m(&self) -> Vector3<f64> {
        Vector3::new(-self.scenario.receiver_behind_m, 0.0, self.scenario.receiver_below_m)
    }

    /// Validates this section and the checks that need `[world]` too.
    pub fn validate_with(&self, world: &WorldConfig, v: &mut Validator) {
        self.validate(v);
        let steps = 1.0 / (world.step_rate_hz * self.dt_s);
        v.check(
            self.dt_s > 0.0 && steps >= 1.0 && (steps - steps.round()).abs() < 1e-6,
            "dt_s",
            self.dt_s,
            format!(
                "world.step_rate_hz = {} needs a period that is a whole number of dt_s",
                world.step_rate_hz
            ),
        );
        if self.turbulence.level != turbulence::TurbulenceLevel::None || self.turbulence.sigma_mps.is_some() {
            v.check(
                world.altitude_m >= turbulence::HIGH_ALT_MODEL_MIN_M,
                "turbulence.level",
                self.turbulence.level.name(),
                format!(
                    "the 8785C model here is the one above 2000 ft; world.altitude_m = {} is below {:.1} m",
                    world.altitude_m,
                    turbulence::HIGH_ALT_MODEL_MIN_M
                ),
            );
        }
    }
}

impl Validate for ControlConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(
            self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 0.05,
            "dt_s",
            self.dt_s,
            "must be in (0, 0.05] s",
        );
        v.section("scenario", |v| self.scenario.validate(v));
        v.section("turbulence", |v| self.turbulence.validate(v));
        v.section("gust", |v| self.gust.validate(v));
        v.section("boom", |v| self.boom.validate(v));
        v.section("stationkeeping", |v| self.stationkeeping.validate(v));
        v.section("tanker", |v| self.tanker.validate(v));
        v.section("receiver", |v| self.receiver.validate(v));
        v.section("camera", |v| self.camera.validate(v));
        v.section("vision_model", |v| self.vision_model.validate(v));
        v.section("estimator", |v| self.estimator.validate(v));
        v.section("montecarlo", |v| {
            for (i, o) in self.montecarlo.initial_offset_m.iter().enumerate() {
                v.non_negative(&format!("initial_offset_m[{i}]"), *o);
            }
            v.section("appearance", |v| self.montecarlo.appearance.validate(v));
        });
        // The docking point must be reachable inside the contact envelope.
        let geometry = self.boom.geometry();
        let pose = geometry.pose_to_reach(&self.docking_point_m());
        if let Some(why) = self.boom.envelope().violation(&pose) {
            v.check(
                false,
                "boom.envelope",
                format!(
                    "elevation {:.2} deg, azimuth {:.2} deg, extension {:.2} m",
                    pose.elevation_rad.to_degrees(),
                    pose.azimuth_rad.to_degrees(),
                    pose.extension_m
                ),
                format!("excludes the docking point ({why}); scenario.docking_behind_m/docking_below_m and boom.pivot_in_tanker_m set it"),
            );
        }
        // The LQR design must succeed at this dt.
        if self.dt_s > 0.0
            && self.dt_s.is_finite()
            && let Err(e) = boom_control::BoomDesign::from_config(&self.boom, self.dt_s)
        {
            v.check(false, "boom.lqr", "weights", format!("LQR design failed: {e}"));
        }
    }
}
