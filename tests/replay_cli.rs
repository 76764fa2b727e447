//! `aar-hil replay` pacing and progress: `--pace realtime` keeps the recorded
//! timestamps' rate, `fast` does not wait, and a replay that runs for more
//! than a few seconds logs a progress line with its rate.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use opencv::core::{Mat, Scalar, Vector};
use opencv::imgcodecs;

const FRAMES: usize = 12;
/// Recorded frame interval: slower than any debug build measures a frame.
const GAP_NS: u64 = 500_000_000;

fn folder(dir: &Path) -> std::path::PathBuf {
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let grey = Mat::new_rows_cols_with_default(540, 700, opencv::core::CV_8UC3, Scalar::all(60.0)).unwrap();
    let mut stamps = String::from("frame,stamp_ns\n");
    for i in 0..FRAMES {
        let p = frames.join(format!("f{i:03}.png"));
        assert!(imgcodecs::imwrite(p.to_str().unwrap(), &grey, &Vector::new()).unwrap());
        stamps.push_str(&format!("{i},{}\n", i as u64 * GAP_NS));
    }
    std::fs::write(frames.join("timestamps.csv"), stamps).unwrap();
    frames
}

fn replay(frames: &Path, pace: &str, csv: &Path) -> (std::process::Output, Duration) {
    let t0 = Instant::now();
    let out = common::aar_hil()
        .args(["replay", "--pace", pace, "--telemetry"])
        .arg(csv)
        .arg(frames)
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (out, t0.elapsed())
}

#[test]
fn realtime_keeps_the_recorded_rate_and_logs_progress_fast_does_not_wait() {
    let dir = tempfile::tempdir().unwrap();
    let frames = folder(dir.path());
    let span = Duration::from_nanos(GAP_NS * (FRAMES as u64 - 1));

    let (out, took) = replay(&frames, "realtime", &dir.path().join("rt.csv"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("\"frames\":{FRAMES}")));
    assert!(took >= span, "realtime took {took:?} for a {span:?} recording");
    assert!(took < span + Duration::from_secs(5), "realtime took {took:?} for a {span:?} recording");
    // 5.5 s of replay: one progress line (every 5 s) with its rate.
    let stderr = String::from_utf8_lossy(&out.stderr);
    let progress: Vec<&str> = stderr.lines().filter(|l| l.contains("replay progress")).collect();
    assert_eq!(progress.len(), 1, "{stderr}");
    assert!(progress[0].contains("fps=") && progress[0].contains("tracking="), "{}", progress[0]);
    // At 2 fps recorded, the replay's rate is about 2 fps.
    let fps = progress[0].split("fps=").nth(1).unwrap().split_whitespace().next().unwrap();
    let fps: f64 = fps.trim_matches('"').parse().unwrap_or_else(|e| panic!("{fps}: {e}"));
    assert!((1.5..2.5).contains(&fps), "{}", progress[0]);

    let (out, took) = replay(&frames, "fast", &dir.path().join("fast.csv"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(took < span, "fast took {took:?}, as long as the recording");
    let rows = std::fs::read_to_string(dir.path().join("fast.csv")).unwrap().lines().count();
    assert_eq!(rows, FRAMES + 1);
}
