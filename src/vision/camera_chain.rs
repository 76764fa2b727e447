//! The cameras a pixel passes through before it becomes a ray of the camera
//! the pose is measured in.
//!
//! In the digital simulation and the loop through FlightGear's window the
//! camera that takes the picture *is* the tanker camera: a detected pixel is
//! undistorted and is then a pixel of that camera's pinhole.
//!
//! On the rig (paper, section VII-B) a physical camera films the monitor on
//! which FlightGear draws the tanker camera's view, so a pixel passes through
//! two cameras:
//!
//! ```text
//!  physical camera pixel ──undistort (intrinsic calibration)──▶ ideal camera pixel
//!    ──H⁻¹ (screen homography)──▶ FlightGear screen pixel = pixel of the virtual tanker camera
//!                                   (the window's size and the view's field of view)
//! ```
//!
//! The pose is solved in the virtual tanker camera, whatever the physical
//! camera's resolution, lens and placement in front of the monitor.
//!
//! **Where the chain is composed.** The detector runs on the physical
//! camera's image and only its centroids are mapped through the chain. The
//! alternative, warping the image (or its region of interest) into screen
//! pixels first, resamples the LEDs (a few pixels across) once more, which
//! blurs them and biases centroids near the region's edge, and costs a
//! `warpPerspective` per frame (about a millisecond for a 1292x964 frame on
//! one core) where mapping seven points costs microseconds. Mapping a
//! centroid instead of the blob is exact for an affine map and, for the
//! homography of a monitor, off by the map's curvature over a blob's radius:
//! 0.0008 px at the image centre and 0.0019 px near a corner for a disc of
//! 4 px radius, filmed 17° off the screen normal through a barrel lens (the
//! test `mapping_a_centroid_is_mapping_the_blob`), against centroid noise of
//! about 0.05 px (`docs/rig-chain.md`).

use nalgebra::{Point2, Point3, Vector3};

use crate::calibration::CameraModel;
use crate::calibration::Pinhole;
use crate::calibration::screen::{ScreenHomography, camera_raw_from_screen};

/// The monitor a physical camera films: where its pixels appear in the
/// camera, and the virtual camera FlightGear draws them with.
#[derive(Debug, Clone, PartialEq)]
pub struct FilmedScreen {
    /// Screen pixels to undistorted physical-camera pixels.
    pub homography: ScreenHomography,
    /// FlightGear's tanker camera: the window's size and the view's
    /// horizontal field of view, no distortion.
    pub virtual_camera: CameraModel,
}

impl FilmedScreen {
    /// The screen of `homography` drawn with a horizontal field of view of
    /// `hfov_deg` (FlightGear's `/sim/current-view/field-of-view`).
    #[must_use]
    pub fn new(homography: ScreenHomography, hfov_deg: f64) -> Self {
        let virtual_camera =
            CameraModel::from_hfov(homography.screen_width, homography.screen_height, hfov_deg);
        Self { homography, virtual_camera }
    }
}

/// Where a filmed screen is described: its homography file and how
/// FlightGear draws it (`[camera.screen]`, or the command line).
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenInput {
    /// The homography file (`aar-hil calibrate-screen`).
    pub homography: std::path::PathBuf,
    /// FlightGear's view's horizontal field of view, degrees.
    pub field_of_view_deg: f64,
    /// FlightGear's window size, pixels, when known: the homography must be
    /// for it.
    pub size_px: Option<(u32, u32)>,
}

impl ScreenInput {
    /// The screen, checked to show a screen of `size_px` (when given) to
    /// `camera` ([`check_fit`]).
    pub fn load(&self, camera: &CameraModel) -> Result<FilmedScreen, FilmedScreenError> {
        let h = ScreenHomography::load(&self.homography)?;
        check_fit(&h, camera, self.size_px)
            .map_err(|source| FilmedScreenError::Fit { path: self.homography.clone(), source })?;
        let screen = FilmedScreen::new(h, self.field_of_view_deg);
        tracing::info!(
            homography = %self.homography.display(),
            screen_px = ?(screen.virtual_camera.width, screen.virtual_camera.height),
            field_of_view_deg = self.field_of_view_deg,
            "the camera films FlightGear's screen: poses are measured in FlightGear's tanker camera"
        );
        Ok(screen)
    }
}

/// Why a screen homography file cannot be used with a camera.
#[derive(Debug, thiserror::Error)]
pub enum FilmedScreenError {
    /// The file cannot be read (the error names it).
    #[error(transparent)]
    File(#[from] crate::calibration::screen::ScreenError),
    /// A recording's screen that no screen is (the origin names the
    /// recording and its channel).
    #[error("{origin}: {reason}")]
    Record { origin: String, reason: String },
    #[error("{}: {source}", path.display())]
    Fit {
        path: std::path::PathBuf,
        #[source]
        source: ChainError,
    },
}

/// Raw pixels of the camera that takes the frames ↔ ideal pixels of the
/// camera the pose is measured in.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraChain {
    /// The camera that takes the frames (its calibration).
    physical: CameraModel,
    /// The screen it films, on the rig.
    screen: Option<FilmedScreen>,
    /// The measuring camera's pinhole (the virtual camera's on the rig).
    k: Pinhole,
}

impl CameraChain {
    /// The camera that takes the frames is the measuring camera.
    #[must_use]
    pub fn direct(model: &CameraModel) -> Self {
        Self { physical: model.clone(), screen: None, k: Pinhole::of(model) }
    }

    /// `physical` films `screen`; poses are measured in the screen's virtual camera.
    #[must_use]
    pub fn through_screen(physical: &CameraModel, screen: FilmedScreen) -> Self {
        let k = Pinhole::of(&screen.virtual_camera);
        Self { physical: physical.clone(), screen: Some(screen), k }
    }

    /// The camera that takes the frames: their size, and the camera info a
    /// recording of them carries.
    #[must_use]
    pub fn physical(&self) -> &CameraModel {
        &self.physical
    }

    /// The camera the pose is measured in: the physical one, or on the rig
    /// FlightGear's virtual tanker camera (whose field of view `--fg-view`
    /// keeps FlightGear at).
    #[must_use]
    pub fn measuring(&self) -> &CameraModel {
        self.screen.as_ref().map_or(&self.physical, |s| &s.virtual_camera)
    }

    /// The measuring camera's pinhole, in which the solvers work.
    #[must_use]
    pub fn pinhole(&self) -> &Pinhole {
        &self.k
    }

    /// The screen the camera films, if it films one.
    #[must_use]
    pub fn screen(&self) -> Option<&FilmedScreen> {
        self.screen.as_ref()
    }

    /// A detected raw pixel as an ideal pixel of the measuring camera.
    #[must_use]
    pub fn ideal_from_raw(&self, raw_px: Point2<f64>) -> Point2<f64> {
        let ideal = self.physical.undistort_pixel(raw_px);
        match &self.screen {
            None => ideal,
            Some(s) => s.homography.screen_from_camera_px(ideal),
        }
    }

    /// Ideal pixels of the measuring camera per raw pixel near `raw_px`
    /// (the square root of the map's area ratio), to carry a centroid's
    /// uncertainty through the chain.
    #[must_use]
    pub fn scale_at(&self, raw_px: Point2<f64>) -> f64 {
        let o = self.ideal_from_raw(raw_px);
        let dx = self.ideal_from_raw(raw_px + nalgebra::Vector2::new(1.0, 0.0)) - o;
        let dy = self.ideal_from_raw(raw_px + nalgebra::Vector2::new(0.0, 1.0)) - o;
        let area = (dx.x * dy.y - dx.y * dy.x).abs();
        if area.is_finite() && area > 0.0 { area.sqrt() } else { 1.0 }
    }

    /// Where a point of the measuring camera's frame (metres) appears in the
    /// raw frame; `None` behind the camera (or behind the screen's camera),
    /// or where the physical lens's model does not image it (far outside
    /// its field, [`CameraModel::images_radius2`]).
    #[must_use]
    pub fn raw_from_cam(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        match &self.screen {
            None => self.physical.project(p_cam),
            Some(s) => {
                let screen_px = s.virtual_camera.project(p_cam)?;
                let q = s.homography.camera_from_screen * Vector3::new(screen_px.x, screen_px.y, 1.0);
                (q.z > 0.0).then_some(())?;
                camera_raw_from_screen(&s.homography, &self.physical, screen_px)
            }
        }
    }
}

/// Why a homography cannot serve a camera and a screen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    #[error("the homography is for a {h_width}x{h_height} camera but the camera model is {width}x{height}")]
    CameraSize { h_width: u32, h_height: u32, width: u32, height: u32 },
    #[error("the homography is for a {h_width}x{h_height} screen but the screen is {width}x{height}")]
    ScreenSize { h_width: u32, h_height: u32, width: u32, height: u32 },
    #[error(
        "the screen's {corner} corner maps to {at}, not into the {width}x{height} camera image: \
         the homography does not show this screen to this camera"
    )]
    OffImage { corner: &'static str, at: String, width: u32, height: u32 },
}

/// Checks that `h` maps a screen of `screen_size` into the image of
/// `camera`: the sizes agree, and each screen corner lands in front of the
/// camera and inside its undistorted image (with a margin of a quarter of
/// the image for a monitor filmed a little larger than the frame).
pub fn check_fit(
    h: &ScreenHomography,
    camera: &CameraModel,
    screen_size: Option<(u32, u32)>,
) -> Result<(), ChainError> {
    if (h.camera_width, h.camera_height) != (camera.width, camera.height) {
        return Err(ChainError::CameraSize {
            h_width: h.camera_width,
            h_height: h.camera_height,
            width: camera.width,
            height: camera.height,
        });
    }
    if let Some((width, height)) = screen_size
        && (h.screen_width, h.screen_height) != (width, height)
    {
        return Err(ChainError::ScreenSize {
            h_width: h.screen_width,
            h_height: h.screen_height,
            width,
            height,
        });
    }
    let (w, hgt) = (f64::from(camera.width), f64::from(camera.height));
    let (sw, sh) = (f64::from(h.screen_width) - 0.5, f64::from(h.screen_height) - 0.5);
    for (corner, x, y) in [
        ("top-left", -0.5, -0.5),
        ("top-right", sw, -0.5),
        ("bottom-right", sw, sh),
        ("bottom-left", -0.5, sh),
    ] {
        let q = h.camera_from_screen * Vector3::new(x, y, 1.0);
        let p = Point2::new(q.x / q.z, q.y / q.z);
        let inside = q.z > 0.0
            && p.x.is_finite()
            && p.y.is_finite()
            && (-0.25 * w..=1.25 * w).contains(&p.x)
            && (-0.25 * hgt..=1.25 * hgt).contains(&p.y);
        if !inside {
            let at = if q.z > 0.0 { format!("({:.0}, {:.0})", p.x, p.y) } else { "behind the camera".into() };
            return Err(ChainError::OffImage { corner, at, width: camera.width, height: camera.height });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion};

    use super::*;

    fn oblique() -> (CameraModel, ScreenHomography) {
        let mut cam = CameraModel::from_hfov(1292, 964, 40.0);
        cam.dist = [-0.18, 0.05, 0.0, 0.0, 0.0];
        let pose = Isometry3::from_parts(
            Translation3::new(0.02, -0.01, 0.95),
            UnitQuaternion::from_euler_angles(0.05, 0.30, 0.02),
        );
        let h = ScreenHomography::of_monitor(&cam, &pose, (1024, 768), 0.52);
        (cam, h)
    }

    #[test]
    fn a_point_goes_through_both_cameras_and_back() {
        let (cam, h) = oblique();
        let chain = CameraChain::through_screen(&cam, FilmedScreen::new(h, 41.0));
        let p = Point3::new(0.9, -0.4, 21.0);
        let raw = chain.raw_from_cam(&p).unwrap();
        let ideal = chain.ideal_from_raw(raw);
        let expected = chain.pinhole().project(&p).unwrap();
        assert!((ideal - expected).norm() < 1e-6, "{ideal} vs {expected}");
        // Taking the physical camera for the measuring one misplaces it.
        let direct = chain.physical().project(&p).unwrap();
        assert!((direct - raw).norm() > 10.0, "{direct} vs {raw}");
    }

    #[test]
    fn direct_chain_is_the_camera_model() {
        let cam = CameraModel::nominal();
        let chain = CameraChain::direct(&cam);
        let p = Point3::new(0.5, 0.2, 12.0);
        assert_eq!(chain.raw_from_cam(&p), cam.project(&p));
        assert_eq!(chain.measuring(), &cam);
        assert!((chain.scale_at(Point2::new(300.0, 200.0)) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn scale_is_screen_pixels_per_camera_pixel() {
        // 1024 screen pixels over 0.52 m at 0.95 m with fx ≈ 1775: about
        // 970 camera pixels, so about 1.05 screen pixels per camera pixel.
        let (cam, h) = oblique();
        let chain = CameraChain::through_screen(&cam, FilmedScreen::new(h, 41.0));
        let s = chain.scale_at(Point2::new(646.0, 482.0));
        assert!((0.9..1.3).contains(&s), "{s}");
    }

    #[test]
    fn mapping_a_centroid_is_mapping_the_blob() {
        // The centroid of a disc of radius 4 px mapped through the chain,
        // against the centroid of the disc's mapped pixels, at the image's
        // centre and near its corner, where lens and tilt bend the map most.
        let (cam, h) = oblique();
        let chain = CameraChain::through_screen(&cam, FilmedScreen::new(h, 41.0));
        for c in [Point2::new(646.0, 482.0), Point2::new(120.0, 110.0)] {
            let mut sum = nalgebra::Vector2::zeros();
            let mut n = 0.0;
            for i in -40..=40 {
                for j in -40..=40 {
                    let d = nalgebra::Vector2::new(f64::from(i), f64::from(j)) * 0.1;
                    if d.norm() <= 4.0 {
                        sum += chain.ideal_from_raw(c + d).coords;
                        n += 1.0;
                    }
                }
            }
            let bias = (sum / n - chain.ideal_from_raw(c).coords).norm();
            assert!(bias < 2e-3, "{bias} px at {c}");
        }
    }

    #[test]
    fn the_shipped_rig_files_fit_each_other() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration");
        let cam = CameraModel::load(dir.join("manta-g125c-8mm-nominal.yml")).unwrap();
        let h = ScreenHomography::load(&dir.join("rig-screen-nominal.yml")).unwrap();
        check_fit(&h, &cam, Some((1920, 1080))).unwrap();
        assert_eq!(h.views, 0, "the shipped homography is nominal, fitted to no image");
        // Its screen is square-on: the screen's centre at the image's centre.
        let c = h.camera_from_screen_px(Point2::new(959.5, 539.5));
        assert!((c - Point2::new(645.5, 481.5)).norm() < 1e-9, "{c}");
    }

    #[test]
    fn homographies_that_do_not_fit_are_refused() {
        let (cam, h) = oblique();
        check_fit(&h, &cam, Some((1024, 768))).unwrap();
        assert!(matches!(check_fit(&h, &CameraModel::nominal(), None), Err(ChainError::CameraSize { .. })));
        assert!(matches!(check_fit(&h, &cam, Some((1920, 1080))), Err(ChainError::ScreenSize { .. })));
        // A screen far larger than the camera sees.
        let big = ScreenHomography {
            camera_from_screen: h.camera_from_screen * Matrix3::from_diagonal(&Vector3::new(8.0, 8.0, 1.0)),
            ..h
        };
        let e = check_fit(&big, &cam, None).unwrap_err().to_string();
        assert!(e.contains("corner maps to"), "{e}");
    }
}
