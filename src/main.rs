//! The `aar-hil` command line: parse, set up logging, load the config, and
//! hand over to the library. Exit status 2 means bad input (arguments or a
//! config file); 1 means a failure while running.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use tracing_subscriber::EnvFilter;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::calibrate::{self, ImageProgress};
use aar_hil::calibration::chessboard::{Board, BoardSize, SubPixWindow};
use aar_hil::calibration::screen::{self, ScreenBoard};
use aar_hil::config::{Config, ConfigError};
use aar_hil::daemon::{self, DaemonOptions, SourceKind};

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
    Sim(SimArgs),
    /// Draw PNG plots from a telemetry CSV (written by sim or replay).
    ///
    /// Pose error per axis (paper figs. 13-15), tanker-to-receptacle
    /// distance (fig. 16), boom against commands (figs. 17-18), LED detection
    /// error (fig. 11) and the latency histogram. Plots whose columns are
    /// empty are skipped. Needs a TrueType font (Debian's fonts-dejavu-core).
    Report(ReportArgs),
    /// Calibrate the camera from chessboard images and write the camera model.
    ///
    /// Finds the board's inner corners in every image of DIR (OpenCV's
    /// chessboard detector refined with cornerSubPix), calibrates pinhole +
    /// k1 k2 p1 p2 k3, prints the RMS reprojection error overall and per
    /// image (outliers flagged) and writes OpenCV FileStorage YAML. Exit 2 on
    /// fewer than 5 usable views, images of differing sizes or an unreadable file.
    Calibrate(CalibrateArgs),
    /// Find the screen homography H (FlightGear screen pixels to undistorted
    /// camera pixels) from camera images of a chessboard shown full screen.
    ///
    /// Show the pattern from --write-pattern full screen on the monitor
    /// (or any board whose corners' screen pixels you know: --square-px and
    /// --first-corner-px), film it with the calibrated camera, then run this
    /// with --images. H is written beside the camera model unless --out says otherwise.
    CalibrateScreen(CalibrateScreenArgs),
    /// Run many docking attempts in parallel and report the success rate.
    ///
    /// Each run draws its own turbulence, vision-noise stream and initial
    /// offset from --seed. Progress goes to stderr, one CSV row per run to
    /// --csv, and a JSON summary is the last line on stdout.
    Montecarlo(MonteCarloArgs),
    /// Print the boom controller's LQR gains, loop margins and step responses.
    Margins(MarginsArgs),
    /// List the GigE Vision cameras that answer discovery: vendor, model, serial, address.
    Cameras,
    /// Record frames from the configured source (or --camera) into an MCAP file.
    ///
    /// Images go on /camera/image as ROS 2 sensor_msgs/msg/Image (CDR), so
    /// Foxglove and ROS 2 bag tools open the file. SIGINT/SIGTERM finish the
    /// file properly; a killed recorder leaves a file readable up to its last
    /// complete chunk. Prints a JSON summary line at the end.
    Record(RecordArgs),
    /// Measure the receiver's pose in recorded footage, one CSV row per frame.
    ///
    /// Runs the vision pipeline (Itti saliency ROI, HSI LED segmentation,
    /// Munkres matching, GLSDC pose) over an image folder (PNG/JPEG in name
    /// order) or an .mcap recording, as fast as it can. The CSV starts with
    /// frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz (cam_from_rcv: metres
    /// and a Rodrigues vector). Exit 2 on a missing or malformed input file.
    Replay(ReplayArgs),
    /// Run the rig: the configured camera ([camera] of --config: the Aravis
    /// GigE camera filming FlightGear's screen, or a replay) feeds the
    /// vision, the controllers act on the measured pose, FlightGear is driven
    /// over UDP multiplayer. Telemetry and plots go to --out. Under systemd
    /// (Type=notify) it reports READY after the first processed frame and
    /// feeds the watchdog only while frames are processed.
    Run(RunArgs),
    /// Write the receiver aircraft FlightGear draws for the rig (the F-16
    /// with the configured LEDs and receptacle marking) into DIR/aar-receiver.
    ///
    /// The LED layout comes from [vision] (markers_csv), the receptacle from
    /// [control.scenario] receptacle_in_receiver_m. Start FlightGear with
    /// --fg-aircraft=DIR and use Aircraft/aar-receiver/Models/aar-receiver.xml
    /// as the receiver's MP model. Prints the files written.
    FgScene(FgSceneArgs),
}

#[derive(Args)]
struct FgSceneArgs {
    /// Config file (TOML).
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Aircraft directory to write into (FlightGear's --fg-aircraft).
    #[arg(long, value_name = "DIR", default_value = "flightgear/Aircraft")]
    out: PathBuf,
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
struct CalibrateArgs {
    /// Directory of chessboard images (png, jpg, bmp, tif, pgm, ppm, webp).
    #[arg(long, value_name = "DIR")]
    images: PathBuf,
    /// Inner corners of the board, COLSxROWS (a board of 10x7 squares is 9x6).
    #[arg(long, value_name = "COLSxROWS")]
    board: BoardSize,
    /// Side of one square, metres.
    #[arg(long, value_name = "METRES", value_parser = parse_positive_m)]
    square: f64,
    /// The camera model to write (OpenCV FileStorage YAML).
    #[arg(long, value_name = "FILE.yml")]
    out: PathBuf,
    /// Also write the model as ROS camera_info YAML.
    #[arg(long, value_name = "FILE.yaml")]
    ros_out: Option<PathBuf>,
    /// camera_name in the ROS file.
    #[arg(long, default_value = "aar_hil_camera")]
    camera_name: String,
    /// Write each image with its detected corners drawn into this directory.
    #[arg(long, value_name = "DIR")]
    debug_dir: Option<PathBuf>,
    /// cornerSubPix half-window in pixels for every view (default: 11,
    /// shrunk where squares are small; 11 reproduces OpenCV's sample).
    #[arg(long, value_name = "PX", value_parser = clap::value_parser!(i32).range(1..=50))]
    sub_pix_half_window: Option<i32>,
}

#[derive(Args)]
struct CalibrateScreenArgs {
    /// Directory of camera images of the board shown full screen.
    #[arg(long, value_name = "DIR", required_unless_present = "write_pattern")]
    images: Option<PathBuf>,
    /// The camera model (from `calibrate`), to undistort the corners.
    #[arg(long, value_name = "FILE.yml", required_unless_present = "write_pattern")]
    model: Option<PathBuf>,
    /// FlightGear's screen (window) size in pixels, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", value_parser = parse_screen)]
    screen: (u32, u32),
    /// Inner corners of the board on screen, COLSxROWS (one odd, one even).
    #[arg(long, value_name = "COLSxROWS")]
    board: BoardSize,
    /// Side of a square on screen, pixels (default: the largest centred board
    /// with a one-square margin, as --write-pattern draws it).
    #[arg(long, value_name = "PX", requires = "first_corner_px")]
    square_px: Option<f64>,
    /// Screen pixel X,Y of the first inner corner (the one below-right of the
    /// black top-left square).
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, requires = "square_px")]
    first_corner_px: Option<(f64, f64)>,
    /// Write the pattern to show full screen (PNG) and, without --images, stop.
    #[arg(long, value_name = "FILE.png")]
    write_pattern: Option<PathBuf>,
    /// Where to write H (default: beside the model, <model>.screen.yml).
    #[arg(long, value_name = "FILE.yml")]
    out: Option<PathBuf>,
}

fn parse_positive_m(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: must be a positive number of metres")),
    }
}

fn parse_screen(s: &str) -> Result<(u32, u32), String> {
    let err = || format!("{s:?}: expected WIDTHxHEIGHT in pixels, e.g. 1600x1200");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| err())?, h.parse().map_err(|_| err())?);
    if w == 0 || h == 0 {
        return Err(err());
    }
    Ok((w, h))
}

fn parse_xy(s: &str) -> Result<(f64, f64), String> {
    let err = || format!("{s:?}: expected X,Y in pixels");
    let (x, y) = s.split_once(',').ok_or_else(err)?;
    let (x, y): (f64, f64) = (x.trim().parse().map_err(|_| err())?, y.trim().parse().map_err(|_| err())?);
    if !(x.is_finite() && y.is_finite()) {
        return Err(err());
    }
    Ok((x, y))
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
struct RecordArgs {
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

#[derive(Args)]
struct ReplayArgs {
    /// An image folder or an .mcap recording.
    path: PathBuf,
    /// Camera model (OpenCV FileStorage or ROS camera_info YAML). Default:
    /// the nominal 700x540, 41° camera without distortion.
    #[arg(long, value_name = "FILE.yml")]
    calibration: Option<PathBuf>,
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
    /// A config file whose [vision] section to use (default: built-in defaults).
    #[arg(long)]
    config: Option<PathBuf>,
}

fn parse_pose(s: &str) -> Result<[f64; 6], String> {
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

#[derive(Args)]
struct RunArgs {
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
    /// Directory for telemetry.csv and the report's PNG plots.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Skip drawing the report at the end.
    #[arg(long)]
    no_report: bool,
    /// Frame rate of the synthetic camera, Hz.
    #[arg(long, default_value_t = 30.0)]
    frame_rate: f64,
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
        Command::Run(args) => run_rig(args),
        Command::Replay(args) => run_replay(args),
        Command::Calibrate(args) => run_calibrate(args),
        Command::CalibrateScreen(args) => run_calibrate_screen(args),
        Command::Report(args) => run_report(args),
        Command::Montecarlo(args) => run_montecarlo(args),
        Command::Margins(args) => run_margins(args),
        Command::Cameras => run_cameras(),
        Command::Record(args) => run_record(args),
        Command::FgScene(args) => run_fg_scene(args),
    }
}

fn run_fg_scene(args: FgSceneArgs) -> ExitCode {
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    use aar_hil::flightgear::scene::{ReceiverScene, SceneError};
    match ReceiverScene::from_config(&cfg).and_then(|scene| scene.write_dir(&args.out)) {
        Ok(files) => {
            for f in &files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if matches!(e, SceneError::Markers(_)) { 2 } else { 1 })
        }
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
    let opts = DaemonOptions {
        source: SourceKind::SyntheticWorld,
        duration: args.duration,
        fg_hosts: args.fg_addr,
        hold: args.hold,
        out_dir: args.out.clone(),
        model: None,
        frame_rate_hz: args.frame_rate,
        mode: "sim",
    };
    drive(cfg, opts, !args.no_report)
}

/// Runs the daemon to its end, draws the report into its output directory
/// when asked, and prints the JSON summary as the last line.
fn drive(cfg: Config, opts: DaemonOptions, report: bool) -> ExitCode {
    let rt = match runtime() {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    let out_dir = opts.out_dir.clone();
    let result = rt.block_on(async {
        let shutdown = aar_hil::shutdown::on_signals()?;
        daemon::run(cfg, opts, shutdown).await.map_err(anyhow::Error::from)
    });
    match result {
        Ok(summary) => {
            if report {
                match aar_hil::report::run(&summary.telemetry, &out_dir) {
                    Ok(files) => {
                        tracing::info!(plots = files.len(), dir = %out_dir.display(), "report written")
                    }
                    Err(e) => eprintln!("warning: report not written: {e}"),
                }
            }
            print_line(&summary.to_json());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run_rig(args: RunArgs) -> ExitCode {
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
    let model = match &args.calibration {
        Some(p) => match aar_hil::calibration::CameraModel::load(p) {
            Ok(m) => Some(m),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
        None => {
            tracing::warn!(
                "no --calibration: using the nominal 700x540, 41 degree camera; frames of another size are rejected"
            );
            None
        }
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
    };
    drive(cfg, opts, true)
}

/// Prints one line to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn print_line(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}

fn print_progress(p: ImageProgress<'_>) {
    let name =
        p.path.file_name().map_or_else(|| p.path.display().to_string(), |n| n.to_string_lossy().into());
    let what = if p.found { "board found" } else { "board NOT found" };
    eprintln!("[{:>3}/{}] {name}: {what}", p.index, p.total);
}

fn run_calibrate(args: CalibrateArgs) -> ExitCode {
    let board = Board::new(args.board, args.square);
    let window = args.sub_pix_half_window.map_or(SubPixWindow::Adaptive, SubPixWindow::Fixed);
    if let Some(dir) = &args.debug_dir
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("error: {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    let result = calibrate::image_files(&args.images).and_then(|files| {
        calibrate::calibrate_images(&files, &board, window, args.debug_dir.as_deref(), print_progress)
    });
    let (cal, collected) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(if e.is_bad_input() { 2 } else { 1 });
        }
    };
    if !collected.not_found.is_empty() {
        eprintln!("board not found in: {}", collected.not_found.join(", "));
    }
    print!("{cal}");
    let saved = cal.model.save_opencv(&args.out, Some(cal.rms_px)).and_then(|()| match &args.ros_out {
        Some(p) => cal.model.save_ros(p, &args.camera_name),
        None => Ok(()),
    });
    if let Err(e) = saved {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    println!("wrote {}", args.out.display());
    if let Some(p) = &args.ros_out {
        println!("wrote {}", p.display());
    }
    ExitCode::SUCCESS
}

fn run_calibrate_screen(args: CalibrateScreenArgs) -> ExitCode {
    let (w, h) = args.screen;
    let board = match (args.square_px, args.first_corner_px) {
        (Some(s), Some(xy)) => Ok(ScreenBoard::at(w, h, args.board, s, xy)),
        _ => ScreenBoard::centred(w, h, args.board),
    };
    let result = board.and_then(|b| b.check().map(|()| b)).and_then(|board| {
        if let Some(p) = &args.write_pattern {
            board.write_pattern(p)?;
            println!("wrote {} ({w}x{h}; show it full screen)", p.display());
        }
        let (Some(images), Some(model_path)) = (&args.images, &args.model) else {
            return Ok(());
        };
        let model = CameraModel::load(model_path)?;
        let files = calibrate::image_files(images)?;
        let hom = screen::calibrate_screen(&files, &board, &model, print_progress)?;
        let out = args.out.clone().unwrap_or_else(|| screen::default_path_beside(model_path));
        hom.save(&out)?;
        let m = &hom.camera_from_screen;
        println!("camera_from_screen H (screen px -> undistorted camera px), from {} views:", hom.views);
        for r in 0..3 {
            println!("  [{:>14.6e} {:>14.6e} {:>14.6e}]", m[(r, 0)], m[(r, 1)], m[(r, 2)]);
        }
        println!("RMS {:.4} px", hom.rms_px);
        println!("wrote {}", out.display());
        Ok(())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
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

fn run_cameras() -> ExitCode {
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
    ExitCode::SUCCESS
}

fn run_record(args: RecordArgs) -> ExitCode {
    use aar_hil::camera::aravis::AravisCamera;
    use aar_hil::camera::config::SourceKind;
    use aar_hil::camera::recorder::{self, McapRecorder};

    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let camera_cfg = cfg.camera.clone();
    let aravis_cfg = match (&args.camera, &camera_cfg) {
        (Some(address), c) => {
            let mut a = c.as_ref().and_then(|c| c.aravis.clone()).unwrap_or_default();
            a.address = address.clone();
            Some(a)
        }
        (None, Some(c)) if c.source == SourceKind::Aravis => c.aravis.clone(),
        _ => None,
    };
    let mut camera: Option<AravisCamera> = None;
    let mut replay: Option<Box<dyn aar_hil::camera::FrameSource>> = None;
    let opened = match (&aravis_cfg, &camera_cfg) {
        // About a second of frames may wait, so a scheduling stall loses none.
        (Some(a), _) => AravisCamera::open_with_depth(a, 32).map(|c| camera = Some(c)),
        (None, Some(c)) => c.open().map(|s| replay = Some(s)),
        (None, None) => {
            eprintln!(
                "error: {}: no [camera] section; add one or pass --camera ADDRESS",
                args.config.display()
            );
            return ExitCode::from(2);
        }
    };
    if let Err(e) = opened {
        eprintln!("error: {e}");
        return ExitCode::from(1);
    }
    let source: &mut dyn aar_hil::camera::FrameSource = match (camera.as_mut(), replay.as_mut()) {
        (Some(c), _) => c,
        (None, Some(r)) => r.as_mut(),
        (None, None) => return ExitCode::from(1),
    };
    let model = match &args.calibration {
        Some(p) => match aar_hil::calibration::CameraModel::load(p) {
            Ok(m) => Some(m),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
        None => None,
    };
    let recorder = match McapRecorder::create(&args.out, model.as_ref()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let rt = match runtime() {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    let shutdown = match rt.block_on(async { aar_hil::shutdown::on_signals() }) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot install signal handlers: {e}");
            return ExitCode::from(1);
        }
    };
    tracing::info!(source = %source.describe(), out = %args.out.display(), "recording");
    let stats = recorder::record(source, recorder, args.duration, &|| shutdown.is_cancelled());
    match stats {
        Ok(s) => {
            let counters = camera
                .as_ref()
                .map(|c| {
                    let k = c.counters();
                    format!(
                        ",\"camera\":{{\"completed\":{},\"failed\":{},\"underruns\":{},\"missing_packets\":{},\"resent_packets\":{},\"missing_frame_ids\":{},\"dropped_downstream\":{},\"losses\":{}}}",
                        k.completed,
                        k.failed,
                        k.underruns,
                        k.missing_packets,
                        k.resent_packets,
                        k.missing_frame_ids,
                        k.dropped_downstream,
                        k.losses
                    )
                })
                .unwrap_or_default();
            println!(
                "{{\"frames_written\":{},\"dropped_in_recorder\":{},\"source_errors\":{},\"elapsed_s\":{:.3},\"fps\":{:.2}{counters}}}",
                s.frames_written,
                s.dropped_in_recorder,
                s.source_errors,
                s.elapsed.as_secs_f64(),
                s.frames_written as f64 / s.elapsed.as_secs_f64().max(1e-9)
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run_replay(args: ReplayArgs) -> ExitCode {
    let vision = match &args.config {
        Some(p) => match load(p) {
            Ok(c) => c.vision,
            Err(code) => return code,
        },
        None => aar_hil::vision::VisionConfig::default(),
    };
    if args.calibration.is_none() {
        tracing::warn!("no --calibration: using the nominal 700x540, 41 degree camera without distortion");
    }
    let job = aar_hil::replay::ReplayJob {
        source: args.path,
        calibration: args.calibration,
        markers: args.markers,
        initial_pose: args
            .initial_pose
            .map(|p| aar_hil::vision::pose::from_rodrigues([p[0], p[1], p[2]], [p[3], p[4], p[5]])),
        telemetry: args.telemetry,
        debug_dir: args.debug_dir,
        debug_frames: args.debug_frames,
        vision,
    };
    let result = aar_hil::replay::run(&job, |s| {
        tracing::info!(
            frames = s.frames,
            tracking = s.tracking,
            held = s.held,
            lost = s.lost,
            "replay progress"
        );
    });
    match result {
        Ok(s) => {
            println!(
                "{{\"frames\":{},\"tracking\":{},\"held\":{},\"lost\":{},\"errors\":{}}}",
                s.frames, s.tracking, s.held, s.lost, s.errors
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
        }
    }
}
