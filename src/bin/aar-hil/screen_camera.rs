//! `aar-hil screen-camera` and `show-pattern`.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use aar_hil::calibration::chessboard::BoardSize;
use aar_hil::calibration::screen::ScreenBoard;
use aar_hil::emulator::pattern_window::PatternWindow;
use aar_hil::emulator::serve::{self, Scene, ServeOptions};
use aar_hil::emulator::settings::Settings;
use aar_hil::json_line::rounded;

use crate::cli_error::CliError;
use crate::{parse_duration, print_json, runtime_with_shutdown};

#[derive(Args)]
pub(crate) struct ScreenCameraArgs {
    /// The emulator's settings (camera identity and lens, monitor, pose, sensor, chessboard).
    #[arg(long, default_value = "config/emulator/screen-camera.toml")]
    config: PathBuf,
    /// What the camera looks at: the monitor showing the X display, a
    /// printed chessboard at varied poses (for `calibrate`), or nothing, the
    /// lens capped (dark frames for `defect-map`).
    #[arg(long, value_enum, default_value_t = SceneChoice::Screen)]
    scene: SceneChoice,
    /// The X display the monitor shows (default $DISPLAY); its whole screen is the monitor.
    #[arg(long, value_name = "DISPLAY")]
    display: Option<String>,
    /// Serve this long, then exit 0 (default: until SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration)]
    duration: Option<Duration>,
    /// Write the truth (lens.yml: the camera model the frames are made
    /// with; screen.yml: the true screen homography) into this directory.
    #[arg(long, value_name = "DIR")]
    write_truth: Option<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum SceneChoice {
    Screen,
    Chessboard,
    Dark,
}

pub(crate) fn run_screen_camera(args: ScreenCameraArgs) -> Result<(), CliError> {
    let settings = Settings::load(&args.config).map_err(CliError::bad)?;
    // The runtime runs the signal handlers: it lives to the end of the command.
    let (_runtime, shutdown) = runtime_with_shutdown()?;
    let mut on_ready = |id: &aar_hil::emulator::gige::Identity| {
        // Serving goes on without its first line: the error is told, not returned.
        let shown = print_json(&serde_json::to_string(&ServingLine {
            serving: &id.interface,
            serial: &id.serial,
            vendor: &id.vendor,
            model: &id.model,
            width: id.width,
            height: id.height,
            frame_rate_hz: id.frame_rate_hz,
        }));
        if let Err(e) = shown {
            eprintln!("error: {e}");
        }
    };
    let opts = ServeOptions {
        settings,
        settings_path: args.config.clone(),
        scene: match args.scene {
            SceneChoice::Screen => Scene::Screen,
            SceneChoice::Chessboard => Scene::Chessboard,
            SceneChoice::Dark => Scene::Dark,
        },
        display: args.display,
        duration: args.duration,
        truth_dir: args.write_truth,
        stop: &shutdown,
        on_ready: &mut on_ready,
    };
    let s = serve::serve(opts).map_err(|e| CliError::bad_if(e.is_bad_input(), e))?;
    print_json(&serde_json::to_string(&ServedLine {
        rendered: s.rendered,
        served: s.served,
        repeated: s.repeated,
        elapsed_s: rounded(s.elapsed_s, 3),
        render_fps: rounded(s.rendered as f64 / s.elapsed_s.max(1e-9), 2),
        render_ms_p50: rounded(s.render_ms_p50, 2),
        render_ms_p99: rounded(s.render_ms_p99, 2),
    }))
}

#[derive(Args)]
pub(crate) struct ShowPatternArgs {
    /// The X display to cover (default $DISPLAY).
    #[arg(long, value_name = "DISPLAY")]
    display: Option<String>,
    /// Inner corners of the board on screen, COLSxROWS (one odd, one even):
    /// the same as `calibrate-screen --board`.
    #[arg(long, value_name = "COLSxROWS")]
    board: BoardSize,
    /// Show it this long, then exit 0 (default: until SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration)]
    duration: Option<Duration>,
}

pub(crate) fn run_show_pattern(args: ShowPatternArgs) -> Result<(), CliError> {
    let result = PatternWindow::screen_size(args.display.as_deref()).and_then(|(w, h)| {
        let board = ScreenBoard::centred(w, h, args.board)
            .and_then(|b| b.check().map(|()| b))
            .map_err(|e| aar_hil::camera::x11::X11Error::Unsupported(e.to_string()))?;
        let window = PatternWindow::show(args.display.as_deref(), &board)?;
        Ok((window, board))
    });
    let (window, board) = result
        .map_err(|e| CliError::bad_if(matches!(e, aar_hil::camera::x11::X11Error::Unsupported(_)), e))?;
    let shown = serde_json::to_string(&ShowingLine {
        showing: format!("{}x{}", window.width, window.height),
        board: board.size.to_string(),
        square_px: board.square_px,
        first_corner_px: [board.first_corner_px.0, board.first_corner_px.1],
    });
    print_json(&shown)?;
    // The runtime runs the signal handlers: it lives to the end of the command.
    let (_runtime, shutdown) = runtime_with_shutdown()?;
    let t0 = std::time::Instant::now();
    while !shutdown.is_cancelled() && args.duration.is_none_or(|d| t0.elapsed() < d) {
        std::thread::sleep(Duration::from_millis(100));
        if !window.alive() {
            return Err(CliError::failed("the X display went away"));
        }
    }
    Ok(())
}

/// `screen-camera`'s first line: the camera it serves.
#[derive(serde::Serialize)]
struct ServingLine<'a> {
    serving: &'a str,
    serial: &'a str,
    vendor: &'a str,
    model: &'a str,
    width: u32,
    height: u32,
    frame_rate_hz: f64,
}

/// `screen-camera`'s last line: what it rendered and served.
#[derive(serde::Serialize)]
struct ServedLine {
    rendered: u64,
    served: u64,
    /// Frames that carried a picture already sent (the renderer stalled
    /// for longer than a fill waits for a new one).
    repeated: u64,
    elapsed_s: f64,
    render_fps: f64,
    render_ms_p50: f64,
    render_ms_p99: f64,
}

/// `show-pattern`'s line: the board on screen.
#[derive(serde::Serialize)]
struct ShowingLine {
    showing: String,
    board: String,
    square_px: f64,
    first_corner_px: [f64; 2],
}
