//! WGS84 geodetic coordinates and their ECEF form.
//!
//! Constants are the defining parameters of WGS84 (NIMA TR8350.2, 3rd ed.,
//! table 3.1), the same ones SimGear's `SGGeodesy` uses, so positions match
//! what FlightGear computes from the same latitude, longitude and altitude.

use nalgebra::{Matrix3, Vector3};

/// Semi-major axis a, metres (WGS84 defining parameter).
pub const A_M: f64 = 6_378_137.0;
/// Flattening f = 1/298.257223563 (WGS84 defining parameter).
pub const F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared, e² = f(2 − f).
pub const E2: f64 = F * (2.0 - F);

/// A point given by geodetic latitude and longitude (radians) and height above
/// the ellipsoid (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_m: f64,
}

impl Geodetic {
    /// Builds a point from degrees and metres, the units of config files.
    #[must_use]
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self { lat_rad: lat_deg.to_radians(), lon_rad: lon_deg.to_radians(), alt_m }
    }

    #[must_use]
    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }

    #[must_use]
    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }

    /// Prime-vertical radius of curvature N(φ) = a / √(1 − e² sin²φ).
    #[must_use]
    pub fn prime_vertical_radius_m(&self) -> f64 {
        let s = self.lat_rad.sin();
        A_M / (1.0 - E2 * s * s).sqrt()
    }

    /// Meridian radius of curvature M(φ) = a(1 − e²) / (1 − e² sin²φ)^{3/2}.
    #[must_use]
    pub fn meridian_radius_m(&self) -> f64 {
        let s = self.lat_rad.sin();
        A_M * (1.0 - E2) / (1.0 - E2 * s * s).powf(1.5)
    }

    /// ECEF position in metres:
    /// x = (N + h) cosφ cosλ, y = (N + h) cosφ sinλ, z = (N(1 − e²) + h) sinφ.
    #[must_use]
    pub fn to_ecef(&self) -> Vector3<f64> {
        let n = self.prime_vertical_radius_m();
        let (sin_lat, cos_lat) = self.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = self.lon_rad.sin_cos();
        Vector3::new(
            (n + self.alt_m) * cos_lat * cos_lon,
            (n + self.alt_m) * cos_lat * sin_lon,
            (n * (1.0 - E2) + self.alt_m) * sin_lat,
        )
    }

    /// Inverse of [`Geodetic::to_ecef`], by fixed-point iteration on the
    /// latitude (Bowring's form of the latitude equation). Converges to below
    /// 1e-12 rad in a handful of steps for any point outside the Earth's core;
    /// the loop is capped so that it always ends.
    #[must_use]
    pub fn from_ecef(ecef_m: &Vector3<f64>) -> Self {
        let (x, y, z) = (ecef_m.x, ecef_m.y, ecef_m.z);
        let p = x.hypot(y);
        let lon_rad = y.atan2(x);
        if p < 1e-9 {
            // On the polar axis latitude is ±90° and height is measured from the pole.
            let b = A_M * (1.0 - F);
            let lat_rad = if z >= 0.0 { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
            return Self { lat_rad, lon_rad, alt_m: z.abs() - b };
        }
        let mut lat_rad = z.atan2(p * (1.0 - E2));
        for _ in 0..10 {
            let s = lat_rad.sin();
            let n = A_M / (1.0 - E2 * s * s).sqrt();
            let next = (z + E2 * n * s).atan2(p);
            let done = (next - lat_rad).abs() < 1e-14;
            lat_rad = next;
            if done {
                break;
            }
        }
        let (s, c) = lat_rad.sin_cos();
        let n = A_M / (1.0 - E2 * s * s).sqrt();
        // Use the better-conditioned formula for the height on each side of 45°.
        let alt_m = if c.abs() > 0.5 { p / c - n } else { z / s - n * (1.0 - E2) };
        Self { lat_rad, lon_rad, alt_m }
    }

    /// Rotation whose columns are the local north, east and down unit vectors
    /// expressed in ECEF: `ecef = R · ned`.
    #[must_use]
    pub fn ecef_from_ned(&self) -> Matrix3<f64> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let (so, co) = self.lon_rad.sin_cos();
        let north = Vector3::new(-sl * co, -sl * so, cl);
        let east = Vector3::new(-so, co, 0.0);
        let down = Vector3::new(-cl * co, -cl * so, -sl);
        Matrix3::from_columns(&[north, east, down])
    }

    /// The point displaced by `ned_m` (north, east, down metres) from this one,
    /// exactly (through ECEF), so offsets of tens of metres between aircraft
    /// keep millimetre accuracy.
    #[must_use]
    pub fn offset_ned(&self, ned_m: &Vector3<f64>) -> Self {
        Self::from_ecef(&(self.to_ecef() + self.ecef_from_ned() * ned_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Test vectors from `docs/flightgear-mp.md` ("Orientation"; computed with
    /// SimGear's formulas and matched against a live fgfs 2020.3.16).
    const VECTORS: [(f64, f64, f64, [f64; 3]); 4] = [
        (0.0, 0.0, 0.0, [6_378_137.0, 0.0, 0.0]),
        (0.0, 0.0, 0.0, [6_378_137.0, 0.0, 0.0]),
        (37.6189, -122.375, 3048.0, [-2_709_833.982, -4_274_136.168, 3_873_885.756]),
        (51.4775, 0.0, 1000.0, [3_981_230.147, 0.0, 4_967_586.098]),
    ];

    #[test]
    fn reference_vectors_to_ecef() {
        for (lat, lon, alt, xyz) in VECTORS {
            let e = Geodetic::from_degrees(lat, lon, alt).to_ecef();
            // The reference prints millimetres; allow half of one.
            for i in 0..3 {
                assert!((e[i] - xyz[i]).abs() < 5e-4, "{lat},{lon}: axis {i}: {} vs {}", e[i], xyz[i]);
            }
        }
    }

    #[test]
    fn ecef_round_trip_across_the_globe() {
        for lat in (-89..=89).step_by(7) {
            for lon in (-180..=180).step_by(30) {
                for alt in [-100.0, 0.0, 4000.0, 40_000.0] {
                    let g = Geodetic::from_degrees(lat as f64 + 0.3, lon as f64, alt);
                    let back = Geodetic::from_ecef(&g.to_ecef());
                    // 1e-11 rad is 0.06 mm on the ground; 1e-6 m in height.
                    assert_relative_eq!(back.lat_rad, g.lat_rad, epsilon = 1e-11);
                    assert!((back.alt_m - g.alt_m).abs() < 1e-6, "{lat} {lon} {alt}: {}", back.alt_m);
                    let dlon = (back.lon_rad - g.lon_rad).rem_euclid(std::f64::consts::TAU);
                    assert!(!(1e-11..=std::f64::consts::TAU - 1e-11).contains(&dlon));
                }
            }
        }
    }

    #[test]
    fn poles_are_handled() {
        let g = Geodetic::from_ecef(&Vector3::new(0.0, 0.0, 6_356_752.314_245 + 10.0));
        assert_relative_eq!(g.lat_deg(), 90.0, epsilon = 1e-12);
        assert!((g.alt_m - 10.0).abs() < 1e-3);
    }

    #[test]
    fn ned_offset_is_exact() {
        let g = Geodetic::from_degrees(64.0, -22.0, 4000.0);
        let d = Vector3::new(-33.5, 0.0, 8.0);
        let o = g.offset_ned(&d);
        let back = g.ecef_from_ned().transpose() * (o.to_ecef() - g.to_ecef());
        assert_relative_eq!(back, d, epsilon = 1e-9);
        assert!((o.alt_m - (4000.0 - 8.0)).abs() < 1e-3, "{}", o.alt_m);
    }
}
