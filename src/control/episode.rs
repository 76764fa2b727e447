//! One docking run: the world plus the source of its pose measurements,
//! stepped until the scenario ends. `sim` steps it in real time, Monte Carlo
//! as fast as it can.

use super::measurement::RelativePoseMeasurement;
use super::noise::sub_seed;
use super::scenario::Phase;
use super::vision_model::VisionModel;
use super::world::{ControlWorld, RunSetup, WorldError};
use super::{ControlConfig, PoseSource};
use crate::world::WorldConfig;

/// Where the measurements come from.
#[derive(Debug, Clone)]
pub enum MeasurementSource {
    /// The stochastic stand-in for the vision pipeline.
    Model(Box<VisionModel>),
    /// The true pose, every step, exposed the moment it is used.
    Truth,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Contact made and held for `contact_hold_s`.
    pub docked: bool,
    pub final_phase: Phase,
    /// Tip offset across the boom axis at contact; without contact the tip's
    /// distance from the receptacle at the end, m.
    pub miss_m: f64,
    pub closure_at_contact_mps: Option<f64>,
    pub contact_time_s: Option<f64>,
    pub sim_time_s: f64,
    pub attempts: u32,
    /// Reason of the last transition (why it ended, for failures).
    pub last_reason: String,
    pub frames: u64,
    pub frames_dropped: u64,
}

impl RunOutcome {
    /// How `world`'s run ended, with the frames its measurement source
    /// exposed and those that gave no measurement.
    #[must_use]
    pub fn of(world: &ControlWorld, frames: u64, frames_dropped: u64) -> Self {
        let sc = world.scenario();
        let st = &world.stats;
        RunOutcome {
            docked: sc.docked,
            final_phase: sc.phase(),
            miss_m: st.miss_at_contact_m.unwrap_or(world.truth().tip_distance_m),
            closure_at_contact_mps: st.closure_at_contact_mps,
            contact_time_s: st.contact_time_s,
            sim_time_s: world.t_s(),
            attempts: sc.attempts,
            last_reason: sc.transitions.last().map(|t| t.reason.clone()).unwrap_or_default(),
            frames,
            frames_dropped,
        }
    }
}

/// What the vision pipeline did over a run in the loop (the batch
/// simulation's; the statistical model has none).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VisionStats {
    /// Frames rendered and measured.
    pub frames: u64,
    /// Frames the pipeline tracked (a fresh pose).
    pub frames_tracked: u64,
    /// The first tracked frame.
    pub first_lock_frame: Option<u64>,
    /// The largest distance between a measured and the true receptacle
    /// position over the tracked frames, m.
    pub worst_error_m: f64,
    /// The camera's look drawn for the run.
    pub appearance: Option<super::appearance_draw::AppearanceDraw>,
}

/// A world and its measurement source.
#[derive(Debug, Clone)]
pub struct Episode {
    pub world: ControlWorld,
    source: MeasurementSource,
}

impl Episode {
    /// Builds a run. `seed` derives the vision noise stream; the turbulence
    /// seed is in `setup`.
    pub fn new(
        control: &ControlConfig,
        world: &WorldConfig,
        setup: &RunSetup,
        seed: u64,
    ) -> Result<Self, WorldError> {
        let world = ControlWorld::new(control, world, setup)?;
        let source = match control.pose_source {
            PoseSource::Measured => {
                MeasurementSource::Model(Box::new(VisionModel::new(&control.vision_model, sub_seed(seed, 3))))
            }
            PoseSource::True => MeasurementSource::Truth,
        };
        Ok(Self { world, source })
    }

    /// The measurement available for the coming step.
    fn measure(&mut self) -> Option<RelativePoseMeasurement> {
        let t = self.world.t_s();
        let truth = self.world.truth_receptacle_in_cam_m();
        match &mut self.source {
            MeasurementSource::Model(m) => m.sample(t, &truth),
            MeasurementSource::Truth => Some(RelativePoseMeasurement { t_s: t, receptacle_in_cam_m: truth }),
        }
    }

    /// One world step with this step's measurement.
    pub fn step(&mut self) {
        let m = self.measure();
        self.world.step(m);
    }

    #[must_use]
    pub fn finished(&self) -> bool {
        self.world.scenario().finished
    }

    /// Steps until the scenario ends (it aborts itself at its timeout).
    pub fn run_to_end(&mut self, timeout_s: f64) -> RunOutcome {
        let cap = timeout_s + 10.0;
        while !self.finished() && self.world.t_s() < cap {
            self.step();
        }
        self.outcome()
    }

    #[must_use]
    pub fn outcome(&self) -> RunOutcome {
        let (frames, frames_dropped) = match &self.source {
            MeasurementSource::Model(m) => (m.frames, m.dropped),
            MeasurementSource::Truth => (0, 0),
        };
        RunOutcome::of(&self.world, frames, frames_dropped)
    }
}
