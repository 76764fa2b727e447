//! `aar-hil defect-map`: the camera's hot photosites from dark frames.

use std::path::PathBuf;

use clap::Args;

use aar_hil::camera::FrameSource;
use aar_hil::camera::defects::{
    DEFAULT_DARK_FRAMES, DEFAULT_MIN_EXCESS_DN, DarkStack, FindOptions, MIN_DARK_FRAMES,
};
use aar_hil::camera::replay::{self, Pace, ReplayOptions};
use aar_hil::json_line::rounded;

use crate::cli_error::CliError;
use crate::progress::Progress;
use crate::record::open_camera;
use crate::{print_json, runtime_with_shutdown};

/// Faults in a row after which a camera is given up on.
const MAX_FAULTS_IN_A_ROW: u32 = 10;

#[derive(Args)]
pub(crate) struct DefectMapArgs {
    /// Config file; its [camera] section says where frames come from (as for `record`).
    #[arg(long, default_value = "config/hil.toml")]
    config: PathBuf,
    /// Take the dark frames from this Aravis camera (IP address or serial)
    /// instead of the configured source; settings from [camera.aravis] when
    /// present, else defaults. Take them at the rig's exposure and gain.
    #[arg(long, value_name = "ADDRESS", conflicts_with = "recording")]
    camera: Option<String>,
    /// Take the dark frames from a recording instead: an .mcap file
    /// (`record`) or a folder of PNG/JPEG images.
    #[arg(long, value_name = "PATH")]
    recording: Option<PathBuf>,
    /// How many dark frames (at least 5); a recording's first ones.
    #[arg(long, default_value_t = DEFAULT_DARK_FRAMES)]
    frames: u32,
    /// The smallest excess over the dark level, DN, that makes a site hot
    /// (it must also be 6 times the frames' dark noise).
    #[arg(long, value_name = "DN", default_value_t = DEFAULT_MIN_EXCESS_DN)]
    min_excess_dn: f64,
    /// The map to write (TOML); name it in [camera] defect_map or pass it
    /// to `run --defect-map` / `replay --defect-map`.
    #[arg(long, value_name = "FILE.toml")]
    out: PathBuf,
}

pub(crate) fn run_defect_map(args: DefectMapArgs) -> Result<(), CliError> {
    if (args.frames as usize) < MIN_DARK_FRAMES {
        return Err(CliError::bad(format!(
            "--frames {}: a map needs at least {MIN_DARK_FRAMES}",
            args.frames
        )));
    }
    if !(args.min_excess_dn.is_finite() && args.min_excess_dn > 0.0) {
        return Err(CliError::bad(format!(
            "--min-excess-dn {}: must be a positive number",
            args.min_excess_dn
        )));
    }
    let mut source: Box<dyn FrameSource> = match &args.recording {
        Some(path) => {
            let opts = ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() };
            replay::open(path, &opts).map_err(CliError::bad)?
        }
        None => open_camera(&args.config, args.camera.as_ref())?,
    };
    // The runtime runs the signal handlers: it lives to the end of the command.
    let (_runtime, shutdown) = runtime_with_shutdown()?;
    tracing::info!(source = %source.describe(), frames = args.frames, "taking dark frames (the lens capped)");
    let bar = Progress::new("dark frames", Some(u64::from(args.frames)));
    let mut stack = DarkStack::new();
    let mut faults = 0;
    while stack.len() < args.frames as usize && !shutdown.is_cancelled() {
        match source.next_frame() {
            Ok(Some(frame)) => {
                faults = 0;
                stack.push(&frame).map_err(CliError::bad)?;
                bar.set(stack.len() as u64, "");
            }
            Ok(None) => break,
            Err(e) => {
                faults += 1;
                tracing::warn!(err = %e, "no frame");
                if faults >= MAX_FAULTS_IN_A_ROW {
                    return Err(CliError::failed(format!(
                        "{}: {faults} faults in a row, last: {e}",
                        source.describe()
                    )));
                }
            }
        }
    }
    bar.finish();
    let map = stack.map(FindOptions { min_excess_dn: args.min_excess_dn }).map_err(CliError::bad)?;
    map.save(&args.out).map_err(CliError::failed)?;
    print_json(&serde_json::to_string(&DefectMapLine {
        out: args.out.display().to_string(),
        source: source.describe(),
        frames: map.dark_frames,
        size: format!("{}x{}", map.width_px, map.height_px),
        pixel_format: map.pixel_format.genicam_name().to_string(),
        dark_level_dn: rounded(map.dark_level_dn, 1),
        dark_noise_dn: rounded(map.dark_noise_dn, 2),
        threshold_dn: rounded(map.threshold_dn, 1),
        hot_sites: map.sites.len(),
        hot_share_percent: rounded(100.0 * map.hot_share(), 4),
    }))
}

/// `defect-map`'s summary line.
#[derive(serde::Serialize)]
struct DefectMapLine {
    out: String,
    source: String,
    frames: u32,
    size: String,
    pixel_format: String,
    dark_level_dn: f64,
    dark_noise_dn: f64,
    threshold_dn: f64,
    hot_sites: usize,
    hot_share_percent: f64,
}
