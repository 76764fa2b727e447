//! `aar-hil replay`: the vision over recorded footage.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use crate::cli_error::CliError;
use crate::progress::Progress;
use crate::{load, print_json, runtime_with_shutdown};

#[derive(Args)]
pub(crate) struct ReplayArgs {
    /// An image folder or an .mcap recording.
    path: PathBuf,
    /// The image topic of an .mcap recording: sensor_msgs/msg/Image (raw:
    /// mono8, bgr8, rgb8, bgra8, rgba8, the four Bayer orders bayer_rggb8,
    /// bayer_grbg8, bayer_gbrg8 and bayer_bggr8, the 16-bit forms of all
    /// of these, or 4:2:2 yuv422 (uyvy) and yuv422_yuy2 (yuyv)) or
    /// sensor_msgs/msg/CompressedImage (JPEG or PNG, as image_transport's
    /// compressed records it).
    #[arg(long, default_value = "/camera/image")]
    topic: String,
    /// Significant bits of the recording's 16-bit samples (mono16,
    /// bayer_*16, bgr16, …), the low bits of each word: 16 as the ROS
    /// encodings declare them; 12 for a 12-bit camera whose driver copies
    /// its samples into 16-bit words unshifted (AVT's VimbaX driver does
    /// with BayerRG12).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u8).range(9..=16))]
    sample_bits: u8,
    /// Camera model (OpenCV FileStorage or ROS camera_info YAML). Default:
    /// [camera] calibration of --config, else the camera info an .mcap
    /// recording carries beside its frames, else the nominal 700x540, 41°
    /// camera without distortion.
    #[arg(long, value_name = "FILE.yml")]
    calibration: Option<PathBuf>,
    /// The recording camera's hot photosites (`aar-hil defect-map`), replaced
    /// in each frame before it is measured. Default: [camera] defect_map of
    /// --config, else the map an .mcap recording of `run` says it replaced,
    /// else none.
    #[arg(long, value_name = "FILE.toml")]
    defect_map: Option<PathBuf>,
    /// The screen homography (`aar-hil calibrate-screen`) of the monitor the
    /// recording camera filmed (the rig): poses are measured in
    /// FlightGear's camera, as `run` measures them. Default: [camera.screen]
    /// of --config, else the screen an .mcap recording of `run` says its
    /// camera filmed, else none.
    #[arg(long, value_name = "FILE.yml", conflicts_with = "no_screen")]
    screen_homography: Option<PathBuf>,
    /// Measure the frames as they are, ignoring [camera.screen] of --config
    /// and the screen the recording names.
    #[arg(long)]
    no_screen: bool,
    /// LED layout CSV with header x,y,z (metres, receiver marker frame).
    /// Default: [vision] of --config, else the shipped seven LEDs.
    #[arg(long, value_name = "FILE.csv")]
    markers: Option<PathBuf>,
    /// Rough first pose cam_from_rcv: tx,ty,tz (m), rx,ry,rz (Rodrigues, rad).
    #[arg(long, value_name = "TX,TY,TZ,RX,RY,RZ", value_parser = parse_pose, allow_hyphen_values = true)]
    initial_pose: Option<[f64; 6]>,
    /// Where to write the per-frame CSV.
    #[arg(long, value_name = "OUT.csv")]
    telemetry: PathBuf,
    /// Write saliency map, LED mask and overlay PNGs of the first frames here.
    #[arg(long, value_name = "DIR")]
    debug_dir: Option<PathBuf>,
    /// How many frames --debug-dir covers.
    #[arg(long, default_value_t = 10)]
    debug_frames: u64,
    /// A config file whose [vision] section to use (default: built-in
    /// defaults), and whose [camera] calibration, defect_map and screen, if
    /// it has them, are the defaults of --calibration, --defect-map and
    /// --screen-homography, as `run` takes them.
    #[arg(long)]
    config: Option<PathBuf>,
    /// fast: as fast as the pipeline goes; realtime: at the rate of the
    /// recorded timestamps (an image folder without timestamps.csv: 30 fps),
    /// as the camera delivered them.
    #[arg(long, value_enum, default_value = "fast")]
    pace: PaceArg,
    /// The marker detector: leds, sift, orb or snake; replaces [vision] marker_detector.
    #[arg(long, value_name = "NAME", value_parser = super::compare_cmd::parse_detector)]
    marker_detector: Option<aar_hil::vision::MarkerDetector>,
    /// Measure as if nothing hid the LEDs, even where the recording (an
    /// MCAP file of a run on FlightGear's view) says where the boom was.
    #[arg(long)]
    no_recorded_boom: bool,
    #[command(flatten)]
    live: super::LiveArgs,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum PaceArg {
    Fast,
    Realtime,
}

pub(crate) fn parse_pose(s: &str) -> Result<[f64; 6], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|f| f.trim().parse::<f64>().map_err(|_| format!("{f:?} is not a number")))
        .collect::<Result<_, _>>()?;
    let p: [f64; 6] = v
        .try_into()
        .map_err(|v: Vec<f64>| format!("{} values given, expected 6: tx,ty,tz,rx,ry,rz", v.len()))?;
    if p.iter().any(|x| !x.is_finite()) || p[2] <= 0.0 {
        return Err("all six must be finite and tz (the range) > 0".into());
    }
    Ok(p)
}

/// The interval of the progress log lines without a terminal.
const LOG_EVERY: Duration = Duration::from_secs(5);

pub(crate) fn run_replay(args: ReplayArgs) -> Result<(), CliError> {
    let (mut vision, camera) = match &args.config {
        Some(p) => {
            let cfg = load(p)?;
            (cfg.vision, cfg.camera)
        }
        None => (aar_hil::vision::VisionConfig::default(), None),
    };
    if let Some(d) = args.marker_detector {
        vision.marker_detector = d;
    }
    // Config paths are already relative to the config file (Config::load).
    let calibration = args.calibration.or_else(|| camera.as_ref().and_then(|c| c.calibration.clone()));
    let defect_map = args.defect_map.or_else(|| camera.as_ref().and_then(|c| c.defect_map.clone()));
    let screen = if args.no_screen {
        aar_hil::replay::ScreenChoice::Off
    } else {
        super::rig::screen_input(
            args.screen_homography.as_deref(),
            camera.as_ref().and_then(|c| c.screen.as_ref()),
        )
        .map_or(aar_hil::replay::ScreenChoice::Recorded, |(input, _)| {
            aar_hil::replay::ScreenChoice::Given(input)
        })
    };
    let job = aar_hil::replay::ReplayJob {
        source: args.path,
        topic: Some(args.topic),
        sample_bits: args.sample_bits,
        calibration,
        defect_map,
        markers: args.markers,
        initial_pose: args
            .initial_pose
            .map(|p| aar_hil::vision::pose::from_rodrigues([p[0], p[1], p[2]], [p[3], p[4], p[5]])),
        telemetry: args.telemetry,
        debug_dir: args.debug_dir,
        debug_frames: args.debug_frames,
        vision,
        pace: match args.pace {
            PaceArg::Fast => aar_hil::camera::replay::Pace::Fast,
            PaceArg::Realtime => aar_hil::camera::replay::Pace::RealTime,
        },
        screen,
        recorded_boom: !args.no_recorded_boom,
    };
    // On a terminal a bar over the frames; otherwise one line every few
    // seconds, like the daemon's: rate, counts, and the share of frames
    // tracked since the last line.
    let bar = Progress::new("replay", aar_hil::replay::expected_frames(&job));
    let (mut last_at, mut last) = (std::time::Instant::now(), aar_hil::replay::ReplaySummary::default());
    // SIGINT/SIGTERM end the replay between frames with the rows so far flushed.
    // The runtime runs the signal handlers: it lives to the end of the command.
    let (_runtime, stop) = runtime_with_shutdown()?;
    let live = args.live.options();
    let result = aar_hil::replay::run_with_live(&job, live.as_ref(), stop, |s| {
        if bar.shown() {
            bar.set(s.frames, format!("tracking {} · held {} · lost {}", s.tracking, s.held, s.lost));
            return;
        }
        if last_at.elapsed() < LOG_EVERY {
            return;
        }
        let n = s.frames - last.frames;
        let fps = n as f64 / last_at.elapsed().as_secs_f64();
        let tracking_pct = 100.0 * (s.tracking - last.tracking) as f64 / n.max(1) as f64;
        (last_at, last) = (std::time::Instant::now(), *s);
        tracing::info!(
            fps = format!("{fps:.1}"),
            frames = s.frames,
            tracking = s.tracking,
            held = s.held,
            lost = s.lost,
            tracking_pct = format!("{tracking_pct:.0}"),
            "replay progress"
        );
    });
    bar.finish();
    let (counts, foxglove) = result.map_err(|e| CliError::bad_if(e.is_bad_input(), e))?;
    print_json(&serde_json::to_string(&ReplayLine { counts, foxglove }))
}

/// `replay`'s summary line: the counts, then what the live view published.
#[derive(serde::Serialize)]
struct ReplayLine {
    #[serde(flatten)]
    counts: aar_hil::replay::ReplaySummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    foxglove: Option<aar_hil::live::LiveCounts>,
}
