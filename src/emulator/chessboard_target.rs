//! A printed chessboard held before the emulated camera at varied poses, for
//! the intrinsic calibration: its texture and a deterministic set of poses
//! that spread the board over the image, tilted both ways, as an operator
//! would wave it (at least the 15-25 views OpenCV's calibration advice asks for).

use nalgebra::{Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use super::render::Texture;
use super::scene::PlaneGrid;
use crate::calibration::CameraModel;
use crate::calibration::chessboard::Board;
use crate::camera::CameraError;

/// Texels per chessboard square: square edges fall on texel boundaries, so
/// bilinear sampling puts each edge exactly where the board has it.
pub const TEXELS_PER_SQUARE: u32 = 48;
/// Radiance of the paper's white and black under the room's light, and of
/// the room around the board (relative to display white).
pub const WHITE: f32 = 0.85;
pub const BLACK: f32 = 0.04;
pub const ROOM: f32 = 0.2;

/// The board's texture: `cols+1` x `rows+1` squares and a white margin of one
/// square; the square above-left of the first inner corner is black.
pub fn texture(board: &Board) -> Result<Texture, CameraError> {
    let n = TEXELS_PER_SQUARE;
    let (sq_x, sq_y) = (board.cols + 3, board.rows + 3);
    let (w, h) = (sq_x * n, sq_y * n);
    let mut v = vec![WHITE; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (x / n, y / n);
            let inside = a >= 1 && b >= 1 && a <= board.cols + 1 && b <= board.rows + 1;
            if inside && (a + b) % 2 == 0 {
                v[(y * w + x) as usize] = BLACK;
            }
        }
    }
    let texel_m = board.square_m / f64::from(n);
    // Texel centre u is at (u + 0.5)·texel from the texture's left edge; the
    // first inner corner (the board frame's origin) is two squares in.
    let origin = -2.0 * board.square_m + 0.5 * texel_m;
    let grid = PlaneGrid { origin_m: (origin, origin), texel_m: (texel_m, texel_m) };
    Texture::grey(&v, w, h, grid, ROOM)
}

/// `count` poses `cam_from_board` at which the whole board (with its
/// margin) is inside the image with `margin_px` to spare: distances
/// `range_m`, tilts up to `max_tilt_deg` about the board's x and y axes, a
/// turn up to 20 degrees about its normal, the centre anywhere in the image.
/// The same `seed` gives the same poses.
#[must_use]
pub fn poses(
    model: &CameraModel,
    board: &Board,
    count: usize,
    range_m: (f64, f64),
    max_tilt_deg: f64,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = move || f64::from(rng.next_u32()) / f64::from(u32::MAX);
    let sq = board.square_m;
    let (wb, hb) = (f64::from(board.cols + 1) * sq, f64::from(board.rows + 1) * sq);
    let centre_b =
        Vector3::new(f64::from(board.cols - 1) * sq / 2.0, f64::from(board.rows - 1) * sq / 2.0, 0.0);
    let outline = [(-sq, -sq), (wb, -sq), (wb, hb), (-sq, hb)];
    let margin_px = 20.0;
    let mut out = Vec::new();
    for _ in 0..count * 200 {
        if out.len() == count {
            break;
        }
        let z = range_m.0 + unit() * (range_m.1 - range_m.0);
        let (u, v) = (unit() * f64::from(model.width), unit() * f64::from(model.height));
        // Alternate the tilt's sign so views differ in both directions.
        let k = out.len();
        let ax = (if k % 2 == 0 { 1.0 } else { -1.0 }) * (0.3 + 0.7 * unit()) * max_tilt_deg;
        let ay = (if (k / 2) % 2 == 0 { 1.0 } else { -1.0 }) * (0.3 + 0.7 * unit()) * max_tilt_deg;
        let az = (unit() - 0.5) * 40.0;
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), az.to_radians())
            * Rotation3::from_axis_angle(&Vector3::y_axis(), ay.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), ax.to_radians());
        let c = Vector3::new(z * (u - model.cx) / model.fx, z * (v - model.cy) / model.fy, z);
        let t = c - r * centre_b;
        let pose = Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&r));
        let inside = outline.iter().all(|&(x, y)| {
            model.project(&(pose * Point3::new(x, y, 0.0))).is_some_and(|p: Point2<f64>| {
                p.x > margin_px
                    && p.y > margin_px
                    && p.x < f64::from(model.width) - margin_px
                    && p.y < f64::from(model.height) - margin_px
            })
        });
        if inside {
            out.push(pose);
        }
    }
    out
}
