//! The digital simulation as a batch job: the synthetic camera renders the
//! simulated world's true pose, the real vision pipeline measures each
//! frame, and the controllers act on those measurements, all stepped in
//! simulated time as fast as the machine allows: no sleeping, no wall clock,
//! so a run costs its rendering and vision time only, and the same seed
//! gives the same run bit for bit (OpenCV is kept on one thread).
//!
//! Timing in simulated time follows the real loop: a frame is exposed every
//! 1/`frame_rate_hz` of world time, showing the world of that instant, and
//! its measurement reaches the controllers `[control.vision_model]
//! latency_s` later (the loop's measured frame-to-command p99), valid at the
//! frame's time. Between measurements the controllers run on their
//! estimator, as in `aar-hil sim`.
//!
//! The pipeline's first prior is the true pose at the start, as in `aar-hil
//! sim`: the run's initial offset (up to a metre) and the turbulence move
//! the receiver from there before the first frame is measured.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Vector3};

use crate::calibration::CameraModel;
use crate::camera::synthetic::{Scene, SyntheticCamera};
use crate::config::Config;
use crate::control::episode::{RunOutcome, VisionStats};
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::noise::sub_seed;
use crate::control::world::{ControlWorld, RunSetup, WorldError};
use crate::flightgear::camera_pose;
use crate::vision::{Measurement, Pipeline, TrackStatus};

/// One exposed frame of a run, kept when [`PipelineEpisode::record_frames`]
/// asked for it (`aar-hil compare`).
#[derive(Debug, Clone)]
pub struct FrameRecord {
    /// World time of the exposure, s.
    pub t_s: f64,
    /// The true `cam_from_rcv` the frame was rendered at.
    pub truth: Isometry3<f64>,
    /// What the pipeline measured (`None`: the frame could not be rendered or measured).
    pub measurement: Option<Measurement>,
    /// Wall time of the pipeline's `process` on this frame, s.
    pub process_s: f64,
}

/// A docking run with the vision pipeline in the loop.
pub struct PipelineEpisode {
    pub world: ControlWorld,
    camera: SyntheticCamera,
    pipeline: Pipeline,
    receptacle_in_receiver_m: Vector3<f64>,
    frame_period_s: f64,
    latency_s: f64,
    next_frame_s: f64,
    pending: VecDeque<RelativePoseMeasurement>,
    pub stats: VisionStats,
    /// Every frame's record, when recording.
    pub records: Option<Vec<FrameRecord>>,
}

impl PipelineEpisode {
    /// A run of `cfg` from `setup`, the camera's noise drawn from `seed`;
    /// the scene is drawn with the config's LED layout.
    pub fn new(cfg: &Config, setup: &RunSetup, seed: u64, scene: &Scene) -> Result<Self, WorldError> {
        let world = ControlWorld::new(&cfg.control, &cfg.world, setup)?;
        let model = CameraModel::nominal();
        let layout =
            crate::replay::layout(None, &cfg.vision).map_err(|e| WorldError::Vision(e.to_string()))?;
        let scene = Scene { leds_m: layout.leds_m.clone(), ..scene.clone() };
        let frame_rate_hz = cfg.control.vision_model.frame_rate_hz;
        let period = std::time::Duration::from_secs_f64(1.0 / frame_rate_hz);
        let camera = SyntheticCamera::new(&model, scene, Vec::new(), period, sub_seed(seed, 5))
            .map_err(|e| WorldError::Vision(e.to_string()))?;
        let receptacle_in_receiver_m = Vector3::from(cfg.control.scenario.receptacle_in_receiver_m);
        let start =
            camera_pose::true_cam_from_rcv(&world.snapshot(false), world.mount(), &receptacle_in_receiver_m);
        let pipeline = Pipeline::new(&cfg.vision, &model, layout, Some(start))
            .map_err(|e| WorldError::Vision(e.to_string()))?;
        Ok(Self {
            world,
            camera,
            pipeline,
            receptacle_in_receiver_m,
            frame_period_s: 1.0 / frame_rate_hz,
            latency_s: cfg.control.vision_model.latency_s,
            next_frame_s: 0.0,
            pending: VecDeque::new(),
            stats: VisionStats::default(),
            records: None,
        })
    }

    /// Keep a [`FrameRecord`] of every frame from now on (in `records`).
    pub fn record_frames(&mut self) {
        self.records.get_or_insert_with(Vec::new);
    }

    /// Exposes and measures a frame if one is due now.
    fn expose(&mut self) {
        let t_s = self.world.t_s();
        if t_s + 1e-9 < self.next_frame_s {
            return;
        }
        self.next_frame_s += self.frame_period_s;
        let seq = self.stats.frames;
        self.stats.frames += 1;
        let snapshot = self.world.snapshot(false);
        let truth =
            camera_pose::true_cam_from_rcv(&snapshot, self.world.mount(), &self.receptacle_in_receiver_m);
        // A frame the renderer or the pipeline cannot handle is a lost frame.
        let Ok(mut frame) = self.camera.render(seq, &truth) else { return };
        frame.stamp_ns = (t_s.max(0.0) * 1e9).round() as u64;
        let started = std::time::Instant::now();
        let measured = self.pipeline.process(&frame);
        let process_s = started.elapsed().as_secs_f64();
        if let Some(records) = self.records.as_mut() {
            records.push(FrameRecord { t_s, truth, measurement: measured.as_ref().ok().cloned(), process_s });
        }
        let Ok(m) = measured else { return };
        if let (TrackStatus::Tracking, Some(pose)) = (m.status, m.cam_from_rcv) {
            self.stats.frames_tracked += 1;
            self.stats.first_lock_frame.get_or_insert(seq);
            let error_m = (pose.translation.vector - truth.translation.vector).norm();
            self.stats.worst_error_m = self.stats.worst_error_m.max(error_m);
            self.pending
                .push_back(RelativePoseMeasurement { t_s, receptacle_in_cam_m: pose.translation.vector });
        }
    }

    /// One world step with the newest measurement whose latency has passed.
    pub fn step(&mut self) {
        self.expose();
        let t_s = self.world.t_s();
        let mut ready = None;
        while self.pending.front().is_some_and(|m| m.t_s + self.latency_s <= t_s + 1e-9) {
            ready = self.pending.pop_front();
        }
        self.world.step(ready);
    }

    /// Steps until the scenario ends (it aborts itself at its timeout).
    pub fn run_to_end(&mut self, timeout_s: f64) -> RunOutcome {
        let cap = timeout_s + 10.0;
        while !self.world.scenario().finished && self.world.t_s() < cap {
            self.step();
        }
        RunOutcome::of(&self.world, self.stats.frames, self.stats.frames - self.stats.frames_tracked)
    }
}

/// A Monte Carlo member with the pipeline in the loop (a
/// [`crate::control::montecarlo::Runner`]).
pub fn pipeline_run(
    cfg: &Config,
    setup: &RunSetup,
    run_seed: u64,
    scene: &Scene,
) -> Result<(RunOutcome, Option<VisionStats>), WorldError> {
    // One OpenCV thread: the campaign's parallelism is across runs, and a
    // run's frames must not depend on how OpenCV splits its work.
    let _ = opencv::core::set_num_threads(1);
    let mut ep = PipelineEpisode::new(cfg, setup, run_seed, scene)?;
    let outcome = ep.run_to_end(cfg.control.scenario.timeout_s);
    Ok((outcome, Some(ep.stats)))
}
