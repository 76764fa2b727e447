//! The docking scenario (paper §II-B, §VI): geometry, thresholds and the
//! state machine that sequences it.
//!
//! ```text
//! approach ──markers seen──▶ stationkeeping ──distance < 29.5 m──▶ boom_release
//!    boom_release ──on station, boom aligned, settled──▶ docking
//!    docking ──tip ≤ 0.20 m, closure ≤ 1.5 m/s──▶ contact ──held──▶ (docked)
//!    docking ──measurement stale, or tip passed the receptacle──▶ boom_release (retry)
//!    contact ──envelope left──▶ disconnect;   any ──timeout / attempts used up──▶ abort
//! ```
//!
//! "Distance" for the boom release is the along-track separation between
//! the tanker reference point and the receptacle, the paper's y (it keeps the
//! lateral x = 0 and vertical z = 8 m fixed while y varies, §II-B, §VII-A).
//! Every transition but contact is decided on the *estimated* pose; contact
//! is physics (the nozzle meets the receptacle or not), decided on truth.

use serde::Deserialize;
use tracing::info;

use crate::validate::{Validate, Validator};

/// `[control.scenario]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Receptacle start: along-track distance behind the tanker reference, m (paper: 33.5).
    pub receiver_behind_m: f64,
    /// Receptacle start: height below the tanker reference, m (paper: 8).
    pub receiver_below_m: f64,
    /// Docking point (the APF's R0): along-track distance behind the tanker, m.
    pub docking_behind_m: f64,
    /// Docking point: height below the tanker, m (paper keeps z = 8 m).
    pub docking_below_m: f64,
    /// Along-track separation below which the boom is released, m (paper: 29.5).
    pub boom_release_distance_m: f64,
    /// Boom trail (stowed) position.
    pub boom_trail_elevation_deg: f64,
    pub boom_trail_azimuth_deg: f64,
    pub boom_trail_extension_m: f64,
    /// The receptacle in the receiver's body frame (x fwd, y right, z down),
    /// m; only used to place the receiver's reference point for FlightGear
    /// [assumption: F-16 receptacle on the spine aft of the canopy].
    pub receptacle_in_receiver_m: [f64; 3],
    /// On-station tolerance on the position error, m.
    pub station_tolerance_m: f64,
    /// On-station tolerance on the relative speed, m/s.
    pub station_speed_tolerance_mps: f64,
    /// Boom-aim tolerance: tip's lateral offset from the line to the receptacle, m.
    pub aim_tolerance_m: f64,
    /// How long all docking conditions must hold before the telescope extends, s.
    pub settle_s: f64,
    /// Telescope standoff short of the receptacle while aiming, m.
    pub standoff_m: f64,
    /// Telescope extension rate while docking, m/s.
    pub docking_speed_mps: f64,
    /// How far past the measured receptacle the telescope is commanded, m.
    pub overtravel_m: f64,
    /// Contact: tip within this distance of the receptacle, m (0.20: the
    /// paper's docking accuracy, `docs/control-constants.md`).
    pub contact_radius_m: f64,
    /// Contact: closure rate at most this, m/s (1.5, `docs/control-constants.md`).
    pub max_closure_mps: f64,
    /// Contact must be held this long for the docking to count, s.
    pub contact_hold_s: f64,
    /// Docking attempts before abort.
    pub max_attempts: u32,
    /// Abort if not docked by then, s.
    pub timeout_s: f64,
    /// A pose older than this is stale: controllers hold, no docking, s.
    pub max_measurement_age_s: f64,
    /// Abort once stationkeeping has had no pose for this long, s (the
    /// controllers only hold, so the formation drifts).
    pub lost_measurement_abort_s: f64,
}

impl Validate for ScenarioConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive("receiver_behind_m", self.receiver_behind_m);
        v.non_negative("receiver_below_m", self.receiver_below_m);
        v.positive("docking_behind_m", self.docking_behind_m);
        v.non_negative("docking_below_m", self.docking_below_m);
        v.positive("boom_release_distance_m", self.boom_release_distance_m);
        v.check(
            self.boom_release_distance_m <= self.receiver_behind_m,
            "boom_release_distance_m",
            self.boom_release_distance_m,
            "must not exceed receiver_behind_m (the approach would start past release)",
        );
        v.check(
            self.docking_behind_m < self.boom_release_distance_m,
            "docking_behind_m",
            self.docking_behind_m,
            "must be less than boom_release_distance_m (the boom would never be released)",
        );
        v.in_range("boom_trail_elevation_deg", self.boom_trail_elevation_deg, 0.0, 90.0);
        v.in_range("boom_trail_azimuth_deg", self.boom_trail_azimuth_deg, -30.0, 30.0);
        v.non_negative("boom_trail_extension_m", self.boom_trail_extension_m);
        for (i, p) in self.receptacle_in_receiver_m.iter().enumerate() {
            v.check(p.is_finite(), &format!("receptacle_in_receiver_m[{i}]"), p, "must be finite");
        }
        v.positive("station_tolerance_m", self.station_tolerance_m);
        v.positive("station_speed_tolerance_mps", self.station_speed_tolerance_mps);
        v.positive("aim_tolerance_m", self.aim_tolerance_m);
        v.non_negative("settle_s", self.settle_s);
        v.non_negative("standoff_m", self.standoff_m);
        v.positive("docking_speed_mps", self.docking_speed_mps);
        v.non_negative("overtravel_m", self.overtravel_m);
        v.positive("contact_radius_m", self.contact_radius_m);
        v.positive("max_closure_mps", self.max_closure_mps);
        v.non_negative("contact_hold_s", self.contact_hold_s);
        v.check(self.max_attempts >= 1, "max_attempts", self.max_attempts, "must be at least 1");
        v.positive("timeout_s", self.timeout_s);
        v.positive("max_measurement_age_s", self.max_measurement_age_s);
        v.check(
            self.lost_measurement_abort_s.is_finite()
                && self.lost_measurement_abort_s >= self.max_measurement_age_s,
            "lost_measurement_abort_s",
            self.lost_measurement_abort_s,
            "must be at least max_measurement_age_s",
        );
    }
}

/// The scenario's phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// Waiting for the first pose: the tanker flies on, the boom trails.
    Approach,
    /// APF stationkeeping towards the docking point.
    Stationkeeping,
    /// Boom released: it aims at the receptacle with the telescope short of it.
    BoomRelease,
    /// The telescope extends towards the receptacle.
    Docking,
    /// Nozzle in the receptacle (latched).
    Contact,
    /// Contact lost by leaving the envelope (terminal).
    Disconnect,
    /// Gave up (terminal).
    Abort,
}

impl Phase {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Approach => "approach",
            Self::Stationkeeping => "stationkeeping",
            Self::BoomRelease => "boom_release",
            Self::Docking => "docking",
            Self::Contact => "contact",
            Self::Disconnect => "disconnect",
            Self::Abort => "abort",
        }
    }
}

/// One logged transition.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    pub t_s: f64,
    pub from: Phase,
    pub to: Phase,
    pub reason: String,
}

/// What the state machine looks at each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub t_s: f64,
    /// A pose no older than `max_measurement_age_s` is available.
    pub fresh: bool,
    /// Age of the newest pose, s (infinite before the first).
    pub measurement_age_s: f64,
    /// Estimated along-track separation tanker→receptacle, m.
    pub along_track_m: f64,
    /// Estimated distance of the receptacle from the docking point, m.
    pub station_error_m: f64,
    /// Estimated relative speed, m/s.
    pub relative_speed_mps: f64,
    /// Estimated lateral offset of the boom line from the receptacle, m.
    pub aim_error_m: f64,
    /// The estimated receptacle lies inside the contact envelope.
    pub reachable: bool,
    /// True tip-to-receptacle distance, m.
    pub tip_distance_m: f64,
    /// True closure rate (decrease of that distance), m/s.
    pub closure_mps: f64,
    /// True along-boom position of the receptacle ahead of the tip, m
    /// (negative: the tip has passed it).
    pub tip_to_receptacle_along_m: f64,
    /// While latched: the boom is inside the envelope.
    pub in_envelope: bool,
}

/// The state machine.
#[derive(Debug, Clone)]
pub struct Scenario {
    cfg: ScenarioConfig,
    phase: Phase,
    since_s: f64,
    settled_since_s: Option<f64>,
    /// Docking runs that reached the receptacle (contact or a miss).
    pub attempts: u32,
    pub transitions: Vec<Transition>,
    /// Set once contact has been held for `contact_hold_s`.
    pub docked: bool,
    /// Set when the run should stop (docked, disconnect or abort).
    pub finished: bool,
}

impl Scenario {
    #[must_use]
    pub fn new(cfg: &ScenarioConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            phase: Phase::Approach,
            since_s: 0.0,
            settled_since_s: None,
            attempts: 0,
            transitions: Vec::new(),
            docked: false,
            finished: false,
        }
    }

    #[must_use]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// When the current phase began.
    #[must_use]
    pub fn since_s(&self) -> f64 {
        self.since_s
    }

    fn go(&mut self, t_s: f64, to: Phase, reason: impl Into<String>) {
        let reason = reason.into();
        info!(t_s, from = self.phase.name(), to = to.name(), reason = reason.as_str(), "scenario transition");
        self.transitions.push(Transition { t_s, from: self.phase, to, reason });
        self.phase = to;
        self.since_s = t_s;
        self.settled_since_s = None;
        if matches!(to, Phase::Disconnect | Phase::Abort) {
            self.finished = true;
        }
    }

    /// Advances on one observation; returns the phase entered, if it changed.
    pub fn update(&mut self, o: &Observation) -> Option<Phase> {
        let before = self.phase;
        let c = &self.cfg;
        let t = o.t_s;
        if !matches!(self.phase, Phase::Contact | Phase::Disconnect | Phase::Abort) && t >= c.timeout_s {
            self.go(t, Phase::Abort, format!("timeout after {:.1} s", c.timeout_s));
            return Some(Phase::Abort);
        }
        let lost = o.measurement_age_s >= c.lost_measurement_abort_s;
        if lost && !matches!(self.phase, Phase::Approach | Phase::Disconnect | Phase::Abort) {
            self.go(t, Phase::Abort, format!("no pose for {:.1} s", o.measurement_age_s));
            return Some(Phase::Abort);
        }
        match self.phase {
            Phase::Approach if o.fresh => self.go(t, Phase::Stationkeeping, "receptacle markers detected"),
            Phase::Stationkeeping if o.fresh && o.along_track_m < c.boom_release_distance_m => self.go(
                t,
                Phase::BoomRelease,
                format!("along-track distance {:.2} m < {:.2} m", o.along_track_m, c.boom_release_distance_m),
            ),
            Phase::BoomRelease => {
                let ready = o.fresh
                    && o.reachable
                    && o.station_error_m < c.station_tolerance_m
                    && o.relative_speed_mps < c.station_speed_tolerance_mps
                    && o.aim_error_m < c.aim_tolerance_m;
                if !ready {
                    self.settled_since_s = None;
                } else {
                    let since = *self.settled_since_s.get_or_insert(t);
                    if t - since >= c.settle_s {
                        let n = self.attempts + 1;
                        self.go(t, Phase::Docking, format!("on station and aligned, attempt {n}"));
                    }
                }
            }
            Phase::Docking => {
                if o.tip_distance_m <= c.contact_radius_m && o.closure_mps <= c.max_closure_mps {
                    self.attempts += 1;
                    self.go(
                        t,
                        Phase::Contact,
                        format!(
                            "tip {:.3} m from receptacle, closure {:.2} m/s",
                            o.tip_distance_m, o.closure_mps
                        ),
                    );
                } else if o.tip_distance_m <= c.contact_radius_m
                    || o.tip_to_receptacle_along_m < -c.contact_radius_m
                {
                    let why = if o.tip_distance_m <= c.contact_radius_m {
                        format!("closure {:.2} m/s too fast", o.closure_mps)
                    } else {
                        format!("tip passed the receptacle {:.3} m off", o.tip_distance_m)
                    };
                    self.retry_or_abort(t, why);
                } else if !o.fresh {
                    self.go(t, Phase::BoomRelease, "measurement stale: retract to standoff");
                }
            }
            Phase::Contact => {
                if !o.in_envelope {
                    self.go(t, Phase::Disconnect, "boom left the envelope");
                } else if !self.docked && t - self.since_s >= c.contact_hold_s {
                    self.docked = true;
                    self.finished = true;
                    info!(t_s = t, "docked: contact held {:.1} s", c.contact_hold_s);
                }
            }
            _ => {}
        }
        (self.phase != before).then_some(self.phase)
    }

    /// A docking run ended at the receptacle without contact: it counts as
    /// an attempt (a retract for a stale pose does not).
    fn retry_or_abort(&mut self, t: f64, why: String) {
        self.attempts += 1;
        if self.attempts >= self.cfg.max_attempts {
            self.go(t, Phase::Abort, format!("{why}; {} attempts used", self.attempts));
        } else {
            self.go(t, Phase::BoomRelease, format!("{why}; retract and retry"));
        }
    }
}
