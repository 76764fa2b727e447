//! `aar-hil compare`: the paper's comparison of marker detectors (section
//! VII-A, fig. 11, Table I, figs. 12-15), in the closed loop.
//!
//! For each detector the digital simulation's approach runs in simulated
//! time ([`crate::batch::PipelineEpisode`]) with that detector's pose closing
//! the loop: same config, same turbulence seed, same camera-noise seed, so
//! the runs differ only by the detector (and what its measurements make the
//! controllers do). Per frame it records:
//!
//! - ε, eq. 43: the mean distance between the detected marker pixels and
//!   the true ones (the marker points' model coordinates projected with the
//!   true pose), over the frames the detector measured;
//! - the wall time of the pipeline's frame (detection, matching and the
//!   pipeline's own GLSDC), measured on one core (OpenCV on one thread);
//! - GLSDC and LHM solved again on the same marker points from the same
//!   start (the previous frame's pose; LHM from its rotation), each timed,
//!   and their position errors against the truth (eq. 44).
//!
//! It writes `fig11_marker_error.png` (ε per frame, every detector),
//! `pose_error_glsdc_lhm.png` (x, y, z error of GLSDC and LHM on the LED
//! run's markers, figs. 13-15), `compare.md` (Table I and each run's docking
//! outcome, and each detector's ε from varied starts:
//! [`start_dependence`]), `frames.csv` (one row per detector and frame)
//! and `template.png` (the rendered template of the feature matchers).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use super::start_dependence::{self, StartRow};
use super::{BLUE, GREEN, GREY, RED, ReportError, Series, draw_panels, register_font};
use crate::batch::{FrameRecord, PipelineEpisode};
use crate::calibration::CameraModel;
use crate::calibration::Pinhole;
use crate::config::Config;
use crate::control::episode::RunOutcome;
use crate::control::world::RunSetup;
use crate::synthetic::camera::Scene;
use crate::vision::pose::glsdc::{self, GlsdcSettings};
use crate::vision::pose::lhm::{self, LhmSettings};
use crate::vision::shape_template::Template;
use crate::vision::{MarkerDetector, Pipeline, TrackStatus, VisionError};

/// What to compare and where to write it.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub detectors: Vec<MarkerDetector>,
    pub out_dir: PathBuf,
    /// The camera-noise seed of every run (the turbulence seed is the config's).
    pub seed: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// A file or setting the user fixes (exit 2).
    #[error("{0}")]
    BadInput(String),
    #[error("{0}")]
    Report(#[from] ReportError),
    #[error("{detector}: {message}")]
    Run { detector: &'static str, message: String },
}

impl CompareError {
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(self, CompareError::BadInput(_))
    }
}

/// One frame of one run, as compared.
#[derive(Debug, Clone, Default)]
pub struct FrameRow {
    pub t_s: f64,
    pub status: Option<TrackStatus>,
    pub markers: usize,
    pub eps_px: Option<f64>,
    pub process_ms: f64,
    /// The pipeline's pose error (measured − true), m, when tracking.
    pub loop_error_m: Option<Vector3<f64>>,
    pub glsdc_error_m: Option<Vector3<f64>>,
    pub glsdc_ms: Option<f64>,
    pub lhm_error_m: Option<Vector3<f64>>,
    pub lhm_ms: Option<f64>,
    /// Why the frame gave no pose, when it did not.
    pub hold_reason: Option<String>,
}

/// One detector's run.
#[derive(Debug, Clone)]
pub struct DetectorRun {
    pub detector: MarkerDetector,
    pub outcome: RunOutcome,
    pub frames: Vec<FrameRow>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

/// Everything the command measured, and the files written.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub runs: Vec<DetectorRun>,
    /// Each detector from varied starts (single frames).
    pub starts: Vec<StartRow>,
    pub files: Vec<PathBuf>,
    pub markdown: String,
}

/// Runs the comparison and writes its files.
pub fn run(cfg: &Config, opts: &CompareOptions) -> Result<Comparison, CompareError> {
    // Table I is measured on one core: OpenCV must not spread a frame's work.
    let _ = opencv::core::set_num_threads(1);
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|source| ReportError::Io { path: opts.out_dir.clone(), source })?;
    // Every detector's setup first: a template that cannot be read is bad
    // input, reported before any run.
    let layout = cfg.vision.layout(None).map_err(|e| CompareError::BadInput(e.to_string()))?;
    for &d in &opts.detectors {
        let mut c = cfg.vision.clone();
        c.marker_detector = d;
        Pipeline::new(&c, &CameraModel::nominal(), layout.clone(), None).map_err(|e| match e {
            VisionError::Template { .. } => CompareError::BadInput(format!("vision.shape.template = {e}")),
            VisionError::Markers { .. } => CompareError::BadInput(e.to_string()),
            e => CompareError::Run { detector: d.as_str(), message: e.to_string() },
        })?;
    }
    if cfg.vision.shape.template.is_none() {
        let t = Template::render(cfg.vision.shape.marking_px, cfg.vision.shape.context)
            .map_err(|e| CompareError::Run { detector: "template", message: e.to_string() })?;
        let path = opts.out_dir.join("template.png");
        t.save(&path).map_err(|e| CompareError::Run { detector: "template", message: e.to_string() })?;
    }
    let k = Pinhole::of(&CameraModel::nominal());
    let glsdc = GlsdcSettings {
        max_iterations: cfg.vision.glsdc_max_iterations,
        tolerance: cfg.vision.glsdc_tolerance,
    };
    let lhm =
        LhmSettings { max_iterations: cfg.vision.lhm_max_iterations, tolerance: cfg.vision.lhm_tolerance };
    let setup = RunSetup { turbulence_seed: cfg.control.turbulence.seed, ..RunSetup::default() };
    let mut runs = Vec::new();
    for &detector in &opts.detectors {
        let mut c = cfg.clone();
        c.vision.marker_detector = detector;
        let started = Instant::now();
        let mut ep = PipelineEpisode::new(&c, &setup, opts.seed, &Scene::default())
            .map_err(|e| CompareError::Run { detector: detector.as_str(), message: e.to_string() })?;
        ep.record_frames();
        let outcome = ep.run_to_end(c.control.scenario.timeout_s);
        let wall_s = started.elapsed().as_secs_f64();
        let records = ep.records.take().unwrap_or_default();
        let frames = rows(&records, &k, &glsdc, &lhm);
        tracing::info!(
            detector = detector.as_str(),
            docked = outcome.docked,
            frames = frames.len(),
            wall_s = format!("{wall_s:.1}"),
            "compare: run done"
        );
        runs.push(DetectorRun { detector, outcome, frames, wall_s });
    }
    let mut files = write_plots(&runs, &opts.out_dir)?;
    let csv = opts.out_dir.join("frames.csv");
    std::fs::write(&csv, frames_csv(&runs))
        .map_err(|source| ReportError::Io { path: csv.clone(), source })?;
    files.push(csv);
    // The detectors' dependence on their start, from single frames.
    tracing::info!("compare: each detector from varied starts");
    let starts = start_dependence::measure(&cfg.vision, &layout, &opts.detectors, opts.seed)
        .map_err(|message| CompareError::Run { detector: "starts", message })?;
    let mut markdown = markdown(&runs);
    markdown.push('\n');
    markdown.push_str(&start_dependence::markdown(&starts));
    let md = opts.out_dir.join("compare.md");
    std::fs::write(&md, &markdown).map_err(|source| ReportError::Io { path: md.clone(), source })?;
    files.push(md);
    Ok(Comparison { runs, starts, files, markdown })
}

/// Per-frame rows: ε, the pipeline's time, and GLSDC and LHM again on the same points.
fn rows(records: &[FrameRecord], k: &Pinhole, glsdc_s: &GlsdcSettings, lhm_s: &LhmSettings) -> Vec<FrameRow> {
    let mut out = Vec::with_capacity(records.len());
    // The start of both solvers: the pose the pipeline held before this frame.
    let mut previous: Option<Isometry3<f64>> = None;
    for r in records {
        let mut row = FrameRow { t_s: r.t_s, process_ms: r.process_s * 1e3, ..FrameRow::default() };
        if let Some(m) = &r.measurement {
            row.status = Some(m.status);
            row.markers = m.marker_points.len();
            row.hold_reason.clone_from(&m.hold_reason);
            if !m.marker_points.is_empty() {
                let gaps: Vec<f64> = m
                    .marker_points
                    .iter()
                    .filter_map(|p| k.project(&(r.truth * p.model_m)).map(|t| (p.ideal_px - t).norm()))
                    .collect();
                row.eps_px = (!gaps.is_empty()).then(|| gaps.iter().sum::<f64>() / gaps.len() as f64);
            }
            if let (TrackStatus::Tracking, Some(pose)) = (m.status, m.cam_from_rcv) {
                row.loop_error_m = Some(pose.translation.vector - r.truth.translation.vector);
            }
            if m.status == TrackStatus::Tracking
                && let Some(start) = previous
            {
                let obj: Vec<Point3<f64>> = m.marker_points.iter().map(|p| p.model_m).collect();
                let img: Vec<Point2<f64>> = m.marker_points.iter().map(|p| p.ideal_px).collect();
                let w = vec![1.0; obj.len()];
                let t0 = Instant::now();
                let g = glsdc::solve(k, &obj, &img, &w, &start, glsdc_s);
                let g_ms = t0.elapsed().as_secs_f64() * 1e3;
                let t1 = Instant::now();
                let l = lhm::solve(k, &obj, &img, Some(&start.rotation), lhm_s);
                let l_ms = t1.elapsed().as_secs_f64() * 1e3;
                let truth_t = r.truth.translation.vector;
                if let Ok(g) = g {
                    row.glsdc_error_m = Some(g.estimate.cam_from_rcv.translation.vector - truth_t);
                    row.glsdc_ms = Some(g_ms);
                }
                if let Ok(l) = l {
                    row.lhm_error_m = Some(l.cam_from_rcv.translation.vector - truth_t);
                    row.lhm_ms = Some(l_ms);
                }
            }
            if m.cam_from_rcv.is_some() {
                previous = m.cam_from_rcv;
            }
        }
        out.push(row);
    }
    out
}

/// The value at quantile `q` (nearest rank) of `v`; `None` when empty.
#[must_use]
pub fn quantile(v: &[f64], q: f64) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    Some(s[((s.len() - 1) as f64 * q).round() as usize])
}

fn colour(d: MarkerDetector) -> plotters::style::RGBColor {
    match d {
        MarkerDetector::Leds => GREEN,
        MarkerDetector::Sift => BLUE,
        MarkerDetector::Orb => GREY,
        MarkerDetector::Snake => RED,
    }
}

fn write_plots(runs: &[DetectorRun], out_dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    register_font()?;
    let mut files = Vec::new();
    let path = out_dir.join("fig11_marker_error.png");
    let lines: Vec<Series<'_>> = runs
        .iter()
        .map(|r| Series {
            label: r.detector.as_str(),
            points: r.frames.iter().filter_map(|f| Some((f.t_s, f.eps_px?))).collect(),
            colour: colour(r.detector),
        })
        .collect();
    draw_panels(
        &path,
        "Marker detection error eps (eq. 43) per frame, each detector in the loop (paper fig. 11)",
        "time (s)",
        &[("eps (px)", lines)],
    )?;
    files.push(path);
    if let Some(led) = runs.iter().find(|r| r.detector == MarkerDetector::Leds).or(runs.first()) {
        let path = out_dir.join("pose_error_glsdc_lhm.png");
        let axis = |i: usize, label: &'static str| {
            let pick = |e: &Option<Vector3<f64>>| e.map(|v| v[i]);
            (
                label,
                vec![
                    Series {
                        label: "GLSDC",
                        points: led
                            .frames
                            .iter()
                            .filter_map(|f| Some((f.t_s, pick(&f.glsdc_error_m)?)))
                            .collect(),
                        colour: BLUE,
                    },
                    Series {
                        label: "LHM",
                        points: led
                            .frames
                            .iter()
                            .filter_map(|f| Some((f.t_s, pick(&f.lhm_error_m)?)))
                            .collect(),
                        colour: RED,
                    },
                ],
            )
        };
        let title = format!(
            "Position error of GLSDC and LHM on the {} markers (cam_from_rcv, paper figs. 13-15)",
            led.detector.as_str()
        );
        draw_panels(
            &path,
            &title,
            "time (s)",
            &[axis(0, "x error (m)"), axis(1, "y error (m)"), axis(2, "z error (m)")],
        )?;
        files.push(path);
    }
    Ok(files)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".into(), |x| format!("{x:.digits$}"))
}

fn rms(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (n > 0).then(|| (s / n as f64).sqrt())
}

/// Table I and the outcomes, as Markdown.
#[must_use]
pub fn markdown(runs: &[DetectorRun]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### Marker detectors in the loop (fig. 11, Table I)\n");
    let _ = writeln!(
        s,
        "| detector | frames | tracking | held | lost | ε median (px) | ε p95 (px) | time/frame median (ms) | p95 (ms) | position RMS x / y / z (m) | docked | final phase | miss (m) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in runs {
        let count = |st: TrackStatus| r.frames.iter().filter(|f| f.status == Some(st)).count();
        let eps: Vec<f64> = r.frames.iter().filter_map(|f| f.eps_px).collect();
        let ms: Vec<f64> = r.frames.iter().filter(|f| f.status.is_some()).map(|f| f.process_ms).collect();
        let axis = |i: usize| rms(r.frames.iter().filter_map(|f| f.loop_error_m.map(|e| e[i])));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} / {} | {} | {:?} | {:.3} |",
            r.detector.as_str(),
            r.frames.len(),
            count(TrackStatus::Tracking),
            count(TrackStatus::Held),
            count(TrackStatus::Lost),
            opt(quantile(&eps, 0.5), 2),
            opt(quantile(&eps, 0.95), 2),
            opt(quantile(&ms, 0.5), 2),
            opt(quantile(&ms, 0.95), 2),
            opt(axis(0), 3),
            opt(axis(1), 3),
            opt(axis(2), 3),
            if r.outcome.docked { "yes" } else { "no" },
            r.outcome.final_phase,
            r.outcome.miss_m,
        );
    }
    let _ = writeln!(s, "\n### Pose methods on the same marker points (Table I, figs. 12-15)\n");
    let _ = writeln!(
        s,
        "| markers of | method | frames | time median (ms) | p95 (ms) | error RMS x / y / z (m) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for r in runs {
        for (name, pick) in [("GLSDC", 0usize), ("LHM", 1)] {
            let ms: Vec<f64> =
                r.frames.iter().filter_map(|f| if pick == 0 { f.glsdc_ms } else { f.lhm_ms }).collect();
            let err = |i: usize| {
                rms(r.frames.iter().filter_map(|f| {
                    let e = if pick == 0 { f.glsdc_error_m } else { f.lhm_error_m };
                    e.map(|e| e[i])
                }))
            };
            let _ = writeln!(
                s,
                "| {} | {name} | {} | {} | {} | {} / {} / {} |",
                r.detector.as_str(),
                ms.len(),
                opt(quantile(&ms, 0.5), 3),
                opt(quantile(&ms, 0.95), 3),
                opt(err(0), 3),
                opt(err(1), 3),
                opt(err(2), 3),
            );
        }
    }
    s
}

fn frames_csv(runs: &[DetectorRun]) -> String {
    let mut s = String::from(
        "detector,t_s,status,markers,eps_px,process_ms,loop_err_x_m,loop_err_y_m,loop_err_z_m,glsdc_err_x_m,glsdc_err_y_m,glsdc_err_z_m,glsdc_ms,lhm_err_x_m,lhm_err_y_m,lhm_err_z_m,lhm_ms,hold_reason\n",
    );
    let v3 = |e: &Option<Vector3<f64>>| match e {
        Some(e) => format!("{:.5},{:.5},{:.5}", e.x, e.y, e.z),
        None => ",,".into(),
    };
    let o = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.5}"));
    for r in runs {
        for f in &r.frames {
            let _ = writeln!(
                s,
                "{},{:.4},{},{},{},{:.4},{},{},{},{},{},\"{}\"",
                r.detector.as_str(),
                f.t_s,
                f.status.map_or("error", TrackStatus::as_str),
                f.markers,
                o(f.eps_px),
                f.process_ms,
                v3(&f.loop_error_m),
                v3(&f.glsdc_error_m),
                o(f.glsdc_ms),
                v3(&f.lhm_error_m),
                o(f.lhm_ms),
                f.hold_reason.as_deref().unwrap_or("").replace('"', "'"),
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), Some(51.0));
        assert_eq!(quantile(&v, 0.95), Some(95.0));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
