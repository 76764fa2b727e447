//! `aar-hil replay` of the rig's footage: frames of the camera that films
//! FlightGear's monitor, replayed through the camera's calibration and the
//! screen homography (`--screen-homography`, or `[camera.screen]` of
//! `--config`, or as the recording says the run measured them), measure the
//! pose in FlightGear's camera as `run` does; replayed as the camera's own
//! frames they do not.

use std::path::{Path, PathBuf};
use std::process::Command;

use aar_hil::emulator::render::PixelLayout;
use aar_hil::emulator::scene::StandOff;
use aar_hil::live::mcap_log::TelemetryMcap;
use aar_hil::report::filmed_panel::{self, RigCamera};
use aar_hil::report::scorecard::rough_prior;
use aar_hil::telemetry::chain_record::ChainRecord;
use aar_hil::vision::pose::rodrigues;
use aar_hil::vision::{MarkerLayout, Pipeline, VisionConfig};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The replay's rows: status and range `tz` (m, NaN when lost).
fn replay(args: &[&std::ffi::OsStr], csv: &Path) -> (String, Vec<(String, f64)>) {
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("replay")
        .args(args)
        .arg("--telemetry")
        .arg(csv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let text = std::fs::read_to_string(csv).unwrap();
    let rows = text
        .lines()
        .skip(1)
        .map(|l| {
            let r: Vec<&str> = l.split(',').collect();
            (r[2].to_string(), r[6].parse().unwrap_or(f64::NAN))
        })
        .collect();
    (stderr, rows)
}

#[test]
fn footage_of_the_rigs_monitor_replays_through_the_screen_homography() {
    // The emulated Manta of `aar-hil screen-camera` filming FlightGear's
    // full-screen view square-on from 1.0 m, demosaiced as the daemon does.
    let rig = RigCamera::load(&repo().join("config/emulator/screen-camera.toml")).unwrap();
    let n = 60;
    let pictures = filmed_panel::screen_pictures(n).unwrap();
    let panel = rig.shipped_panel("evenly lit", PixelLayout::Uniform);
    let (frames, chain) = rig.film(&pictures, &panel, StandOff::square_on(1.0)).unwrap();
    let prior = rough_prior(&frames[0].1, 1);

    let dir = tempfile::tempdir().unwrap();
    let lens = dir.path().join("lens.yml");
    rig.lens.save_opencv(&lens, None).unwrap();
    let homography = dir.path().join("screen.yml");
    chain.screen().unwrap().homography.save(&homography).unwrap();
    let mcap = dir.path().join("rig.mcap");
    // Recorded as `run --mcap` records the rig: the lens model with each
    // frame, the screen it films once.
    let recorded_chain = ChainRecord::of(chain.screen(), None);
    let mut log = TelemetryMcap::create(&mcap, &rig.lens, &recorded_chain, false).unwrap();
    for (f, _) in &frames {
        log.write_frame(f).unwrap();
    }
    log.finish().unwrap();

    // What the rig's daemon measures of the same frames.
    let mut live =
        Pipeline::with_chain(&VisionConfig::default(), chain.clone(), MarkerLayout::default(), Some(prior))
            .unwrap();
    let measured: Vec<(String, f64)> = frames
        .iter()
        .map(|(f, _)| {
            let m = live.process(f).unwrap();
            (m.status.as_str().to_string(), m.cam_from_rcv.map_or(f64::NAN, |p| p.translation.vector.z))
        })
        .collect();

    let (t, r) = (prior.translation.vector, rodrigues(&prior));
    let prior_arg = format!("--initial-pose={},{},{},{},{},{}", t.x, t.y, t.z, r.x, r.y, r.z);
    let (stderr, through_screen) = replay(
        &[
            mcap.as_os_str(),
            "--calibration".as_ref(),
            lens.as_os_str(),
            "--screen-homography".as_ref(),
            homography.as_os_str(),
            prior_arg.as_ref(),
        ],
        &dir.path().join("screen.csv"),
    );
    assert!(stderr.contains("FlightGear's screen"), "{stderr}");
    assert_eq!(through_screen.len(), n);
    for (i, (got, want)) in through_screen.iter().zip(&measured).enumerate() {
        assert_eq!(got.0, want.0, "frame {i}");
        assert!(
            (got.1.is_nan() && want.1.is_nan()) || (got.1 - want.1).abs() < 1e-5,
            "frame {i}: {} against {}",
            got.1,
            want.1
        );
    }
    let errors: Vec<f64> = through_screen
        .iter()
        .zip(&frames)
        .filter(|(r, _)| r.0 == "tracking")
        .map(|(r, (_, truth))| r.1 - truth.translation.vector.z)
        .collect();
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    assert!(errors.len() >= n - 5, "{} of {n} tracked", errors.len());
    assert!(rms < 0.03, "range RMS {:.1} mm through the screen", rms * 1e3);

    // No calibration given: the camera info the recording carries beside
    // each frame is the lens's, and measures the same.
    let (stderr, from_recording) = replay(
        &[mcap.as_os_str(), "--screen-homography".as_ref(), homography.as_os_str(), prior_arg.as_ref()],
        &dir.path().join("recorded-model.csv"),
    );
    assert!(stderr.contains("the camera model the recording carries"), "{stderr}");
    assert_eq!(from_recording.len(), n);
    for (i, (got, want)) in from_recording.iter().zip(&through_screen).enumerate() {
        assert_eq!(got.0, want.0, "frame {i}");
        assert!((got.1.is_nan() && want.1.is_nan()) || (got.1 - want.1).abs() < 1e-5, "frame {i}");
    }

    // Given nothing but the first pose: the recording's model and screen,
    // the same again.
    let (stderr, alone) = replay(&[mcap.as_os_str(), prior_arg.as_ref()], &dir.path().join("alone.csv"));
    assert!(stderr.contains("the recording's camera filmed FlightGear's screen"), "{stderr}");
    assert_eq!(alone.len(), n);
    for (i, (got, want)) in alone.iter().zip(&through_screen).enumerate() {
        assert_eq!(got.0, want.0, "frame {i}");
        assert!((got.1.is_nan() && want.1.is_nan()) || (got.1 - want.1).abs() < 1e-5, "frame {i}");
    }

    // The same footage as the camera's own frames: the monitor is a metre
    // away, so whatever is measured is not the receiver 9-31 m out.
    let (stderr, as_filmed) = replay(
        &[
            mcap.as_os_str(),
            "--calibration".as_ref(),
            lens.as_os_str(),
            "--no-screen".as_ref(),
            prior_arg.as_ref(),
        ],
        &dir.path().join("direct.csv"),
    );
    assert!(!stderr.contains("FlightGear's screen"), "{stderr}");
    let near_truth = as_filmed
        .iter()
        .zip(&frames)
        .filter(|(r, (_, truth))| r.0 == "tracking" && (r.1 - truth.translation.vector.z).abs() < 0.5)
        .count();
    println!(
        "through the screen: {} of {n} tracked, range RMS {:.1} mm; as the camera's own frames: {near_truth} \
         within 0.5 m of the range",
        errors.len(),
        rms * 1e3
    );
    assert!(near_truth < n / 4, "{near_truth} frames near the true range without the screen");

    // `--config` of the rig gives the defaults `run` takes: its [camera]
    // calibration and [camera.screen]; `--no-screen` leaves the screen out.
    let config = repo().join("config/hil.toml");
    let (stderr, _) =
        replay(&[mcap.as_os_str(), "--config".as_ref(), config.as_os_str()], &dir.path().join("config.csv"));
    assert!(stderr.contains("rig-screen-nominal.yml") && !stderr.contains("no calibration"), "{stderr}");
    assert!(!stderr.contains("the recording carries"), "{stderr}");
    let (stderr, _) = replay(
        &[mcap.as_os_str(), "--config".as_ref(), config.as_os_str(), "--no-screen".as_ref()],
        &dir.path().join("no-screen.csv"),
    );
    assert!(!stderr.contains("FlightGear's screen"), "{stderr}");
}
