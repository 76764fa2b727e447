//! Monte Carlo docking: many independent runs in parallel (rayon), each
//! with its own turbulence, vision-noise stream and initial offset, all
//! derived from one seed so any row can be reproduced.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::episode::{Episode, RunOutcome};
use super::noise::{Gaussian, sub_seed};
use super::turbulence::TurbulenceLevel;
use super::world::{RunSetup, WorldError};
use crate::config::Config;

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
}

/// The campaign's statistics.
#[derive(Debug, Clone, PartialEq)]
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
    pub sigma_mps: f64,
    pub wall_time_s: f64,
    /// Failed runs per final phase name.
    pub failures: Vec<(String, usize)>,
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

/// Runs one campaign member.
pub fn run_one(cfg: &Config, run: usize, seed: u64) -> Result<RunRecord, MonteCarloError> {
    let run_seed = sub_seed(seed, run as u64);
    let mut g = Gaussian::new(sub_seed(run_seed, 11));
    let spread = Vector3::from(cfg.control.montecarlo.initial_offset_m);
    let initial_offset_m = Vector3::from_fn(|k, _| (2.0 * g.uniform() - 1.0) * spread[k]);
    let setup = RunSetup { turbulence_seed: sub_seed(run_seed, 10), initial_offset_m };
    let mut ep =
        Episode::new(cfg, &setup, run_seed).map_err(|source| MonteCarloError::World { run, source })?;
    let outcome = ep.run_to_end(cfg.control.scenario.timeout_s);
    Ok(RunRecord { run, run_seed, initial_offset_m, outcome })
}

/// Runs the campaign in parallel; `progress(done, total)` is called from the
/// workers after each run.
pub fn run(
    cfg: &Config,
    opts: &MonteCarloOptions,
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
    let records: Result<Vec<RunRecord>, MonteCarloError> = (0..opts.runs)
        .into_par_iter()
        .map(|i| {
            let r = run_one(&cfg, i, opts.seed);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, opts.runs);
            r
        })
        .collect();
    let records = records?;
    let sigma = cfg.control.turbulence.sigma_at(cfg.world.altitude_m);
    let summary = summarise(&records, sigma, start.elapsed().as_secs_f64());
    Ok((records, summary))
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

fn summarise(records: &[RunRecord], sigma_mps: f64, wall_time_s: f64) -> Summary {
    let n = records.len();
    let successes = records.iter().filter(|r| r.outcome.docked).count();
    let (ci95_low, ci95_high) = wilson95(successes, n);
    let misses: Vec<f64> = records.iter().map(|r| r.outcome.miss_m).collect();
    let mut failures: Vec<(String, usize)> = Vec::new();
    for r in records.iter().filter(|r| !r.outcome.docked) {
        let name = r.outcome.final_phase.name().to_string();
        match failures.iter_mut().find(|(k, _)| *k == name) {
            Some((_, c)) => *c += 1,
            None => failures.push((name, 1)),
        }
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
        sigma_mps,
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
            "run,run_seed,offset_x_m,offset_y_m,offset_z_m,docked,final_state,miss_m,closure_mps,contact_time_s,sim_time_s,attempts,frames,frames_dropped,reason"
        )?;
        for r in records {
            let o = &r.outcome;
            let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.4},{},{},{:.4},{},{},{:.2},{},{},{},\"{}\"",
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
            )?;
        }
        w.flush()
    };
    write().map_err(err)
}

impl Summary {
    /// The last-line JSON object of `aar-hil montecarlo`.
    #[must_use]
    pub fn to_json(&self, level: TurbulenceLevel, seed: u64) -> String {
        let failures: Vec<String> = self.failures.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
        format!(
            "{{\"runs\":{},\"successes\":{},\"success_rate\":{:.4},\"ci95_low\":{:.4},\"ci95_high\":{:.4},\"p95_miss_m\":{:.4},\"mean_miss_m\":{:.4},\"max_miss_m\":{:.4},\"turbulence\":\"{}\",\"sigma_mps\":{:.3},\"seed\":{},\"wall_time_s\":{:.2},\"failures\":{{{}}}}}",
            self.runs,
            self.successes,
            self.success_rate,
            self.ci95_low,
            self.ci95_high,
            self.p95_miss_m,
            self.mean_miss_m,
            self.max_miss_m,
            level.name(),
            self.sigma_mps,
            seed,
            self.wall_time_s,
            failures.join(",")
        )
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
}
