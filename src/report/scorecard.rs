//! The vision corpus and its scorecard: approaches rendered by the synthetic
//! camera under a grid of imaging conditions ([`crate::synthetic::appearance`]),
//! each flown 31 m → 9 m from a rough first guess, and the numbers the
//! pipeline must meet on each (`docs/vision.md`): the tracking rate after
//! the first lock, the lateral and range RMS, the worst position error and
//! the frame of the first lock.
//!
//! `cargo bench --bench vision_scorecard` prints the whole table for both
//! detectors; `tests/vision_corpus.rs` asserts a subset.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::{Isometry3, Point2, UnitQuaternion, Vector3};

use crate::calibration::CameraModel;
use crate::camera::defects::DEFAULT_DARK_FRAMES;
use crate::camera::{CameraError, Frame};
use crate::synthetic::appearance::{Appearance, Background, LedProfile};
use crate::synthetic::camera::{DrawnBoom, Scene, SyntheticCamera, approach_poses};
use crate::vision::camera_chain::CameraChain;
use crate::vision::occluder::Occluder;
use crate::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig, VisionError};

/// One imaging condition of the corpus: what the camera sees and the
/// camera that sees it (the pipeline is given that camera's model, as a
/// calibration would give it, and the lens's lateral colour, as the same
/// calibration measures it).
#[derive(Debug, Clone)]
pub struct Condition {
    pub name: String,
    pub scene: Scene,
    pub camera: CameraModel,
}

impl Condition {
    /// `cfg` with what `aar-hil calibrate` reports of this condition's lens
    /// beside its model: the lateral colour, `[vision] lateral_colour`.
    #[must_use]
    pub fn calibrated(&self, cfg: &VisionConfig) -> VisionConfig {
        told_lateral_colour(cfg, self.scene.appearance.lateral_colour)
    }
}

/// `cfg` told of a lens that images red 1 + `e` and blue 1 − `e` times as
/// large as green (the synthetic and the emulated cameras' lateral colour),
/// as `aar-hil calibrate` reports it; `cfg` itself when `e` is 0.
#[must_use]
pub fn told_lateral_colour(cfg: &VisionConfig, e: f64) -> VisionConfig {
    if e == 0.0 {
        return cfg.clone();
    }
    VisionConfig { lateral_colour: [1.0 + e, 1.0 - e], ..cfg.clone() }
}

/// The corpus's camera: 700x540, 41° horizontal field of view, a barrel
/// lens as a calibration would report it.
#[must_use]
pub fn camera_model() -> CameraModel {
    let mut m = CameraModel::from_hfov(700, 540, 41.0);
    m.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    m
}

/// Other cameras a user may bring, each with a lens as its calibration
/// would report it: the rig's Manta G-125C at its full 1292x964 (3.75 µm
/// pixels) behind a 41° lens; a 1920x1080 camera with a 60° wide lens and
/// strong barrel distortion; a 1280x720 camera at 50° whose principal point
/// is off centre. All image an LED on at least as many pixels as the
/// corpus's camera, so the same bounds apply.
#[must_use]
pub fn other_cameras() -> Vec<(&'static str, CameraModel)> {
    let with = |w, h, hfov_deg, dist, offset_px: (f64, f64)| {
        let mut m = CameraModel::from_hfov(w, h, hfov_deg);
        m.dist = dist;
        m.cx += offset_px.0;
        m.cy += offset_px.1;
        m
    };
    vec![
        ("Manta 1292x964, 41°", with(1292, 964, 41.0, [-0.10, 0.06, 0.0004, -0.0002, 0.0], (0.0, 0.0))),
        ("1920x1080, 60° strong barrel", with(1920, 1080, 60.0, [-0.28, 0.11, 0.0, 0.0, -0.02], (0.0, 0.0))),
        (
            "1280x720, 50°, centre off 25 px",
            with(1280, 720, 50.0, [-0.15, 0.05, 0.0, 0.0, 0.0], (18.0, -17.0)),
        ),
    ]
}

/// Glow colour of footage rendered elsewhere: R 255 with G and B kept
/// (saturation ≈ 0.6).
pub const GLOW_RGB: [f64; 3] = [255.0, 100.0, 110.0];

/// `glow` through a Bayer sensor with `hot` hot sites, corrected with the
/// map of its dark frames (uncorrected if the map cannot be made, which the
/// row's figures then show).
fn mapped_hot_sites(glow: &Appearance, hot: u32, noise_sigma_dn: f64) -> Appearance {
    let sensor = Appearance { bayer: true, hot_pixels: hot, ..glow.clone() };
    let m = camera_model();
    let map = sensor.dark_frame_map(m.width, m.height, noise_sigma_dn, DEFAULT_DARK_FRAMES, u64::from(hot));
    Appearance { defect_map: map.ok().map(Arc::new), ..sensor }
}

/// The grid of conditions, each a scene for the synthetic camera.
#[must_use]
pub fn conditions() -> Vec<Condition> {
    let base = Scene::default();
    let with = |name: &str, appearance: Appearance| Condition {
        name: name.to_string(),
        scene: Scene { appearance, ..base.clone() },
        camera: camera_model(),
    };
    let distract = |c: Condition| Condition {
        scene: Scene { red_beacon: true, sun_glint_px: Some(Point2::new(560.0, 95.0)), ..c.scene },
        ..c
    };
    let glow = Appearance { led_profile: LedProfile::Glow { rgb: GLOW_RGB }, ..Appearance::default() };
    let cameras = other_cameras();
    let on = |k: usize, name: &str, appearance: Appearance| Condition {
        name: name.to_string(),
        scene: Scene { appearance, ..base.clone() },
        camera: cameras[k].1.clone(),
    };
    vec![
        with("disc (as drawn)", Appearance::default()),
        distract(with("disc + beacon + glint", Appearance::default())),
        with("glow S0.6 on paint", Appearance { paint_to_led: Some(0), ..glow.clone() }),
        distract(with(
            "glow S0.5 + jpeg 75 + distractors",
            Appearance {
                led_profile: LedProfile::Glow { rgb: [255.0, 128.0, 128.0] },
                jpeg_quality: Some(75),
                ..Appearance::default()
            },
        )),
        distract(with(
            "white core + red halo",
            Appearance { led_profile: LedProfile::CoreHalo, ..Appearance::default() },
        )),
        with("over-exposed x1.6", Appearance { exposure: 1.6, ..glow.clone() }),
        with("dark x0.45, gain 2.2", Appearance { exposure: 0.45, gain: 2.2, ..glow.clone() }),
        with("auto-exposure hunting ±1 EV", Appearance { exposure_hunt_ev: 1.0, ..glow.clone() }),
        with("warm white balance", Appearance { white_balance: [1.25, 1.0, 0.8], ..glow.clone() }),
        with("cool white balance", Appearance { white_balance: [0.8, 1.0, 1.3], ..glow.clone() }),
        with("defocus 1.5 px", Appearance { defocus_sigma_px: 1.5, ..glow.clone() }),
        with("motion blur 6 px", Appearance { motion_blur_px: 6.0, motion_blur_deg: 20.0, ..glow.clone() }),
        with("bayer + demosaic", Appearance { bayer: true, ..glow.clone() }),
        // 0.1 % of the sites, a quarter of them red (appearance.rs).
        with("bayer + 378 hot pixels", Appearance { bayer: true, hot_pixels: 378, ..glow.clone() }),
        // 0.5 % of the sites, replaced before the demosaic from a map made
        // of 30 of the sensor's dark frames, as `aar-hil defect-map` does.
        with("bayer + 1890 hot pixels, dark-frame map", mapped_hot_sites(&glow, 1890, base.noise_sigma_dn)),
        with("jpeg 85", Appearance { jpeg_quality: Some(85), ..glow.clone() }),
        with("jpeg 50", Appearance { jpeg_quality: Some(50), ..glow.clone() }),
        with("overcast sky", Appearance { background: Background::Overcast, ..glow.clone() }),
        distract(with(
            "terrain + distractors",
            Appearance { background: Background::Terrain, ..glow.clone() },
        )),
        distract(with("clouds + distractors", Appearance { background: Background::Clouds, ..glow.clone() })),
        with("boom over receptacle", Appearance { boom_occlusion: true, ..glow.clone() }),
        // Imatest's "serious" from 0.15 % red to blue (appearance.rs).
        with("lateral colour 0.15 % (serious)", Appearance { lateral_colour: 0.00075, ..glow.clone() }),
        with(
            "monitor: crosstalk + bayer + blur",
            Appearance { crosstalk: 0.3, bayer: true, defocus_sigma_px: 0.8, ..glow.clone() },
        ),
        distract(with(
            "all at once",
            Appearance {
                led_profile: LedProfile::CoreHalo,
                background: Background::Terrain,
                white_balance: [1.1, 1.0, 0.9],
                defocus_sigma_px: 0.8,
                motion_blur_px: 3.0,
                bayer: true,
                jpeg_quality: Some(70),
                paint_to_led: Some(0),
                boom_occlusion: true,
                ..Appearance::default()
            },
        )),
        on(0, "Manta 1292x964, 41°: bayer + glow", Appearance { bayer: true, ..glow.clone() }),
        distract(on(1, "1920x1080, 60° strong barrel: glow + distractors", glow.clone())),
        on(
            2,
            "1280x720, 50°, centre off: defocus 1.2 px",
            Appearance { defocus_sigma_px: 1.2, ..glow.clone() },
        ),
    ]
}

/// FlightGear's LED spheres, 0.035 m in radius (`flightgear/README.md`).
pub const FLIGHTGEAR_LED_RADIUS_M: f64 = 0.035;

/// Not conditions of the corpus but a measurement of one renderer's
/// drawing: FlightGear's LEDs (0.035 m, flat saturated red) drawn with their
/// edge blended and drawn as a rasteriser without multisampling draws
/// them. The two differ only in that, so what the second costs in range is
/// what FlightGear's aliased LEDs cost the measurement.
#[must_use]
pub fn aliasing_conditions() -> Vec<Condition> {
    let flat = |name: &str, antialiased| Condition {
        name: name.to_string(),
        camera: camera_model(),
        scene: Scene {
            led_radius_m: FLIGHTGEAR_LED_RADIUS_M,
            appearance: Appearance {
                led_profile: LedProfile::FlatDisc { antialiased },
                ..Appearance::default()
            },
            ..Scene::default()
        },
    };
    vec![
        flat("flat disc r 35 mm, edge blended", true),
        flat("flat disc r 35 mm, no antialiasing (as FlightGear draws)", false),
    ]
}

/// A rough first guess for seed `seed`: the true first pose turned 20°
/// about one of the marker frame's axes (by seed) and its range 25 % long
/// or short.
#[must_use]
pub fn rough_prior(truth: &Isometry3<f64>, seed: u64) -> Isometry3<f64> {
    let axes = [Vector3::x(), Vector3::y(), Vector3::z(), -Vector3::x(), -Vector3::y(), -Vector3::z()];
    let axis = axes[(seed % 6) as usize];
    let scale = if seed.is_multiple_of(2) { 1.25 } else { 0.75 };
    let rot = truth.rotation * UnitQuaternion::from_scaled_axis(axis * 20f64.to_radians());
    Isometry3::from_parts((truth.translation.vector * scale).into(), rot)
}

/// What one condition scored (over every seed run).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Score {
    /// Frames rendered.
    pub frames: usize,
    /// Frames from the first lock on, and those of them tracking.
    pub after_lock: usize,
    pub tracking: usize,
    /// Lateral (x, y) and range (z) RMS position error over the frames after
    /// the first lock that have a pose, m.
    pub lateral_rms_m: f64,
    pub range_rms_m: f64,
    /// The largest position error after the first lock, m.
    pub worst_m: f64,
    /// The latest first-lock frame over the seeds (`None`: some run never locked).
    pub first_lock: Option<usize>,
    /// Mean LED candidates per frame, for the table.
    pub mean_blobs: f64,
}

impl Score {
    /// Tracking frames / frames from the first lock on (0 without a lock).
    #[must_use]
    pub fn tracking_rate(&self) -> f64 {
        if self.after_lock == 0 { 0.0 } else { self.tracking as f64 / self.after_lock as f64 }
    }

    /// The corpus bounds: ≥ 95 % tracking, lateral RMS ≤ 1.5 cm, range RMS
    /// ≤ 3 cm, worst ≤ 15 cm, first lock within 10 frames.
    #[must_use]
    pub fn meets_bounds(&self) -> bool {
        self.first_lock.is_some_and(|f| f < 10)
            && self.tracking_rate() >= 0.95
            && self.lateral_rms_m <= 0.015
            && self.range_rms_m <= 0.03
            && self.worst_m <= 0.15
    }

    /// One markdown table row.
    #[must_use]
    pub fn row(&self, name: &str, mode: &str) -> String {
        let lock = self.first_lock.map_or_else(|| "never".to_string(), |f| f.to_string());
        if self.after_lock == 0 {
            return format!("| {name} | {mode} | 0/0 | – | – | – | {lock} | {:.1} | no |", self.mean_blobs);
        }
        format!(
            "| {name} | {mode} | {}/{} ({:.1} %) | {:.1} mm | {:.1} mm | {:.1} mm | {lock} | {:.1} | {} |",
            self.tracking,
            self.after_lock,
            100.0 * self.tracking_rate(),
            1e3 * self.lateral_rms_m,
            1e3 * self.range_rms_m,
            1e3 * self.worst_m,
            self.mean_blobs,
            if self.meets_bounds() { "yes" } else { "no" }
        )
    }
}

/// The markdown header matching [`Score::row`].
pub const TABLE_HEADER: &str = "| condition | detector | tracking after lock | lateral RMS | range RMS | worst | first lock | blobs/frame | meets |\n|---|---|---|---|---|---|---|---|---|";

/// Sums of one or more runs, turned into a [`Score`] at the end.
#[derive(Debug, Default)]
struct Tally {
    frames: usize,
    after_lock: usize,
    tracking: usize,
    lat_sq: f64,
    lat_n: usize,
    rng_sq: f64,
    rng_n: usize,
    worst: f64,
    first_lock: Option<usize>,
    never: bool,
    blobs: usize,
}

impl Tally {
    /// Feeds one approach: each frame with its truth through a fresh pipeline.
    fn run(
        &mut self,
        cfg: &VisionConfig,
        chain: &CameraChain,
        prior: Isometry3<f64>,
        frames: impl Iterator<Item = Result<Scored, CameraError>>,
    ) -> Result<(), ScorecardError> {
        let mut pipe = Pipeline::with_chain(cfg, chain.clone(), MarkerLayout::default(), Some(prior))?;
        let mut locked = None;
        for (i, item) in frames.enumerate() {
            let Scored { frame, truth, boom } = item?;
            pipe.set_occluders(boom.as_slice());
            let m = pipe.process(&frame)?;
            self.frames += 1;
            self.blobs += m.blobs;
            if locked.is_none() && m.status == TrackStatus::Tracking {
                locked = Some(i);
            }
            if locked.is_none() {
                continue;
            }
            self.after_lock += 1;
            self.tracking += usize::from(m.status == TrackStatus::Tracking);
            if let Some(p) = m.cam_from_rcv {
                let e = p.translation.vector - truth.translation.vector;
                self.lat_sq += e.x * e.x + e.y * e.y;
                self.lat_n += 2;
                self.rng_sq += e.z * e.z;
                self.rng_n += 1;
                self.worst = self.worst.max(e.norm());
            }
        }
        match locked {
            Some(f) => self.first_lock = Some(self.first_lock.map_or(f, |g| g.max(f))),
            None => self.never = true,
        }
        Ok(())
    }

    fn score(&self) -> Score {
        Score {
            frames: self.frames,
            after_lock: self.after_lock,
            tracking: self.tracking,
            lateral_rms_m: (self.lat_sq / self.lat_n.max(1) as f64).sqrt(),
            range_rms_m: (self.rng_sq / self.rng_n.max(1) as f64).sqrt(),
            worst_m: self.worst,
            first_lock: if self.never { None } else { self.first_lock },
            mean_blobs: self.blobs as f64 / self.frames.max(1) as f64,
        }
    }
}

/// One frame to score: the frame, the true pose, and the boom as the
/// pipeline is told of it.
struct Scored {
    frame: Frame,
    truth: Isometry3<f64>,
    boom: Option<Occluder>,
}

/// What the pipeline is told of the boom while an approach is scored.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BoomTold {
    /// Nothing: the pipeline finds out from the pictures (a replay of
    /// footage without the boom's state).
    #[default]
    Nothing,
    /// The boom's axis as the tanker's kinematics give it, `error_m` off
    /// the drawn one (both ends, the same way, a direction across the line
    /// of sight that each seed draws) and grown by `error_m` for it.
    Kinematics { error_m: f64 },
}

impl BoomTold {
    /// The occluder the pipeline is told of, for the boom `drawn` in the
    /// approach of `seed`.
    #[must_use]
    pub fn occluder(self, drawn: Option<DrawnBoom>, seed: u64) -> Option<Occluder> {
        let BoomTold::Kinematics { error_m } = self else { return None };
        let drawn = drawn?;
        let theta = (seed as f64 * 2.399_963).rem_euclid(std::f64::consts::TAU);
        let off = Vector3::new(theta.cos(), theta.sin(), 0.0) * error_m;
        Some(Occluder {
            a_cam: drawn.pivot_cam + off,
            b_cam: drawn.nozzle_cam + off,
            radius_m: drawn.radius_m + error_m,
        })
    }
}

/// Why a scorecard run could not be made (not a poor score).
#[derive(Debug, thiserror::Error)]
pub enum ScorecardError {
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Vision(#[from] VisionError),
}

/// Scores `condition` with `cfg` over one 31 m → 9 m approach of `frames`
/// frames per seed, each from [`rough_prior`] of that seed.
pub fn score(
    condition: &Condition,
    cfg: &VisionConfig,
    frames: usize,
    seeds: &[u64],
) -> Result<Score, ScorecardError> {
    score_between(condition, cfg, frames, seeds, (31.0, 9.0))
}

/// [`score`] over an approach from `range_m.0` to `range_m.1`, m (a part of
/// the whole one, from fresh guesses at its start).
pub fn score_between(
    condition: &Condition,
    cfg: &VisionConfig,
    frames: usize,
    seeds: &[u64],
    range_m: (f64, f64),
) -> Result<Score, ScorecardError> {
    score_with(condition, &condition.calibrated(cfg), frames, seeds, range_m)
}

/// [`score_between`] with `cfg` as it is, not told of the lens's lateral
/// colour (to measure what that costs).
pub fn score_with(
    condition: &Condition,
    cfg: &VisionConfig,
    frames: usize,
    seeds: &[u64],
    range_m: (f64, f64),
) -> Result<Score, ScorecardError> {
    score_told(condition, cfg, frames, seeds, range_m, BoomTold::Nothing)
}

/// [`score_with`], the pipeline told `boom` of the boom each frame.
pub fn score_told(
    condition: &Condition,
    cfg: &VisionConfig,
    frames: usize,
    seeds: &[u64],
    range_m: (f64, f64),
    boom: BoomTold,
) -> Result<Score, ScorecardError> {
    let model = &condition.camera;
    let poses = approach_poses(frames, range_m.0, range_m.1);
    let mut tally = Tally::default();
    for &seed in seeds {
        let cam = SyntheticCamera::new(
            model,
            condition.scene.clone(),
            poses.clone(),
            Duration::from_millis(33),
            seed,
        )?;
        let prior = rough_prior(&poses[0], seed);
        let frames = poses.iter().enumerate().map(|(i, p)| {
            Ok(Scored { frame: cam.render(i as u64, p)?, truth: *p, boom: boom.occluder(cam.boom(p), seed) })
        });
        tally.run(cfg, &CameraChain::direct(model), prior, frames)?;
    }
    Ok(tally.score())
}

/// Scores frames that come with their truth (e.g. FlightGear's window, with
/// the pose the simulation sent): the approach through a fresh pipeline from
/// each prior of `priors`, summed as [`score`] sums its seeds.
pub fn score_frames(
    cfg: &VisionConfig,
    model: &CameraModel,
    priors: &[Isometry3<f64>],
    frames: &[(Frame, Isometry3<f64>)],
) -> Result<Score, ScorecardError> {
    score_frames_through(cfg, &CameraChain::direct(model), priors, frames)
}

/// [`score_frames`] for frames taken through `chain` (on the rig, a camera
/// filming FlightGear's monitor), the truth in the chain's measuring camera.
pub fn score_frames_through(
    cfg: &VisionConfig,
    chain: &CameraChain,
    priors: &[Isometry3<f64>],
    frames: &[(Frame, Isometry3<f64>)],
) -> Result<Score, ScorecardError> {
    let mut tally = Tally::default();
    for prior in priors {
        let scored = frames
            .iter()
            .map(|(frame, truth)| Ok(Scored { frame: frame.clone(), truth: *truth, boom: None }));
        tally.run(cfg, chain, *prior, scored)?;
    }
    Ok(tally.score())
}
