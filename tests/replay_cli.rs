//! `aar-hil replay` pacing and progress: `--pace realtime` keeps the recorded
//! timestamps' rate, `fast` does not wait, and a replay that runs for more
//! than a few seconds logs a progress line with its rate, or on a terminal
//! shows a progress bar instead.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use opencv::core::{Mat, Scalar, Vector};
use opencv::imgcodecs;

const FRAMES: usize = 12;
/// Recorded frame interval: slower than any debug build measures a frame.
const GAP_NS: u64 = 500_000_000;

fn folder(dir: &Path) -> std::path::PathBuf {
    let stamps: Vec<u64> = (0..FRAMES as u64).map(|i| i * GAP_NS).collect();
    folder_with_stamps(dir, &stamps)
}

fn folder_with_stamps(dir: &Path, stamps_ns: &[u64]) -> std::path::PathBuf {
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let grey = Mat::new_rows_cols_with_default(540, 700, opencv::core::CV_8UC3, Scalar::all(60.0)).unwrap();
    let mut stamps = String::from("frame,stamp_ns\n");
    for (i, stamp_ns) in stamps_ns.iter().enumerate() {
        let p = frames.join(format!("f{i:03}.png"));
        assert!(imgcodecs::imwrite(p.to_str().unwrap(), &grey, &Vector::new()).unwrap());
        stamps.push_str(&format!("{i},{stamp_ns}\n"));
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
    // stderr is a pipe here: no progress bar in it.
    assert!(!stderr.contains("replay ["), "{stderr}");

    let (out, took) = replay(&frames, "fast", &dir.path().join("fast.csv"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(took < span, "fast took {took:?}, as long as the recording");
    let rows = std::fs::read_to_string(dir.path().join("fast.csv")).unwrap().lines().count();
    assert_eq!(rows, FRAMES + 1);
}

#[test]
fn sigterm_ends_a_realtime_replay_within_two_seconds_with_the_rows_flushed() {
    let dir = tempfile::tempdir().unwrap();
    let frames = folder(dir.path());
    let csv = dir.path().join("rt.csv");
    /// Kills the replay if the test fails before it ends.
    struct Kill(std::process::Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = Kill(
        common::aar_hil()
            .args(["-q", "replay", "--pace", "realtime", "--telemetry"])
            .arg(&csv)
            .arg(&frames)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(2200));
    let _ = std::process::Command::new("kill").arg(child.0.id().to_string()).status();
    let t0 = Instant::now();
    let status = child.0.wait().unwrap();
    let took = t0.elapsed();
    let mut stdout = String::new();
    std::io::Read::read_to_string(child.0.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    assert!(status.success(), "{status}");
    assert!(took < Duration::from_secs(2), "stopped after {took:?}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows = text.lines().count() - 1;
    // About 2.2 s of a 2 fps recording: 5 frames, certainly not all 12.
    assert!((2..FRAMES).contains(&rows), "{rows} rows");
    assert!(text.ends_with('\n'), "last row cut off");
    assert!(stdout.contains(&format!("\"frames\":{rows}")), "{stdout}");
}

/// A minute's gap in the recorded stamps (a paused recording) is replayed
/// as one second, not waited out.
#[test]
fn realtime_does_not_wait_out_a_long_gap_in_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let frames = folder_with_stamps(dir.path(), &[0, GAP_NS, 60_000_000_000, 60_000_000_000 + GAP_NS]);
    let (out, took) = replay(&frames, "realtime", &dir.path().join("gap.csv"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"frames\":4"));
    // 0.5 s + 1 s (the capped gap) + 0.5 s.
    assert!(took >= Duration::from_millis(1900), "took {took:?}");
    assert!(took < Duration::from_secs(6), "took {took:?}: the gap was waited out");
}

/// Every file of an image folder gets its row, in name order, the broken
/// ones with their error; the replay goes on after them. An image whose
/// header declares 20000x20000 pixels is refused by its header.
#[test]
fn every_file_of_a_folder_gets_a_row_with_its_error() {
    let dir = tempfile::tempdir().unwrap();
    let frames = folder_with_stamps(dir.path(), &[0, GAP_NS, 2 * GAP_NS, 3 * GAP_NS]);
    std::fs::write(frames.join("f001.png"), b"").unwrap();
    let mut huge = std::fs::read(frames.join("f000.png")).unwrap();
    huge[16..24].copy_from_slice(&[0, 0, 0x4e, 0x20, 0, 0, 0x4e, 0x20]);
    std::fs::write(frames.join("f002.png"), huge).unwrap();
    let csv = dir.path().join("t.csv");
    let (out, _) = replay(&frames, "fast", &csv);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{text}");
    assert!(rows[0].starts_with("0,0,"), "{}", rows[0]);
    assert!(rows[1].starts_with("1,") && rows[1].contains("f001.png (frame 1): empty file"), "{}", rows[1]);
    assert!(rows[2].starts_with("2,") && rows[2].contains("20000x20000"), "{}", rows[2]);
    assert!(rows[3].starts_with(&format!("3,{},", 3 * GAP_NS)) && rows[3].ends_with(','), "{}", rows[3]);
}

#[test]
fn on_a_terminal_the_replay_shows_a_bar_over_its_frames_instead_of_log_lines() {
    let dir = tempfile::tempdir().unwrap();
    let frames = folder(dir.path());
    let csv = dir.path().join("rt.csv");
    // util-linux's script(1) runs the command on a pseudo-terminal and
    // copies what it writes there (stdout and stderr) to its own stdout.
    let command = format!(
        "'{}' replay --pace realtime --telemetry '{}' '{}'",
        env!("CARGO_BIN_EXE_aar-hil"),
        csv.display(),
        frames.display()
    );
    let out = std::process::Command::new("script")
        .args(["-q", "-e", "-c", &command, "/dev/null"])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .env("COLUMNS", "120")
        .env("TERM", "xterm")
        .output()
        .unwrap();
    let screen = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{screen}");
    assert!(screen.contains(&format!("\"frames\":{FRAMES}")), "{screen}");
    // The bar: its prefix, elapsed time and a count over the folder's frames.
    assert!(screen.contains("replay [00:00:0"), "{screen}");
    assert!(screen.contains(&format!("/{FRAMES} (")), "{screen}");
    // …in place of the log lines.
    assert!(!screen.contains("replay progress"), "{screen}");
}
