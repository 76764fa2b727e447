//! The white receptacle marking painted on the receiver's back: the shape
//! the feature-matching and active-contour marker detectors look for
//! (`docs/shape-detectors.md`), and the one the synthetic camera draws.
//!
//! It is a rectangle 0.44 m across and 0.80 m long on the curved top of the
//! fuselage (radius 0.8 m, height z = -x²/1.6 in the receiver marker frame,
//! the LED layout's frame), from 0.35 m behind the receptacle to 0.45 m in
//! front of it, with a dark slot 0.16 m x 0.25 m inside. Its four corners
//! share one height (x = ±0.22 m), so the marking is planar: its image is
//! a homography of any other view of it, which feature matching relies on.
//! The corners are the marker points both shape detectors report, in the
//! order of [`CORNERS_XY_M`].

use nalgebra::Point3;

/// Half the marking's width (receiver x), m.
pub const HALF_WIDTH_M: f64 = 0.22;
/// The marking's aft and forward edges (receiver y), m.
pub const AFT_M: f64 = -0.35;
pub const FORE_M: f64 = 0.45;
/// The dark slot inside: x half width, aft and forward edges, m.
pub const SLOT_HALF_WIDTH_M: f64 = 0.08;
pub const SLOT_AFT_M: f64 = -0.10;
pub const SLOT_FORE_M: f64 = 0.15;
/// The marking's grey level as painted (all channels), DN; the slot's.
pub const PAINT_DN: f64 = 225.0;
pub const SLOT_DN: f64 = 45.0;

/// The marking's corners in (x, y), counter-clockwise seen from above:
/// aft-left, aft-right, fore-right, fore-left (x right wing, y forward).
pub const CORNERS_XY_M: [(f64, f64); 4] =
    [(-HALF_WIDTH_M, AFT_M), (HALF_WIDTH_M, AFT_M), (HALF_WIDTH_M, FORE_M), (-HALF_WIDTH_M, FORE_M)];

/// The height of the fuselage's top surface at `x`, m (z = -x²/1.6).
#[must_use]
pub fn surface_z_m(x: f64) -> f64 {
    -x * x / 1.6
}

/// The four corners as marker-frame points, with the forward edge at
/// `fore_m` (the renderer may extend the paint forward; [`FORE_M`] otherwise).
#[must_use]
pub fn corners_m(fore_m: f64) -> [Point3<f64>; 4] {
    CORNERS_XY_M.map(|(x, y)| {
        let y = if y > 0.0 { fore_m } else { y };
        Point3::new(x, y, surface_z_m(x))
    })
}

/// The slot's corners, in the same order.
#[must_use]
pub fn slot_corners_m() -> [Point3<f64>; 4] {
    [
        (-SLOT_HALF_WIDTH_M, SLOT_AFT_M),
        (SLOT_HALF_WIDTH_M, SLOT_AFT_M),
        (SLOT_HALF_WIDTH_M, SLOT_FORE_M),
        (-SLOT_HALF_WIDTH_M, SLOT_FORE_M),
    ]
    .map(|(x, y)| Point3::new(x, y, surface_z_m(x)))
}

/// The marker points of the shape detectors: the corners as painted by default.
#[must_use]
pub fn marker_points_m() -> Vec<Point3<f64>> {
    corners_m(FORE_M).to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_are_planar_and_the_size_drawn() {
        let c = corners_m(FORE_M);
        assert!(c.iter().all(|p| (p.z - c[0].z).abs() < 1e-12));
        assert!(((c[1] - c[0]).norm() - 0.44).abs() < 1e-12);
        assert!(((c[3] - c[0]).norm() - 0.80).abs() < 1e-12);
    }
}
