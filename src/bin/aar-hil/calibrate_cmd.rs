//! `aar-hil calibrate` and `calibrate-screen`.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::calibrate::{self, ImageProgress};
use aar_hil::calibration::chessboard::{Board, BoardSize, SubPixWindow};
use aar_hil::calibration::screen::{self, ScreenBoard};

use crate::cli_error::CliError;
use crate::parse_duration;
use crate::progress::Progress;

#[derive(Args)]
pub(crate) struct CalibrateArgs {
    /// Directory of chessboard images (png, jpg, bmp, tif, pgm, ppm, webp).
    #[arg(long, value_name = "DIR", required_unless_present_any = ["camera", "recording"], conflicts_with_all = ["camera", "recording"])]
    images: Option<PathBuf>,
    #[command(flatten)]
    live: LiveSource,
    /// With --camera or --recording: stop after this many distinct views.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(5..=200))]
    views: u32,
    /// With --camera or --recording: a view is kept only when its corners
    /// lie on average this many pixels from those of every kept view.
    #[arg(long, value_name = "PX", default_value_t = 25.0)]
    min_shift_px: f64,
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
pub(crate) struct CalibrateScreenArgs {
    /// Directory of camera images of the board shown full screen.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["camera", "recording"])]
    images: Option<PathBuf>,
    #[command(flatten)]
    live: LiveSource,
    /// With --camera or --recording: use this many frames (one H is fitted to all).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    frames: u32,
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

/// Frames straight from a camera or from a recording, instead of an image folder.
#[derive(Args)]
pub(crate) struct LiveSource {
    /// Take the views from this GigE Vision camera (IP address or Aravis device id).
    #[arg(long, value_name = "ADDRESS", conflicts_with = "recording")]
    camera: Option<String>,
    /// Take the views from this recording (`aar-hil record`'s MCAP, or an image folder).
    #[arg(long, value_name = "FILE.mcap")]
    recording: Option<PathBuf>,
    /// Where the views taken from the camera or recording are written as
    /// PNG (default: beside the output, <out stem>-views/).
    #[arg(long, value_name = "DIR")]
    views_dir: Option<PathBuf>,
    /// Give up on the camera or recording after this long.
    #[arg(long, value_name = "SECONDS", value_parser = parse_duration, default_value = "120")]
    timeout: Duration,
}

impl LiveSource {
    fn wanted(&self) -> bool {
        self.camera.is_some() || self.recording.is_some()
    }

    /// Opens the camera (defaults of [camera.aravis]) or the recording.
    fn open(&self) -> Result<Box<dyn aar_hil::camera::FrameSource>, CliError> {
        use aar_hil::camera::replay::{self, Pace, ReplayOptions};
        if let Some(address) = &self.camera {
            let cfg =
                aar_hil::camera::config::AravisConfig { address: address.clone(), ..Default::default() };
            return aar_hil::camera::aravis::AravisCamera::open(&cfg)
                .map(|c| Box::new(c) as Box<dyn aar_hil::camera::FrameSource>)
                .map_err(|e| CliError::failed(format!("camera {address}: {e}")));
        }
        let path = self.recording.clone().unwrap_or_default();
        replay::open(&path, &ReplayOptions { pace: Pace::Fast, ..Default::default() }).map_err(CliError::bad)
    }

    fn dir_beside(&self, out: &std::path::Path) -> PathBuf {
        self.views_dir.clone().unwrap_or_else(|| {
            let stem =
                out.file_stem().map_or_else(|| "calibration".into(), |s| s.to_string_lossy().into_owned());
            out.with_file_name(format!("{stem}-views"))
        })
    }
}

pub(crate) fn parse_positive_m(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: must be a positive number of metres")),
    }
}

pub(crate) fn parse_screen(s: &str) -> Result<(u32, u32), String> {
    let err = || format!("{s:?}: expected WIDTHxHEIGHT in pixels, e.g. 1600x1200");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| err())?, h.parse().map_err(|_| err())?);
    if w == 0 || h == 0 {
        return Err(err());
    }
    Ok((w, h))
}

pub(crate) fn parse_xy(s: &str) -> Result<(f64, f64), String> {
    let err = || format!("{s:?}: expected X,Y in pixels");
    let (x, y) = s.split_once(',').ok_or_else(err)?;
    let (x, y): (f64, f64) = (x.trim().parse().map_err(|_| err())?, y.trim().parse().map_err(|_| err())?);
    if !(x.is_finite() && y.is_finite()) {
        return Err(err());
    }
    Ok((x, y))
}

/// Each image's outcome: a line per image on stderr, or on a terminal a
/// bar over the images with a line for each image without the board.
pub(crate) fn image_progress() -> impl FnMut(ImageProgress<'_>) {
    let mut bar: Option<Progress> = None;
    move |p: ImageProgress<'_>| {
        let bar = bar.get_or_insert_with(|| Progress::new("calibrate", Some(p.total as u64)));
        let name =
            p.path.file_name().map_or_else(|| p.path.display().to_string(), |n| n.to_string_lossy().into());
        let what = if p.found { "board found" } else { "board NOT found" };
        if !bar.shown() || !p.found {
            bar.println(format!("[{:>3}/{}] {name}: {what}", p.index, p.total));
        }
        bar.set(p.index as u64, name);
        if p.index == p.total {
            bar.finish();
        }
    }
}

pub(crate) fn run_calibrate(args: CalibrateArgs) -> Result<(), CliError> {
    let board = Board::new(args.board, args.square);
    let window = args.sub_pix_half_window.map_or(SubPixWindow::Adaptive, SubPixWindow::Fixed);
    if let Some(dir) = &args.debug_dir {
        std::fs::create_dir_all(dir).map_err(|e| CliError::bad(format!("{}: {e}", dir.display())))?;
    }
    let images = match (&args.images, args.live.wanted()) {
        (Some(dir), _) => dir.clone(),
        (None, _) => pick_board_views(&args, &board)?,
    };
    let (cal, collected) = calibrate::image_files(&images)
        .and_then(|files| {
            calibrate::calibrate_images(&files, &board, window, args.debug_dir.as_deref(), image_progress())
        })
        .map_err(|e| CliError::bad_if(e.is_bad_input(), e))?;
    if !collected.not_found.is_empty() {
        eprintln!("board not found in: {}", collected.not_found.join(", "));
    }
    print!("{cal}");
    cal.model
        .save_opencv(&args.out, Some(cal.rms_px))
        .and_then(|()| match &args.ros_out {
            Some(p) => cal.model.save_ros(p, &args.camera_name),
            None => Ok(()),
        })
        .map_err(CliError::failed)?;
    println!("wrote {}", args.out.display());
    if let Some(p) = &args.ros_out {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// Takes distinct views of the board from the camera or recording into the views folder.
fn pick_board_views(args: &CalibrateArgs, board: &Board) -> Result<PathBuf, CliError> {
    use aar_hil::calibration::live_views::{self, PickOptions};
    let mut source = args.live.open()?;
    let dir = args.live.dir_beside(&args.out);
    let opts = PickOptions {
        views: args.views as usize,
        min_shift_px: args.min_shift_px,
        timeout: args.live.timeout,
    };
    eprintln!(
        "taking {} distinct views of the board from {} into {}",
        args.views,
        source.describe(),
        dir.display()
    );
    let picked = live_views::pick_board_views(
        source.as_mut(),
        board,
        opts,
        &dir,
        &tokio_util::sync::CancellationToken::new(),
        |p| {
            eprintln!(
                "[{:>3}/{}] view kept ({} frames, {} with the board)",
                p.kept.len(),
                args.views,
                p.frames,
                p.with_board
            );
        },
    )
    .map_err(CliError::failed)?;
    eprintln!(
        "{} views from {} frames ({} with the board, {} source errors)",
        picked.kept.len(),
        picked.frames,
        picked.with_board,
        picked.source_errors
    );
    Ok(dir)
}

pub(crate) fn run_calibrate_screen(args: CalibrateScreenArgs) -> Result<(), CliError> {
    let mut args = args;
    if args.images.is_none() && args.live.wanted() {
        let Some(model) = &args.model else {
            return Err(CliError::bad("--model is needed to undistort the corners"));
        };
        let out = args.out.clone().unwrap_or_else(|| screen::default_path_beside(model));
        let dir = args.live.dir_beside(&out);
        let mut source = args.live.open()?;
        // A few frames skipped: the pattern may have just been put on screen.
        let p = aar_hil::calibration::live_views::save_frames(
            source.as_mut(),
            args.frames as usize,
            5,
            &dir,
            args.live.timeout,
        )
        .map_err(CliError::failed)?;
        eprintln!("{} frames of the pattern from {} in {}", p.kept.len(), source.describe(), dir.display());
        args.images = Some(dir);
    } else if args.images.is_none() && args.write_pattern.is_none() {
        return Err(CliError::bad("one of --images, --camera, --recording or --write-pattern is needed"));
    }
    let (w, h) = args.screen;
    let board = match (args.square_px, args.first_corner_px) {
        (Some(s), Some(xy)) => Ok(ScreenBoard::at(w, h, args.board, s, xy)),
        _ => ScreenBoard::centred(w, h, args.board),
    };
    board
        .and_then(|b| b.check().map(|()| b))
        .and_then(|board| {
            if let Some(p) = &args.write_pattern {
                board.write_pattern(p)?;
                println!("wrote {} ({w}x{h}; show it full screen)", p.display());
            }
            let (Some(images), Some(model_path)) = (&args.images, &args.model) else {
                return Ok(());
            };
            let model = CameraModel::load(model_path)?;
            let files = calibrate::image_files(images)?;
            let hom = screen::calibrate_screen(&files, &board, &model, image_progress())?;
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
        })
        .map_err(|e| CliError::bad_if(e.is_bad_input(), e))
}
