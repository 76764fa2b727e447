//! `aar-hil calibrate` and `calibrate-screen`.

use super::*;

#[derive(Args)]
pub(crate) struct CalibrateArgs {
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
pub(crate) struct CalibrateScreenArgs {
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

pub(crate) fn print_progress(p: ImageProgress<'_>) {
    let name =
        p.path.file_name().map_or_else(|| p.path.display().to_string(), |n| n.to_string_lossy().into());
    let what = if p.found { "board found" } else { "board NOT found" };
    eprintln!("[{:>3}/{}] {name}: {what}", p.index, p.total);
}

pub(crate) fn run_calibrate(args: CalibrateArgs) -> ExitCode {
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

pub(crate) fn run_calibrate_screen(args: CalibrateScreenArgs) -> ExitCode {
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
