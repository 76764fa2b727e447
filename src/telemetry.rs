//! Per-frame telemetry: one record per processed frame, written as CSV.
//!
//! The column names are declared here once, and the writer, the report and
//! the tests all use them, so a renamed column cannot silently drop a plot.
//! Empty cells mean "not known" (no truth in replay, no pose when lost).
//! The first ten columns are the measurement itself, in the order the replay
//! interface promises: `frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz`
//! (`cam_from_rcv`: translation in metres, rotation as a Rodrigues vector).
//! [`mcap_log`] writes the same records as JSON into MCAP, with the frames.

pub mod mcap_log;

use std::fmt::Write as _;
use std::io::{self, Write};

/// One processed frame.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FrameRecord {
    /// Frame id from the source.
    pub frame: u64,
    /// Exposure timestamp, ns.
    pub stamp_ns: u64,
    /// `tracking`, `held` or `lost`.
    pub status: String,
    /// Number of matched LEDs.
    pub markers: u32,
    /// Measured `cam_from_rcv`: translation (m) and Rodrigues vector (rad).
    pub pose: Option<[f64; 6]>,
    /// True `cam_from_rcv`, where the source knows it (synthetic camera).
    pub true_pose: Option<[f64; 6]>,
    /// Mean distance between detected LED centroids and the true LED
    /// projections, px (the paper's fig. 11), where truth is known.
    pub marker_error_px: Option<f64>,
    /// Simulation time, s (closed-loop modes).
    pub t_s: Option<f64>,
    /// Frame arrival to the control command computed from it, ms.
    pub latency_ms: Option<f64>,
    /// Time spent in the vision pipeline, ms.
    pub vision_ms: Option<f64>,
    /// Scenario state name.
    pub scenario: Option<String>,
    /// Tanker (boom pivot) to receptacle distance, m (fig. 16).
    pub distance_m: Option<f64>,
    /// Boom state: elevation, azimuth (deg), extension (m).
    pub boom: Option<[f64; 3]>,
    /// Boom commands: elevation, azimuth (deg), extension (m).
    pub boom_cmd: Option<[f64; 3]>,
    /// Boom tip in contact.
    pub contact: Option<bool>,
    /// Frame arrival to the start of its vision, ms: the wait in the
    /// hand-over (the stage latency before vision's `vision_ms`).
    pub queue_ms: Option<f64>,
    /// The tanker's stationkeeping command in force (APF acceleration,
    /// tanker frame x fwd, y right, z down), m/s².
    pub tanker_cmd_mps2: Option<[f64; 3]>,
}

/// Column names, in file order.
pub const COLUMNS: [&str; 37] = [
    "frame",
    "stamp_ns",
    "status",
    "markers",
    "tx",
    "ty",
    "tz",
    "rx",
    "ry",
    "rz",
    "true_tx",
    "true_ty",
    "true_tz",
    "true_rx",
    "true_ry",
    "true_rz",
    "err_x_m",
    "err_y_m",
    "err_z_m",
    "marker_error_px",
    "t_s",
    "latency_ms",
    "vision_ms",
    "scenario",
    "distance_m",
    "boom_elevation_deg",
    "boom_azimuth_deg",
    "boom_extension_m",
    "cmd_elevation_deg",
    "cmd_azimuth_deg",
    "cmd_extension_m",
    "contact",
    "pose_error_m",
    "queue_ms",
    "cmd_tanker_ax_mps2",
    "cmd_tanker_ay_mps2",
    "cmd_tanker_az_mps2",
];

impl FrameRecord {
    /// The position error (measured − true), m, per axis (paper eq. 44).
    #[must_use]
    pub fn error_m(&self) -> Option<[f64; 3]> {
        let (p, t) = (self.pose?, self.true_pose?);
        Some([p[0] - t[0], p[1] - t[1], p[2] - t[2]])
    }

    /// Appends this record as one CSV line (with newline) to `out`.
    pub fn write_csv_line(&self, out: &mut String) {
        fn num(out: &mut String, v: Option<f64>) {
            if let Some(v) = v.filter(|v| v.is_finite()) {
                let _ = write!(out, "{v}");
            }
            out.push(',');
        }
        let _ = write!(out, "{},{},{},{},", self.frame, self.stamp_ns, self.status, self.markers);
        for i in 0..6 {
            num(out, self.pose.map(|p| p[i]));
        }
        for i in 0..6 {
            num(out, self.true_pose.map(|p| p[i]));
        }
        let err = self.error_m();
        for i in 0..3 {
            num(out, err.map(|e| e[i]));
        }
        num(out, self.marker_error_px);
        num(out, self.t_s);
        num(out, self.latency_ms);
        num(out, self.vision_ms);
        out.push_str(self.scenario.as_deref().unwrap_or(""));
        out.push(',');
        num(out, self.distance_m);
        for i in 0..3 {
            num(out, self.boom.map(|b| b[i]));
        }
        for i in 0..3 {
            num(out, self.boom_cmd.map(|b| b[i]));
        }
        if let Some(c) = self.contact {
            out.push_str(if c { "1" } else { "0" });
        }
        out.push(',');
        if let Some(e) = err {
            let _ = write!(out, "{}", (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
        }
        out.push(',');
        num(out, self.queue_ms);
        for i in 0..3 {
            num(out, self.tanker_cmd_mps2.map(|a| a[i]));
        }
        out.pop(); // the last separator
        out.push('\n');
    }
}

/// Writes records as CSV with the header first.
pub struct CsvWriter<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> CsvWriter<W> {
    /// Writes the header line.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{}", COLUMNS.join(","))?;
        Ok(Self { out, line: String::with_capacity(512) })
    }

    pub fn write(&mut self, r: &FrameRecord) -> io::Result<()> {
        self.line.clear();
        r.write_csv_line(&mut self.line);
        self.out.write_all(self.line.as_bytes())
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// A telemetry CSV read back by column name, for the report and tests.
#[derive(Debug, Clone)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

/// Why a telemetry file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("empty file: no header line")]
    Empty,
    #[error("line {line}: {found} cells, the header has {expected}")]
    Ragged { line: usize, found: usize, expected: usize },
}

impl Table {
    /// Parses CSV text whose first line is a header. Cells hold no commas.
    pub fn parse(text: &str) -> Result<Self, TableError> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> =
            lines.next().ok_or(TableError::Empty)?.split(',').map(str::to_string).collect();
        let mut rows = Vec::new();
        for (i, l) in lines.enumerate() {
            let cells: Vec<String> = l.split(',').map(str::to_string).collect();
            if cells.len() != header.len() {
                return Err(TableError::Ragged { line: i + 2, found: cells.len(), expected: header.len() });
            }
            rows.push(cells);
        }
        Ok(Self { header, rows })
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    #[must_use]
    pub fn has(&self, column: &str) -> bool {
        self.header.iter().any(|h| h == column)
    }

    /// The numeric values of a column, `None` where a cell is empty or not a number.
    #[must_use]
    pub fn numbers(&self, column: &str) -> Vec<Option<f64>> {
        match self.header.iter().position(|h| h == column) {
            Some(i) => self.rows.iter().map(|r| r[i].trim().parse().ok()).collect(),
            None => vec![None; self.rows.len()],
        }
    }

    /// The raw text of a column.
    #[must_use]
    pub fn texts(&self, column: &str) -> Vec<&str> {
        match self.header.iter().position(|h| h == column) {
            Some(i) => self.rows.iter().map(|r| r[i].as_str()).collect(),
            None => vec![""; self.rows.len()],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_line_have_the_same_width() {
        let mut line = String::new();
        FrameRecord::default().write_csv_line(&mut line);
        assert_eq!(line.trim_end().split(',').count(), COLUMNS.len());
        let full = FrameRecord {
            frame: 3,
            stamp_ns: 99,
            status: "tracking".into(),
            markers: 7,
            pose: Some([0.1, 0.2, 12.0, 0.0, 0.01, 0.0]),
            true_pose: Some([0.1, 0.25, 12.5, 0.0, 0.0, 0.0]),
            marker_error_px: Some(0.3),
            t_s: Some(1.5),
            latency_ms: Some(2.0),
            vision_ms: Some(1.2),
            scenario: Some("approach".into()),
            distance_m: Some(30.1),
            boom: Some([30.0, 0.0, 1.0]),
            boom_cmd: Some([29.0, 0.5, 1.2]),
            contact: Some(false),
            queue_ms: Some(0.1),
            tanker_cmd_mps2: Some([0.01, -0.02, 0.0]),
        };
        line.clear();
        full.write_csv_line(&mut line);
        assert_eq!(line.trim_end().split(',').count(), COLUMNS.len());
    }

    #[test]
    fn round_trip_through_the_table() {
        let mut w = CsvWriter::new(Vec::new()).unwrap();
        let rec = FrameRecord {
            frame: 1,
            status: "tracking".into(),
            pose: Some([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]),
            true_pose: Some([0.0, 0.01, 10.02, 0.0, 0.0, 0.0]),
            ..Default::default()
        };
        w.write(&rec).unwrap();
        w.write(&FrameRecord { frame: 2, status: "lost".into(), ..Default::default() }).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert!(text.starts_with("frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz,"));
        let t = Table::parse(&text).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.texts("status"), ["tracking", "lost"]);
        let ez = t.numbers("err_z_m");
        assert!((ez[0].unwrap() + 0.02).abs() < 1e-12);
        assert_eq!(ez[1], None);
        assert!(matches!(Table::parse("a,b\n1\n"), Err(TableError::Ragged { line: 2, .. })));
    }
}
