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
//!
//! The camera's look (exposure, blur, the red navigation light, a sun
//! glint, the boom over the receptacle) is drawn per run from
//! `[control.montecarlo.appearance]` ([`scene_for_run`]) and recorded in the
//! run's row. Frames come from [`SyntheticCamera::render_into`]: the same
//! drawing as the reference renderer over a background made once, with the
//! sensor noise read from a bank (`docs/batch-simulation.md` has the cost).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector3};

use crate::calibration::CameraModel;
use crate::camera::{Frame, PixelFormat};
use crate::config::Config;
use crate::control::appearance_draw::AppearanceDraw;
use crate::control::episode::{RunOutcome, VisionStats};
use crate::control::measurement::RelativePoseMeasurement;
use crate::control::noise::sub_seed;
use crate::control::world::{ControlWorld, RunSetup, WorldError};
use crate::flightgear::camera_pose;
use crate::synthetic::camera::{Scene, SyntheticCamera};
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

/// How the episode's frames are rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderPath {
    /// [`SyntheticCamera::render_into`]: the background made once, buffers
    /// kept, noise from a bank (the batch simulation's).
    Batch,
    /// [`SyntheticCamera::render`]: new buffers and fresh noise every frame
    /// (the reference, and the benchmark's baseline).
    Reference,
}

/// Where one frame's wall time went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTime {
    pub render: Duration,
    pub vision: Duration,
}

/// A docking run with the vision pipeline in the loop.
pub struct PipelineEpisode {
    pub world: ControlWorld,
    camera: SyntheticCamera,
    pipeline: Pipeline,
    path: RenderPath,
    frame: Frame,
    /// Per-frame wall times, when [`Self::time_frames`] asked for them.
    pub times: Option<Vec<FrameTime>>,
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
        let layout = cfg.vision.layout(None).map_err(|e| WorldError::Vision(e.to_string()))?;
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
            path: RenderPath::Batch,
            frame: Frame::new(0, 1, 1, PixelFormat::Bgr8, vec![0u8; 3], 0)
                .map_err(|e| WorldError::Vision(e.to_string()))?,
            times: None,
            receptacle_in_receiver_m,
            frame_period_s: 1.0 / frame_rate_hz,
            latency_s: cfg.control.vision_model.latency_s,
            next_frame_s: 0.0,
            pending: VecDeque::new(),
            stats: VisionStats::default(),
            records: None,
        })
    }

    /// Renders with `path` (the batch renderer unless told).
    #[must_use]
    pub fn with_render_path(mut self, path: RenderPath) -> Self {
        self.path = path;
        self
    }

    /// Records where each frame's wall time goes, in [`Self::times`].
    #[must_use]
    pub fn time_frames(mut self) -> Self {
        self.times = Some(Vec::new());
        self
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
        let started = Instant::now();
        let rendered = match self.path {
            RenderPath::Batch => self.camera.render_into(seq, &truth, &mut self.frame),
            RenderPath::Reference => self.camera.render(seq, &truth).map(|f| self.frame = f),
        };
        if rendered.is_err() {
            return;
        }
        self.frame.stamp_ns = (t_s.max(0.0) * 1e9).round() as u64;
        let rendered_at = Instant::now();
        let measured = self.pipeline.process(&self.frame);
        let vision = rendered_at.elapsed();
        if let Some(times) = &mut self.times {
            times.push(FrameTime { render: rendered_at - started, vision });
        }
        if let Some(records) = self.records.as_mut() {
            let measurement = measured.as_ref().ok().cloned();
            records.push(FrameRecord { t_s, truth, measurement, process_s: vision.as_secs_f64() });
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

/// The scene run `run_seed` sees: `scene` with the look it draws from
/// `[control.montecarlo.appearance]` (exposure scales the scene's, a drawn
/// blur replaces none, a drawn light or occlusion is added to the scene's).
#[must_use]
pub fn scene_for_run(cfg: &Config, scene: &Scene, run_seed: u64) -> (Scene, AppearanceDraw) {
    let draw = cfg.control.montecarlo.appearance.draw(run_seed);
    let model = CameraModel::nominal();
    let mut s = scene.clone();
    let a = &mut s.appearance;
    a.exposure *= draw.exposure;
    if draw.defocus_sigma_px > 0.0 {
        a.defocus_sigma_px = draw.defocus_sigma_px;
    }
    if draw.motion_blur_px > 0.0 {
        (a.motion_blur_px, a.motion_blur_deg) = (draw.motion_blur_px, draw.motion_blur_deg);
    }
    a.boom_occlusion |= draw.boom_occlusion;
    s.red_beacon |= draw.red_beacon;
    if let Some([u, v]) = draw.sun_glint_at {
        s.sun_glint_px = Some(nalgebra::Point2::new(u * f64::from(model.width), v * f64::from(model.height)));
    }
    (s, draw)
}

/// A Monte Carlo member with the pipeline in the loop (a
/// [`crate::montecarlo::Runner`]).
pub fn pipeline_run(
    cfg: &Config,
    setup: &RunSetup,
    run_seed: u64,
    scene: &Scene,
) -> Result<(RunOutcome, Option<VisionStats>), WorldError> {
    // One OpenCV thread: the campaign's parallelism is across runs, and a
    // run's frames must not depend on how OpenCV splits its work.
    let _ = opencv::core::set_num_threads(1);
    let (scene, draw) = scene_for_run(cfg, scene, run_seed);
    let mut ep = PipelineEpisode::new(cfg, setup, run_seed, &scene)?;
    let outcome = ep.run_to_end(cfg.control.scenario.timeout_s);
    ep.stats.appearance = Some(draw);
    Ok((outcome, Some(ep.stats)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::appearance_draw::AppearanceDistribution;

    #[test]
    fn a_run_sees_the_look_it_draws() {
        let mut cfg =
            Config::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).unwrap();
        let (plain, draw) = scene_for_run(&cfg, &Scene::default(), 9);
        assert_eq!(plain, Scene::default(), "the shipped config draws the plain camera");
        assert_eq!(draw.exposure, 1.0);
        cfg.control.montecarlo.appearance = AppearanceDistribution {
            exposure: [0.5, 0.5],
            defocus_sigma_px: [1.0, 1.0],
            motion_blur_px: [2.0, 2.0],
            red_beacon: 1.0,
            sun_glint: 1.0,
            boom_occlusion: 1.0,
        };
        let (s, draw) = scene_for_run(&cfg, &Scene::default(), 9);
        assert_eq!(scene_for_run(&cfg, &Scene::default(), 9), (s.clone(), draw));
        let a = &s.appearance;
        assert_eq!((a.exposure, a.defocus_sigma_px, a.motion_blur_px), (0.5, 1.0, 2.0));
        assert_eq!(a.motion_blur_deg, draw.motion_blur_deg);
        assert!(s.red_beacon && a.boom_occlusion);
        let [u, v] = draw.sun_glint_at.unwrap();
        let g = s.sun_glint_px.unwrap();
        assert!((g.x - 700.0 * u).abs() < 1e-9 && (g.y - 540.0 * v).abs() < 1e-9);
    }
}
