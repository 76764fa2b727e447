//! The `aar-hil` command line: parse, set up logging, load the config, and
//! hand over to the library. Each command returns a [`CliError`] when it
//! cannot do its job, and `main` alone prints it and picks the exit status:
//! 2 means bad input (arguments or a config file); 1 means a failure while
//! running (cli_error.rs says why the two differ).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use tracing_subscriber::EnvFilter;

use aar_hil::calibration::CameraModel;
use aar_hil::config::Config;
use aar_hil::daemon::{self, DaemonOptions};
use aar_hil::flightgear::view::ViewDriver;
use cli_error::CliError;

mod calibrate_cmd;
mod cli_error;
mod compare_cmd;
mod defect_map;
mod fg_scene;
mod montecarlo;
mod progress;
mod record;
mod replay_cmd;
mod report_cmd;
mod rig;
mod screen_camera;
mod sim;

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
    /// Run the digital simulation: the paper's closed loop with no hardware.
    ///
    /// The synthetic camera renders the simulated world's true state through
    /// the nominal 700x540, 41 deg camera; the vision pipeline measures the
    /// receiver's pose from the seven LEDs; the controllers act on that
    /// measurement ([control] pose_source = "true" uses the truth instead).
    /// The receiver flies level (240 m/s, 4000 m on shipped defaults) with
    /// its receptacle starting 33.5 m behind and 8 m below the tanker; APF
    /// stationkeeping closes to the docking point, the boom is released below
    /// 29.5 m and docks. Writes telemetry.csv and the report's plots to --out
    /// and prints a JSON summary as its last line. Without --duration the run
    /// ends when the scenario does. FlightGear is optional (packets to a host
    /// that is not listening are counted and warned about once a minute).
    /// With --camera flightgear the frames come from FlightGear's own window
    /// instead, its view kept at the tanker camera: the hardware-in-the-loop
    /// chain with no camera (config/fg-loop.toml, flightgear/README.md).
    Sim(sim::SimArgs),
    /// Draw PNG plots from a telemetry CSV (written by sim or replay).
    ///
    /// Pose error per axis (paper figs. 13-15), tanker-to-receptacle
    /// distance (fig. 16), boom against commands (figs. 17-18), LED detection
    /// error (fig. 11) and the latency histogram. Plots whose columns are
    /// empty are skipped. Needs a TrueType font (Debian's fonts-dejavu-core).
    Report(report_cmd::ReportArgs),
    /// Compare the marker detectors in the closed loop (the paper's fig. 11 and Table I).
    ///
    /// Runs the digital simulation's approach in simulated time once per
    /// detector (LED segmentation, SIFT and ORB matching of the painted
    /// receptacle marking, a greedy active contour on it), each one's pose
    /// closing the loop, with the same turbulence and camera-noise seeds.
    /// Writes the detection error per frame (eq. 43, fig11_marker_error.png),
    /// GLSDC against LHM on the same markers (pose_error_glsdc_lhm.png),
    /// compare.md (time per frame, errors, docking outcome) and frames.csv,
    /// and prints the Markdown. OpenCV runs on one thread.
    Compare(compare_cmd::CompareArgs),
    /// Draw the live view's image with its annotations from a recording, as PNG.
    ///
    /// Reads telemetry.mcap (sim --mcap, run --mcap), takes a
    /// foxglove.CompressedImage on /camera/image/compressed and the
    /// foxglove.ImageAnnotations on /camera/annotations with the same log
    /// time (the last in the file, or the first at or after --frame), draws
    /// the detected LEDs, the reprojected LEDs, the saliency region and the
    /// track state with OpenCV as a Foxglove viewer shows them, and writes
    /// the PNG. Prints a JSON line naming it. Exit 2 on a file that is not
    /// such a recording.
    Overlay(report_cmd::OverlayArgs),
    /// Calibrate the camera from chessboard images and write the camera model.
    ///
    /// Finds the board's inner corners in every image of DIR (OpenCV's
    /// chessboard detector refined with cornerSubPix), calibrates pinhole +
    /// k1 k2 p1 p2 k3, prints the RMS reprojection error overall and per
    /// image (outliers flagged) and writes OpenCV FileStorage YAML. Exit 2 on
    /// fewer than 5 usable views, images of differing sizes or an unreadable file.
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Find the screen homography H (FlightGear screen pixels to undistorted
    /// camera pixels) from camera images of a chessboard shown full screen.
    ///
    /// Show the pattern from --write-pattern full screen on the monitor
    /// (or any board whose corners' screen pixels you know: --square-px and
    /// --first-corner-px), film it with the calibrated camera, then run this
    /// with --images. H is written beside the camera model unless --out says otherwise.
    CalibrateScreen(calibrate_cmd::CalibrateScreenArgs),
    /// Run many docking attempts in parallel and report the success rate.
    ///
    /// Each run draws its own turbulence, vision-noise stream and initial
    /// offset from --seed. Progress goes to stderr, one CSV row per run to
    /// --csv, and a JSON summary is the last line on stdout.
    Montecarlo(montecarlo::MonteCarloArgs),
    /// Print the boom controller's LQR gains, loop margins and step responses.
    Margins(montecarlo::MarginsArgs),
    /// List the GigE Vision cameras that answer discovery: vendor, model, serial, address.
    Cameras,
    /// Record frames from the configured source (or --camera) into an MCAP file.
    ///
    /// Images go on /camera/image as ROS 2 sensor_msgs/msg/Image (CDR), so
    /// Foxglove and ROS 2 bag tools open the file. SIGINT/SIGTERM finish the
    /// file properly; a killed recorder leaves a file readable up to its last
    /// complete chunk. Prints a JSON summary line at the end.
    Record(record::RecordArgs),
    /// Find the camera's hot photosites in dark frames (the lens capped) and
    /// write them as a defect map.
    ///
    /// Take the frames at the exposure and gain the rig runs at (hot sites
    /// grow with both): from --camera, the configured source, or a
    /// --recording of dark frames. A site is hot when its median over the
    /// frames stands more than --min-excess-dn (and 6 times the dark noise)
    /// above the dark level. Name the map in [camera] defect_map (or pass
    /// --defect-map to run or replay): each hot site is then replaced by
    /// the median of its unflagged neighbours of its own colour before the
    /// frame is demosaiced and measured. Exit 2 when the frames are not dark.
    DefectMap(defect_map::DefectMapArgs),
    /// Measure the receiver's pose in recorded footage, one CSV row per frame.
    ///
    /// Runs the vision pipeline (Itti saliency ROI, HSI LED segmentation,
    /// Munkres matching, GLSDC pose) over an image folder (PNG/JPEG in name
    /// order) or an .mcap recording, as fast as it can (--pace realtime: at
    /// the recorded rate), every frame in order. The CSV starts with
    /// frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz (cam_from_rcv: metres
    /// and a Rodrigues vector). Exit 2 on a missing or malformed input file.
    Replay(replay_cmd::ReplayArgs),
    /// Run the rig: the configured camera ([camera] of --config: the Aravis
    /// GigE camera filming FlightGear's screen, or a replay) feeds the
    /// vision, the controllers act on the measured pose, FlightGear is driven
    /// over UDP multiplayer. Telemetry and plots go to --out. Under systemd
    /// (Type=notify) it reports READY after the first processed frame and
    /// feeds the watchdog only while frames are processed.
    Run(rig::RunArgs),
    /// Write the receiver aircraft FlightGear draws for the rig (the F-16
    /// with the configured LEDs and receptacle marking) into DIR/aar-receiver.
    ///
    /// The LED layout comes from [vision] (markers_csv), the receptacle from
    /// [control.scenario] receptacle_in_receiver_m. Start FlightGear with
    /// --fg-aircraft=DIR and use Aircraft/aar-receiver/Models/aar-receiver.xml
    /// as the receiver's MP model. Prints the files written.
    FgScene(fg_scene::FgSceneArgs),
    /// Serve an emulated GigE Vision camera (an AVT Manta G-125C: 1292x964
    /// BayerRG8 at 30 frames/s) on 127.0.0.1 that films the monitor showing
    /// an X display, for a rig with no hardware.
    ///
    /// The frames are what a camera at the configured pose before the
    /// monitor would see: the screen plane's perspective, the lens model's
    /// distortion, defocus, the exposure and gain the client sets, shot and
    /// read noise, the RGGB mosaic. --scene chessboard shows it a printed
    /// board at varied poses instead (for `calibrate --camera`). Prints a JSON
    /// line when it serves and one at the end. docs/rig-procedure.md has the
    /// whole procedure.
    ScreenCamera(screen_camera::ScreenCameraArgs),
    /// Show the screen calibration pattern full screen on an X display (on
    /// top of FlightGear's window), for `calibrate-screen`.
    ShowPattern(screen_camera::ShowPatternArgs),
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
    // Under systemd (JOURNAL_STREAM set: stderr is the journal's stream) log
    // to the journal natively: each event's level as its priority and its
    // fields as journal fields (`journalctl -o verbose` shows them, and
    // `journalctl FRAMES=...` filters on them). Without the journal's socket,
    // plain lines as below, without the timestamps the journal adds itself.
    if std::env::var_os("JOURNAL_STREAM").is_some() {
        use tracing_subscriber::layer::SubscriberExt;
        use tracing_subscriber::util::SubscriberInitExt;
        match tracing_journald::layer() {
            Ok(journal) => {
                tracing_subscriber::registry().with(filter).with(journal).init();
                return;
            }
            Err(_) => {
                let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
                builder.with_ansi(false).without_time().init();
                return;
            }
        }
    }
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose, cli.quiet);
    progress::set_quiet(cli.quiet > 0);
    let result = match cli.command {
        Command::Sim(args) => sim::run_sim(args),
        Command::Run(args) => rig::run_rig(args),
        Command::Replay(args) => replay_cmd::run_replay(args),
        Command::Calibrate(args) => calibrate_cmd::run_calibrate(args),
        Command::CalibrateScreen(args) => calibrate_cmd::run_calibrate_screen(args),
        Command::Report(args) => report_cmd::run_report(args),
        Command::Compare(args) => compare_cmd::run_compare(args),
        Command::Overlay(args) => report_cmd::run_overlay(args),
        Command::Montecarlo(args) => montecarlo::run_montecarlo(args),
        Command::Margins(args) => montecarlo::run_margins(args),
        Command::Cameras => record::run_cameras(),
        Command::Record(args) => record::run_record(args),
        Command::DefectMap(args) => defect_map::run_defect_map(args),
        Command::FgScene(args) => fg_scene::run_fg_scene(args),
        Command::ScreenCamera(args) => screen_camera::run_screen_camera(args),
        Command::ShowPattern(args) => screen_camera::run_show_pattern(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// Loads a config file; a bad one is bad input (exit 2).
fn load(path: &std::path::Path) -> Result<Config, CliError> {
    Config::load(path).map_err(CliError::bad)
}

/// Loads a camera model file if one was named; a bad file is bad input (exit 2).
fn load_model(path: Option<&std::path::Path>) -> Result<Option<CameraModel>, CliError> {
    path.map(|p| CameraModel::load(p).map_err(CliError::bad)).transpose()
}

/// The async runtime and the SIGINT/SIGTERM token of a command that runs
/// until it is stopped (or ends by itself).
fn runtime_with_shutdown() -> Result<(tokio::runtime::Runtime, tokio_util::sync::CancellationToken), CliError>
{
    let rt = runtime()?;
    let shutdown = rt
        .block_on(async { aar_hil::shutdown::on_signals() })
        .map_err(|e| CliError::failed(format!("cannot install signal handlers: {e}")))?;
    Ok((rt, shutdown))
}

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failed(format!("cannot start the async runtime: {e}")))
}

/// Runs the daemon to its end, draws the report into its output directory
/// when asked, and prints the JSON summary as the last line.
fn drive(cfg: Config, opts: DaemonOptions, report: bool) -> Result<(), CliError> {
    let rt = runtime()?;
    let out_dir = opts.out_dir.clone();
    let summary = rt
        .block_on(async {
            let shutdown = aar_hil::shutdown::on_signals()?;
            daemon::run(cfg, opts, shutdown).await.map_err(anyhow::Error::from)
        })
        .map_err(|e| {
            let bad_input =
                e.downcast_ref::<daemon::DaemonError>().is_some_and(daemon::DaemonError::is_bad_input);
            CliError::bad_if(bad_input, format!("{e:#}"))
        })?;
    if report {
        match aar_hil::report::run(&summary.telemetry, &out_dir) {
            Ok(files) => tracing::info!(plots = files.len(), dir = %out_dir.display(), "report written"),
            Err(e) => eprintln!("warning: report not written: {e}"),
        }
    }
    print_json(&summary.to_json())
}

/// Where a daemon run (`sim`, `run`) writes: telemetry, report, debug
/// images, MCAP.
#[derive(Args)]
pub(crate) struct DaemonOutput {
    /// Directory for telemetry.csv (and .mcap) and the report's PNG plots.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Instead of --out: a new directory DIR/run-YYYYMMDDTHHMMSSZ (UTC) for
    /// this run, never one that exists, so a restarted service keeps the
    /// telemetry of the run before it. DIR is created if missing.
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    runs_in: Option<PathBuf>,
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
    #[command(flatten)]
    live: LiveArgs,
}

/// The live view's options, shared by `sim`, `run` and `replay`.
#[derive(Args)]
pub(crate) struct LiveArgs {
    /// Serve the live view to Foxglove (or Lichtblick) over the Foxglove
    /// WebSocket protocol at [HOST:]PORT while the loop runs: the camera
    /// image (JPEG) with the detected and reprojected LEDs, the 3D formation,
    /// the poses and the telemetry (docs/foxglove.md). A bare PORT listens on
    /// 127.0.0.1 only; 0.0.0.0:PORT opens it to the network. Slow clients
    /// never slow the loop: what they cannot take is dropped and counted.
    #[arg(long, value_name = "[HOST:]PORT", value_parser = aar_hil::live::parse_listen)]
    foxglove: Option<(String, u16)>,
    /// With --foxglove: camera images a second sent (annotations go with each).
    #[arg(long, value_name = "HZ", default_value_t = aar_hil::live::DEFAULT_IMAGE_RATE_HZ, value_parser = parse_rate)]
    foxglove_image_rate: f64,
}

impl LiveArgs {
    pub(crate) fn options(&self) -> Option<aar_hil::live::LiveOptions> {
        self.foxglove.clone().map(|(host, port)| aar_hil::live::LiveOptions {
            image_rate_hz: self.foxglove_image_rate,
            ..aar_hil::live::LiveOptions::new(host, port)
        })
    }
}

fn parse_rate(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(hz) if hz.is_finite() && hz > 0.0 => Ok(hz),
        _ => Err(format!("{s:?}: must be a positive number of images a second")),
    }
}

impl DaemonOutput {
    /// Where this run writes: --out, or a new directory under --runs-in.
    fn out_dir(&self) -> Result<PathBuf, CliError> {
        let Some(runs) = &self.runs_in else { return Ok(self.out.clone()) };
        let dir = std::fs::create_dir_all(runs)
            .and_then(|()| aar_hil::run_dir::create_new(runs, std::time::SystemTime::now()))
            .map_err(|e| {
                CliError::failed(format!(
                    "--runs-in {}: cannot make this run's directory: {e}",
                    runs.display()
                ))
            })?;
        tracing::info!(dir = %dir.display(), "this run's telemetry goes to a new directory");
        Ok(dir)
    }

    fn debug_images(&self) -> Option<daemon::stages::DebugImages> {
        self.debug_dir.clone().map(|dir| daemon::stages::DebugImages {
            dir,
            frames: self.debug_frames,
            every: self.debug_every,
        })
    }
}

/// Connects to FlightGear's property server to keep its view at the tanker
/// camera, with the field of view of the camera `model`.
fn connect_view(telnet: &str, model: &CameraModel) -> Result<ViewDriver, CliError> {
    ViewDriver::connect(telnet, model.hfov_deg()).map_err(|e| {
        CliError::failed(format!(
            "FlightGear's property server at {telnet}: {e} (start FlightGear with --telnet, \
             e.g. flightgear/fgfs-headless.sh)"
        ))
    })
}

/// Prints one line to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn print_line(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}

/// Prints a command's JSON summary line; one that could not be serialised
/// is a failed run (exit 1).
fn print_json(line: &serde_json::Result<String>) -> Result<(), CliError> {
    match line {
        Ok(line) => {
            print_line(line);
            Ok(())
        }
        Err(e) => Err(CliError::failed(format!("cannot write the summary: {e}"))),
    }
}
