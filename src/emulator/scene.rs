//! What stands in front of the emulated camera: a plane (the monitor's
//! screen, or a printed chessboard) at a pose, and the map from each camera
//! pixel to the point of that plane it sees.
//!
//! Frames: the camera's are OpenCV's (x right, y down, z forward). A plane's
//! own frame P has its surface at z = 0, x and y along its rows and columns
//! (for the monitor: screen pixel x right, y down, origin at the screen's
//! centre; for a chessboard: the board frame of
//! [`crate::calibration::chessboard::Board::object_points`]). A pose is
//! `cam_from_plane`: p_cam = R p_plane + t.

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::calibration::CameraModel;

/// A pixel grid laid on a plane: texel (u, v) is at plane point
/// (`origin_m.0` + u·`texel_m.0`, `origin_m.1` + v·`texel_m.1`, 0), texel
/// centres at whole (u, v) as in OpenCV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneGrid {
    pub origin_m: (f64, f64),
    pub texel_m: (f64, f64),
}

impl PlaneGrid {
    /// The plane point of texel (u, v), metres.
    #[must_use]
    pub fn plane_from_texel(&self, u: f64, v: f64) -> Point2<f64> {
        Point2::new(self.origin_m.0 + u * self.texel_m.0, self.origin_m.1 + v * self.texel_m.1)
    }

    /// The texel at plane point `p`.
    #[must_use]
    pub fn texel_from_plane(&self, p: Point2<f64>) -> Point2<f64> {
        Point2::new((p.x - self.origin_m.0) / self.texel_m.0, (p.y - self.origin_m.1) / self.texel_m.1)
    }

    /// The 3x3 matrix taking homogeneous texels to plane metres.
    #[must_use]
    pub fn plane_from_texel_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.texel_m.0,
            0.0,
            self.origin_m.0,
            0.0,
            self.texel_m.1,
            self.origin_m.1,
            0.0,
            0.0,
            1.0,
        )
    }
}

/// The monitor: its visible screen area in metres and its resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monitor {
    pub width_m: f64,
    pub height_m: f64,
    pub width_px: u32,
    pub height_px: u32,
}

impl Monitor {
    /// Screen pixels on the monitor's plane, centred on the screen's middle.
    #[must_use]
    pub fn grid(&self) -> PlaneGrid {
        let (px, py) = (self.width_m / f64::from(self.width_px), self.height_m / f64::from(self.height_px));
        PlaneGrid {
            origin_m: (
                -px * (f64::from(self.width_px) - 1.0) / 2.0,
                -py * (f64::from(self.height_px) - 1.0) / 2.0,
            ),
            texel_m: (px, py),
        }
    }
}

/// Where the camera stands before the monitor: `distance_m` from the aim
/// point, off the screen's normal by `azimuth_deg` (camera to the screen's
/// right when positive) and `elevation_deg` (above when positive), aimed at
/// the aim point (screen centre + `aim_offset_m`, screen x right, y down),
/// rolled by `roll_deg` about its optical axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandOff {
    pub distance_m: f64,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub roll_deg: f64,
    pub aim_offset_m: (f64, f64),
}

impl StandOff {
    /// A camera `distance_m` straight in front of the plane's centre,
    /// looking along its normal, not rolled.
    #[must_use]
    pub fn square_on(distance_m: f64) -> Self {
        Self { distance_m, azimuth_deg: 0.0, elevation_deg: 0.0, roll_deg: 0.0, aim_offset_m: (0.0, 0.0) }
    }

    /// `cam_from_plane` of a camera so placed before the plane z = 0, looking
    /// along +z of the plane.
    #[must_use]
    pub fn cam_from_plane(&self) -> Isometry3<f64> {
        let (a, e) = (self.azimuth_deg.to_radians(), self.elevation_deg.to_radians());
        let aim = Point3::new(self.aim_offset_m.0, self.aim_offset_m.1, 0.0);
        // The viewer's side of the screen is -z; up on the screen is -y.
        let centre = aim + self.distance_m * Vector3::new(a.sin() * e.cos(), -e.sin(), -a.cos() * e.cos());
        look_at(centre, aim, self.roll_deg)
    }

    /// The angle between the camera's line of sight and the screen's normal, degrees.
    #[must_use]
    pub fn off_normal_deg(&self) -> f64 {
        let (a, e) = (self.azimuth_deg.to_radians(), self.elevation_deg.to_radians());
        (a.cos() * e.cos()).clamp(-1.0, 1.0).acos().to_degrees()
    }
}

/// `cam_from_plane` of a camera at `centre` (plane frame) looking at
/// `target`, its image rows along the plane's +y ("down") as far as the view
/// allows, then rolled by `roll_deg`.
#[must_use]
pub fn look_at(centre: Point3<f64>, target: Point3<f64>, roll_deg: f64) -> Isometry3<f64> {
    let z = (target - centre).normalize();
    let down = Vector3::new(0.0, 1.0, 0.0);
    let x = down.cross(&z).try_normalize(1e-9).unwrap_or_else(Vector3::x);
    let y = z.cross(&x);
    let r_plane_from_cam = Rotation3::from_basis_unchecked(&[x, y, z]);
    let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), roll_deg.to_radians());
    let r = (r_plane_from_cam * roll).inverse();
    let t = -(r * centre.coords);
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&r))
}

/// The homography taking texels of `grid` to ideal (undistorted) pixels of
/// `model` for a plane at `cam_from_plane`: H = K [r1 r2 t] G.
#[must_use]
pub fn camera_from_texel(
    model: &CameraModel,
    cam_from_plane: &Isometry3<f64>,
    grid: &PlaneGrid,
) -> Matrix3<f64> {
    let r = cam_from_plane.rotation.to_rotation_matrix();
    let t = cam_from_plane.translation.vector;
    let rt =
        Matrix3::from_columns(&[r.matrix().column(0).into_owned(), r.matrix().column(1).into_owned(), t]);
    let k = Matrix3::new(model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0);
    let h = k * rt * grid.plane_from_texel_matrix();
    h / h[(2, 2)]
}

/// Undistorted normalised rays (x', y') of every sensor pixel of a model,
/// computed once (the distortion is inverted iteratively per pixel).
pub struct Rays {
    pub width: u32,
    pub height: u32,
    /// Row-major, one (x', y') per pixel.
    pub xy: Vec<[f32; 2]>,
}

impl Rays {
    #[must_use]
    pub fn of(model: &CameraModel) -> Self {
        let (w, h) = (model.width as usize, model.height as usize);
        let mut xy = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let n = model.undistort_to_normalised(Point2::new(u as f64, v as f64));
                xy.push([n.x as f32, n.y as f32]);
            }
        }
        Self { width: model.width, height: model.height, xy }
    }

    /// The texel of `grid` each pixel sees on a plane at `cam_from_plane`,
    /// (-1e6, -1e6) where the ray misses the plane's front.
    #[must_use]
    pub fn texels(&self, cam_from_plane: &Isometry3<f64>, grid: &PlaneGrid) -> Vec<[f32; 2]> {
        // Ray p = s·(x', y', 1) in the camera; in the plane frame
        // q = Rᵀ(p − t): q_z = 0 gives s.
        let inv = cam_from_plane.inverse();
        let r = inv.rotation.to_rotation_matrix().into_inner();
        let c = inv.translation.vector; // camera centre in the plane frame
        let miss = [-1e6f32, -1e6f32];
        self.xy
            .iter()
            .map(|&[x, y]| {
                let d = r * Vector3::new(f64::from(x), f64::from(y), 1.0);
                if d.z.abs() < 1e-12 {
                    return miss;
                }
                let s = -c.z / d.z;
                if s <= 0.0 {
                    return miss;
                }
                let q = grid.texel_from_plane(Point2::new(c.x + s * d.x, c.y + s * d.y));
                [q.x as f32, q.y as f32]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_on_camera_sees_the_aim_point_at_its_centre() {
        let s = StandOff::square_on(1.0);
        let p = s.cam_from_plane();
        let c = p * Point3::origin();
        assert!((c - Point3::new(0.0, 0.0, 1.0)).norm() < 1e-12, "{c}");
        // Screen right is image right, screen down is image down.
        let right = p * Point3::new(0.1, 0.0, 0.0);
        let down = p * Point3::new(0.0, 0.1, 0.0);
        assert!(right.x > 0.09 && down.y > 0.09, "{right} {down}");
    }

    #[test]
    fn oblique_view_keeps_the_aim_point_centred_and_reports_its_angle() {
        let s = StandOff {
            distance_m: 0.9,
            azimuth_deg: 20.0,
            elevation_deg: 10.0,
            roll_deg: 3.0,
            aim_offset_m: (0.02, -0.01),
        };
        let p = s.cam_from_plane();
        let c = p * Point3::new(0.02, -0.01, 0.0);
        assert!(c.x.abs() < 1e-9 && c.y.abs() < 1e-9 && (c.z - 0.9).abs() < 1e-9, "{c}");
        let expect = (20f64.to_radians().cos() * 10f64.to_radians().cos()).acos().to_degrees();
        assert!((s.off_normal_deg() - expect).abs() < 1e-9);
    }

    #[test]
    fn rays_and_homography_agree_without_distortion() {
        let model = CameraModel::from_hfov(64, 48, 50.0);
        let monitor = Monitor { width_m: 0.4, height_m: 0.3, width_px: 80, height_px: 60 };
        let s = StandOff {
            distance_m: 0.8,
            azimuth_deg: 25.0,
            elevation_deg: -5.0,
            roll_deg: 2.0,
            aim_offset_m: (0.0, 0.0),
        };
        let pose = s.cam_from_plane();
        let grid = monitor.grid();
        let h = camera_from_texel(&model, &pose, &grid);
        let hinv = h.try_inverse().unwrap();
        let texels = Rays::of(&model).texels(&pose, &grid);
        for &(u, v) in &[(0usize, 0usize), (63, 0), (31, 24), (10, 40)] {
            let t = texels[v * 64 + u];
            let q = hinv * Vector3::new(u as f64, v as f64, 1.0);
            let (tu, tv) = (q.x / q.z, q.y / q.z);
            assert!(
                (f64::from(t[0]) - tu).abs() < 1e-3 && (f64::from(t[1]) - tv).abs() < 1e-3,
                "{t:?} vs {tu},{tv}"
            );
        }
    }
}
