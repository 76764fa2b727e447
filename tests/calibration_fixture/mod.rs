//! Test fixtures for the calibration tests: a renderer of chessboard views
//! through a known camera, and image files in a temporary directory.
//!
//! The renderer inverse-maps each output pixel: the four corners of the
//! pixel's footprint are undistorted through the camera model to rays, the
//! rays are intersected with the board plane, and 3x3 samples inside the
//! footprint (interpolated between its corners) are coloured by the board
//! square they fall in. So the image is what an ideal pinhole camera behind
//! the known lens would record, with area anti-aliasing, and the corner
//! positions are exact: projecting the board's corners with the same model
//! and pose gives where a perfect detector would find them.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use aar_hil::calibration::CameraModel;
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;

/// Grey levels of the rendered scene.
pub const BLACK: f64 = 35.0;
pub const WHITE: f64 = 215.0;
pub const BACKGROUND: f64 = 110.0;
/// Sub-samples per pixel side.
const SS: usize = 3;

/// The board's pose: P_cam = R·P_board + t (P_board in square units, the
/// first inner corner at the origin, z = 0 on the board).
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub cam_from_board_r: Matrix3<f64>,
    pub cam_from_board_t: Vector3<f64>,
}

impl Pose {
    /// A pose from tilts about the board's own x and y axes and a turn about
    /// its normal (degrees), with the board's centre at `centre_cam` in the
    /// camera frame (square units).
    #[must_use]
    pub fn looking_at(
        cols: u32,
        rows: u32,
        tilt_x_deg: f64,
        tilt_y_deg: f64,
        spin_deg: f64,
        centre_cam: Vector3<f64>,
    ) -> Self {
        let r = Rotation3::from_euler_angles(
            tilt_x_deg.to_radians(),
            tilt_y_deg.to_radians(),
            spin_deg.to_radians(),
        )
        .into_inner();
        let c = Vector3::new((f64::from(cols) - 1.0) / 2.0, (f64::from(rows) - 1.0) / 2.0, 0.0);
        Self { cam_from_board_r: r, cam_from_board_t: centre_cam - r * c }
    }
}

/// Undistorted normalised coordinates of every pixel-footprint corner
/// (u - 0.5, v - 0.5) of a `width` x `height` image, computed once per camera.
pub struct RayGrid {
    pub width: usize,
    pub height: usize,
    rays: Vec<(f64, f64)>,
}

impl RayGrid {
    #[must_use]
    pub fn new(model: &CameraModel) -> Self {
        let (w, h) = (model.width as usize, model.height as usize);
        let mut rays = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                let px = Point2::new(i as f64 - 0.5, j as f64 - 0.5);
                let n = model.undistort_to_normalised(px);
                // The inversion must be exact, or the render would not be the
                // model's image: re-distort and compare.
                let d = model.distort_normalised(n);
                let back = Point2::new(model.fx * d.x + model.cx, model.fy * d.y + model.cy);
                assert!((back - px).norm() < 1e-6, "undistortion did not converge at {px}");
                rays.push((n.x, n.y));
            }
        }
        Self { width: w, height: h, rays }
    }
}

/// A chessboard of `cols` x `rows` inner corners: squares of side 1 from
/// -1 to cols (x) and -1 to rows (y), the square at (-1, -1) black, and a
/// white margin one square wide around it.
#[derive(Debug, Clone, Copy)]
pub struct SceneBoard {
    pub cols: u32,
    pub rows: u32,
}

impl SceneBoard {
    fn grey(&self, x: f64, y: f64) -> f64 {
        let (c, r) = (f64::from(self.cols), f64::from(self.rows));
        if !(-2.0..c + 1.0).contains(&x) || !(-2.0..r + 1.0).contains(&y) {
            return BACKGROUND;
        }
        if !(-1.0..c).contains(&x) || !(-1.0..r).contains(&y) {
            return WHITE;
        }
        let (a, b) = ((x + 1.0).floor() as i64, (y + 1.0).floor() as i64);
        if (a + b) % 2 == 0 { BLACK } else { WHITE }
    }
}

/// Renders `board` at `pose` through the camera of `rays`; `seed` drives a
/// small uniform noise of ±`noise` grey levels.
#[must_use]
pub fn render(rays: &RayGrid, board: SceneBoard, pose: &Pose, noise: f64, seed: u64) -> Vec<u8> {
    let r = pose.cam_from_board_r;
    let t = pose.cam_from_board_t;
    // Plain f64s: nalgebra's generic code is slow in unoptimised test builds.
    let col = |c: usize| [r[(0, c)], r[(1, c)], r[(2, c)]];
    let (e1, e2, n) = (col(0), col(1), col(2));
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let t = [t.x, t.y, t.z];
    let n_t = dot(n, t);
    // Where the ray through normalised (x, y) meets the board plane, in board coordinates.
    let on_board = |x: f64, y: f64| {
        let denom = n[0] * x + n[1] * y + n[2];
        let lambda = n_t / denom;
        if denom.abs() < 1e-12 || lambda <= 0.0 {
            return None;
        }
        let p = [x * lambda - t[0], y * lambda - t[1], lambda - t[2]];
        Some((dot(e1, p), dot(e2, p)))
    };
    render_scene(rays, on_board, |x, y| board.grey(x, y), noise, seed)
}

/// Renders a plane scene: `to_scene` maps a normalised undistorted ray
/// (x, y) to scene coordinates (None: the ray misses the scene), `grey` gives
/// the scene's grey level there. The scene's features must be much larger
/// than one pixel's footprint.
#[must_use]
pub fn render_scene(
    rays: &RayGrid,
    to_scene: impl Fn(f64, f64) -> Option<(f64, f64)>,
    grey: impl Fn(f64, f64) -> f64,
    noise: f64,
    seed: u64,
) -> Vec<u8> {
    let hits: Vec<Option<(f64, f64)>> = rays.rays.iter().map(|&(x, y)| to_scene(x, y)).collect();
    let corner_grey: Vec<f64> = hits.iter().map(|h| h.map_or(BACKGROUND, |(x, y)| grey(x, y))).collect();
    let (w, h) = (rays.width, rays.height);
    let mut out = vec![0u8; w * h];
    let mut rng = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    for v in 0..h {
        for u in 0..w {
            let k = v * (w + 1) + u;
            let corners = [hits[k], hits[k + 1], hits[k + w + 1], hits[k + w + 2]];
            let value = match corners {
                [Some(_), Some(_), Some(_), Some(_)]
                    if [k + 1, k + w + 1, k + w + 2].iter().all(|&q| corner_grey[q] == corner_grey[k]) =>
                {
                    // The footprint is far smaller than a square, so four
                    // corners of one colour mean no edge runs through it.
                    corner_grey[k]
                }
                [Some(a), Some(b), Some(c), Some(d)] => {
                    let mut sum = 0.0;
                    for sj in 0..SS {
                        let fy = (sj as f64 + 0.5) / SS as f64;
                        for si in 0..SS {
                            let fx = (si as f64 + 0.5) / SS as f64;
                            let top = (a.0 + (b.0 - a.0) * fx, a.1 + (b.1 - a.1) * fx);
                            let bot = (c.0 + (d.0 - c.0) * fx, c.1 + (d.1 - c.1) * fx);
                            sum += grey(top.0 + (bot.0 - top.0) * fy, top.1 + (bot.1 - top.1) * fy);
                        }
                    }
                    sum / (SS * SS) as f64
                }
                _ => BACKGROUND,
            };
            rng = rng.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            let uniform = ((rng >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
            out[v * w + u] = (value + noise * uniform).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Writes an 8-bit grey image as PNG.
pub fn write_png(path: &Path, width: usize, height: usize, px: &[u8]) {
    let m = Mat::new_rows_cols_with_data::<u8>(height as i32, width as i32, px).unwrap();
    assert!(imgcodecs::imwrite(path, &m, &Vector::new()).unwrap(), "{}", path.display());
}

/// Reads an 8-bit grey image (for the tests' own checks).
pub fn read_gray(path: &Path) -> Mat {
    imgcodecs::imread(path, imgcodecs::IMREAD_GRAYSCALE).unwrap()
}

/// The test camera: 640x480 with a lens of the strength of a typical
/// machine-vision 6-8 mm lens, principal point off centre, non-square pixels.
#[must_use]
pub fn test_camera() -> CameraModel {
    CameraModel {
        width: 640,
        height: 480,
        fx: 610.0,
        fy: 606.5,
        cx: 323.4,
        cy: 237.8,
        dist: [-0.21, 0.07, 0.0011, -0.0007, 0.0],
    }
}

/// Sorted paths of a directory's files (for tests that list what they wrote).
#[must_use]
pub fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    v
}
