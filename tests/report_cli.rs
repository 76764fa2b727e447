//! `aar-hil report` on telemetry this test writes: every plot that has data
//! is drawn as a valid PNG, plots without data are skipped, bad files exit 2.

mod common;

use aar_hil::telemetry::{CsvWriter, FrameRecord};

fn telemetry(with_truth: bool) -> Vec<u8> {
    let mut w = CsvWriter::new(Vec::new()).unwrap();
    for i in 0..300u64 {
        let t = i as f64 / 30.0;
        let range = 33.5 - 0.2 * t;
        let pose = [0.002 * t.sin(), 0.01 * (0.5 * t).cos(), range + 0.02 * (1.3 * t).sin(), 0.0, 0.0, 0.0];
        let truth = [0.0, 0.0, range, 0.0, 0.0, 0.0];
        w.write(&FrameRecord {
            frame: i,
            stamp_ns: i * 33_333_333,
            status: "tracking".into(),
            markers: 7,
            pose: Some(pose),
            true_pose: with_truth.then_some(truth),
            marker_error_px: with_truth.then_some(0.2 + 0.05 * t.sin()),
            t_s: Some(t),
            latency_ms: Some(2.0 + (i % 7) as f64 * 0.1),
            vision_ms: Some(1.5),
            scenario: Some("approach".into()),
            distance_m: Some(range),
            boom: Some([30.0 - 0.1 * t, 0.2 * t.sin(), 0.5 * t / 10.0]),
            boom_cmd: Some([29.5 - 0.1 * t, 0.25 * t.sin(), 0.6 * t / 10.0]),
            contact: Some(false),
            queue_ms: Some(0.2),
            tanker_cmd_mps2: Some([0.05 * t.cos(), 0.0, 0.01]),
            frame_age_ms: None,
            occluded: 0,
            rms_px: Some(0.2),
            blobs: 7,
            ..FrameRecord::default()
        })
        .unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn draws_each_plot_that_has_data() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("telemetry.csv");
    std::fs::write(&csv, telemetry(true)).unwrap();
    let out = dir.path().join("report");
    let run = common::aar_hil().arg("report").arg(&csv).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    for name in ["pose_error.png", "distance.png", "boom.png", "marker_error.png", "latency.png"] {
        let bytes = std::fs::read(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{name} is not a PNG");
        assert!(bytes.len() > 10_000, "{name} is suspiciously small ({} bytes)", bytes.len());
    }
    if std::env::var_os("AAR_HIL_KEEP_REPORT").is_some() {
        let keep = common::fgfs::repo().join("target/report-sample");
        let _ = std::fs::create_dir_all(&keep);
        for e in std::fs::read_dir(&out).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, keep.join(p.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn replay_without_truth_skips_the_error_plots() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("telemetry.csv");
    std::fs::write(&csv, telemetry(false)).unwrap();
    let out = dir.path().join("report");
    let run = common::aar_hil().arg("report").arg(&csv).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success());
    assert!(!out.join("pose_error.png").exists());
    assert!(!out.join("marker_error.png").exists());
    assert!(out.join("distance.png").exists());
}

#[test]
fn a_bad_file_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("broken.csv");
    std::fs::write(&csv, "frame,status\n1,tracking,extra\n").unwrap();
    let run = common::aar_hil().arg("report").arg(&csv).output().unwrap();
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("broken.csv") && err.contains("line 2"), "{err}");
    let run = common::aar_hil().args(["report", "/nonexistent.csv"]).output().unwrap();
    assert_eq!(run.status.code(), Some(2));
}
