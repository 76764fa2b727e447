//! The LED layout: where the markers sit on the receiver, in the receiver
//! marker frame (metres; x right wing, y forward, z up, origin at the
//! receptacle on the fuselage's top surface). The paper's aircraft frames
//! name x right wing and y forward; z up makes the frame right-handed, which
//! rotation matrices need.
//!
//! A layout comes from the `[vision]` config (`markers_m`) or from a CSV file
//! whose header is exactly `x,y,z` and whose rows are one LED each.

use std::path::Path;

use nalgebra::Point3;

use super::VisionError;

/// The configured LEDs, in marker-frame metres. The index of an LED in this
/// list is its identity everywhere downstream (matching, telemetry).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerLayout {
    pub leds_m: Vec<Point3<f64>>,
}

impl Default for MarkerLayout {
    fn default() -> Self {
        Self::from_rows(&crate::receiver::leds::DEFAULT_LEDS_M)
    }
}

impl MarkerLayout {
    /// A layout from `[x, y, z]` rows in metres.
    #[must_use]
    pub fn from_rows(rows: &[[f64; 3]]) -> Self {
        Self { leds_m: rows.iter().map(|r| Point3::new(r[0], r[1], r[2])).collect() }
    }

    /// Number of LEDs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.leds_m.len()
    }

    /// True for a layout with no LEDs (never valid for tracking).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.leds_m.is_empty()
    }

    /// Largest distance between two LEDs, m.
    #[must_use]
    pub fn spread_m(&self) -> f64 {
        let mut d: f64 = 0.0;
        for a in &self.leds_m {
            for b in &self.leds_m {
                d = d.max((a - b).norm());
            }
        }
        d
    }

    /// Reads a CSV file with header `x,y,z` (metres). Blank lines and lines
    /// starting with `#` are skipped.
    pub fn load_csv(path: &Path) -> Result<Self, VisionError> {
        let text = std::fs::read_to_string(path).map_err(|e| VisionError::Markers {
            path: path.display().to_string(),
            message: format!("cannot read marker layout: {e}"),
        })?;
        Self::parse_csv(&text)
            .map_err(|message| VisionError::Markers { path: path.display().to_string(), message })
    }

    /// Parses CSV text with header `x,y,z`; the error names the line.
    pub fn parse_csv(text: &str) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((hline, header)) = lines.next() else {
            return Err("empty file: expected a header `x,y,z` and one row per LED".into());
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != ["x", "y", "z"] {
            return Err(format!("line {hline}: header is {header:?}, expected `x,y,z`"));
        }
        let mut leds_m = Vec::new();
        for (n, line) in lines {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 3 {
                return Err(format!("line {n}: {} fields in {line:?}, expected 3 (x,y,z)", fields.len()));
            }
            let mut xyz = [0.0; 3];
            for (k, f) in fields.iter().enumerate() {
                let v: f64 = f.parse().map_err(|_| {
                    format!("line {n}: {f:?} is not a number (column {})", ["x", "y", "z"][k])
                })?;
                if !v.is_finite() || v.abs() > 100.0 {
                    return Err(format!(
                        "line {n}: {v} m is not a plausible marker coordinate (|v| <= 100 m)"
                    ));
                }
                xyz[k] = v;
            }
            leds_m.push(Point3::new(xyz[0], xyz[1], xyz[2]));
        }
        let layout = Self { leds_m };
        layout.check()?;
        Ok(layout)
    }

    /// A layout the pose solvers can use: at least 4 LEDs, no two closer than 1 cm.
    pub fn check(&self) -> Result<(), String> {
        if self.len() < 4 {
            return Err(format!("{} LED(s); pose estimation needs at least 4", self.len()));
        }
        for (i, a) in self.leds_m.iter().enumerate() {
            for (j, b) in self.leds_m.iter().enumerate().skip(i + 1) {
                if (a - b).norm() < 0.01 {
                    return Err(format!("LEDs {i} and {j} are less than 1 cm apart"));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_csv_equals_the_default_layout() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/markers.csv");
        let layout = MarkerLayout::load_csv(&path).unwrap();
        assert_eq!(layout, MarkerLayout::default());
        let spread = layout.spread_m();
        assert!((1.8..2.2).contains(&spread), "spread {spread} m");
    }

    #[test]
    fn bad_csv_names_the_line() {
        let err = MarkerLayout::parse_csv("x,y,z\n0,0,0\n1,0,zero\n").unwrap_err();
        assert!(err.contains("line 3") && err.contains("zero"), "{err}");
        let err = MarkerLayout::parse_csv("a,b,c\n").unwrap_err();
        assert!(err.contains("line 1"), "{err}");
        let err = MarkerLayout::parse_csv("x,y,z\n0,0,0\n1,0,0\n").unwrap_err();
        assert!(err.contains("at least 4"), "{err}");
        let err = MarkerLayout::parse_csv("x,y,z\n0,0\n").unwrap_err();
        assert!(err.contains("line 2"), "{err}");
    }

    #[test]
    fn missing_file_is_named() {
        let err = MarkerLayout::load_csv(Path::new("/nonexistent/m.csv")).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/m.csv"), "{err}");
    }
}
