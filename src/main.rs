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
    /// Until the control loop lands the motion is SCRIPTED: the tanker flies
    /// straight and level (240 m/s, 4000 m on shipped defaults) and the
    /// receiver starts 8 m below and 33.5 m behind it and closes to the
    /// boom-release distance of 29.5 m, the boom held at its trail position.
    /// Needs only a config file; FlightGear is optional (packets to a host
    /// that is not listening are counted and warned about once a minute).
    Sim(SimArgs),
    /// Draw PNG plots from a telemetry CSV (written by sim, run or replay):
    /// pose error per axis (paper figs. 13-15), tanker-to-receptacle
    /// distance (fig. 16), boom against commands (figs. 17-18), LED detection
    /// error (fig. 11) and the latency histogram. Plots whose columns are
    /// empty are skipped. Needs a TrueType font (Debian's fonts-dejavu-core).
    Report(ReportArgs),
}

#[derive(Args)]
struct ReportArgs {
    /// Telemetry CSV file.
    telemetry: PathBuf,
    /// Directory for the PNG files (created if missing).
    #[arg(long, default_value = "out")]
    out: PathBuf,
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
        Command::Report(args) => run_report(args),
    }
}

fn run_report(args: ReportArgs) -> ExitCode {
    match aar_hil::report::run(&args.telemetry, &args.out) {
        Ok(files) => {
            for f in &files {
                println!("{}", f.display());
            }
            if files.is_empty() {
                eprintln!("warning: {}: no column held data to plot", args.telemetry.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            // A file the user named that cannot be read or parsed is bad input.
            let bad_input = matches!(
                e,
                aar_hil::report::ReportError::Io { .. } | aar_hil::report::ReportError::Table { .. }
            );
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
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
    let opts = SimOptions { duration: args.duration, fg_hosts: args.fg_addr, hold: args.hold };
    let result = rt.block_on(async {
        let shutdown = aar_hil::shutdown::on_signals()?;
        sim::run(cfg, opts, shutdown).await.map_err(anyhow::Error::from)
    });
    match result {
        Ok(summary) => {
            println!(
                "{{\"sim_time_s\":{:.3},\"separation_m\":{:.3},\"packets_sent\":{},\"refused\":{}}}",
                summary.sim_time_s, summary.separation_m, summary.sender.packets_sent, summary.sender.refused
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
