//! The `aar-hil` command line: parse, set up logging, load the config, and
//! hand over to the library. Exit status 2 means bad input (arguments or a
//! config file); 1 means a failure while running.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use tracing_subscriber::EnvFilter;

use aar_hil::config::{Config, ConfigError};
use aar_hil::sim::{self, SimOptions};

#[derive(Parser)]
#[command(
    name = "aar-hil",
    version,
    about = "Vision-based aerial refuelling hardware-in-the-loop daemon (Duan & Zhang, IEEE TIM 2015)"
)]
struct Cli {
    /// More log output (-v debug, -vv trace). RUST_LOG overrides both flags.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Less log output (-q warnings only, -qq errors only).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, conflicts_with = "verbose")]
    quiet: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the digital simulation and send it to FlightGear over UDP multiplayer.
    ///
    /// The receiver flies level (240 m/s, 4000 m on shipped defaults) with its
    /// receptacle starting 33.5 m behind and 8 m below the tanker; the tanker's
    /// APF stationkeeping closes to the docking point, the boom is released
    /// below 29.5 m and docks. Turbulence, the boom, the controllers and the
    /// scenario come from the [control] config. Without --duration the run
    /// ends when the scenario does and prints a JSON summary as its last line.
    /// FlightGear is optional (packets to a host that is not listening are
    /// counted and warned about once a minute).
    Sim(SimArgs),
    /// Run many docking attempts in parallel and report the success rate.
    ///
    /// Each run draws its own turbulence, vision-noise stream and initial
    /// offset from --seed. Progress goes to stderr, one CSV row per run to
    /// --csv, and a JSON summary is the last line on stdout.
    Montecarlo(MonteCarloArgs),
    /// Print the boom controller's LQR gains, loop margins and step responses.
    Margins(MarginsArgs),
}

#[derive(Args)]
struct MonteCarloArgs {
    /// Config file.
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Number of runs.
    #[arg(long, default_value_t = 1000)]
    runs: usize,
    /// Turbulence level: none, light, moderate or severe (overrides the config).
    #[arg(long, value_parser = aar_hil::control::turbulence::TurbulenceLevel::parse)]
    turbulence: aar_hil::control::turbulence::TurbulenceLevel,
    /// Campaign seed; run i uses a seed derived from it.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where to write one CSV row per run.
    #[arg(long, default_value = "montecarlo.csv")]
    csv: PathBuf,
}

#[derive(Args)]
struct MarginsArgs {
    /// Config file.
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
}

#[derive(Args)]
struct SimArgs {
    /// Config file.
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Run this many seconds, then exit 0 (default: until SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration)]
    duration: Option<Duration>,
    /// FlightGear MP input HOST:PORT (repeatable); replaces flightgear.hosts.
    #[arg(long = "fg-addr", value_name = "HOST:PORT", value_parser = parse_fg_addr)]
    fg_addr: Vec<String>,
    /// Hold both aircraft still at their start positions (zero velocity), to
    /// check what FlightGear shows against what was sent.
    #[arg(long)]
    hold: bool,
    /// Write a per-tick telemetry CSV (phase, poses, boom, tip distance) here.
    #[arg(long, value_name = "PATH")]
    telemetry: Option<PathBuf>,
}

fn parse_duration(s: &str) -> Result<Duration, String> {
    let secs: f64 = s.parse().map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if !secs.is_finite() || secs <= 0.0 {
        return Err(format!("{s}: must be a positive number of seconds"));
    }
    Ok(Duration::from_secs_f64(secs))
}

fn parse_fg_addr(s: &str) -> Result<String, String> {
    aar_hil::flightgear::config::parse_host_port(s).map(|_| s.to_string())
}

fn init_logging(verbose: u8, quiet: u8) {
    let level = match (verbose, quiet) {
        (0, 0) => "info",
        (1, _) => "debug",
        (v, _) if v >= 2 => "trace",
        (_, 1) => "warn",
        _ => "error",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    // Under systemd the journal adds its own timestamps and shows no colours.
    let journald = std::env::var_os("JOURNAL_STREAM").is_some();
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    if journald {
        builder.with_ansi(false).without_time().init();
    } else {
        builder.init();
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose, cli.quiet);
    match cli.command {
        Command::Sim(args) => run_sim(args),
        Command::Montecarlo(args) => run_montecarlo(args),
        Command::Margins(args) => run_margins(args),
    }
}

fn load(path: &std::path::Path) -> Result<Config, ExitCode> {
    Config::load(path).map_err(|e: ConfigError| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

fn runtime() -> Result<tokio::runtime::Runtime, ExitCode> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| {
        eprintln!("error: cannot start the async runtime: {e}");
        ExitCode::from(1)
    })
}

fn run_sim(args: SimArgs) -> ExitCode {
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let rt = match runtime() {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    let opts = SimOptions {
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: args.hold,
        telemetry: args.telemetry,
    };
    let result = rt.block_on(async {
        let shutdown = aar_hil::shutdown::on_signals()?;
        sim::run(cfg, opts, shutdown).await.map_err(anyhow::Error::from)
    });
    match result {
        Ok(summary) => {
            println!(
                "{{\"sim_time_s\":{:.3},\"separation_m\":{:.3},\"packets_sent\":{},\"refused\":{},\"final_state\":\"{}\",\"docked\":{},\"miss_m\":{:.4}}}",
                summary.sim_time_s,
                summary.separation_m,
                summary.sender.packets_sent,
                summary.sender.refused,
                summary.final_state,
                summary.docked,
                summary.miss_m
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run_montecarlo(args: MonteCarloArgs) -> ExitCode {
    use aar_hil::control::montecarlo::{self, MonteCarloOptions};
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    if args.runs == 0 {
        eprintln!("error: --runs must be at least 1");
        return ExitCode::from(2);
    }
    let opts = MonteCarloOptions { runs: args.runs, level: args.turbulence, seed: args.seed };
    let step = (args.runs / 20).max(1);
    let start = std::time::Instant::now();
    eprintln!(
        "montecarlo: {} runs, turbulence {}, seed {}, {} threads",
        args.runs,
        args.turbulence.name(),
        args.seed,
        rayon::current_num_threads()
    );
    let progress = |done: usize, total: usize| {
        if done.is_multiple_of(step) || done == total {
            eprintln!("montecarlo: {done}/{total} runs ({:.1} s)", start.elapsed().as_secs_f64());
        }
    };
    let (records, summary) = match montecarlo::run(&cfg, &opts, progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = montecarlo::write_csv(&args.csv, &records) {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    eprintln!("montecarlo: wrote {} rows to {}", records.len(), args.csv.display());
    println!("{}", summary.to_json(args.turbulence, args.seed));
    ExitCode::SUCCESS
}

fn run_margins(args: MarginsArgs) -> ExitCode {
    use aar_hil::control::margins;
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let c = &cfg.control;
    let (design, m) = match margins::boom_margins(&c.boom, c.dt_s) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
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
        match margins::step_response(&c.boom, trim, cfg.world.airspeed_mps, c.dt_s, i, steps[i], 10.0) {
            Ok(s) => {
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
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(1);
            }
        }
    }
    ExitCode::SUCCESS
}
