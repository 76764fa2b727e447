//! `aar-hil run`: the rig, the configured camera through the daemon.

use super::*;

#[derive(Args)]
pub(crate) struct RunArgs {
    /// Config file; needs a [camera] section.
    #[arg(long, default_value = "config/hil.toml")]
    config: PathBuf,
    /// Camera model (OpenCV FileStorage or ROS camera_info YAML); default:
    /// calibration/nominal-700x540.yml's nominal camera.
    #[arg(long, value_name = "FILE.yml")]
    calibration: Option<PathBuf>,
    /// Stop after this long (default: when the scenario ends, or on SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration)]
    duration: Option<Duration>,
    /// FlightGear MP input HOST:PORT (repeatable); replaces flightgear.hosts.
    #[arg(long = "fg-addr", value_name = "HOST:PORT", value_parser = parse_fg_addr)]
    fg_addr: Vec<String>,
    /// Directory for telemetry.csv and the report.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Write the vision's debug images (saliency map, LED mask, and an
    /// overlay with the detected and reprojected LEDs) of some frames here.
    #[arg(long, value_name = "DIR")]
    debug_dir: Option<PathBuf>,
    /// With --debug-dir: one frame in this many.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..))]
    debug_every: u64,
    /// With --debug-dir: at most this many frames.
    #[arg(long, default_value_t = 10)]
    debug_frames: u64,
    /// Also write OUT/telemetry.mcap: the telemetry records (JSON) and the
    /// camera frames (ROS 2 sensor_msgs/msg/Image), replayable with `aar-hil
    /// replay`. Frames with sensor noise hardly compress: the synthetic
    /// camera's take ~0.7 MB each, 22 MB/s at 30 fps.
    #[arg(long)]
    mcap: bool,
}

pub(crate) fn run_rig(args: RunArgs) -> ExitCode {
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let Some(camera) = cfg.camera.clone() else {
        eprintln!(
            "error: {}: no [camera] section: the rig needs a camera (or a replay)",
            args.config.display()
        );
        return ExitCode::from(2);
    };
    let model = match load_model(args.calibration.as_deref()) {
        Ok(Some(m)) => Some(m),
        Ok(None) => {
            tracing::warn!(
                "no --calibration: using the nominal 700x540, 41 degree camera; frames of another size are rejected"
            );
            None
        }
        Err(code) => return code,
    };
    let source = match camera.open() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: camera: {e}");
            return ExitCode::from(1);
        }
    };
    let opts = DaemonOptions {
        source: SourceKind::External(source),
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: false,
        out_dir: args.out.clone(),
        model,
        frame_rate_hz: 30.0,
        mode: "run",
        debug: args.debug_dir.map(|dir| daemon::stages::DebugImages {
            dir,
            frames: args.debug_frames,
            every: args.debug_every,
        }),
        mcap: args.mcap,
    };
    drive(cfg, opts, true)
}
