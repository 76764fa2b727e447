//! `aar-hil screen-camera`: the emulated camera served over GigE Vision.
//! A render thread (this one) grabs the X display, films it with the
//! [`ScreenCamera`] (or shows the camera a chessboard), and publishes each
//! mosaic to the [`FrameSlot`] the fake camera's fill callback copies from.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use super::chessboard_target;
use super::gige::{FakeGigE, Identity};
use super::render::{Renderer, View};
use super::screen::ScreenCamera;
use super::settings::Settings;
use super::slot::FrameSlot;
use crate::calibration::chessboard::Board;
use crate::calibration::{CameraModel, ModelFileError};
use crate::camera::x11::{WindowSelect, X11Capture, X11Error};
use crate::camera::{CameraError, FrameSource};

/// What the camera looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// The monitor showing the X display.
    Screen,
    /// A printed chessboard at `[chessboard] poses` poses, each held `hold_s`.
    Chessboard,
    /// Nothing: the lens capped, for the dark frames of `defect-map` (the
    /// read noise, the black level and the hot sites alone).
    Dark,
}

/// Why the emulator could not run. `Settings`, `Lens` and `Display` are the
/// input's fault (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Settings(#[from] crate::config::ConfigError),
    #[error("{path}: camera.lens: {source}")]
    Lens {
        path: PathBuf,
        #[source]
        source: ModelFileError,
    },
    #[error("X display: {0}")]
    Display(#[from] X11Error),
    #[error("{0}")]
    Camera(#[from] CameraError),
    #[error("GigE Vision: {0}")]
    GigE(String),
    #[error("{path}: cannot write the truth: {reason}")]
    Truth { path: PathBuf, reason: String },
}

impl ServeError {
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            ServeError::Settings(_) | ServeError::Lens { .. } | ServeError::Display(X11Error::BadDisplay(_))
        )
    }
}

/// How to run.
pub struct ServeOptions<'a> {
    pub settings: Settings,
    pub settings_path: PathBuf,
    pub scene: Scene,
    /// X display to film (`None`: `$DISPLAY`).
    pub display: Option<String>,
    pub duration: Option<Duration>,
    /// Write the true lens model and screen homography into this directory.
    pub truth_dir: Option<PathBuf>,
    pub stop: &'a tokio_util::sync::CancellationToken,
    /// Hears once that the camera is on the network.
    pub on_ready: &'a mut dyn FnMut(&Identity),
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeSummary {
    pub rendered: u64,
    pub served: u64,
    /// Frames that carried a picture an earlier frame had carried (the
    /// renderer stalled for longer than the fill's wait).
    pub repeated: u64,
    pub elapsed_s: f64,
    pub render_ms_p50: f64,
    pub render_ms_p99: f64,
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_nanos() as u64
}

/// Loads the lens model the settings name.
pub fn load_lens(settings: &Settings, settings_path: &Path) -> Result<CameraModel, ServeError> {
    let path = settings.lens_path(settings_path);
    CameraModel::load(&path).map_err(|source| ServeError::Lens { path: settings_path.to_owned(), source })
}

fn write_truth(dir: &Path, model: &CameraModel, screen: Option<&ScreenCamera>) -> Result<(), ServeError> {
    let err = |p: &Path, reason: String| ServeError::Truth { path: p.to_owned(), reason };
    std::fs::create_dir_all(dir).map_err(|e| err(dir, e.to_string()))?;
    let lens = dir.join("lens.yml");
    model.save_opencv(&lens, None).map_err(|e| err(&lens, e.to_string()))?;
    if let Some(sc) = screen {
        let h = sc.true_homography();
        let p = dir.join("screen.yml");
        h.save(&p).map_err(|e| err(&p, e.to_string()))?;
    }
    Ok(())
}

enum Producer {
    Screen {
        capture: X11Capture,
        camera: Box<ScreenCamera>,
    },
    Chessboard {
        renderer: Renderer,
        poses: Vec<nalgebra::Isometry3<f64>>,
        hold: Duration,
        current: Option<(usize, Box<View>)>,
        texture: super::render::Texture,
        started: Instant,
        rate: Duration,
        next_due: Instant,
    },
}

/// Runs the emulated camera until `stop`, the duration, or a failure.
pub fn serve(opts: ServeOptions<'_>) -> Result<ServeSummary, ServeError> {
    let s = &opts.settings;
    let model = load_lens(s, &opts.settings_path)?;
    let sensor = s.sensor();
    let mut producer = match opts.scene {
        Scene::Screen => {
            let capture =
                X11Capture::open(opts.display.as_deref(), &WindowSelect::Root, None, s.camera.frame_rate_hz)?;
            let r = capture.region();
            let monitor = super::scene::Monitor {
                width_m: s.monitor.width_m,
                height_m: s.monitor.height_m,
                width_px: u32::from(r.width),
                height_px: u32::from(r.height),
            };
            let camera = ScreenCamera::new(model.clone(), sensor, monitor, s.standoff(), s.display())?;
            Producer::Screen { capture, camera: Box::new(camera) }
        }
        Scene::Dark => {
            // One pose of a plane that gives no light, nor does its surround.
            let renderer = Renderer::new(model.clone(), sensor)?;
            let grid = super::scene::PlaneGrid { origin_m: (-1.0, -1.0), texel_m: (1.0, 1.0) };
            let texture = super::render::Texture::grey(&[0.0; 4], 2, 2, grid, 0.0)?;
            let pose = nalgebra::Isometry3::translation(0.0, 0.0, 1.0);
            let rate = Duration::from_secs_f64(1.0 / s.camera.frame_rate_hz);
            Producer::Chessboard {
                renderer,
                poses: vec![pose],
                // One pose: how long each is held does not matter.
                hold: Duration::from_secs(3600),
                current: None,
                texture,
                started: Instant::now(),
                rate,
                next_due: Instant::now(),
            }
        }
        Scene::Chessboard => {
            let board = Board::new(s.board_size(), s.chessboard.square_m);
            let c = &s.chessboard;
            let poses = chessboard_target::poses(
                &model,
                &board,
                c.poses as usize,
                (c.min_distance_m, c.max_distance_m),
                c.max_tilt_deg,
                c.seed,
            );
            if poses.is_empty() {
                return Err(ServeError::Camera(CameraError::Config {
                    key: "chessboard".into(),
                    reason: "no pose shows the whole board; bring it closer or make it smaller".into(),
                }));
            }
            let texture = chessboard_target::texture(&board)?;
            let renderer = Renderer::new(model.clone(), sensor)?;
            let rate = Duration::from_secs_f64(1.0 / s.camera.frame_rate_hz);
            Producer::Chessboard {
                renderer,
                poses,
                hold: Duration::from_secs_f64(c.hold_s),
                current: None,
                texture,
                started: Instant::now(),
                rate,
                next_due: Instant::now(),
            }
        }
    };
    if let Some(dir) = &opts.truth_dir {
        let screen = match &producer {
            Producer::Screen { camera, .. } => Some(camera.as_ref()),
            Producer::Chessboard { .. } => None,
        };
        write_truth(dir, &model, screen)?;
    }
    let id = Identity {
        interface: s.camera.interface.clone(),
        serial: s.camera.serial.clone(),
        vendor: s.camera.vendor.clone(),
        model: s.camera.model.clone(),
        width: model.width,
        height: model.height,
        frame_rate_hz: s.camera.frame_rate_hz,
    };
    // A fill waits up to three frame periods for a picture it has not
    // served (100 ms at 30 frames/s): the camera then sends every picture
    // once, at the rate the renderer keeps up with (`FrameSlot`).
    let fresh_wait = Duration::from_secs_f64(3.0 / s.camera.frame_rate_hz);
    let slot = Arc::new(FrameSlot::new(
        model.width,
        model.height,
        sensor.reference_exposure_us.round() as u32,
        fresh_wait,
    ));
    let gige = FakeGigE::start(&id, slot.clone()).map_err(ServeError::GigE)?;
    (opts.on_ready)(&id);
    let t0 = Instant::now();
    let mut render_ms = Vec::new();
    let mut seq = 0u64;
    let mut failures = 0u32;
    let mut screen_due = Instant::now();
    while !opts.stop.is_cancelled() && opts.duration.is_none_or(|d| t0.elapsed() < d) {
        if !gige.is_running() {
            return Err(ServeError::GigE("the fake camera stopped".into()));
        }
        let (exposure_us, gain_raw) = slot.exposure_and_gain();
        // The fake's GainRaw is taken as decibels, as the Manta's Gain is.
        let (exposure_us, gain_db) = (f64::from(exposure_us.max(1)), f64::from(gain_raw));
        // Render only as often as the client takes frames: at the rate it
        // set, not the settings' (a frame rendered between two fills is
        // never sent). The capture's own pacing is the settings' rate.
        if matches!(producer, Producer::Screen { .. })
            && let Some(p) = gige.frame_period_us()
        {
            let now = Instant::now();
            if screen_due > now {
                std::thread::sleep(screen_due - now);
            }
            screen_due = (screen_due + Duration::from_micros(u64::from(p))).max(Instant::now());
        }
        let frame = match &mut producer {
            Producer::Screen { capture, camera } => match capture.next_frame() {
                Ok(Some(screen)) => {
                    let t = Instant::now();
                    let f = camera.render(&screen, exposure_us, gain_db, seq, now_ns());
                    render_ms.push(t.elapsed().as_secs_f64() * 1e3);
                    f
                }
                Ok(None) => break,
                Err(e) => Err(e),
            },
            Producer::Chessboard { renderer, poses, hold, current, texture, started, rate, next_due } => {
                let now = Instant::now();
                if *next_due > now {
                    std::thread::sleep(*next_due - now);
                }
                *next_due = (*next_due + *rate).max(Instant::now());
                let k = (started.elapsed().as_secs_f64() / hold.as_secs_f64()) as usize % poses.len();
                if current.as_ref().is_none_or(|(i, _)| *i != k) {
                    *current = Some((k, Box::new(renderer.view(poses[k], texture.grid)?)));
                }
                let view =
                    &current.as_ref().map(|(_, v)| v).ok_or_else(|| ServeError::GigE("no view".into()))?;
                let t = Instant::now();
                let f = renderer.render(view, texture, exposure_us, gain_db, seq, now_ns());
                render_ms.push(t.elapsed().as_secs_f64() * 1e3);
                f
            }
        };
        match frame {
            Ok(f) => {
                failures = 0;
                // `stamp_ns` is when the screen (or chessboard) was captured.
                slot.publish(f.data, f.stamp_ns);
                seq += 1;
            }
            Err(e) => {
                failures += 1;
                tracing::warn!(error = %e, "no frame this time");
                if failures > 100 {
                    return Err(e.into());
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
    render_ms.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        render_ms.get(((render_ms.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN)
    };
    let summary = ServeSummary {
        rendered: seq,
        served: slot.served(),
        repeated: slot.repeated(),
        elapsed_s: t0.elapsed().as_secs_f64(),
        render_ms_p50: pct(0.5),
        render_ms_p99: pct(0.99),
    };
    drop(gige);
    Ok(summary)
}
