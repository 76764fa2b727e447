//! `aar-hil sim`: the digital simulation through the daemon.

use super::*;

#[derive(Args)]
pub(crate) struct SimArgs {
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
    /// Directory for telemetry.csv and the report's PNG plots.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Skip drawing the report at the end.
    #[arg(long)]
    no_report: bool,
    /// Frame rate of the synthetic camera, Hz.
    #[arg(long, default_value_t = 30.0)]
    frame_rate: f64,
    /// Also write OUT/telemetry.mcap: the telemetry records (JSON) and the
    /// camera frames (ROS 2 sensor_msgs/msg/Image), replayable with `aar-hil
    /// replay`. Frames with sensor noise hardly compress: the synthetic
    /// camera's take ~0.7 MB each, 22 MB/s at 30 fps.
    #[arg(long)]
    mcap: bool,
}

pub(crate) fn run_sim(args: SimArgs) -> ExitCode {
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let opts = DaemonOptions {
        source: SourceKind::SyntheticWorld,
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: args.hold,
        out_dir: args.out.clone(),
        model: None,
        frame_rate_hz: args.frame_rate,
        mode: "sim",
        mcap: args.mcap,
    };
    drive(cfg, opts, !args.no_report)
}
