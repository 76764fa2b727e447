//! Writes a long synthetic recording for soak tests of `aar-hil replay`:
//! `FRAMES` 700x540 BGR8 frames (default 18 000, ten minutes at 30 fps) of
//! the synthetic camera over an approach from 31 m to 9 m and back, with the
//! red beacon and the sun glint in view, stamped 1/30 s apart, through
//! `McapRecorder` (the format `aar-hil record` writes).
//!
//! Sensor noise is off by default: noisy frames do not compress (about
//! 0.6 MB each), so ten minutes would take ~10 GB of disk; pass a noise
//! sigma in DN as the third argument to have it anyway.
//!
//! Run: `cargo run --release --example long_recording -- OUT.mcap [FRAMES] [NOISE_DN]`

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use aar_hil::calibration::CameraModel;
use aar_hil::camera::recorder::McapRecorder;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: long_recording OUT.mcap [FRAMES (18000)] [NOISE_DN (0)]");
        return ExitCode::from(2);
    };
    let frames: usize = match args.get(1).map(|s| s.parse()) {
        None => 18_000,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("FRAMES must be a positive whole number");
            return ExitCode::from(2);
        }
    };
    let noise_sigma_dn: f64 = match args.get(2).map(|s| s.parse()) {
        None => 0.0,
        Some(Ok(s)) if s >= 0.0 => s,
        Some(_) => {
            eprintln!("NOISE_DN must be a number >= 0");
            return ExitCode::from(2);
        }
    };
    match write(&out, frames, noise_sigma_dn) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn write(
    out: &std::path::Path,
    frames: usize,
    noise_sigma_dn: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let model = CameraModel::from_hfov(700, 540, 41.0);
    // In and out again, so the pose keeps changing for the whole recording.
    let half = approach_poses(frames.div_ceil(2), 31.0, 9.0);
    let poses: Vec<_> = half.iter().chain(half.iter().rev()).take(frames).copied().collect();
    let scene = Scene { noise_sigma_dn, ..Scene::with_distractors() };
    let period = Duration::from_nanos(33_333_333);
    let cam = SyntheticCamera::new(&model, scene, Vec::new(), period, 7)?;
    let mut rec = McapRecorder::create(out, Some(&model.camera_info()))?;
    let t0 = Instant::now();
    for (i, p) in poses.iter().enumerate() {
        let mut f = cam.render(i as u64, p)?;
        f.stamp_ns = i as u64 * period.as_nanos() as u64;
        rec.write(&f)?;
        if (i + 1) % 1000 == 0 {
            eprintln!("{} frames, {:.0} s", i + 1, t0.elapsed().as_secs_f64());
        }
    }
    let n = rec.finish()?;
    let bytes = std::fs::metadata(out)?.len();
    println!("{}: {n} frames, {:.1} MB", out.display(), bytes as f64 / 1e6);
    Ok(())
}
