//! `aar-hil run`: the rig, the configured camera through the daemon.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use aar_hil::calibration::CameraModel;
use aar_hil::camera::config::{CameraConfig, ScreenConfig};
use aar_hil::camera::defects::DefectMap;
use aar_hil::daemon::{self, DaemonOptions, FrameInput};
use aar_hil::vision::camera_chain::{FilmedScreen, ScreenInput};

use crate::cli_error::CliError;
use crate::{DaemonOutput, connect_view, drive, load, parse_duration, parse_fg_addr};

#[derive(Args)]
pub(crate) struct RunArgs {
    /// Config file; needs a [camera] section.
    #[arg(long, default_value = "config/hil.toml")]
    config: PathBuf,
    /// The camera's model (OpenCV FileStorage or ROS camera_info YAML);
    /// replaces [camera] calibration. Default: that key, else the nominal
    /// 700x540, 41 degree camera.
    #[arg(long, value_name = "FILE.yml")]
    calibration: Option<PathBuf>,
    /// The camera's hot photosites (`aar-hil defect-map`); replaces
    /// [camera] defect_map. Default: that key, else none.
    #[arg(long, value_name = "FILE.toml")]
    defect_map: Option<PathBuf>,
    /// The screen homography (`aar-hil calibrate-screen`) of the monitor the
    /// camera films; replaces [camera.screen] homography.
    #[arg(long, value_name = "FILE.yml", conflicts_with = "no_screen")]
    screen_homography: Option<PathBuf>,
    /// Measure the frames as they are, ignoring [camera.screen]: the camera
    /// is taken to be the tanker camera itself.
    #[arg(long)]
    no_screen: bool,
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
    /// Frames are then taken to show the world sent
    /// flightgear.window.latency_s before they arrive (the truth in the
    /// telemetry).
    #[arg(long)]
    fg_view: bool,
    /// FlightGear's property server HOST:PORT for --fg-view.
    #[arg(long, value_name = "HOST:PORT", requires = "fg_view")]
    fg_telnet: Option<String>,
}

pub(crate) fn run_rig(args: RunArgs) -> Result<(), CliError> {
    let cfg = load(&args.config)?;
    let Some(camera) = cfg.camera.clone() else {
        return Err(CliError::bad(format!(
            "{}: no [camera] section: the rig needs a camera (or a replay)",
            args.config.display()
        )));
    };
    let camera_key = |leaf: &str| format!("camera.{leaf}");
    let calibration = match (&args.calibration, &camera.calibration) {
        (Some(p), _) => Some((p.clone(), "--calibration".to_string())),
        // Config paths are already relative to the config file (Config::load).
        (None, Some(p)) => Some((p.clone(), camera_key("calibration"))),
        (None, None) => None,
    };
    let model = match &calibration {
        Some((path, key)) => CameraModel::load(path).map_err(|e| CliError::bad(format!("{key}: {e}")))?,
        None => {
            tracing::warn!(
                "no camera calibration ([camera] calibration or --calibration): using the nominal \
                 700x540, 41 degree camera; frames of another size are rejected"
            );
            CameraModel::nominal()
        }
    };
    let defects = match (&args.defect_map, &camera.defect_map) {
        (Some(p), _) => Some(load_defects(p, "--defect-map")?),
        (None, Some(p)) => Some(load_defects(p, &camera_key("defect_map"))?),
        (None, None) => None,
    };
    let screen = if args.no_screen { None } else { screen_of(&args, &camera, &model)? };
    // FlightGear draws the tanker camera's view with the measuring camera's
    // field of view: the screen's virtual camera on the rig.
    let measuring = screen.as_ref().map_or(&model, |s| &s.virtual_camera);
    // The view first: a FlightGear that is not there is told before the
    // camera is opened.
    let view = if args.fg_view {
        let telnet = args.fg_telnet.clone().unwrap_or_else(|| cfg.flightgear.window.telnet.clone());
        Some(connect_view(&telnet, measuring)?)
    } else {
        None
    };
    let source = camera.open().map_err(|e| CliError::failed(format!("camera: {e}")))?;
    // A camera filming FlightGear's screen shows the world FlightGear drew
    // from the packets of [flightgear.window] latency_s before each frame
    // arrives: measurements are timed so, and telemetry carries the pose
    // sent then as the truth. Any other camera is timed by arrival.
    let input = match view {
        Some(view) => FrameInput::FlightGear(daemon::FlightGearDrawn {
            capture: source,
            latency_s: cfg.flightgear.window.latency_s,
            view,
        }),
        None => FrameInput::External(source),
    };
    let out_dir = args.output.out_dir()?;
    let opts = DaemonOptions {
        input,
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: false,
        out_dir,
        model: Some(model),
        screen,
        mode: "run",
        debug: args.output.debug_images(),
        mcap: args.output.mcap,
        live: args.output.live.options(),
        defects,
    };
    drive(cfg, opts, true)
}

/// A defect map named by `key`; one that cannot be read is bad input
/// (exit 2, naming the key).
fn load_defects(path: &std::path::Path, key: &str) -> Result<Arc<DefectMap>, CliError> {
    let map = DefectMap::load(path).map_err(|e| CliError::bad(format!("{key}: {e}")))?;
    tracing::info!(
        map = %path.display(),
        sites = map.sites.len(),
        size = %format!("{}x{}", map.width_px, map.height_px),
        "hot photosites replaced before each frame is measured"
    );
    Ok(Arc::new(map))
}

/// The monitor the camera films, as `--screen-homography` (`explicit`) or
/// `[camera.screen]` (`screen`) describe it, with the name of the one it
/// came from (for errors); `None` when neither does.
pub(crate) fn screen_input(
    explicit: Option<&Path>,
    screen: Option<&ScreenConfig>,
) -> Option<(ScreenInput, String)> {
    let (homography, key) = match (explicit, screen) {
        (Some(p), _) => (p.to_path_buf(), "--screen-homography".to_string()),
        (None, Some(s)) => (s.homography.clone(), "camera.screen.homography".to_string()),
        (None, None) => return None,
    };
    let input = ScreenInput {
        homography,
        field_of_view_deg: screen.map_or(41.0, |s| s.field_of_view_deg),
        size_px: screen.and_then(|s| s.size_px).map(|[w, h]| (w, h)),
    };
    Some((input, key))
}

/// The monitor the camera films ([`screen_input`]); a file that cannot be
/// read, or a homography that does not fit the camera and the screen, is
/// bad input (exit 2, naming the key).
fn screen_of(
    args: &RunArgs,
    camera: &CameraConfig,
    model: &CameraModel,
) -> Result<Option<FilmedScreen>, CliError> {
    let Some((input, key)) = screen_input(args.screen_homography.as_deref(), camera.screen.as_ref()) else {
        return Ok(None);
    };
    let screen = input.load(model).map_err(|e| CliError::bad(format!("{key}: {e}")))?;
    Ok(Some(screen))
}
