//! `aar-hil sim`, the digital simulation, end to end: synthetic camera →
//! vision → control → FlightGear packets, as a user runs it.

mod common;

use std::collections::HashMap;
use std::process::Stdio;
use std::time::{Duration, Instant};

use aar_hil::camera::recorder::{CAMERA_INFO_TOPIC, IMAGE_TOPIC};
use aar_hil::live::mcap_log::TELEMETRY_TOPIC;
use aar_hil::telemetry::Table;

/// Messages per topic of a complete MCAP file, and the first telemetry
/// record with a true pose.
fn mcap_topics(path: &std::path::Path) -> (HashMap<String, u64>, serde_json::Value) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display())).is_some(),
        "{}: no summary section: not finished",
        path.display()
    );
    let mut per_topic = HashMap::new();
    let mut first = serde_json::Value::Null;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if m.channel.topic == TELEMETRY_TOPIC && first.is_null() {
            assert_eq!(m.channel.message_encoding, "json");
            assert_eq!(m.channel.schema.as_ref().unwrap().encoding, "jsonschema");
            let record: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if !record["true_pose"].is_null() {
                first = record;
            }
        }
        *per_topic.entry(m.channel.topic.clone()).or_insert(0) += 1;
    }
    (per_topic, first)
}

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
fn sigterm_stops_within_two_seconds_with_telemetry_and_mcap_flushed() {
    let out_dir = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let mut child = common::aar_hil()
        .args(["-q", "sim", "--no-report", "--mcap", "--fg-addr", &closed.to_string(), "--out"])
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
    // The MCAP file is finished too (summary written), with every CSV row in it.
    let (topics, _) = mcap_topics(&out_dir.path().join("telemetry.mcap"));
    assert_eq!(topics[TELEMETRY_TOPIC], t.len() as u64, "{topics:?}");
    assert!(topics[IMAGE_TOPIC] > 30, "{topics:?}");
}

#[test]
fn mcap_holds_every_record_and_frame_and_replays() {
    let out_dir = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let run = common::aar_hil()
        .args(["-q", "sim", "--no-report", "--mcap", "--duration", "3", "--fg-addr", &closed.to_string()])
        .arg("--out")
        .arg(out_dir.path())
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let s = summary(&run.stdout);
    let n = |v: &serde_json::Value| v.as_u64().unwrap_or_else(|| panic!("not a count: {v} in {s}"));
    let (frames, mcap) = (n(&s["frames"]), &s["mcap"]);
    // 90 at 30 fps; a debug build on a loaded machine measures fewer.
    assert!(frames > 20, "{s}");
    let path = out_dir.path().join("telemetry.mcap");
    assert_eq!(mcap["path"], path.display().to_string());

    let (topics, first) = mcap_topics(&path);
    let csv_rows = Table::parse(&std::fs::read_to_string(out_dir.path().join("telemetry.csv")).unwrap())
        .unwrap()
        .len() as u64;
    // Every record control made is in the file, as many as CSV rows; frames
    // control never saw (replaced in its hand-over) or could not queue are
    // the reported drops.
    assert_eq!(topics[TELEMETRY_TOPIC], n(&mcap["records"]), "{topics:?} {s}");
    assert_eq!(topics[TELEMETRY_TOPIC], csv_rows, "{topics:?} {s}");
    assert_eq!(
        csv_rows + n(&s["measurements_dropped"]) + n(&s["telemetry_dropped"]),
        frames,
        "{topics:?} {s}"
    );
    // Every measured frame is in the file, or counted as dropped from it.
    assert_eq!(topics[IMAGE_TOPIC], n(&mcap["images"]), "{topics:?} {s}");
    assert_eq!(topics[IMAGE_TOPIC] + n(&mcap["images_dropped"]), frames, "{topics:?} {s}");
    assert_eq!(topics[CAMERA_INFO_TOPIC], topics[IMAGE_TOPIC]);
    assert!(topics[IMAGE_TOPIC] as f64 >= 0.95 * frames as f64, "{topics:?} {s}");
    // The records carry the CSV's fields.
    for key in ["frame", "stamp_ns", "status", "markers", "pose", "true_pose", "latency_ms", "boom_cmd"] {
        assert!(first.get(key).is_some(), "record lacks {key}: {first}");
    }

    // The file replays like a recording, and the vision tracks in it. A
    // record's true pose is the rough first pose.
    let p = first["true_pose"].as_array().unwrap();
    let pose: Vec<String> = p.iter().map(|v| v.as_f64().unwrap().to_string()).collect();
    let csv = out_dir.path().join("replay.csv");
    let replay = common::aar_hil()
        .args(["-q", "replay", "--config", "config/sim.toml", "--initial-pose", &pose.join(",")])
        .arg(&path)
        .arg("--telemetry")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(replay.status.success(), "{}", String::from_utf8_lossy(&replay.stderr));
    let r = summary(&replay.stdout);
    assert_eq!(r["frames"].as_u64(), Some(topics[IMAGE_TOPIC]), "{r}");
    assert!(r["tracking"].as_f64().unwrap() >= 0.95 * topics[IMAGE_TOPIC] as f64, "{r}");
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
