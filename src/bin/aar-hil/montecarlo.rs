//! `aar-hil montecarlo` and `margins`.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use aar_hil::config::Config;
use aar_hil::control::world::RunSetup;
use aar_hil::montecarlo::shard::Shard;
use aar_hil::synthetic::camera::Scene;

use crate::cli_error::CliError;
use crate::progress::Progress;
use crate::{load, print_json};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct MonteCarloArgs {
    #[command(subcommand)]
    action: Option<MonteCarloAction>,
    /// Config file.
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Number of runs of the whole campaign (all shards together).
    #[arg(long, default_value_t = 1000)]
    runs: usize,
    /// Turbulence level: none, light, moderate or severe (overrides the config).
    #[arg(long, required = true, value_parser = aar_hil::control::turbulence::TurbulenceLevel::parse)]
    turbulence: Option<aar_hil::control::turbulence::TurbulenceLevel>,
    /// Campaign seed; run i uses a seed derived from it and i alone.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Run only the K-th of N disjoint, contiguous ranges of the runs (0 <=
    /// K < N); needs --jsonl, whose files `montecarlo merge` combines.
    #[arg(long, value_name = "K/N", value_parser = Shard::parse, requires = "jsonl")]
    shard: Option<Shard>,
    /// Where to write one CSV row per run.
    #[arg(long, default_value = "montecarlo.csv")]
    csv: PathBuf,
    /// The measurement source: `model`, the statistical stand-in for the
    /// vision fitted to its errors (fast), or `pipeline`, the synthetic
    /// camera and the vision pipeline on every frame, in simulated time.
    #[arg(long, value_enum, default_value_t = VisionSource::Model)]
    vision: VisionSource,
    /// With --vision pipeline: what the camera sees besides the LEDs:
    /// `clean`, or `distractors` (a red beacon and a sun glint in view).
    #[arg(long, value_enum, default_value_t = SceneChoice::Clean)]
    scene: SceneChoice,
    /// Also write the campaign and one JSON line per run here (the shard
    /// file of --shard; a whole campaign is shard 0/1).
    #[arg(long, value_name = "FILE.jsonl")]
    jsonl: Option<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum VisionSource {
    Model,
    Pipeline,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SceneChoice {
    Clean,
    Distractors,
}

#[derive(Subcommand)]
enum MonteCarloAction {
    /// Combine the --jsonl files of a campaign's shards into the summary one
    /// machine would print for the same runs; a shard that is missing or was
    /// cut short is named, and nothing is summarised (exit 2).
    Merge {
        /// The shards' --jsonl files.
        #[arg(required = true, value_name = "SHARD.jsonl")]
        files: Vec<PathBuf>,
    },
}

#[derive(Args)]
pub(crate) struct MarginsArgs {
    /// Config file.
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
}

pub(crate) fn run_montecarlo(args: MonteCarloArgs) -> Result<(), CliError> {
    use aar_hil::montecarlo::{self, Campaign, MonteCarloOptions, RunRow};
    if let Some(MonteCarloAction::Merge { files }) = &args.action {
        return run_merge(files);
    }
    let Some(turbulence) = args.turbulence else {
        return Err(CliError::bad("--turbulence is required"));
    };
    let cfg = load(&args.config)?;
    if args.runs == 0 {
        return Err(CliError::bad("--runs must be at least 1"));
    }
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let range = shard.range(args.runs);
    let opts = MonteCarloOptions { runs: args.runs, level: turbulence, seed: args.seed };
    let step = (range.len() / 20).max(1);
    let start = std::time::Instant::now();
    eprintln!(
        "montecarlo: runs {}..{} of {} (shard {shard}), turbulence {}, seed {}, {} threads",
        range.start,
        range.end,
        args.runs,
        turbulence.name(),
        args.seed,
        rayon::current_num_threads()
    );
    // On a terminal a bar over the runs; otherwise a line every 5 %.
    let bar = Progress::new("montecarlo", Some(range.len() as u64));
    let progress = |done: usize, total: usize| {
        if bar.shown() {
            bar.set(done as u64, "runs");
        } else if done.is_multiple_of(step) || done == total {
            eprintln!("montecarlo: {done}/{total} runs ({:.1} s)", start.elapsed().as_secs_f64());
        }
    };
    let scene = match args.scene {
        SceneChoice::Clean => Scene::default(),
        SceneChoice::Distractors => Scene::with_distractors(),
    };
    let pipeline =
        |cfg: &Config, setup: &RunSetup, seed: u64| aar_hil::batch::pipeline_run(cfg, setup, seed, &scene);
    let (runner, vision): (&montecarlo::Runner<'_>, &str) = match args.vision {
        VisionSource::Model => (&montecarlo::model_run, "model"),
        VisionSource::Pipeline => (&pipeline, "pipeline"),
    };
    let result = montecarlo::run_range_with(&cfg, &opts, range, runner, vision, progress);
    bar.finish();
    let (records, summary) = result.map_err(CliError::failed)?;
    montecarlo::write_csv(&args.csv, &records).map_err(CliError::failed)?;
    eprintln!("montecarlo: wrote {} rows to {}", records.len(), args.csv.display());
    // The cost of simulated time: what a campaign of this kind will take.
    let simulated_s: f64 = records.iter().map(|r| r.outcome.sim_time_s).sum();
    let threads = rayon::current_num_threads();
    eprintln!(
        "montecarlo: {simulated_s:.1} s simulated in {:.1} s on {threads} thread(s): {:.1}x real time per thread",
        summary.wall_time_s,
        simulated_s / (summary.wall_time_s * threads as f64).max(1e-9)
    );
    if let Some(path) = &args.jsonl {
        let rows: Vec<RunRow> = records.iter().map(RunRow::from).collect();
        let campaign = Campaign { vision: vision.to_string(), ..Campaign::of(&cfg, &opts) };
        montecarlo::shard::write(path, &campaign, shard, &rows, summary.wall_time_s)
            .map_err(|e| CliError::failed(format!("{}: {e}", path.display())))?;
        eprintln!("montecarlo: wrote shard {shard} to {}", path.display());
    }
    print_json(&summary.to_json())
}

/// `montecarlo merge`: the summary of a campaign's shard files.
/// A shard file that is missing, cut short or from another campaign is bad
/// input (exit 2): nothing is summarised.
fn run_merge(files: &[PathBuf]) -> Result<(), CliError> {
    let summary = aar_hil::montecarlo::shard::merge(files).map_err(CliError::bad)?;
    print_json(&summary.to_json())
}

pub(crate) fn run_margins(args: MarginsArgs) -> Result<(), CliError> {
    use aar_hil::control::margins;
    let cfg = load(&args.config)?;
    let c = &cfg.control;
    let (design, m) = margins::boom_margins(&c.boom, c.dt_s).map_err(CliError::failed)?;
    let trim = c.boom.geometry().pose_to_reach(&c.docking_point_m());
    println!(
        "docking trim: elevation {:.2} deg, azimuth {:.2} deg, extension {:.3} m; dt {} s",
        trim.elevation_rad.to_degrees(),
        trim.azimuth_rad.to_degrees(),
        trim.extension_m,
        c.dt_s
    );
    let names = ["elevation", "azimuth", "telescope"];
    let steps = [1f64.to_radians(), 1f64.to_radians(), 0.3];
    for i in 0..3 {
        let g = design.gains[i];
        let l = m[i];
        println!(
            "{:<9}  Ki {:>9.4}  Kp {:>9.4}  Kd {:>8.4}   GM {:>6.2} dB at {:>6.2} rad/s   PM {:>6.2} deg at {:>5.2} rad/s   delay margin {:.3} s   |z|max {:.4}",
            names[i],
            g.ki,
            g.kp,
            g.kd,
            l.gain_margin_db,
            l.phase_crossover_rps,
            l.phase_margin_deg,
            l.gain_crossover_rps,
            l.delay_margin_s,
            l.closed_loop_radius
        );
    }
    for i in 0..3 {
        let s = margins::step_response(&c.boom, trim, cfg.world.airspeed_mps, c.dt_s, i, steps[i], 10.0)
            .map_err(CliError::failed)?;
        let (unit, input) = if i == 2 {
            ("m", format!("{:.3} m/s^2", s.peak_input))
        } else {
            ("deg", format!("{:.2} deg", s.peak_input.to_degrees()))
        };
        let size = if i == 2 { s.step } else { s.step.to_degrees() };
        println!(
            "step {:<9} {:.2} {unit}: overshoot {:.2} %, rise {:.3} s, 2% settling {:.3} s, steady-state error {:.3} %, peak input {input}, peak coupling {:.2e}",
            names[i],
            size,
            s.overshoot_pct,
            s.rise_s,
            s.settling_s,
            s.steady_state_error_pct,
            s.peak_cross_coupling
        );
    }
    Ok(())
}
