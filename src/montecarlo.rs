//! Monte Carlo docking: many independent runs in parallel (rayon), each
//! with its own turbulence, vision-noise stream and initial offset, all
//! derived from one seed so any row can be reproduced.
//!
//! Run `i` of a campaign depends only on the campaign's seed and `i`, so a
//! campaign can be cut into shards (disjoint ranges of `i`, [`shard`]) that
//! run on different machines and merge into the summary one machine would
//! have computed: the summary is a function of the per-run rows alone
//! ([`RunRow`], the JSON-lines records), taken in run order.

pub mod shard;

use std::collections::BTreeMap;
use std::io::Write;
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::control::appearance_draw::AppearanceDraw;
use crate::control::episode::{Episode, RunOutcome, VisionStats};
use crate::control::noise::{Gaussian, sub_seed};
use crate::control::turbulence::TurbulenceLevel;
use crate::control::world::{RunSetup, WorldError};

/// What a Monte Carlo campaign is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonteCarloOptions {
    pub runs: usize,
    pub level: TurbulenceLevel,
    pub seed: u64,
}

/// One run's inputs and result.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub run: usize,
    pub run_seed: u64,
    pub initial_offset_m: Vector3<f64>,
    pub outcome: RunOutcome,
    /// With the vision pipeline in the loop.
    pub vision: Option<VisionStats>,
}

/// What one campaign member runs: the world with its measurement source,
/// from the run's setup and seed, to its end. [`model_run`] is the
/// statistical vision model's; the batch simulation's puts the vision
/// pipeline in the loop (`crate::batch`).
pub type Runner<'a> =
    dyn Fn(&Config, &RunSetup, u64) -> Result<(RunOutcome, Option<VisionStats>), WorldError> + Sync + 'a;

/// A run with the measurement source the config names (the statistical
/// vision model, or the true pose).
pub fn model_run(
    cfg: &Config,
    setup: &RunSetup,
    run_seed: u64,
) -> Result<(RunOutcome, Option<VisionStats>), WorldError> {
    let mut ep = Episode::new(&cfg.control, &cfg.world, setup, run_seed)?;
    Ok((ep.run_to_end(cfg.control.scenario.timeout_s), None))
}

/// The campaign's statistics, and the last line `aar-hil montecarlo` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub runs: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// Wilson score interval, 95 %.
    pub ci95_low: f64,
    pub ci95_high: f64,
    /// 95th percentile (nearest rank) of the miss distance, m.
    pub p95_miss_m: f64,
    pub mean_miss_m: f64,
    pub max_miss_m: f64,
    /// Time from the start to contact over the docked runs: median and 95th
    /// percentile (nearest rank), s (None when none docked).
    #[serde(default)]
    pub median_time_to_dock_s: Option<f64>,
    #[serde(default)]
    pub p95_time_to_dock_s: Option<f64>,
    /// Turbulence level name.
    pub turbulence: String,
    pub sigma_mps: f64,
    /// The measurement source ([`Campaign::vision`]).
    pub vision: String,
    /// Campaign seed.
    pub seed: u64,
    /// Time the runs took; for a merged campaign, the sum over its shards.
    pub wall_time_s: f64,
    /// Failed runs per final phase name.
    pub failures: BTreeMap<String, usize>,
}

/// One run's result as a flat record: a JSON line of `--jsonl` and of a
/// shard file, and what the summary is computed from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    pub run: usize,
    pub run_seed: u64,
    pub offset_x_m: f64,
    pub offset_y_m: f64,
    pub offset_z_m: f64,
    pub docked: bool,
    pub final_state: String,
    pub miss_m: f64,
    pub closure_mps: Option<f64>,
    pub contact_time_s: Option<f64>,
    pub sim_time_s: f64,
    pub attempts: u32,
    pub frames: u64,
    pub frames_dropped: u64,
    pub reason: String,
    /// With the vision pipeline in the loop: frames it tracked, its first
    /// lock, and its worst position error over the tracked frames (m).
    pub frames_tracked: Option<u64>,
    pub first_lock_frame: Option<u64>,
    pub worst_error_m: Option<f64>,
    /// With the vision pipeline in the loop: the camera's look this run
    /// drew from `[control.montecarlo.appearance]`.
    pub appearance: Option<AppearanceDraw>,
}

impl From<&RunRecord> for RunRow {
    fn from(r: &RunRecord) -> Self {
        let o = &r.outcome;
        Self {
            run: r.run,
            run_seed: r.run_seed,
            offset_x_m: r.initial_offset_m.x,
            offset_y_m: r.initial_offset_m.y,
            offset_z_m: r.initial_offset_m.z,
            docked: o.docked,
            final_state: o.final_phase.name().to_string(),
            miss_m: o.miss_m,
            closure_mps: o.closure_at_contact_mps,
            contact_time_s: o.contact_time_s,
            sim_time_s: o.sim_time_s,
            attempts: o.attempts,
            frames: o.frames,
            frames_dropped: o.frames_dropped,
            reason: o.last_reason.clone(),
            frames_tracked: r.vision.map(|v| v.frames_tracked),
            first_lock_frame: r.vision.and_then(|v| v.first_lock_frame),
            worst_error_m: r.vision.map(|v| v.worst_error_m),
            appearance: r.vision.and_then(|v| v.appearance),
        }
    }
}

/// Errors of a campaign.
#[derive(Debug, thiserror::Error)]
pub enum MonteCarloError {
    #[error("run {run}: {source}")]
    World {
        run: usize,
        #[source]
        source: WorldError,
    },
    #[error("--runs must be at least 1")]
    NoRuns,
    #[error("{path}: cannot write CSV: {source}")]
    Csv {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Runs one campaign member with the statistical vision model.
pub fn run_one(cfg: &Config, run: usize, seed: u64) -> Result<RunRecord, MonteCarloError> {
    run_one_with(cfg, run, seed, &model_run)
}

/// Runs one campaign member with `runner`: its seed, turbulence and initial
/// offset come from the campaign seed and `run` alone.
pub fn run_one_with(
    cfg: &Config,
    run: usize,
    seed: u64,
    runner: &Runner<'_>,
) -> Result<RunRecord, MonteCarloError> {
    let (run_seed, setup) = run_setup(cfg, run, seed);
    let initial_offset_m = setup.initial_offset_m;
    let (outcome, vision) =
        runner(cfg, &setup, run_seed).map_err(|source| MonteCarloError::World { run, source })?;
    Ok(RunRecord { run, run_seed, initial_offset_m, outcome, vision })
}

/// Run `run`'s seed and setup (turbulence seed, initial offset) in the
/// campaign of `seed`.
#[must_use]
pub fn run_setup(cfg: &Config, run: usize, seed: u64) -> (u64, RunSetup) {
    let run_seed = sub_seed(seed, run as u64);
    let mut g = Gaussian::new(sub_seed(run_seed, 11));
    let spread = Vector3::from(cfg.control.montecarlo.initial_offset_m);
    let initial_offset_m = Vector3::from_fn(|k, _| (2.0 * g.uniform() - 1.0) * spread[k]);
    (run_seed, RunSetup { turbulence_seed: sub_seed(run_seed, 10), initial_offset_m })
}

/// Runs the campaign in parallel; `progress(done, total)` is called from the
/// workers after each run.
pub fn run(
    cfg: &Config,
    opts: &MonteCarloOptions,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(Vec<RunRecord>, Summary), MonteCarloError> {
    run_range(cfg, opts, 0..opts.runs, progress)
}

/// Runs the members `runs` of the campaign (a shard of it, [`shard::Shard`])
/// in parallel; the summary is over those runs.
pub fn run_range(
    cfg: &Config,
    opts: &MonteCarloOptions,
    runs: Range<usize>,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(Vec<RunRecord>, Summary), MonteCarloError> {
    run_range_with(cfg, opts, runs, &model_run, "model", progress)
}

/// [`run_range`] with each member run by `runner`; `vision` names the
/// measurement source in the campaign (shards of different sources do not
/// merge).
pub fn run_range_with(
    cfg: &Config,
    opts: &MonteCarloOptions,
    runs: Range<usize>,
    runner: &Runner<'_>,
    vision: &str,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(Vec<RunRecord>, Summary), MonteCarloError> {
    if opts.runs == 0 {
        return Err(MonteCarloError::NoRuns);
    }
    let mut cfg = cfg.clone();
    // The command line's level is authoritative: drop any σ override.
    cfg.control.turbulence.level = opts.level;
    cfg.control.turbulence.sigma_mps = None;
    let start = Instant::now();
    let done = AtomicUsize::new(0);
    let total = runs.len();
    let records: Result<Vec<RunRecord>, MonteCarloError> = runs
        .into_par_iter()
        .map(|i| {
            let r = run_one_with(&cfg, i, opts.seed, runner);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            r
        })
        .collect();
    let records = records?;
    let rows: Vec<RunRow> = records.iter().map(RunRow::from).collect();
    let campaign = Campaign { vision: vision.to_string(), ..Campaign::of(&cfg, opts) };
    let summary = summarise(&rows, &campaign, start.elapsed().as_secs_f64());
    Ok((records, summary))
}

/// What makes two runs members of the same campaign: the same seed,
/// turbulence and number of runs (the config is the user's to keep equal;
/// its σ is recorded).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    pub runs: usize,
    pub seed: u64,
    pub turbulence: String,
    pub sigma_mps: f64,
    /// The measurement source: `model` (the statistical vision model) or
    /// `pipeline` (the vision pipeline on rendered frames).
    pub vision: String,
}

impl Campaign {
    /// The campaign `opts` asks for under `cfg`.
    #[must_use]
    pub fn of(cfg: &Config, opts: &MonteCarloOptions) -> Self {
        let mut turbulence = cfg.control.turbulence.clone();
        turbulence.level = opts.level;
        turbulence.sigma_mps = None;
        Self {
            runs: opts.runs,
            seed: opts.seed,
            turbulence: opts.level.name().to_string(),
            sigma_mps: turbulence.sigma_at(cfg.world.altitude_m),
            vision: "model".into(),
        }
    }
}

/// Wilson score interval for `k` successes in `n` trials at z = 1.96.
#[must_use]
pub fn wilson95(k: usize, n: usize) -> (f64, f64) {
    let (k, n) = (k as f64, n as f64);
    let z = 1.959_963_984_540_054_f64;
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Nearest-rank percentile of unsorted data (`q` in (0, 1]).
#[must_use]
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// The statistics of `rows` (in run order) of `campaign`.
#[must_use]
pub fn summarise(rows: &[RunRow], campaign: &Campaign, wall_time_s: f64) -> Summary {
    let n = rows.len();
    let successes = rows.iter().filter(|r| r.docked).count();
    let (ci95_low, ci95_high) = wilson95(successes, n);
    let misses: Vec<f64> = rows.iter().map(|r| r.miss_m).collect();
    let docking: Vec<f64> = rows.iter().filter(|r| r.docked).filter_map(|r| r.contact_time_s).collect();
    let time_to_dock = |q: f64| (!docking.is_empty()).then(|| percentile(&docking, q));
    let mut failures = BTreeMap::new();
    for r in rows.iter().filter(|r| !r.docked) {
        *failures.entry(r.final_state.clone()).or_insert(0) += 1;
    }
    Summary {
        runs: n,
        successes,
        success_rate: successes as f64 / n as f64,
        ci95_low,
        ci95_high,
        p95_miss_m: percentile(&misses, 0.95),
        mean_miss_m: misses.iter().sum::<f64>() / n as f64,
        max_miss_m: misses.iter().copied().fold(0.0, f64::max),
        median_time_to_dock_s: time_to_dock(0.5),
        p95_time_to_dock_s: time_to_dock(0.95),
        turbulence: campaign.turbulence.clone(),
        sigma_mps: campaign.sigma_mps,
        vision: campaign.vision.clone(),
        seed: campaign.seed,
        wall_time_s,
        failures,
    }
}

/// Writes one CSV row per run.
pub fn write_csv(path: &Path, records: &[RunRecord]) -> Result<(), MonteCarloError> {
    let err = |source| MonteCarloError::Csv { path: path.display().to_string(), source };
    let file = std::fs::File::create(path).map_err(err)?;
    let mut w = std::io::BufWriter::new(file);
    let mut write = || -> std::io::Result<()> {
        writeln!(
            w,
            "run,run_seed,offset_x_m,offset_y_m,offset_z_m,docked,final_state,miss_m,closure_mps,contact_time_s,sim_time_s,attempts,frames,frames_dropped,reason,frames_tracked,first_lock_frame,worst_error_m,exposure,defocus_sigma_px,motion_blur_px,motion_blur_deg,red_beacon,sun_glint_u,sun_glint_v,boom_occlusion"
        )?;
        for r in records {
            let o = &r.outcome;
            let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.4},{},{},{:.4},{},{},{:.2},{},{},{},\"{}\",{},{},{},{}",
                r.run,
                r.run_seed,
                r.initial_offset_m.x,
                r.initial_offset_m.y,
                r.initial_offset_m.z,
                o.docked,
                o.final_phase.name(),
                o.miss_m,
                opt(o.closure_at_contact_mps),
                opt(o.contact_time_s),
                o.sim_time_s,
                o.attempts,
                o.frames,
                o.frames_dropped,
                o.last_reason.replace('"', "'"),
                r.vision.map_or(String::new(), |v| v.frames_tracked.to_string()),
                r.vision.and_then(|v| v.first_lock_frame).map_or(String::new(), |f| f.to_string()),
                opt(r.vision.map(|v| v.worst_error_m)),
                appearance_csv(r.vision.and_then(|v| v.appearance)),
            )?;
        }
        w.flush()
    };
    write().map_err(err)
}

/// The CSV columns of a run's drawn look (empty without one).
fn appearance_csv(a: Option<AppearanceDraw>) -> String {
    let Some(a) = a else { return ",,,,,,,".into() };
    let glint = |k: usize| a.sun_glint_at.map_or(String::new(), |g| format!("{:.4}", g[k]));
    format!(
        "{:.4},{:.3},{:.3},{:.1},{},{},{},{}",
        a.exposure,
        a.defocus_sigma_px,
        a.motion_blur_px,
        a.motion_blur_deg,
        a.red_beacon,
        glint(0),
        glint(1),
        a.boom_occlusion
    )
}

impl Summary {
    /// The last-line JSON object of `aar-hil montecarlo`.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_and_percentile() {
        let (lo, hi) = wilson95(950, 1000);
        // Reference: 0.9346..0.9626 for 950/1000.
        assert!((lo - 0.9346).abs() < 1e-3 && (hi - 0.9626).abs() < 1e-3, "{lo} {hi}");
        let (lo, hi) = wilson95(1000, 1000);
        assert!(lo > 0.996 && hi == 1.0);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.95), 95.0);
    }

    #[test]
    fn time_to_dock_is_over_the_docked_runs() {
        let row = |run: usize, docked: bool, t: Option<f64>| RunRow {
            run,
            run_seed: 0,
            offset_x_m: 0.0,
            offset_y_m: 0.0,
            offset_z_m: 0.0,
            docked,
            final_state: if docked { "contact" } else { "abort" }.into(),
            miss_m: 0.1,
            closure_mps: None,
            contact_time_s: t,
            sim_time_s: 20.0,
            attempts: 1,
            frames: 0,
            frames_dropped: 0,
            reason: String::new(),
            frames_tracked: None,
            first_lock_frame: None,
            worst_error_m: None,
            appearance: None,
        };
        let campaign =
            Campaign { runs: 4, seed: 0, turbulence: "light".into(), sigma_mps: 1.0, vision: "model".into() };
        // A failed run's contact time (a touch outside the envelope) is not a docking.
        let rows = [
            row(0, true, Some(17.0)),
            row(1, false, Some(5.0)),
            row(2, true, Some(19.0)),
            row(3, true, Some(18.0)),
        ];
        let s = summarise(&rows, &campaign, 1.0);
        assert_eq!((s.median_time_to_dock_s, s.p95_time_to_dock_s), (Some(18.0), Some(19.0)));
        let s = summarise(&rows[1..2], &campaign, 1.0);
        assert_eq!((s.median_time_to_dock_s, s.p95_time_to_dock_s), (None, None));
    }
}
