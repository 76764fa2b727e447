//! `aar-hil report`: plots from telemetry; `aar-hil overlay`: the live
//! view's image and annotations from a recording.

use std::path::PathBuf;

use clap::Args;

use crate::cli_error::CliError;
use crate::print_line;

#[derive(Args)]
pub(crate) struct ReportArgs {
    /// Telemetry CSV file.
    telemetry: PathBuf,
    /// Directory for the PNG files (created if missing).
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

pub(crate) fn run_report(args: ReportArgs) -> Result<(), CliError> {
    let files = aar_hil::report::run(&args.telemetry, &args.out).map_err(|e| {
        // A file the user named that cannot be read or parsed is bad input.
        let bad_input =
            matches!(e, aar_hil::report::ReportError::Io { .. } | aar_hil::report::ReportError::Table { .. });
        CliError::bad_if(bad_input, e)
    })?;
    for f in &files {
        println!("{}", f.display());
    }
    if files.is_empty() {
        eprintln!("warning: {}: no column held data to plot", args.telemetry.display());
    }
    Ok(())
}

#[derive(Args)]
pub(crate) struct OverlayArgs {
    /// MCAP recording with the live view's channels (telemetry.mcap).
    recording: PathBuf,
    /// The PNG to write.
    #[arg(long, default_value = "overlay.png")]
    out: PathBuf,
    /// Draw the first view image at or after this frame id (default: the last one).
    #[arg(long)]
    frame: Option<u64>,
    /// The picture's size against the camera frame, e.g. 0.5 to halve it.
    #[arg(long, default_value_t = 1.0, value_parser = parse_scale)]
    scale: f64,
}

fn parse_scale(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 4.0 => Ok(v),
        _ => Err(format!("{s:?}: the scale must be a number above 0 and at most 4")),
    }
}

pub(crate) fn run_overlay(args: OverlayArgs) -> Result<(), CliError> {
    let opts = aar_hil::report::overlay::OverlayOptions { frame: args.frame, scale: args.scale };
    let d = aar_hil::report::overlay::run(&args.recording, &args.out, &opts)
        .map_err(|e| CliError::bad_if(e.is_bad_input(), e))?;
    let line = serde_json::json!({
        "png": d.png.display().to_string(),
        "frame": d.frame,
        "log_time_ns": d.log_time_ns,
        "width": d.width,
        "height": d.height,
        "circles": d.circles,
        "points": d.points,
        "texts": d.texts,
    });
    print_line(&line.to_string());
    Ok(())
}
