//! `aar-hil sim`, the digital simulation, end to end: synthetic camera →
//! vision → control → FlightGear packets, as a user runs it.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use aar_hil::telemetry::Table;

fn summary(stdout: &[u8]) -> serde_json::Value {
    let text = String::from_utf8_lossy(stdout);
    let last = text.trim_end().lines().last().unwrap_or("");
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {text}"))
}

#[test]
fn shipped_defaults_dock_on_the_measured_pose_and_end_by_themselves() {
    let out_dir = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let run = common::aar_hil()
        .args(["-q", "sim", "--fg-addr", &closed.to_string(), "--out"])
        .arg(out_dir.path())
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let s = summary(&run.stdout);
    for key in
        ["final_state", "docked", "miss_m", "frames", "frames_tracking", "latency_ms_p50", "latency_ms_p99"]
    {
        assert!(s.get(key).is_some(), "summary lacks {key}: {s}");
    }
    assert_eq!(s["docked"], true, "{s}");
    assert_eq!(s["final_state"], "contact", "{s}");
    assert!(s["miss_m"].as_f64().unwrap() <= 0.20, "{s}");
    let (frames, tracking) = (s["frames"].as_u64().unwrap(), s["frames_tracking"].as_u64().unwrap());
    assert!(frames > 300, "{s}");
    assert!(tracking as f64 >= 0.95 * frames as f64, "{s}");

    // Telemetry: one row per measured frame, with truth, and the report's plots.
    let t = Table::parse(&std::fs::read_to_string(out_dir.path().join("telemetry.csv")).unwrap()).unwrap();
    assert!(t.len() as u64 >= frames - 2, "{} rows for {frames} frames", t.len());
    let errors: Vec<f64> = t.numbers("pose_error_m").into_iter().flatten().collect();
    assert!(errors.len() as u64 >= tracking - 2);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!(rms < 0.05, "pose error RMS {rms} m over the run");
    for png in ["pose_error.png", "distance.png", "boom.png", "marker_error.png", "latency.png"] {
        assert!(out_dir.path().join(png).exists(), "{png} not drawn");
    }
}

#[test]
fn sigterm_stops_within_two_seconds_with_telemetry_flushed() {
    let out_dir = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let mut child = common::aar_hil()
        .args(["-q", "sim", "--no-report", "--fg-addr", &closed.to_string(), "--out"])
        .arg(out_dir.path())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(4));
    let _ = std::process::Command::new("kill").arg(child.id().to_string()).status();
    let t0 = Instant::now();
    let status = child.wait().unwrap();
    let took = t0.elapsed();
    assert!(status.success(), "{status}");
    assert!(took < Duration::from_secs(2), "stopped after {took:?}");
    let text = std::fs::read_to_string(out_dir.path().join("telemetry.csv")).unwrap();
    let t = Table::parse(&text).unwrap();
    assert!(t.len() > 30, "only {} rows after 4 s", t.len());
    assert!(text.ends_with('\n'), "last row cut off");
}

#[test]
fn hold_keeps_the_start_geometry() {
    let out_dir = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let run = common::aar_hil()
        .args([
            "-q",
            "sim",
            "--hold",
            "--no-report",
            "--duration",
            "1",
            "--fg-addr",
            &closed.to_string(),
            "--out",
        ])
        .arg(out_dir.path())
        .output()
        .unwrap();
    assert!(run.status.success());
    let s = summary(&run.stdout);
    assert!((s["separation_m"].as_f64().unwrap() - 33.5).abs() < 1e-6, "{s}");
    assert_eq!(s["final_state"], "approach");
}
