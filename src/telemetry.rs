//! Per-frame telemetry: one record per processed frame, written as CSV.
//!
//! The fields are declared here once ([`FIELDS`]): the CSV header, the CSV
//! rows and the MCAP record schema all follow from that list, and the report
//! and the tests read columns by those names, so a renamed column cannot
//! silently drop a plot.
//! Empty cells mean "not known" (no truth in replay, no pose when lost).
//! The first ten columns are the measurement itself, in the order the replay
//! interface promises: `frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz`
//! (`cam_from_rcv`: translation in metres, rotation as a Rodrigues vector).
//! [`record_schema`] describes the same record as JSON for MCAP readers;
//! `crate::live::mcap_log` writes the records that way, with the frames.

pub mod chain_record;
pub mod occluder_record;
pub mod record_schema;

pub use record_schema::{RECORD_SCHEMA_NAME, record_schema};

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
    /// How old the picture was when the frame arrived, ms, where the
    /// camera's timestamps are on the host's clock (`camera::exposure_age_ms`).
    pub frame_age_ms: Option<f64>,
    /// LED candidates taken as cut by the boom and trusted less (touching
    /// its silhouette and smaller than the blobs clear of it)
    /// (`vision::occluder`); 0 when the vision is not told where the boom is.
    pub occluded: u32,
    /// The pose's RMS reprojection residual, px, where one was solved.
    pub rms_px: Option<f64>,
    /// LED candidates the detector found.
    pub blobs: u32,
    /// Before the first lock (and after a loss), why there is none: the
    /// most LEDs an acquisition seed matched and the smallest residual it
    /// reached, px; empty while tracking.
    pub acquire_leds: Option<u32>,
    pub acquire_rms_px: Option<f64>,
    /// While a first lock is being confirmed, the frames it has been found
    /// in (`[vision] lock_confirm_frames`); empty otherwise.
    pub confirming: Option<u32>,
}

/// What kind of value a [`Field`] holds, which fixes its CSV cells and its
/// JSON Schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A whole number, always present.
    Integer,
    /// `tracking`, `held` or `lost`.
    Status,
    /// A number; an empty cell / `null` when not known.
    Number,
    /// Text; an empty cell / `null` when not known.
    Text,
    /// `1`/`0` in the CSV, a boolean in JSON; empty / `null` when not known.
    Flag,
    /// Numbers of a fixed count, one CSV column each; an array in JSON.
    Numbers,
}

/// One cell group of a record as the CSV writer sees it.
enum Cell<'a> {
    Integer(u64),
    Text(&'a str),
    /// Written only when finite.
    Number(Option<f64>),
    /// Written as it formats, NaN included.
    Unfiltered(Option<f64>),
    Flag(Option<bool>),
    /// Up to six numbers, as many written as the field has columns.
    Numbers(Option<[f64; 6]>),
}

/// One field of the telemetry: its JSON key, its CSV columns, what it holds
/// and how to read it off a [`FrameRecord`]. [`FIELDS`] is the one list the
/// CSV header, the CSV rows and the MCAP record schema are made from.
pub struct Field {
    /// Its key in the JSON record (MCAP, live view); `None` for a CSV column
    /// computed from other fields.
    pub key: Option<&'static str>,
    /// Its CSV columns, in file order: one, or one per array element.
    pub columns: &'static [&'static str],
    pub kind: Kind,
    /// What it holds, with units: the schema's description.
    pub description: &'static str,
    cell: for<'a> fn(&'a FrameRecord) -> Cell<'a>,
}

/// Three numbers in the six slots of [`Cell::Numbers`].
fn three(a: Option<[f64; 3]>) -> Cell<'static> {
    Cell::Numbers(a.map(|[x, y, z]| [x, y, z, 0.0, 0.0, 0.0]))
}

/// Every field of a record, in CSV column order.
pub const FIELDS: [Field; 26] = [
    Field {
        key: Some("frame"),
        columns: &["frame"],
        kind: Kind::Integer,
        description: "frame id from the source",
        cell: |r| Cell::Integer(r.frame),
    },
    Field {
        key: Some("stamp_ns"),
        columns: &["stamp_ns"],
        kind: Kind::Integer,
        description: "exposure timestamp, ns",
        cell: |r| Cell::Integer(r.stamp_ns),
    },
    Field {
        key: Some("status"),
        columns: &["status"],
        kind: Kind::Status,
        description: "tracking, held or lost; still: tracked on a FlightGear picture that no longer follows the scene sent, not flown on",
        cell: |r| Cell::Text(&r.status),
    },
    Field {
        key: Some("markers"),
        columns: &["markers"],
        kind: Kind::Integer,
        description: "matched LEDs",
        cell: |r| Cell::Integer(u64::from(r.markers)),
    },
    Field {
        key: Some("pose"),
        columns: &["tx", "ty", "tz", "rx", "ry", "rz"],
        kind: Kind::Numbers,
        description: "measured cam_from_rcv: tx, ty, tz (m), rx, ry, rz (Rodrigues, rad)",
        cell: |r| Cell::Numbers(r.pose),
    },
    Field {
        key: Some("true_pose"),
        columns: &["true_tx", "true_ty", "true_tz", "true_rx", "true_ry", "true_rz"],
        kind: Kind::Numbers,
        description: "true cam_from_rcv, where known: tx, ty, tz (m), rx, ry, rz (rad)",
        cell: |r| Cell::Numbers(r.true_pose),
    },
    Field {
        key: None,
        columns: &["err_x_m", "err_y_m", "err_z_m"],
        kind: Kind::Numbers,
        description: "position error, measured - true, m (paper eq. 44)",
        cell: |r| three(r.error_m()),
    },
    Field {
        key: Some("marker_error_px"),
        columns: &["marker_error_px"],
        kind: Kind::Number,
        description: "mean LED reprojection gap between measured and true pose, px",
        cell: |r| Cell::Number(r.marker_error_px),
    },
    Field {
        key: Some("t_s"),
        columns: &["t_s"],
        kind: Kind::Number,
        description: "simulation time, s",
        cell: |r| Cell::Number(r.t_s),
    },
    Field {
        key: Some("latency_ms"),
        columns: &["latency_ms"],
        kind: Kind::Number,
        description: "frame arrival to the control command computed from it, ms",
        cell: |r| Cell::Number(r.latency_ms),
    },
    Field {
        key: Some("vision_ms"),
        columns: &["vision_ms"],
        kind: Kind::Number,
        description: "time in the vision pipeline, ms",
        cell: |r| Cell::Number(r.vision_ms),
    },
    Field {
        key: Some("scenario"),
        columns: &["scenario"],
        kind: Kind::Text,
        description: "scenario state",
        cell: |r| Cell::Text(r.scenario.as_deref().unwrap_or("")),
    },
    Field {
        key: Some("distance_m"),
        columns: &["distance_m"],
        kind: Kind::Number,
        description: "tanker boom pivot to receptacle distance, m",
        cell: |r| Cell::Number(r.distance_m),
    },
    Field {
        key: Some("boom"),
        columns: &["boom_elevation_deg", "boom_azimuth_deg", "boom_extension_m"],
        kind: Kind::Numbers,
        description: "boom elevation, azimuth (deg), extension (m)",
        cell: |r| three(r.boom),
    },
    Field {
        key: Some("boom_cmd"),
        columns: &["cmd_elevation_deg", "cmd_azimuth_deg", "cmd_extension_m"],
        kind: Kind::Numbers,
        description: "boom commands: elevation, azimuth (deg), extension (m)",
        cell: |r| three(r.boom_cmd),
    },
    Field {
        key: Some("contact"),
        columns: &["contact"],
        kind: Kind::Flag,
        description: "boom tip in contact",
        cell: |r| Cell::Flag(r.contact),
    },
    Field {
        key: None,
        columns: &["pose_error_m"],
        kind: Kind::Number,
        description: "length of the position error, m",
        cell: |r| Cell::Unfiltered(r.error_m().map(|e| (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt())),
    },
    Field {
        key: Some("queue_ms"),
        columns: &["queue_ms"],
        kind: Kind::Number,
        description: "frame arrival to the start of its vision (hand-over wait), ms",
        cell: |r| Cell::Number(r.queue_ms),
    },
    Field {
        key: Some("tanker_cmd_mps2"),
        columns: &["cmd_tanker_ax_mps2", "cmd_tanker_ay_mps2", "cmd_tanker_az_mps2"],
        kind: Kind::Numbers,
        description: "tanker stationkeeping command (APF acceleration), tanker frame x fwd, y right, z down, m/s^2",
        cell: |r| three(r.tanker_cmd_mps2),
    },
    Field {
        key: Some("frame_age_ms"),
        columns: &["frame_age_ms"],
        kind: Kind::Number,
        description: "age of the picture at the frame's arrival (host clock minus the camera's timestamp), ms; empty when the camera's clock is not the host's",
        cell: |r| Cell::Number(r.frame_age_ms),
    },
    Field {
        key: Some("occluded"),
        columns: &["occluded"],
        kind: Kind::Integer,
        description: "LED candidates taken as cut by the boom (touching its silhouette, smaller than the blobs clear of it) and trusted less; 0 when the vision is not told where the boom is",
        cell: |r| Cell::Integer(u64::from(r.occluded)),
    },
    Field {
        key: Some("rms_px"),
        columns: &["rms_px"],
        kind: Kind::Number,
        description: "RMS reprojection residual of the measured pose, px; empty without a pose",
        cell: |r| Cell::Number(r.rms_px),
    },
    Field {
        key: Some("blobs"),
        columns: &["blobs"],
        kind: Kind::Integer,
        description: "LED candidates the detector found in the frame",
        cell: |r| Cell::Integer(u64::from(r.blobs)),
    },
    Field {
        key: Some("acquire_leds"),
        columns: &["acquire_leds"],
        kind: Kind::Number,
        description: "before a lock: the most LEDs an acquisition seed matched (why there is no lock); empty while tracking",
        cell: |r| Cell::Number(r.acquire_leds.map(f64::from)),
    },
    Field {
        key: Some("acquire_rms_px"),
        columns: &["acquire_rms_px"],
        kind: Kind::Number,
        description: "before a lock: the smallest residual an acquisition seed reached, px; empty while tracking or when none converged",
        cell: |r| Cell::Number(r.acquire_rms_px),
    },
    Field {
        key: Some("confirming"),
        columns: &["confirming"],
        kind: Kind::Number,
        description: "while a first lock is confirmed: the frames it has been found in; empty otherwise",
        cell: |r| Cell::Number(r.confirming.map(f64::from)),
    },
];

/// Column names, in file order.
pub fn columns() -> impl Iterator<Item = &'static str> {
    FIELDS.iter().flat_map(|f| f.columns.iter().copied())
}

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
        for field in &FIELDS {
            match (field.cell)(self) {
                Cell::Integer(n) => {
                    let _ = write!(out, "{n},");
                }
                Cell::Text(t) => {
                    out.push_str(t);
                    out.push(',');
                }
                Cell::Number(v) => num(out, v),
                Cell::Unfiltered(v) => {
                    if let Some(v) = v {
                        let _ = write!(out, "{v}");
                    }
                    out.push(',');
                }
                Cell::Flag(f) => {
                    if let Some(f) = f {
                        out.push_str(if f { "1" } else { "0" });
                    }
                    out.push(',');
                }
                Cell::Numbers(a) => {
                    for i in 0..field.columns.len() {
                        num(out, a.map(|a| a[i]));
                    }
                }
            }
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
        writeln!(out, "{}", columns().collect::<Vec<_>>().join(","))?;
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
        assert_eq!(line.trim_end().split(',').count(), columns().count());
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
            frame_age_ms: Some(41.5),
            occluded: 1,
            rms_px: Some(0.21),
            blobs: 9,
            acquire_leds: None,
            acquire_rms_px: None,
            confirming: Some(2),
        };
        line.clear();
        full.write_csv_line(&mut line);
        assert_eq!(line.trim_end().split(',').count(), columns().count());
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
