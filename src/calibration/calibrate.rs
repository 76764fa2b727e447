//! Camera calibration from chessboard images (Zhang's method as OpenCV's
//! `calibrateCamera` implements it): pinhole intrinsics plus k1, k2, p1, p2,
//! k3, with per-view reprojection errors so an operator can see which
//! photographs to retake.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Point2f, Point3f, Size, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs, imgproc};

use super::CameraModel;
use super::chessboard::{self, Board, SubPixWindow};
use super::lateral_colour::{LateralColour, PlaneCorners, plane_corners};

/// Fewest usable views a calibration accepts. Five is OpenCV's and Zhang's
/// practical floor for 4 intrinsics plus 5 distortion terms with a planar
/// target; more views (15-25 across the whole image) give a better model.
pub const MIN_VIEWS: usize = 5;

/// A view is flagged as an outlier when its RMS reprojection error is more
/// than this many times the median of all views ...
pub const OUTLIER_FACTOR: f64 = 2.0;
/// ... and more than this many pixels above that median (so that a set of
/// excellent views, 0.05 px against 0.02 px, raises no alarm).
pub const OUTLIER_MARGIN_PX: f64 = 0.1;

/// File name endings read as images (lower case).
pub const IMAGE_EXTENSIONS: [&str; 10] =
    ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm", "pnm", "webp"];

/// Why a calibration could not be made. All but `OpenCv` are the user's input
/// at fault.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("{dir}: cannot list the images: {source}")]
    ReadDir {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{dir}: no images ({} files)", IMAGE_EXTENSIONS.join(", "))]
    NoImages { dir: PathBuf },
    #[error("{path}: cannot be read as an image")]
    Unreadable { path: PathBuf },
    #[error(
        "{path}: image is {width}x{height} but {first} is {first_width}x{first_height}; all views must be one size"
    )]
    SizeMismatch {
        path: PathBuf,
        width: u32,
        height: u32,
        first: PathBuf,
        first_width: u32,
        first_height: u32,
    },
    #[error(
        "only {usable} usable views, at least {MIN_VIEWS} needed (board not found in: {})",
        if not_found.is_empty() { "-".to_owned() } else { not_found.join(", ") }
    )]
    TooFewViews { usable: usize, not_found: Vec<String> },
    #[error("{path}: cannot write the debug image")]
    DebugWrite { path: PathBuf },
    #[error("OpenCV failed while {doing}: {source}")]
    OpenCv {
        doing: &'static str,
        #[source]
        source: opencv::Error,
    },
}

impl CalibrateError {
    /// True when the input (files, arguments) is at fault rather than the program.
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, CalibrateError::OpenCv { .. } | CalibrateError::DebugWrite { .. })
    }
}

fn cv(doing: &'static str) -> impl FnOnce(opencv::Error) -> CalibrateError {
    move |source| CalibrateError::OpenCv { doing, source }
}

/// One usable view: the detected corners of the whole board.
#[derive(Debug, Clone)]
pub struct View {
    /// The view's name (its file name), for reports.
    pub name: String,
    pub corners: Vector<Point2f>,
    /// The same corners on each colour plane (`None` for a grey image), for
    /// the lens's lateral colour.
    pub planes: Option<PlaneCorners>,
}

/// The reprojection error of one view after calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewError {
    pub name: String,
    /// RMS over the view's corners, pixels.
    pub rms_px: f64,
    /// Worst corner, pixels.
    pub max_px: f64,
    /// Far above the rest (see [`OUTLIER_FACTOR`]).
    pub outlier: bool,
}

/// A finished calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub model: CameraModel,
    /// RMS reprojection error over all corners of all views, pixels (what
    /// `calibrateCamera` returns).
    pub rms_px: f64,
    pub views: Vec<ViewError>,
    /// The lens's lateral colour measured on the views' colour planes
    /// (`None` when the images are grey).
    pub lateral_colour: Option<LateralColour>,
}

/// Calibrates from views of `board` in images of `width` x `height`.
pub fn calibrate(
    board: &Board,
    width: u32,
    height: u32,
    views: &[View],
) -> Result<Calibration, CalibrateError> {
    if views.len() < MIN_VIEWS {
        return Err(CalibrateError::TooFewViews { usable: views.len(), not_found: Vec::new() });
    }
    let obj = board.object_points();
    let objs: Vector<Vector<Point3f>> = views.iter().map(|_| obj.clone()).collect();
    let imgs: Vector<Vector<Point2f>> = views.iter().map(|v| v.corners.clone()).collect();
    let size = Size::new(i32::try_from(width).unwrap_or(i32::MAX), i32::try_from(height).unwrap_or(i32::MAX));
    let mut k = Mat::default();
    let mut d = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    // flags 0: fx, fy, cx, cy free, k1 k2 p1 p2 k3 estimated; OpenCV's default
    // criteria (30 iterations or a step below DBL_EPSILON).
    let rms_px = calib3d::calibrate_camera_def(&objs, &imgs, size, &mut k, &mut d, &mut rvecs, &mut tvecs)
        .map_err(cv("calibrating"))?;

    let at = |r: i32, c: i32| k.at_2d::<f64>(r, c).copied().map_err(cv("reading the camera matrix"));
    let mut dist = [0.0; 5];
    for (i, slot) in dist.iter_mut().enumerate() {
        *slot = *d.at::<f64>(i32::try_from(i).unwrap_or(0)).map_err(cv("reading the distortion"))?;
    }
    let model =
        CameraModel { width, height, fx: at(0, 0)?, fy: at(1, 1)?, cx: at(0, 2)?, cy: at(1, 2)?, dist };

    let mut errors = Vec::with_capacity(views.len());
    for (i, v) in views.iter().enumerate() {
        let mut projected = Vector::<Point2f>::new();
        let (rv, tv) =
            (rvecs.get(i).map_err(cv("reading a pose"))?, tvecs.get(i).map_err(cv("reading a pose"))?);
        calib3d::project_points(&obj, &rv, &tv, &k, &d, &mut projected, &mut opencv::core::no_array(), 0.0)
            .map_err(cv("reprojecting"))?;
        let sq: Vec<f64> = projected
            .iter()
            .zip(v.corners.iter())
            .map(|(p, q)| f64::from(p.x - q.x).powi(2) + f64::from(p.y - q.y).powi(2))
            .collect();
        let rms = (sq.iter().sum::<f64>() / sq.len().max(1) as f64).sqrt();
        let max = sq.iter().copied().fold(0.0, f64::max).sqrt();
        errors.push(ViewError { name: v.name.clone(), rms_px: rms, max_px: max, outlier: false });
    }
    flag_outliers(&mut errors);
    let planes: Vec<PlaneCorners> = views.iter().filter_map(|v| v.planes.clone()).collect();
    let lateral_colour = LateralColour::fit(&planes, &model);
    Ok(Calibration { model, rms_px, views: errors, lateral_colour })
}

impl std::fmt::Display for Calibration {
    /// The operator's report: the model, the overall RMS, and one line per
    /// view with outliers marked.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = &self.model;
        let [k1, k2, p1, p2, k3] = m.dist;
        writeln!(f, "image size     {}x{} px", m.width, m.height)?;
        writeln!(f, "fx, fy         {:.3}, {:.3} px", m.fx, m.fy)?;
        writeln!(f, "cx, cy         {:.3}, {:.3} px", m.cx, m.cy)?;
        writeln!(f, "k1 k2 p1 p2 k3 {k1:.6} {k2:.6} {p1:.6} {p2:.6} {k3:.6}")?;
        writeln!(f, "{}", field_line(m))?;
        writeln!(f, "RMS reprojection error {:.4} px over {} views", self.rms_px, self.views.len())?;
        let width = self.views.iter().map(|v| v.name.len()).max().unwrap_or(4).max(4);
        writeln!(f, "{:<width$}  {:>8}  {:>8}", "view", "rms_px", "max_px")?;
        for v in &self.views {
            let flag =
                if v.outlier { "  OUTLIER: far above the others; retake or drop this view" } else { "" };
            writeln!(f, "{:<width$}  {:>8.4}  {:>8.4}{flag}", v.name, v.rms_px, v.max_px)?;
        }
        match &self.lateral_colour {
            None => writeln!(f, "lateral colour not measured: the images are grey")?,
            Some(lc) => {
                writeln!(f, "lateral colour {lc}")?;
                // What it costs the LEDs unless corrected (docs/vision.md).
                let short_mm = 1e3 * 30.0 * (lc.red - 1.0).abs().max((lc.blue - 1.0).abs());
                write!(f, "  uncorrected, the LEDs' range reads up to {short_mm:.0} mm short at 30 m")?;
                if lc.grade() == "insignificant" {
                    writeln!(f, "; no correction needed")?;
                } else {
                    writeln!(f, "; to correct it, in [vision]:")?;
                    writeln!(f, "  lateral_colour = [{:.5}, {:.5}]", lc.red, lc.blue)?;
                }
            }
        }
        Ok(())
    }
}

/// A fold this much farther out than the image's corners leaves the
/// corners' undistortion well posed.
const FOLD_MARGIN: f64 = 1.1;

/// How far off the axis the distortion model images directions, against
/// the image's corners: past the radius where its polynomial turns back it
/// images nothing (`CameraModel::images_radius2`), and a model that turns
/// back inside the image cannot undistort the pixels beyond the turn (k3,
/// the loosest coefficient, is fixed mostly by views reaching the
/// corners).
fn field_line(m: &CameraModel) -> String {
    let deg = |r: f64| r.atan().to_degrees();
    let corner = m.corner_radius();
    match m.fold_radius() {
        None => format!(
            "field imaged   the distortion does not turn back (corners {:.1}° off the axis)",
            deg(corner)
        ),
        Some(r) if r < FOLD_MARGIN * corner => format!(
            "field imaged   WARNING: the distortion turns back {:.1}° off the axis, inside the image \
             (corners {:.1}°): add views that reach the image's corners and calibrate again",
            deg(r),
            deg(corner)
        ),
        Some(r) => format!(
            "field imaged   out to {:.1}° off the axis, where the distortion turns back (corners {:.1}°)",
            deg(r),
            deg(corner)
        ),
    }
}

/// Marks the views whose RMS error is far above the median of all views.
fn flag_outliers(errors: &mut [ViewError]) {
    let mut rms: Vec<f64> = errors.iter().map(|e| e.rms_px).collect();
    rms.sort_by(f64::total_cmp);
    let n = rms.len();
    if n == 0 {
        return;
    }
    let median = if n % 2 == 1 { rms[n / 2] } else { 0.5 * (rms[n / 2 - 1] + rms[n / 2]) };
    for e in errors {
        e.outlier = e.rms_px > OUTLIER_FACTOR * median && e.rms_px > median + OUTLIER_MARGIN_PX;
    }
}

/// What happened to one image while the views were collected.
#[derive(Debug, Clone)]
pub struct ImageProgress<'a> {
    /// 1-based.
    pub index: usize,
    pub total: usize,
    pub path: &'a Path,
    pub found: bool,
}

/// Views collected from a set of images.
#[derive(Debug, Clone)]
pub struct CollectedViews {
    pub width: u32,
    pub height: u32,
    pub views: Vec<View>,
    /// File names of the images in which the board was not found.
    pub not_found: Vec<String>,
}

/// The image files of a directory (by extension, sorted by name).
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>, CalibrateError> {
    let rd =
        std::fs::read_dir(dir).map_err(|e| CalibrateError::ReadDir { dir: dir.to_owned(), source: e })?;
    let mut files = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| CalibrateError::ReadDir { dir: dir.to_owned(), source: e })?;
        let path = entry.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if is_image && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(CalibrateError::NoImages { dir: dir.to_owned() });
    }
    Ok(files)
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Reads every image, checks they are one size, and detects the board in
/// each. With `debug_dir`, writes each image with its detected corners drawn
/// (as `<name>.png`; coloured rows joined by lines when the whole board was
/// found, red circles for a partial detection). `progress` hears of each
/// image as it is done.
pub fn collect_views(
    files: &[PathBuf],
    board: &Board,
    window: SubPixWindow,
    debug_dir: Option<&Path>,
    mut progress: impl FnMut(ImageProgress<'_>),
) -> Result<CollectedViews, CalibrateError> {
    let mut first: Option<(PathBuf, u32, u32)> = None;
    let mut views = Vec::new();
    let mut not_found = Vec::new();
    for (i, path) in files.iter().enumerate() {
        let unreadable = || CalibrateError::Unreadable { path: path.clone() };
        let bgr = imgcodecs::imread(path, imgcodecs::IMREAD_COLOR).map_err(|_| unreadable())?;
        if bgr.empty() {
            return Err(unreadable());
        }
        let (w, h) = (u32::try_from(bgr.cols()).unwrap_or(0), u32::try_from(bgr.rows()).unwrap_or(0));
        match &first {
            None => first = Some((path.clone(), w, h)),
            Some((fp, fw, fh)) if (*fw, *fh) != (w, h) => {
                return Err(CalibrateError::SizeMismatch {
                    path: path.clone(),
                    width: w,
                    height: h,
                    first: fp.clone(),
                    first_width: *fw,
                    first_height: *fh,
                });
            }
            Some(_) => {}
        }
        let mut gray = Mat::default();
        imgproc::cvt_color(&bgr, &mut gray, imgproc::COLOR_BGR2GRAY, 0).map_err(cv("converting to grey"))?;
        let det = chessboard::detect(&gray, board, window).map_err(cv("detecting the chessboard"))?;
        let planes = if det.found {
            plane_corners(&bgr, &det.corners, window.half_for(&det.corners, board))
                .map_err(cv("refining the corners per colour plane"))?
        } else {
            None
        };
        if let Some(dir) = debug_dir {
            write_debug(dir, path, bgr, board, &det)?;
        }
        progress(ImageProgress { index: i + 1, total: files.len(), path, found: det.found });
        if det.found {
            views.push(View { name: file_name(path), corners: det.corners, planes });
        } else {
            not_found.push(file_name(path));
        }
    }
    let (_, width, height) = first.unwrap_or_default();
    Ok(CollectedViews { width, height, views, not_found })
}

fn write_debug(
    dir: &Path,
    path: &Path,
    mut bgr: Mat,
    board: &Board,
    det: &chessboard::Detection,
) -> Result<(), CalibrateError> {
    calib3d::draw_chessboard_corners(&mut bgr, board.pattern_size(), &det.corners, det.found)
        .map_err(cv("drawing the corners"))?;
    let stem = path.file_stem().map_or_else(|| "image".into(), |s| s.to_string_lossy().into_owned());
    let out = dir.join(format!("{stem}.png"));
    let ok = imgcodecs::imwrite_def(&out, &bgr).unwrap_or(false);
    if ok { Ok(()) } else { Err(CalibrateError::DebugWrite { path: out }) }
}

/// The whole `calibrate` job: collect views from the images, refuse on too
/// few, calibrate.
pub fn calibrate_images(
    files: &[PathBuf],
    board: &Board,
    window: SubPixWindow,
    debug_dir: Option<&Path>,
    progress: impl FnMut(ImageProgress<'_>),
) -> Result<(Calibration, CollectedViews), CalibrateError> {
    let collected = collect_views(files, board, window, debug_dir, progress)?;
    if collected.views.len() < MIN_VIEWS {
        return Err(CalibrateError::TooFewViews {
            usable: collected.views.len(),
            not_found: collected.not_found.clone(),
        });
    }
    let cal = calibrate(board, collected.width, collected.height, &collected.views)?;
    Ok((cal, collected))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_says_how_far_the_distortion_images_and_warns_of_a_turn_inside_the_image() {
        let folding = crate::calibration::model::tests::folding_lens();
        let line = field_line(&folding);
        assert!(
            line.contains("out to 39.9°") && line.contains("corners 21.3°") && !line.contains("WARNING"),
            "{line}"
        );
        let plain = CameraModel { dist: [-0.174, 0.018, 0.0, 0.0, 0.558], ..folding.clone() };
        assert!(field_line(&plain).contains("does not turn back"), "{}", field_line(&plain));
        let inside = CameraModel { dist: [-0.174, 0.0, 0.0, 0.0, -30.0], ..folding };
        assert!(field_line(&inside).contains("WARNING"), "{}", field_line(&inside));
    }

    fn e(name: &str, rms_px: f64) -> ViewError {
        ViewError { name: name.into(), rms_px, max_px: rms_px, outlier: false }
    }

    #[test]
    fn outliers_are_views_far_above_the_median() {
        let mut v = vec![e("a", 0.30), e("b", 0.35), e("c", 0.28), e("d", 0.95), e("e", 0.40)];
        flag_outliers(&mut v);
        let flagged: Vec<&str> = v.iter().filter(|e| e.outlier).map(|e| e.name.as_str()).collect();
        assert_eq!(flagged, ["d"]);
        // Twice the median but only 0.03 px above it: not worth an alarm.
        let mut v = vec![e("a", 0.02), e("b", 0.03), e("c", 0.03), e("d", 0.06)];
        flag_outliers(&mut v);
        assert!(v.iter().all(|e| !e.outlier));
    }

    #[test]
    fn too_few_views_is_refused() {
        let b = Board { cols: 3, rows: 2, square_m: 1.0 };
        let err = calibrate(&b, 64, 48, &[]).unwrap_err();
        assert!(err.is_bad_input());
        assert_eq!(err.to_string(), "only 0 usable views, at least 5 needed (board not found in: -)");
    }
}
