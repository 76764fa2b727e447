//! `aar-hil record` and `cameras`.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use aar_hil::calibration::CameraModel;
use aar_hil::json_line::rounded;

use crate::cli_error::CliError;
use crate::{load, load_model, parse_duration, print_json, runtime_with_shutdown};

#[derive(Args)]
pub(crate) struct RecordArgs {
    /// Config file; its [camera] section says where frames come from.
    #[arg(long, default_value = "config/hil.toml")]
    config: PathBuf,
    /// Record this many seconds (default: until the source ends or SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration)]
    duration: Option<Duration>,
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE.mcap")]
    out: PathBuf,
    /// Record this Aravis camera (IP address or serial) instead of the configured source;
    /// settings come from [camera.aravis] when present, else defaults.
    #[arg(long, value_name = "ADDRESS")]
    camera: Option<String>,
    /// Camera model (OpenCV FileStorage or ROS camera_info YAML) to record
    /// alongside as sensor_msgs/msg/CameraInfo on /camera/camera_info.
    #[arg(long, value_name = "FILE.yml")]
    calibration: Option<PathBuf>,
}

pub(crate) fn run_cameras() -> Result<(), CliError> {
    let cameras = aar_hil::camera::aravis::discover();
    if cameras.is_empty() {
        println!("no cameras found");
    }
    for c in &cameras {
        println!(
            "{vendor}\t{model}\tserial {serial}\t{address}\t(id {id}, {protocol})",
            vendor = c.vendor,
            model = c.model,
            serial = c.serial,
            address = c.address,
            id = c.id,
            protocol = c.protocol
        );
    }
    Ok(())
}

/// The frames `config`'s `[camera]` section names, or those of the Aravis
/// `camera` (IP address or serial) with `[camera.aravis]`'s settings when
/// present, else defaults.
pub(crate) fn open_camera(
    config: &std::path::Path,
    camera: Option<&String>,
) -> Result<Box<dyn aar_hil::camera::FrameSource>, CliError> {
    use aar_hil::camera::aravis::AravisCamera;
    use aar_hil::camera::config::SourceKind;

    let cfg = load(config)?;
    let camera_cfg = cfg.camera.clone();
    let aravis_cfg = match (camera, &camera_cfg) {
        (Some(address), c) => {
            let mut a = c.as_ref().and_then(|c| c.aravis.clone()).unwrap_or_default();
            a.address = address.clone();
            Some(a)
        }
        (None, Some(c)) if c.source == SourceKind::Aravis => c.aravis.clone(),
        _ => None,
    };
    let opened = match (&aravis_cfg, &camera_cfg) {
        // About a second of frames may wait, so a scheduling stall loses none.
        (Some(a), _) => {
            AravisCamera::open_with_depth(a, 32).map(|c| Box::new(c) as Box<dyn aar_hil::camera::FrameSource>)
        }
        (None, Some(c)) => c.open(),
        (None, None) => {
            return Err(CliError::bad(format!(
                "{}: no [camera] section; add one or pass --camera ADDRESS",
                config.display()
            )));
        }
    };
    opened.map_err(CliError::failed)
}

pub(crate) fn run_record(args: RecordArgs) -> Result<(), CliError> {
    use aar_hil::camera::recorder::{self, McapRecorder};

    // A camera's stream counters go in the summary (FrameSource::counters:
    // other sources have none).
    let mut source = open_camera(&args.config, args.camera.as_ref())?;
    let model = load_model(args.calibration.as_deref())?;
    let info = model.as_ref().map(CameraModel::camera_info);
    let recorder = McapRecorder::create(&args.out, info.as_ref()).map_err(CliError::failed)?;
    // The runtime runs the signal handlers: it lives to the end of the command.
    let (_runtime, shutdown) = runtime_with_shutdown()?;
    tracing::info!(source = %source.describe(), out = %args.out.display(), "recording");
    let s =
        recorder::record(source.as_mut(), recorder, args.duration, &shutdown).map_err(CliError::failed)?;
    print_json(&serde_json::to_string(&RecordLine {
        frames_written: s.frames_written,
        dropped_in_recorder: s.dropped_in_recorder,
        source_errors: s.source_errors,
        elapsed_s: rounded(s.elapsed.as_secs_f64(), 3),
        fps: rounded(s.frames_written as f64 / s.elapsed.as_secs_f64().max(1e-9), 2),
        camera: source.counters(),
    }))
}

/// `record`'s summary line.
#[derive(serde::Serialize)]
struct RecordLine {
    frames_written: u64,
    dropped_in_recorder: u64,
    source_errors: u64,
    elapsed_s: f64,
    fps: f64,
    /// The camera's stream counters, when recording from a camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    camera: Option<aar_hil::camera::StreamCounters>,
}
