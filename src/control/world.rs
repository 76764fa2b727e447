//! The simulated world the control loop closes on: tanker and receiver as
//! point masses in turbulence, the boom with its controller, the APF
//! stationkeeping, the estimator and the scenario state machine, stepped at
//! a fixed `dt_s`.
//!
//! Positions live in the formation frame: origin at the tanker's nominal
//! point, which flies straight and level at the formation airspeed along the
//! heading; x forward, y right, z down. The tanker flies level along the
//! heading, so its body frame is this frame shifted to its position; the
//! receptacle relative to the tanker is therefore a plain difference.
//!
//! Each step takes `Option<RelativePoseMeasurement>`: the controllers act on
//! the estimate built from these only. [`ControlWorld::truth_receptacle_in_cam_m`]
//! gives what a perfect camera would see, for the measurement model.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::ControlConfig;
use super::aircraft::{PointMass, track_hold};
use super::boom::{BoomGeometry, BoomPlant, BoomPose, Envelope};
use super::boom_control::{BoomController, BoomDesign};
use super::estimator::AlphaBeta;
use super::lqr::LqrError;
use super::measurement::{CameraMount, RelativePoseMeasurement};
use super::noise::sub_seed;
use super::scenario::{Observation, Phase, Scenario};
use super::stationkeeping::Apf;
use super::turbulence::{DiscreteGust, Dryden, DrydenParams, FieldModel, TurbulenceError};
use crate::geometry::{Attitude, Geodetic};
use crate::world::{AircraftState, BoomState, WorldConfig, WorldState};

/// What can stop a world from being built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("turbulence: {0}")]
    Turbulence(#[from] TurbulenceError),
    #[error("boom LQR design: {0}")]
    Lqr(#[from] LqrError),
    /// The camera or the vision pipeline of a run with the vision in the
    /// loop could not be set up (e.g. the marker layout).
    #[error("vision in the loop: {0}")]
    Vision(String),
}

/// Per-run choices beyond the config: seeds and the initial offset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSetup {
    /// Seed of the turbulence streams.
    pub turbulence_seed: u64,
    /// Added to the receptacle's start position (formation frame), m.
    pub initial_offset_m: Vector3<f64>,
}

/// The turbulence and gust seen by the tanker, the boom and the receiver.
#[derive(Debug, Clone)]
struct WindField {
    tanker: Option<Dryden>,
    receiver: Option<Dryden>,
    /// The tanker's turbulence, newest last, one sample per step.
    history: VecDeque<Vector3<f64>>,
    receiver_now: Vector3<f64>,
    gust: Option<DiscreteGust>,
    frozen: bool,
    dt: f64,
}

const HISTORY_S: f64 = 2.0;

impl WindField {
    fn new(cfg: &ControlConfig, world: &WorldConfig, seed: u64) -> Result<Self, TurbulenceError> {
        let sigma = cfg.turbulence.sigma_at(world.altitude_m);
        let frozen = cfg.turbulence.field == FieldModel::Frozen;
        let params = DrydenParams::isotropic(sigma, cfg.turbulence.scale_length_m, world.airspeed_mps);
        let (tanker, receiver) = if sigma > 0.0 {
            let t = Dryden::new(&params, cfg.dt_s, sub_seed(seed, 1))?;
            let r = if frozen { None } else { Some(Dryden::new(&params, cfg.dt_s, sub_seed(seed, 2))?) };
            (Some(t), r)
        } else {
            (None, None)
        };
        let mut field = Self {
            tanker,
            receiver,
            history: VecDeque::new(),
            receiver_now: Vector3::zeros(),
            gust: DiscreteGust::new(&cfg.gust, world.airspeed_mps),
            frozen,
            dt: cfg.dt_s,
        };
        field.advance();
        Ok(field)
    }

    fn advance(&mut self) {
        let v = self.tanker.as_mut().map_or_else(Vector3::zeros, Dryden::next_mps);
        let cap = (HISTORY_S / self.dt).ceil() as usize + 2;
        if self.history.len() == cap {
            self.history.pop_front();
        }
        self.history.push_back(v);
        if let Some(r) = self.receiver.as_mut() {
            self.receiver_now = r.next_mps();
        }
    }

    /// The tanker's turbulence `delay_s` ago (linear interpolation).
    fn delayed(&self, delay_s: f64) -> Vector3<f64> {
        let n = self.history.len();
        let k = (delay_s.max(0.0) / self.dt).min((n - 1) as f64);
        let i = k.floor() as usize;
        let f = k - i as f64;
        let a = self.history[n - 1 - i];
        let b = self.history[n - 1 - (i + 1).min(n - 1)];
        a * (1.0 - f) + b * f
    }

    fn gust(&self, t_s: f64, delay_s: f64) -> Vector3<f64> {
        self.gust.as_ref().map_or_else(Vector3::zeros, |g| g.velocity_mps(t_s, delay_s))
    }

    /// Wind at a point that meets the tanker's air `delay_s` later.
    fn at(&self, t_s: f64, delay_s: f64) -> Vector3<f64> {
        self.delayed(delay_s) + self.gust(t_s, delay_s)
    }

    fn receiver(&self, t_s: f64, delay_s: f64) -> Vector3<f64> {
        let turb = if self.frozen { self.delayed(delay_s) } else { self.receiver_now };
        turb + self.gust(t_s, delay_s)
    }
}

/// Figures of one run, for telemetry and Monte Carlo.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStats {
    /// Boom tip's offset from the receptacle across the boom axis at contact, m.
    pub miss_at_contact_m: Option<f64>,
    pub closure_at_contact_mps: Option<f64>,
    pub contact_time_s: Option<f64>,
    /// Smallest tip-to-receptacle distance seen while docking, m.
    pub min_docking_distance_m: Option<f64>,
}

/// Truth quantities of the current step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Receptacle in the tanker frame, m.
    pub receptacle_m: Vector3<f64>,
    pub tip_m: Vector3<f64>,
    pub tip_distance_m: f64,
    /// Tip offset from the receptacle across the boom axis, m.
    pub radial_miss_m: f64,
    pub closure_mps: f64,
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct ControlWorld {
    cfg: ControlConfig,
    world_cfg: WorldConfig,
    t_s: f64,
    nominal: Geodetic,
    tanker: PointMass,
    receiver: PointMass,
    receiver_nominal_m: Vector3<f64>,
    receptacle_offset_m: Vector3<f64>,
    boom: BoomPlant,
    controller: BoomController,
    geometry: BoomGeometry,
    envelope: Envelope,
    trail: BoomPose,
    apf: Apf,
    mount: CameraMount,
    estimator: AlphaBeta,
    scenario: Scenario,
    wind: WindField,
    boom_cmd: BoomPose,
    /// Telescope reference while docking, m.
    extension_ref_m: f64,
    /// The latest tanker acceleration command (APF), tanker frame, m/s².
    tanker_cmd: Vector3<f64>,
    /// Whether the estimate behind the latest command was fresh.
    fresh: bool,
    truth: Truth,
    pub stats: RunStats,
}

impl ControlWorld {
    /// Builds the world at its start geometry.
    pub fn new(cfg: &ControlConfig, world_cfg: &WorldConfig, setup: &RunSetup) -> Result<Self, WorldError> {
        let sc = &cfg.scenario;
        let geometry = cfg.boom.geometry();
        let trim = geometry.pose_to_reach(&cfg.docking_point_m());
        let trail = BoomPose {
            elevation_rad: sc.boom_trail_elevation_deg.to_radians(),
            azimuth_rad: sc.boom_trail_azimuth_deg.to_radians(),
            extension_m: sc.boom_trail_extension_m,
        };
        let boom = BoomPlant::new(&cfg.boom, trim, world_cfg.airspeed_mps, trail);
        let design = BoomDesign::from_config(&cfg.boom, cfg.dt_s)?;
        let mut controller = BoomController::new(design, &cfg.boom);
        controller.reset(&boom);
        let receptacle_offset_m = Vector3::from(sc.receptacle_in_receiver_m);
        let receiver_start = cfg.start_point_m() + setup.initial_offset_m - receptacle_offset_m;
        let mut tanker = PointMass::new(&cfg.tanker, Vector3::zeros());
        let mut receiver = PointMass::new(&cfg.receiver, receiver_start);
        let wind = WindField::new(cfg, world_cfg, setup.turbulence_seed)?;
        // Start moving with the air mass, as aircraft in steady turbulence do.
        tanker.set_velocity(wind.at(0.0, 0.0));
        receiver.set_velocity(wind.receiver(0.0, 0.0));
        let mut w = Self {
            cfg: cfg.clone(),
            world_cfg: world_cfg.clone(),
            t_s: 0.0,
            nominal: Geodetic::from_degrees(
                world_cfg.start_lat_deg,
                world_cfg.start_lon_deg,
                world_cfg.altitude_m,
            ),
            tanker,
            receiver,
            receiver_nominal_m: receiver_start,
            receptacle_offset_m,
            boom,
            controller,
            geometry,
            envelope: cfg.boom.envelope(),
            trail,
            apf: Apf::new(&cfg.stationkeeping, cfg.docking_point_m()),
            mount: CameraMount::new(&cfg.camera),
            estimator: AlphaBeta::new(cfg.estimator.alpha, cfg.estimator.beta),
            scenario: Scenario::new(sc),
            wind,
            boom_cmd: trail,
            extension_ref_m: trail.extension_m,
            tanker_cmd: Vector3::zeros(),
            fresh: false,
            truth: Truth {
                receptacle_m: Vector3::zeros(),
                tip_m: Vector3::zeros(),
                tip_distance_m: 0.0,
                radial_miss_m: 0.0,
                closure_mps: 0.0,
            },
            stats: RunStats::default(),
        };
        w.truth = w.compute_truth(None);
        Ok(w)
    }

    #[must_use]
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.cfg.dt_s
    }

    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    #[must_use]
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    #[must_use]
    pub fn boom_pose(&self) -> BoomPose {
        self.boom.pose()
    }

    /// The boom command in force (from the latest [`ControlWorld::command`]).
    #[must_use]
    pub fn boom_command(&self) -> BoomPose {
        self.boom_cmd
    }

    /// The tanker's stationkeeping command (the APF's acceleration, eq.
    /// (38)-(42), tanker frame x fwd, y right, z down), m/s².
    #[must_use]
    pub fn tanker_command_mps2(&self) -> Vector3<f64> {
        self.tanker_cmd
    }

    #[must_use]
    pub fn mount(&self) -> &CameraMount {
        &self.mount
    }

    /// Along-track distance tanker reference → receptacle (truth), m.
    #[must_use]
    pub fn separation_m(&self) -> f64 {
        -self.truth.receptacle_m.x
    }

    /// The true receptacle in the camera frame.
    #[must_use]
    pub fn truth_receptacle_in_cam_m(&self) -> Vector3<f64> {
        self.mount.to_cam(&self.truth.receptacle_m)
    }

    /// The current estimate (receptacle position and velocity, tanker frame)
    /// and whether it is fresh.
    #[must_use]
    pub fn estimate(&self) -> Option<(Vector3<f64>, Vector3<f64>, bool)> {
        let (p, v) = self.estimator.predict(self.t_s)?;
        let age = self.estimator.age_s(self.t_s).unwrap_or(f64::INFINITY);
        Some((p, v, age <= self.cfg.scenario.max_measurement_age_s))
    }

    fn compute_truth(&self, prev: Option<&Truth>) -> Truth {
        let receptacle_m = self.receiver.pos_m + self.receptacle_offset_m - self.tanker.pos_m;
        let pose = self.boom.pose();
        let tip_m = self.geometry.tip_m(&pose);
        let rel = receptacle_m - tip_m;
        let axis = BoomGeometry::axis(pose.elevation_rad, pose.azimuth_rad);
        let along = rel.dot(&axis);
        let tip_distance_m = rel.norm();
        let closure_mps = prev.map_or(0.0, |p| (p.tip_distance_m - tip_distance_m) / self.cfg.dt_s);
        Truth { receptacle_m, tip_m, tip_distance_m, radial_miss_m: (rel - along * axis).norm(), closure_mps }
    }

    /// Advances the world by one `dt_s` with this step's measurement:
    /// [`ControlWorld::command`] then [`ControlWorld::advance`].
    pub fn step(&mut self, measurement: Option<RelativePoseMeasurement>) {
        self.command(measurement);
        self.advance();
    }

    /// Takes in a measurement (if any) and computes the tanker and boom
    /// commands from the estimate, without moving anything. The daemon calls
    /// this the moment a vision measurement arrives, so the command computed
    /// from a frame does not wait for the next physics step; the physics then
    /// applies the latest command at its fixed rate.
    pub fn command(&mut self, measurement: Option<RelativePoseMeasurement>) {
        let dt = self.cfg.dt_s;
        if let Some(m) = measurement {
            self.estimator.update(m.t_s, &m.receptacle_in_tanker_m(&self.mount));
        }
        let est = self.estimate();
        let fresh = est.is_some_and(|e| e.2);
        let phase = self.scenario.phase();

        // Tanker: APF on the estimate; without a fresh pose it holds its speed.
        self.tanker_cmd = match est {
            Some((p, v, true)) if phase != Phase::Approach => self.apf.command(&(-p), &(-v)),
            _ => Vector3::zeros(),
        };

        // Boom command by phase. The telescope reference advances only in
        // physics steps, so commanding twice in one step does not speed it up.
        let sc = &self.cfg.scenario;
        match (phase, est) {
            (Phase::BoomRelease | Phase::Docking, Some((p, _, true))) => {
                let aim = self.geometry.pose_to_reach(&p);
                let angles = self.envelope.clamp_angles(&aim);
                let stroke = self.cfg.boom.stroke_m;
                let extension_m = if phase == Phase::Docking {
                    let target = (aim.extension_m + sc.overtravel_m).clamp(0.0, stroke);
                    (self.extension_ref_m + sc.docking_speed_mps * dt).min(target)
                } else {
                    (aim.extension_m - sc.standoff_m).clamp(0.0, stroke)
                };
                self.boom_cmd = BoomPose { extension_m, ..angles };
            }
            // Stale pose while released: hold the last command.
            (Phase::BoomRelease | Phase::Docking | Phase::Contact, _) => {}
            _ => self.boom_cmd = self.trail,
        }
        self.fresh = fresh;
    }

    /// Moves the world by one `dt_s` under the latest commands.
    pub fn advance(&mut self) {
        let dt = self.cfg.dt_s;
        let t = self.t_s;
        let phase = self.scenario.phase();
        if phase == Phase::Docking {
            self.extension_ref_m = self.boom_cmd.extension_m;
        }
        let tanker_cmd = self.tanker_cmd;
        let fresh = self.fresh;
        let receiver_cmd = track_hold(&self.cfg.receiver, &self.receiver, &self.receiver_nominal_m);

        // Winds: the boom meets the tanker's air about one boom length aft of
        // the pivot, the receiver at its along-track separation.
        let v_air = self.world_cfg.airspeed_mps;
        let wind_t = self.wind.at(t, 0.0);
        let boom_delay = (-self.geometry.pivot_m.x + 0.5 * self.geometry.l1_m).max(0.0) / v_air;
        let wind_b = self.wind.at(t, boom_delay);
        let rcv_delay = (self.tanker.pos_m.x - self.receiver.pos_m.x).max(0.0) / v_air;
        let wind_r = self.wind.receiver(t, rcv_delay);

        self.tanker.step(&tanker_cmd, &wind_t, dt);
        self.receiver.step(&receiver_cmd, &wind_r, dt);
        if phase == Phase::Contact {
            // Latched: the receptacle's toggles hold the nozzle; the boom follows.
            let rcpt = self.receiver.pos_m + self.receptacle_offset_m - self.tanker.pos_m;
            let before = self.boom.pose();
            let pose = self.geometry.pose_to_reach(&rcpt);
            let rates = BoomPose {
                elevation_rad: (pose.elevation_rad - before.elevation_rad) / dt,
                azimuth_rad: (pose.azimuth_rad - before.azimuth_rad) / dt,
                extension_m: (pose.extension_m - before.extension_m) / dt,
            };
            self.boom.set_pose(&pose, &rates);
        } else {
            let u = self.controller.update(&self.boom_cmd, &self.boom);
            self.boom.step(u, &wind_b, dt);
        }
        self.nominal_advance(dt);
        self.wind.advance();
        self.t_s += dt;

        let prev = self.truth;
        self.truth = self.compute_truth(Some(&prev));
        self.observe(fresh);
    }

    fn observe(&mut self, fresh: bool) {
        let est = self.estimate();
        let pose = self.boom.pose();
        let axis = BoomGeometry::axis(pose.elevation_rad, pose.azimuth_rad);
        let (along_track_m, station_error_m, relative_speed_mps, aim_error_m, reachable) = match est {
            Some((p, v, _)) => {
                let rel = p - self.geometry.pivot_m;
                let aim = (rel - rel.dot(&axis) * axis).norm();
                let reach = self.envelope.contains(&self.geometry.pose_to_reach(&p));
                (-p.x, (p - self.cfg.docking_point_m()).norm(), v.norm(), aim, reach)
            }
            None => (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY, false),
        };
        let tr = self.truth;
        let obs = Observation {
            t_s: self.t_s,
            fresh,
            measurement_age_s: self.estimator.age_s(self.t_s).unwrap_or(f64::INFINITY),
            along_track_m,
            station_error_m,
            relative_speed_mps,
            aim_error_m,
            reachable,
            tip_distance_m: tr.tip_distance_m,
            closure_mps: tr.closure_mps,
            tip_to_receptacle_along_m: (tr.receptacle_m - tr.tip_m).dot(&axis),
            in_envelope: self.envelope.contains(&pose),
        };
        if self.scenario.phase() == Phase::Docking {
            let d = self.stats.min_docking_distance_m.map_or(tr.tip_distance_m, |m| m.min(tr.tip_distance_m));
            self.stats.min_docking_distance_m = Some(d);
        }
        let before = self.scenario.phase();
        if let Some(entered) = self.scenario.update(&obs) {
            match entered {
                Phase::Docking => self.extension_ref_m = pose.extension_m,
                Phase::Contact => {
                    self.stats.miss_at_contact_m = Some(tr.radial_miss_m);
                    self.stats.closure_at_contact_mps = Some(tr.closure_mps);
                    self.stats.contact_time_s = Some(self.t_s);
                }
                Phase::Disconnect | Phase::Abort if before == Phase::Contact => {
                    // Unlatched: the boom flies again from where it is.
                    let rates = BoomPose::default();
                    self.boom.set_pose(&pose, &rates);
                    self.controller.reset(&self.boom);
                }
                _ => {}
            }
        }
    }

    /// The tanker's nominal point flies a rhumb line at the formation airspeed.
    fn nominal_advance(&mut self, dt: f64) {
        let p = &mut self.nominal;
        let (s, c) = self.world_cfg.heading_deg.to_radians().sin_cos();
        let distance_m = self.world_cfg.airspeed_mps * dt;
        let m = p.meridian_radius_m();
        let n = p.prime_vertical_radius_m();
        p.lat_rad += distance_m * c / (m + p.alt_m);
        p.lon_rad += distance_m * s / ((n + p.alt_m) * p.lat_rad.cos());
    }

    /// The snapshot the FlightGear sender reads. With `hold` every velocity
    /// is reported as zero (the world is not stepped then).
    #[must_use]
    pub fn snapshot(&self, hold: bool) -> WorldState {
        let (s, c) = self.world_cfg.heading_deg.to_radians().sin_cos();
        let to_ned = |p: &Vector3<f64>| Vector3::new(p.x * c - p.y * s, p.x * s + p.y * c, p.z);
        let attitude = Attitude::from_degrees(self.world_cfg.heading_deg, 0.0, 0.0);
        let v = self.world_cfg.airspeed_mps;
        let body_vel = |pm: &PointMass| {
            if hold { Vector3::zeros() } else { Vector3::new(v + pm.vel_mps.x, pm.vel_mps.y, pm.vel_mps.z) }
        };
        let tanker = AircraftState {
            position: self.nominal.offset_ned(&to_ned(&self.tanker.pos_m)),
            attitude,
            vel_body_mps: body_vel(&self.tanker),
            rates_body_rps: Vector3::zeros(),
        };
        let receiver = AircraftState {
            position: self.nominal.offset_ned(&to_ned(&self.receiver.pos_m)),
            attitude,
            vel_body_mps: body_vel(&self.receiver),
            rates_body_rps: Vector3::zeros(),
        };
        let pose = self.boom.pose();
        WorldState {
            t_s: self.t_s,
            tanker,
            receiver,
            boom: BoomState {
                elevation_rad: pose.elevation_rad,
                azimuth_rad: pose.azimuth_rad,
                extension_m: pose.extension_m,
                contact: self.scenario.phase() == Phase::Contact,
            },
        }
    }
}
