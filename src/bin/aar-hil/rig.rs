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
    #[command(flatten)]
    output: DaemonOutput,
    /// Keep FlightGear's view at the tanker camera (the camera films
    /// FlightGear's screen) through its property server:
    /// flightgear.window.telnet of the config, or --fg-telnet.
    #[arg(long)]
    fg_view: bool,
    /// FlightGear's property server HOST:PORT for --fg-view.
    #[arg(long, value_name = "HOST:PORT", requires = "fg_view")]
    fg_telnet: Option<String>,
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
    let view = if args.fg_view {
        let telnet = args.fg_telnet.clone().unwrap_or_else(|| cfg.flightgear.window.telnet.clone());
        match connect_view(&telnet, model.as_ref().unwrap_or(&CameraModel::nominal())) {
            Ok(v) => Some(v),
            Err(code) => return code,
        }
    } else {
        None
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
        out_dir: args.output.out.clone(),
        model,
        frame_rate_hz: 30.0,
        mode: "run",
        debug: args.output.debug_images(),
        view,
        mcap: args.output.mcap,
    };
    drive(cfg, opts, true)
}
