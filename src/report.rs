//! `aar-hil report`: PNG plots from a telemetry CSV, after the paper's figures.
//!
//! | file | what | paper |
//! |---|---|---|
//! | `pose_error.png` | measured − true position per axis over time | figs. 13–15 |
//! | `distance.png` | tanker-to-receptacle distance over time | fig. 16 |
//! | `boom.png` | boom elevation, azimuth, extension against their commands | figs. 17–18 |
//! | `marker_error.png` | LED detection error against the true projections | fig. 11 |
//! | `latency.png` | histogram of frame-to-command latency | — |
//!
//! [`compare`] draws the marker detectors' comparison (`aar-hil compare`),
//! [`overlay`] the live view's image and annotations from a recording
//! (`aar-hil overlay`), [`scorecard`] scores the vision on the corpus of
//! imaging conditions the synthetic camera draws, [`mixtures`] draws random
//! combinations of those conditions, [`axis_costs`] takes one condition out
//! of a mixture at a time, and [`led_centroids`] measures what a condition
//! costs the LED centroids alone.
//!
//! A plot whose columns hold no values (no truth in a replay, no boom in an
//! open-loop run) is skipped, and the caller is told which were drawn.

pub mod axis_costs;
pub mod compare;
pub mod filmed_panel;
pub mod led_centroids;
pub mod mixtures;
pub mod overlay;
pub mod scorecard;
pub mod start_dependence;

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::telemetry::Table;

/// Where the report looks for a TrueType font (Debian's fonts-dejavu-core).
pub const FONT_PATHS: [&str; 2] =
    ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"];

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Table {
        path: PathBuf,
        #[source]
        source: crate::telemetry::TableError,
    },
    #[error("no font for the plot labels (looked in {}); apt-get install fonts-dejavu-core", FONT_PATHS.join(", "))]
    NoFont,
    #[error("{}: drawing failed: {what}", path.display())]
    Draw { path: PathBuf, what: String },
}

/// Reads `telemetry` and writes the plots into `out_dir`; returns the files written.
pub fn run(telemetry: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let text = std::fs::read_to_string(telemetry)
        .map_err(|source| ReportError::Io { path: telemetry.to_path_buf(), source })?;
    let table =
        Table::parse(&text).map_err(|source| ReportError::Table { path: telemetry.to_path_buf(), source })?;
    std::fs::create_dir_all(out_dir)
        .map_err(|source| ReportError::Io { path: out_dir.to_path_buf(), source })?;
    render(&table, out_dir)
}

fn register_font() -> Result<(), ReportError> {
    static FONT: std::sync::OnceLock<Option<&'static [u8]>> = std::sync::OnceLock::new();
    let bytes = FONT.get_or_init(|| {
        FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).map(|b| &*Box::leak(b.into_boxed_slice()))
    });
    let bytes = bytes.ok_or(ReportError::NoFont)?;
    // Registering twice replaces the same entry; harmless.
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| ReportError::NoFont)
}

/// One line on a panel.
struct Series<'a> {
    label: &'a str,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
}

fn series<'a>(x: &[Option<f64>], y: &[Option<f64>], label: &'a str, colour: RGBColor) -> Series<'a> {
    let points = x.iter().zip(y).filter_map(|(a, b)| Some(((*a)?, (*b)?))).collect();
    Series { label, points, colour }
}

/// Draws panels stacked vertically, each with its own y label and series.
fn draw_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[(&str, Vec<Series<'_>>)],
) -> Result<(), ReportError> {
    let draw_err = |e: String| ReportError::Draw { path: path.to_path_buf(), what: e };
    let height = 260 * panels.len() as u32 + 40;
    let root = BitMapBackend::new(path, (900, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| draw_err(e.to_string()))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (y_label, lines)) in areas.iter().zip(panels) {
        let all: Vec<&(f64, f64)> = lines.iter().flat_map(|s| &s.points).collect();
        let (x0, x1) = bounds(all.iter().map(|p| p.0));
        let (y0, y1) = bounds(all.iter().map(|p| p.1));
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| draw_err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(*y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| draw_err(e.to_string()))?;
        for s in lines {
            let colour = s.colour;
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), colour.stroke_width(2)))
                .map_err(|e| draw_err(e.to_string()))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| draw_err(e.to_string()))?;
    }
    root.present().map_err(|e| draw_err(e.to_string()))
}

/// A padded [min, max] of the values, never empty.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

const RED: RGBColor = RGBColor(200, 30, 30);
const BLUE: RGBColor = RGBColor(30, 60, 200);
const GREEN: RGBColor = RGBColor(20, 140, 60);
const GREY: RGBColor = RGBColor(110, 110, 110);

/// Draws every plot the table has data for.
pub fn render(table: &Table, out_dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    register_font()?;
    let mut written = Vec::new();
    let (t, x_label) = if table.numbers("t_s").iter().any(Option::is_some) {
        (table.numbers("t_s"), "time (s)")
    } else {
        (table.numbers("frame"), "frame")
    };
    let has = |cols: &[&str]| cols.iter().any(|c| table.numbers(c).iter().any(Option::is_some));

    if has(&["err_x_m", "err_y_m", "err_z_m"]) {
        let path = out_dir.join("pose_error.png");
        let panels: Vec<(&str, Vec<Series<'_>>)> =
            [("err_x_m", "x error (m)"), ("err_y_m", "y error (m)"), ("err_z_m", "z error (m)")]
                .iter()
                .map(|(c, l)| (*l, vec![series(&t, &table.numbers(c), "measured - true", BLUE)]))
                .collect();
        draw_panels(&path, "Pose estimation error (cam_from_rcv, paper figs. 13-15)", x_label, &panels)?;
        written.push(path);
    }
    if has(&["distance_m"]) {
        let path = out_dir.join("distance.png");
        let panels =
            [("distance (m)", vec![series(&t, &table.numbers("distance_m"), "tanker to receptacle", BLUE)])];
        draw_panels(&path, "Tanker-to-receptacle distance (paper fig. 16)", x_label, &panels)?;
        written.push(path);
    }
    if has(&["boom_elevation_deg", "boom_azimuth_deg", "boom_extension_m"]) {
        let path = out_dir.join("boom.png");
        let panel = |state: &'static str, cmd: &'static str, label: &'static str| {
            (
                label,
                vec![
                    series(&t, &table.numbers(state), "boom", BLUE),
                    series(&t, &table.numbers(cmd), "command", RED),
                ],
            )
        };
        let panels = [
            panel("boom_elevation_deg", "cmd_elevation_deg", "elevation (deg)"),
            panel("boom_azimuth_deg", "cmd_azimuth_deg", "azimuth (deg)"),
            panel("boom_extension_m", "cmd_extension_m", "extension (m)"),
        ];
        draw_panels(
            &path,
            "Boom angles and extension against commands (paper figs. 17-18)",
            x_label,
            &panels,
        )?;
        written.push(path);
    }
    if has(&["marker_error_px"]) {
        let path = out_dir.join("marker_error.png");
        let frames = table.numbers("frame");
        let panels = [(
            "error (px)",
            vec![series(&frames, &table.numbers("marker_error_px"), "mean LED error", GREEN)],
        )];
        draw_panels(&path, "LED detection error against true projections (paper fig. 11)", "frame", &panels)?;
        written.push(path);
    }
    let latency: Vec<f64> = table.numbers("latency_ms").into_iter().flatten().collect();
    if !latency.is_empty() {
        let path = out_dir.join("latency.png");
        draw_histogram(&path, &latency)?;
        written.push(path);
    }
    Ok(written)
}

fn draw_histogram(path: &Path, values_ms: &[f64]) -> Result<(), ReportError> {
    let draw_err = |e: String| ReportError::Draw { path: path.to_path_buf(), what: e };
    let (_, hi) = bounds(values_ms.iter().copied());
    let bins = 40usize;
    let width = (hi.max(1e-3)) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in values_ms {
        let i = ((v / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    let max = counts.iter().copied().max().unwrap_or(1).max(1);
    let root = BitMapBackend::new(path, (900, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
    let mut sorted = values_ms.to_vec();
    sorted.sort_by(f64::total_cmp);
    let pct = |p: f64| sorted[((sorted.len() - 1) as f64 * p).round() as usize];
    let title = format!(
        "Frame-to-command latency: p50 {:.2} ms, p99 {:.2} ms ({} frames)",
        pct(0.5),
        pct(0.99),
        sorted.len()
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..hi.max(1e-3), 0u32..max + max / 10 + 1)
        .map_err(|e| draw_err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("latency (ms)")
        .y_desc("frames")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| draw_err(e.to_string()))?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, &c)| {
            let x0 = i as f64 * width;
            Rectangle::new([(x0, 0), (x0 + width, c)], GREY.filled())
        }))
        .map_err(|e| draw_err(e.to_string()))?;
    root.present().map_err(|e| draw_err(e.to_string()))
}
