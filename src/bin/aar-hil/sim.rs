//! `aar-hil sim`: the digital simulation through the daemon.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use aar_hil::calibration::CameraModel;
use aar_hil::daemon::{self, DaemonOptions, FrameInput};

use crate::cli_error::CliError;
use crate::{DaemonOutput, connect_view, drive, load, parse_duration, parse_fg_addr};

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
    #[command(flatten)]
    output: DaemonOutput,
    /// Skip drawing the report at the end.
    #[arg(long)]
    no_report: bool,
    /// Frame rate of the synthetic camera, Hz.
    #[arg(long, default_value_t = 30.0)]
    frame_rate: f64,
    /// Where the frames come from: `synthetic` renders the world's truth;
    /// `flightgear` reads FlightGear's window, after putting FlightGear's
    /// view at the tanker camera ([flightgear.window] of the config; see
    /// config/fg-loop.toml and flightgear/README.md).
    #[arg(long, value_enum, default_value_t = CameraChoice::Synthetic)]
    camera: CameraChoice,
    /// X display FlightGear draws on (with --camera flightgear); replaces
    /// flightgear.window.display.
    #[arg(long, value_name = "DISPLAY")]
    fg_display: Option<String>,
    /// FlightGear's property server HOST:PORT (with --camera flightgear);
    /// replaces flightgear.window.telnet.
    #[arg(long, value_name = "HOST:PORT")]
    fg_telnet: Option<String>,
    /// The marker detector: leds, sift, orb or snake; replaces [vision] marker_detector.
    #[arg(long, value_name = "NAME", value_parser = super::compare_cmd::parse_detector)]
    marker_detector: Option<aar_hil::vision::MarkerDetector>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum CameraChoice {
    Synthetic,
    Flightgear,
}

pub(crate) fn run_sim(args: SimArgs) -> Result<(), CliError> {
    let mut cfg = load(&args.config)?;
    if let Some(d) = args.marker_detector {
        cfg.vision.marker_detector = d;
    }
    let input = match args.camera {
        CameraChoice::Synthetic => FrameInput::SyntheticWorld { frame_rate_hz: args.frame_rate },
        CameraChoice::Flightgear => {
            let mut window = cfg.flightgear.window.clone();
            window.display = args.fg_display.or(window.display);
            window.telnet = args.fg_telnet.unwrap_or(window.telnet);
            FrameInput::FlightGear(flightgear_window(&window)?)
        }
    };
    let out_dir = args.output.out_dir()?;
    let opts = DaemonOptions {
        input,
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: args.hold,
        out_dir,
        model: None,
        screen: None,
        mode: "sim",
        debug: args.output.debug_images(),
        mcap: args.output.mcap,
        live: args.output.live.options(),
        defects: None,
    };
    drive(cfg, opts, !args.no_report)
}

/// Opens FlightGear's window and its property server for the loop through
/// FlightGear, checking the window against the nominal camera it stands for.
fn flightgear_window(
    w: &aar_hil::flightgear::config::WindowConfig,
) -> Result<daemon::FlightGearDrawn, CliError> {
    use aar_hil::camera::x11::{Region, WindowSelect, X11Capture, X11Error};
    let model = CameraModel::nominal();
    let select = w.window_name.clone().map_or(WindowSelect::Root, WindowSelect::NameContains);
    let region = w.region.map(|[x, y, width, height]| Region { x: x as i16, y: y as i16, width, height });
    let capture = X11Capture::open(w.display.as_deref(), &select, region, w.rate_hz).map_err(|e| {
        if matches!(e, X11Error::BadDisplay(_)) {
            return CliError::bad(format!("FlightGear's window: {e}"));
        }
        CliError::failed(format!("FlightGear's window: {e} (start FlightGear first: flightgear/README.md)"))
    })?;
    let r = capture.region();
    if (u32::from(r.width), u32::from(r.height)) != (model.width, model.height) {
        return Err(CliError::bad(format!(
            "the part of FlightGear's window read is {}x{}; the vision's camera is {}x{}: start \
             FlightGear with --geometry {}x{}, or set [flightgear.window] region",
            r.width, r.height, model.width, model.height, model.width, model.height
        )));
    }
    let view = connect_view(&w.telnet, &model)?;
    Ok(daemon::FlightGearDrawn { capture: Box::new(capture), latency_s: w.latency_s, view })
}
