//! `aar-hil replay` of an MCAP recording that says where the boom was in
//! each frame (`telemetry.mcap` of a run on FlightGear's view): the
//! pipeline is told the same on the same frames, so the replay measures
//! what the run did; `--no-recorded-boom` measures as if nothing hid the
//! LEDs.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use aar_hil::live::LiveImage;
use aar_hil::live::mcap_log::TelemetryMcap;
use aar_hil::report::mixtures::mixture;
use aar_hil::report::scorecard::{BoomTold, rough_prior};
use aar_hil::synthetic::camera::{SyntheticCamera, approach_poses};
use aar_hil::vision::occluder::Occluder;
use aar_hil::vision::pose::rodrigues;
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};

/// One replay row: status, range (m; NaN when lost) and blobs taken as cut.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    status: String,
    tz_m: f64,
    occluded: u32,
}

fn replay(mcap: &Path, calibration: &Path, prior: &str, csv: &Path, extra: &[&str]) -> (String, Vec<Row>) {
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("replay")
        .arg(mcap)
        .arg("--calibration")
        .arg(calibration)
        .arg(format!("--initial-pose={prior}"))
        .arg("--telemetry")
        .arg(csv)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name}"));
    let (status, tz, occluded) = (col("status"), col("tz"), col("occluded"));
    let rows = lines
        .map(|l| {
            let r: Vec<&str> = l.split(',').collect();
            Row {
                status: r[status].to_string(),
                tz_m: r[tz].parse().unwrap_or(f64::NAN),
                occluded: r[occluded].parse().unwrap(),
            }
        })
        .collect();
    (String::from_utf8_lossy(&out.stdout).into_owned(), rows)
}

#[test]
fn a_recording_that_says_where_the_boom_was_replays_as_it_was_measured() {
    // White LED cores in red halos that the nozzle cuts near contact, on
    // clouds (the corpus's mixture 1.11): the condition where telling the
    // pipeline of the boom matters most (`docs/vision.md`, "The boom's
    // shadow").
    let c = mixture(1, 11);
    let (seed, n) = (1, 120);
    let poses = approach_poses(n, 31.0, 9.0);
    let cam =
        SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), seed)
            .unwrap();
    let prior = rough_prior(&poses[0], seed);
    let told = BoomTold::Kinematics { error_m: 0.0 };

    let dir = tempfile::tempdir().unwrap();
    let calibration = dir.path().join("camera.yml");
    c.camera.save_opencv(&calibration, None).unwrap();
    let mcap = dir.path().join("telemetry.mcap");
    let mut log = TelemetryMcap::create(&mcap, &c.camera, &Default::default(), true).unwrap();
    // What the run measured, the pipeline told of the boom as the daemon tells it.
    let mut live =
        Pipeline::new(&VisionConfig::default(), &c.camera, MarkerLayout::default(), Some(prior)).unwrap();
    let mut measured = Vec::new();
    let mut told_frames = 0;
    for (i, p) in poses.iter().enumerate() {
        let frame = cam.render(i as u64, p).unwrap();
        let occluders: Vec<Occluder> = told.occluder(cam.boom(p), seed).into_iter().collect();
        live.set_occluders(&occluders);
        told_frames += usize::from(!occluders.is_empty());
        let m = live.process(&frame).unwrap();
        measured.push(Row {
            status: m.status.as_str().to_string(),
            tz_m: m.cam_from_rcv.map_or(f64::NAN, |q| q.translation.vector.z),
            occluded: m.occluded as u32,
        });
        log.write_image(&LiveImage {
            frame,
            status: m.status,
            markers: m.markers,
            rms_px: m.rms_px,
            detected_px: Vec::new(),
            reprojected_px: Vec::new(),
            roi: None,
            occluders,
        })
        .unwrap();
    }
    log.finish().unwrap();
    assert!(
        measured.iter().filter(|r| r.occluded > 0).count() >= 5,
        "the boom cut too few blobs: {measured:?}"
    );

    let t = prior.translation.vector;
    let r = rodrigues(&prior);
    let prior_arg = format!("{},{},{},{},{},{}", t.x, t.y, t.z, r.x, r.y, r.z);
    let (summary, told_rows) = replay(&mcap, &calibration, &prior_arg, &dir.path().join("told.csv"), &[]);
    let (_, untold_rows) =
        replay(&mcap, &calibration, &prior_arg, &dir.path().join("untold.csv"), &["--no-recorded-boom"]);

    // Every frame is told, and measures as it did in the run: the same
    // state, the same range to the CSV's micrometre, the same blobs taken
    // as cut.
    assert!(summary.contains(&format!("\"frames\":{n}")), "{summary}");
    assert!(summary.contains(&format!("\"told_boom\":{told_frames}")), "{summary}");
    assert_eq!(told_rows.len(), n);
    for (i, (got, want)) in told_rows.iter().zip(&measured).enumerate() {
        assert_eq!(got.status, want.status, "frame {i}");
        assert_eq!(got.occluded, want.occluded, "frame {i}");
        assert!(
            (got.tz_m.is_nan() && want.tz_m.is_nan()) || (got.tz_m - want.tz_m).abs() < 2e-6,
            "frame {i}: {} against {}",
            got.tz_m,
            want.tz_m
        );
    }
    // Untold, nothing is taken as cut, and the frames the boom cuts measure
    // otherwise.
    assert!(untold_rows.iter().all(|r| r.occluded == 0));
    let differ = told_rows.iter().zip(&untold_rows).filter(|(a, b)| (a.tz_m - b.tz_m).abs() > 1e-4).count();
    assert!(differ > 0, "telling the boom changed no frame");
    let tracked = told_rows.iter().filter(|r| r.status == TrackStatus::Tracking.as_str()).count();
    assert!(tracked >= n - 10, "{tracked} of {n} tracked");

    // What it is worth: the range error over the frames where the nozzle
    // is near the receptacle, told and untold.
    let rms = |rows: &[Row]| {
        let e: Vec<f64> = rows
            .iter()
            .zip(&poses)
            .filter(|(r, p)| r.tz_m.is_finite() && p.translation.vector.z < 14.0)
            .map(|(r, p)| r.tz_m - p.translation.vector.z)
            .collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt()
    };
    println!(
        "range RMS under 14 m told {:.1} mm, untold {:.1} mm; {differ} frames differ",
        rms(&told_rows) * 1e3,
        rms(&untold_rows) * 1e3
    );
}
