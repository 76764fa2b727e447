//! The screen homography H: where a FlightGear screen pixel appears in the
//! camera image (paper, sections VI-B and VII-B).
//!
//! In the rig the camera films the monitor on which FlightGear draws the
//! scene. The monitor is a plane, so once the lens distortion is removed the
//! map from screen pixels to camera pixels is a homography:
//!
//! s · [u_cam, v_cam, 1]ᵀ = H · [x_scr, y_scr, 1]ᵀ,  H = `camera_from_screen`,
//!
//! with (u_cam, v_cam) in the *undistorted* camera image of the camera model
//! (the same pixels [`super::undistort`] produces) and (x_scr, y_scr) in
//! FlightGear's window, both with OpenCV's pixel convention (origin at the
//! top-left pixel's centre, x right, y down). Use `camera_from_screen` to
//! predict where something FlightGear draws at a known screen pixel will be
//! seen (e.g. to check the rig's alignment or to map the synthetic source's
//! frames into camera geometry), and `screen_from_camera` = H⁻¹ to say which
//! screen pixel a detection (an undistorted LED centroid) came from.
//!
//! The paper prints its H in MATLAB's row-vector convention ([x y 1]·H, the
//! translation in the last row); the H here is the column-vector form, i.e.
//! the transpose of the paper's.
//!
//! H is found from camera images of a chessboard shown full screen, whose
//! inner corners are at known screen pixels ([`ScreenBoard`]).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Point2, Vector3};
use opencv::core::{self, FileStorage, FileStorageTrait, FileStorageTraitConst, Mat, Point2d, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs};

use super::CameraModel;
use super::chessboard::{self, Board, BoardSize};
use super::model_file::{self, ModelFileError, Reader};

/// Why the screen homography could not be found, stored or read.
#[derive(Debug, thiserror::Error)]
pub enum ScreenError {
    #[error(transparent)]
    Calibrate(#[from] super::calibrate::CalibrateError),
    #[error(transparent)]
    File(#[from] ModelFileError),
    /// Writing the homography file failed (not the input's fault).
    #[error(transparent)]
    Save(ModelFileError),
    #[error(
        "board {size}: the counts of inner corners must be one odd and one even (e.g. 9x6), \
         or a board turned by 180 degrees looks the same and H could come out rotated"
    )]
    SymmetricBoard { size: BoardSize },
    #[error(
        "{what}: the board ({needed_w}x{needed_h} px with its margin) does not fit a {width}x{height} screen"
    )]
    DoesNotFit { what: String, needed_w: f64, needed_h: f64, width: u32, height: u32 },
    #[error("{path}: image is {width}x{height} but the camera model is for {model_width}x{model_height}")]
    SizeMismatch { path: PathBuf, width: u32, height: u32, model_width: u32, model_height: u32 },
    #[error("the board was not found in any image ({})", names.join(", "))]
    NoViews { names: Vec<String> },
    #[error("the homography is degenerate (are the screen corners right?)")]
    Degenerate,
    #[error("{path}: cannot write the pattern image")]
    PatternWrite { path: PathBuf },
    #[error("OpenCV failed while {doing}: {source}")]
    OpenCv {
        doing: &'static str,
        #[source]
        source: opencv::Error,
    },
}

impl ScreenError {
    /// True when the input (files, arguments) is at fault rather than the program.
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        match self {
            ScreenError::Calibrate(e) => e.is_bad_input(),
            ScreenError::OpenCv { .. } | ScreenError::PatternWrite { .. } | ScreenError::Save(_) => false,
            _ => true,
        }
    }
}

fn cv(doing: &'static str) -> impl FnOnce(opencv::Error) -> ScreenError {
    move |source| ScreenError::OpenCv { doing, source }
}

/// A chessboard shown on the monitor: inner corner (i, j) (i along a row,
/// 0-based, in `findChessboardCorners` order) is at screen pixel
/// (`first_corner_px.0` + i·`square_px`, `first_corner_px.1` + j·`square_px`).
/// The square above-left of the first inner corner is black.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenBoard {
    pub size: BoardSize,
    pub screen_width: u32,
    pub screen_height: u32,
    pub square_px: f64,
    pub first_corner_px: (f64, f64),
}

impl ScreenBoard {
    /// The largest board that fits the screen with a white margin of one
    /// square on every side, centred, its edges on pixel boundaries (so the
    /// rendered pattern is crisp).
    pub fn centred(screen_width: u32, screen_height: u32, size: BoardSize) -> Result<Self, ScreenError> {
        let s = (f64::from(screen_width) / f64::from(size.cols + 3))
            .min(f64::from(screen_height) / f64::from(size.rows + 3))
            .floor();
        let b = Self::at(screen_width, screen_height, size, s, (0.0, 0.0));
        if s < 4.0 {
            return Err(b.does_not_fit("a centred board"));
        }
        // The board's squares start at whole pixel `left`, whose edge is left - 0.5.
        let left = ((f64::from(screen_width) - f64::from(size.cols + 1) * s) / 2.0).floor();
        let top = ((f64::from(screen_height) - f64::from(size.rows + 1) * s) / 2.0).floor();
        Ok(Self { first_corner_px: (left - 0.5 + s, top - 0.5 + s), ..b })
    }

    /// A board of `square_px` squares whose first inner corner is at `first_corner_px`.
    #[must_use]
    pub fn at(
        screen_width: u32,
        screen_height: u32,
        size: BoardSize,
        square_px: f64,
        first_corner_px: (f64, f64),
    ) -> Self {
        Self { size, screen_width, screen_height, square_px, first_corner_px }
    }

    fn does_not_fit(&self, what: &str) -> ScreenError {
        ScreenError::DoesNotFit {
            what: what.to_owned(),
            needed_w: f64::from(self.size.cols + 3) * self.square_px,
            needed_h: f64::from(self.size.rows + 3) * self.square_px,
            width: self.screen_width,
            height: self.screen_height,
        }
    }

    /// Checks that the board and its one-square margin lie on the screen and
    /// that its orientation can be told from the image.
    pub fn check(&self) -> Result<(), ScreenError> {
        if (self.size.cols + self.size.rows).is_multiple_of(2) {
            return Err(ScreenError::SymmetricBoard { size: self.size });
        }
        let s = self.square_px;
        let (x0, y0) = self.first_corner_px;
        let x_end = x0 + f64::from(self.size.cols) * s;
        let y_end = y0 + f64::from(self.size.rows) * s;
        let fits = s.is_finite()
            && s >= 4.0
            && x0 - 2.0 * s >= -0.5
            && y0 - 2.0 * s >= -0.5
            && x_end + s <= f64::from(self.screen_width) - 0.5
            && y_end + s <= f64::from(self.screen_height) - 0.5;
        if fits { Ok(()) } else { Err(self.does_not_fit("the board as given")) }
    }

    /// The inner corners in screen pixels, in detector order.
    #[must_use]
    pub fn corners_px(&self) -> Vec<Point2<f64>> {
        let (x0, y0) = self.first_corner_px;
        let s = self.square_px;
        (0..self.size.rows)
            .flat_map(|j| {
                (0..self.size.cols).map(move |i| Point2::new(x0 + f64::from(i) * s, y0 + f64::from(j) * s))
            })
            .collect()
    }

    /// Whether screen point `p` is on a black square (false on the margin).
    #[must_use]
    pub fn is_black(&self, p: Point2<f64>) -> bool {
        let s = self.square_px;
        let a = ((p.x - (self.first_corner_px.0 - s)) / s).floor();
        let b = ((p.y - (self.first_corner_px.1 - s)) / s).floor();
        let inside = a >= 0.0 && b >= 0.0 && a <= f64::from(self.size.cols) && b <= f64::from(self.size.rows);
        // a + b is a small whole number here.
        inside && (a + b) as i64 % 2 == 0
    }

    /// The pattern to show full screen: an 8-bit grey image of the screen's size.
    pub fn render(&self) -> Result<Mat, ScreenError> {
        let (w, h) = (self.screen_width as usize, self.screen_height as usize);
        let mut px = vec![255u8; w * h];
        for (k, v) in px.iter_mut().enumerate() {
            if self.is_black(Point2::new((k % w) as f64, (k / w) as f64)) {
                *v = 0;
            }
        }
        let rows = i32::try_from(h).unwrap_or(i32::MAX);
        let flat = Mat::new_rows_cols_with_data::<u8>(rows, i32::try_from(w).unwrap_or(i32::MAX), &px)
            .map_err(cv("building the pattern"))?;
        flat.try_clone().map_err(cv("building the pattern"))
    }

    /// Writes [`Self::render`] as an image file (PNG keeps it exact).
    pub fn write_pattern(&self, path: &Path) -> Result<(), ScreenError> {
        let img = self.render()?;
        if imgcodecs::imwrite_def(path, &img).unwrap_or(false) {
            Ok(())
        } else {
            Err(ScreenError::PatternWrite { path: path.to_owned() })
        }
    }
}

/// The homography between FlightGear's screen and the undistorted camera
/// image, with the sizes it is valid for.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenHomography {
    /// H: screen pixels to undistorted camera pixels (column vectors).
    pub camera_from_screen: Matrix3<f64>,
    pub screen_width: u32,
    pub screen_height: u32,
    pub camera_width: u32,
    pub camera_height: u32,
    /// RMS distance between the detected (undistorted) corners and H applied
    /// to their screen positions, camera pixels.
    pub rms_px: f64,
    /// Number of images H was fitted to; 0 for one computed from a nominal
    /// placement ([`Self::of_monitor`]).
    pub views: u32,
}

fn apply(h: &Matrix3<f64>, p: Point2<f64>) -> Point2<f64> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

impl ScreenHomography {
    /// The homography of an ideal monitor filmed by `camera`: a flat screen
    /// `width_m` wide showing `screen_px` pixels (square pixels), whose
    /// centre is the origin of its plane frame (x right along its rows,
    /// y down its columns, z into the screen), placed at `cam_from_screen`
    /// (metres). Screen pixel (x, y) is the plane point
    /// ((x − (W−1)/2)·m, (y − (H−1)/2)·m, 0) with m = `width_m`/W, and
    /// H = K·[r₁ r₂ t]·that map (the plane-to-image homography of a pinhole
    /// camera). For emulators and tests that need the true H of a placement.
    #[must_use]
    pub fn of_monitor(
        camera: &CameraModel,
        cam_from_screen: &nalgebra::Isometry3<f64>,
        screen_px: (u32, u32),
        width_m: f64,
    ) -> Self {
        let (sw, sh) = (f64::from(screen_px.0), f64::from(screen_px.1));
        let m = width_m / sw;
        let plane_from_px =
            Matrix3::new(m, 0.0, -m * (sw - 1.0) / 2.0, 0.0, m, -m * (sh - 1.0) / 2.0, 0.0, 0.0, 1.0);
        let r = cam_from_screen.rotation.to_rotation_matrix();
        let rt = Matrix3::from_columns(&[
            r.matrix().column(0).into_owned(),
            r.matrix().column(1).into_owned(),
            cam_from_screen.translation.vector,
        ]);
        let k = Matrix3::new(camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0);
        let h = k * rt * plane_from_px;
        Self {
            camera_from_screen: h / h[(2, 2)],
            screen_width: screen_px.0,
            screen_height: screen_px.1,
            camera_width: camera.width,
            camera_height: camera.height,
            rms_px: 0.0,
            views: 0,
        }
    }

    /// H⁻¹: undistorted camera pixels to screen pixels.
    #[must_use]
    pub fn screen_from_camera(&self) -> Matrix3<f64> {
        self.camera_from_screen.try_inverse().unwrap_or_else(Matrix3::zeros)
    }

    /// Where screen pixel `p` appears in the undistorted camera image.
    #[must_use]
    pub fn camera_from_screen_px(&self, p: Point2<f64>) -> Point2<f64> {
        apply(&self.camera_from_screen, p)
    }

    /// Which screen pixel an undistorted camera pixel shows.
    #[must_use]
    pub fn screen_from_camera_px(&self, p: Point2<f64>) -> Point2<f64> {
        apply(&self.screen_from_camera(), p)
    }

    /// Writes H (and H⁻¹, for readers without a matrix inverse) as OpenCV
    /// FileStorage YAML.
    pub fn save(&self, path: &Path) -> Result<(), ScreenError> {
        let enc = |e: opencv::Error| ModelFileError::Encode { path: path.to_owned(), reason: e.message };
        let text = self.encode().map_err(|e| ScreenError::Save(enc(e)))?;
        model_file::write_file(path, &text).map_err(ScreenError::Save)
    }

    fn encode(&self) -> opencv::Result<String> {
        let flags = core::FileStorage_WRITE | core::FileStorage_MEMORY | core::FileStorage_FORMAT_YAML;
        let mut fs = FileStorage::new(".yml", flags, "")?;
        fs.write_comment(
            "Screen homography (aar-hil calibrate-screen): s [u v 1]' = camera_from_screen [x y 1]', \
             (x, y) FlightGear screen pixels, (u, v) undistorted camera pixels of the camera model.",
            false,
        )?;
        let to_i32 = |v: u32| i32::try_from(v).unwrap_or(i32::MAX);
        fs.write_i32("screen_width", to_i32(self.screen_width))?;
        fs.write_i32("screen_height", to_i32(self.screen_height))?;
        fs.write_i32("camera_width", to_i32(self.camera_width))?;
        fs.write_i32("camera_height", to_i32(self.camera_height))?;
        let m = |h: &Matrix3<f64>| {
            Mat::from_slice_2d(&[
                [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
                [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
                [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
            ])
        };
        fs.write_mat("camera_from_screen", &m(&self.camera_from_screen)?)?;
        fs.write_mat("screen_from_camera", &m(&self.screen_from_camera())?)?;
        fs.write_f64("rms_px", self.rms_px)?;
        if self.views > 0 {
            fs.write_i32("views", to_i32(self.views))?;
        }
        fs.release_and_get_string()
    }

    /// Reads a file written by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self, ScreenError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelFileError::Io { path: path.to_owned(), source: e })?;
        let r = Reader { path };
        let fs = model_file::open_storage(path, &text)?;
        let root = fs.root(0).map_err(|e| r.parse_err(&e))?;
        let h = r.matrix(&root, "camera_from_screen", 3, 3)?;
        let rms = r.required(&root, "rms_px")?;
        Ok(Self {
            camera_from_screen: Matrix3::from_row_slice(&h),
            screen_width: r.positive_int(&root, "screen_width")?,
            screen_height: r.positive_int(&root, "screen_height")?,
            camera_width: r.positive_int(&root, "camera_width")?,
            camera_height: r.positive_int(&root, "camera_height")?,
            rms_px: r.real(&rms, "rms_px")?,
            // A homography computed for a nominal placement has no `views`.
            views: match r.optional(&root, "views")? {
                Some(_) => r.positive_int(&root, "views")?,
                None => 0,
            },
        })
    }
}

/// The default place for the homography: beside the camera model,
/// `<model stem>.screen.yml`.
#[must_use]
pub fn default_path_beside(model_path: &Path) -> PathBuf {
    let stem = model_path.file_stem().map_or_else(|| "camera".into(), |s| s.to_string_lossy().into_owned());
    model_path.with_file_name(format!("{stem}.screen.yml"))
}

/// Finds H from camera images of `board` shown full screen, seen through the
/// camera `model`: detects the corners, undistorts them, orders them by the
/// board's colours, and fits one least-squares homography to all images.
pub fn calibrate_screen(
    files: &[PathBuf],
    board: &ScreenBoard,
    model: &CameraModel,
    mut progress: impl FnMut(super::calibrate::ImageProgress<'_>),
) -> Result<ScreenHomography, ScreenError> {
    board.check()?;
    let target = Board::new(board.size, 1.0);
    let screen_pts = board.corners_px();
    let mut src = Vector::<Point2d>::new();
    let mut dst = Vector::<Point2d>::new();
    let mut views = 0u32;
    let mut not_found = Vec::new();
    for (i, path) in files.iter().enumerate() {
        let unreadable = || super::calibrate::CalibrateError::Unreadable { path: path.clone() };
        let gray = imgcodecs::imread(path, imgcodecs::IMREAD_GRAYSCALE).map_err(|_| unreadable())?;
        if gray.empty() {
            return Err(unreadable().into());
        }
        let (w, h) = (u32::try_from(gray.cols()).unwrap_or(0), u32::try_from(gray.rows()).unwrap_or(0));
        if (w, h) != (model.width, model.height) {
            return Err(ScreenError::SizeMismatch {
                path: path.clone(),
                width: w,
                height: h,
                model_width: model.width,
                model_height: model.height,
            });
        }
        let det = chessboard::detect(&gray, &target, chessboard::SubPixWindow::Adaptive)
            .map_err(cv("detecting the chessboard"))?;
        progress(super::calibrate::ImageProgress {
            index: i + 1,
            total: files.len(),
            path,
            found: det.found,
        });
        if !det.found {
            not_found.push(path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned()));
            continue;
        }
        let mut cam: Vec<Point2<f64>> = det
            .corners
            .iter()
            .map(|c| model.undistort_pixel(Point2::new(f64::from(c.x), f64::from(c.y))))
            .collect();
        if !first_square_is_black(&gray, model, board, &screen_pts, &cam)? {
            cam.reverse();
        }
        for (s, c) in screen_pts.iter().zip(&cam) {
            src.push(Point2d::new(s.x, s.y));
            dst.push(Point2d::new(c.x, c.y));
        }
        views += 1;
    }
    if views == 0 {
        return Err(ScreenError::NoViews { names: not_found });
    }
    let h = fit(&src, &dst)?;
    let sum_sq: f64 = src
        .iter()
        .zip(dst.iter())
        .map(|(s, d)| (apply(&h, Point2::new(s.x, s.y)) - Point2::new(d.x, d.y)).norm_squared())
        .sum();
    let rms_px = (sum_sq / src.len() as f64).sqrt();
    Ok(ScreenHomography {
        camera_from_screen: h,
        screen_width: board.screen_width,
        screen_height: board.screen_height,
        camera_width: model.width,
        camera_height: model.height,
        rms_px,
        views,
    })
}

/// Least-squares homography over all correspondences, normalised to h33 = 1.
fn fit(src: &Vector<Point2d>, dst: &Vector<Point2d>) -> Result<Matrix3<f64>, ScreenError> {
    let hm = calib3d::find_homography(src, dst, &mut core::no_array(), 0, 3.0).map_err(cv("fitting H"))?;
    if hm.rows() != 3 || hm.cols() != 3 {
        return Err(ScreenError::Degenerate);
    }
    let mut h = Matrix3::zeros();
    for r in 0..3 {
        for c in 0..3 {
            h[(r, c)] = *hm.at_2d::<f64>(r as i32, c as i32).map_err(cv("reading H"))?;
        }
    }
    if h[(2, 2)].abs() <= 1e-12 || !h[(2, 2)].is_finite() || h.determinant().abs() < 1e-12 {
        return Err(ScreenError::Degenerate);
    }
    Ok(h / h[(2, 2)])
}

/// Whether, with the detected corners in the given order, the square
/// above-left of the first inner corner (black on the screen) is dark in the
/// image. The detector may number the corners from either end of the board;
/// the colours tell which (the board is not symmetric under a half turn).
fn first_square_is_black(
    gray: &Mat,
    model: &CameraModel,
    board: &ScreenBoard,
    screen_pts: &[Point2<f64>],
    cam: &[Point2<f64>],
) -> Result<bool, ScreenError> {
    let src: Vector<Point2d> = screen_pts.iter().map(|p| Point2d::new(p.x, p.y)).collect();
    let dst: Vector<Point2d> = cam.iter().map(|p| Point2d::new(p.x, p.y)).collect();
    let h = fit(&src, &dst)?;
    let s = board.square_px;
    let (x0, y0) = board.first_corner_px;
    // Centres of the first black square and of the last (opposite) square,
    // which is white on a board with one odd and one even corner count.
    let last = (x0 + (f64::from(board.size.cols) - 0.5) * s, y0 + (f64::from(board.size.rows) - 0.5) * s);
    let sample = |p: (f64, f64)| -> Result<f64, ScreenError> {
        let ideal = apply(&h, Point2::new(p.0, p.1));
        let d = model.project(&nalgebra::Point3::new(
            (ideal.x - model.cx) / model.fx,
            (ideal.y - model.cy) / model.fy,
            1.0,
        ));
        let d = d.unwrap_or(ideal);
        let (u, v) = (d.x.round() as i32, d.y.round() as i32);
        let (u, v) = (u.clamp(0, gray.cols() - 1), v.clamp(0, gray.rows() - 1));
        Ok(f64::from(*gray.at_2d::<u8>(v, u).map_err(cv("sampling the image"))?))
    };
    let first = sample((x0 - 0.5 * s, y0 - 0.5 * s))?;
    let opposite = sample(last)?;
    Ok(first < opposite)
}

/// Which camera pixel (distorted, as the camera sees it) shows screen pixel
/// `p`: H, then the lens; `None` where the lens's model does not image that
/// direction (far outside its field, `CameraModel::images_radius2`).
#[must_use]
pub fn camera_raw_from_screen(
    h: &ScreenHomography,
    model: &CameraModel,
    p: Point2<f64>,
) -> Option<Point2<f64>> {
    let ideal = h.camera_from_screen_px(p);
    let n = nalgebra::Point3::new((ideal.x - model.cx) / model.fx, (ideal.y - model.cy) / model.fy, 1.0);
    model.project(&n)
}

/// [`camera_raw_from_screen`] for a screen pixel in the camera's view (the
/// undistorted pixel where the lens's model does not image it).
#[must_use]
pub fn camera_raw_from_screen_px(h: &ScreenHomography, model: &CameraModel, p: Point2<f64>) -> Point2<f64> {
    camera_raw_from_screen(h, model, p).unwrap_or_else(|| h.camera_from_screen_px(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_board_fits_and_has_crisp_edges() {
        let b = ScreenBoard::centred(1600, 1200, BoardSize { cols: 9, rows: 6 }).unwrap();
        assert_eq!(b.square_px, 133.0);
        b.check().unwrap();
        let (x0, y0) = b.first_corner_px;
        assert_eq!(x0.fract().abs(), 0.5);
        assert_eq!(y0.fract().abs(), 0.5);
        assert!(b.is_black(Point2::new(x0 - 1.0, y0 - 1.0)));
        assert!(!b.is_black(Point2::new(x0 + 1.0, y0 - 1.0)));
        assert!(!b.is_black(Point2::new(x0 - b.square_px - 1.0, y0)), "margin is white");
        assert_eq!(b.corners_px().len(), 54);
    }

    #[test]
    fn symmetric_boards_and_boards_off_screen_are_refused() {
        let b = ScreenBoard::centred(800, 600, BoardSize { cols: 8, rows: 6 }).unwrap();
        assert!(matches!(b.check(), Err(ScreenError::SymmetricBoard { .. })));
        let b = ScreenBoard::at(800, 600, BoardSize { cols: 9, rows: 6 }, 80.0, (100.0, 100.0));
        let e = b.check().unwrap_err().to_string();
        assert!(e.contains("does not fit a 800x600 screen"), "{e}");
    }

    #[test]
    fn homography_file_round_trips() {
        let h = ScreenHomography {
            camera_from_screen: Matrix3::new(0.41, -0.02, 30.5, 0.015, 0.43, 12.25, 1.1e-5, -2.0e-5, 1.0),
            screen_width: 1600,
            screen_height: 1200,
            camera_width: 700,
            camera_height: 540,
            rms_px: 0.0812,
            views: 3,
        };
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rig.screen.yml");
        h.save(&p).unwrap();
        let back = ScreenHomography::load(&p).unwrap();
        assert_eq!(back, h);
        let q = Point2::new(800.0, 600.0);
        assert!((h.screen_from_camera_px(h.camera_from_screen_px(q)) - q).norm() < 1e-9);
    }

    #[test]
    fn corner_order_is_told_by_the_colours() {
        // The pattern itself as the camera image: an ideal camera of the
        // screen's size looking straight at it (H = identity).
        let board = ScreenBoard::centred(640, 480, BoardSize { cols: 9, rows: 6 }).unwrap();
        let img = board.render().unwrap();
        let cam = CameraModel::from_hfov(640, 480, 50.0);
        let pts = board.corners_px();
        assert!(first_square_is_black(&img, &cam, &board, &pts, &pts).unwrap());
        let reversed: Vec<Point2<f64>> = pts.iter().rev().copied().collect();
        assert!(!first_square_is_black(&img, &cam, &board, &pts, &reversed).unwrap());
    }

    #[test]
    fn default_path_is_beside_the_model() {
        assert_eq!(
            default_path_beside(Path::new("calibration/rig.yml")),
            Path::new("calibration/rig.screen.yml")
        );
    }
}
