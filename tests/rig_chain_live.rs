//! The rig end to end with no hardware: FlightGear 2020.3 under Xvfb draws
//! the tanker camera's view; `aar-hil screen-camera` films that screen from
//! an oblique pose (23 degrees off the screen's normal, through a barrel
//! lens) as the rig's GigE Vision camera, over real GVCP/GVSP on 127.0.0.1;
//! the operator's procedure runs through that camera:
//!
//! 1. `calibrate --camera`: distinct views of a chessboard the camera is
//!    shown; the focal length must come out within 1 % of the emulator's lens;
//!    then `defect-map --camera` with the lens capped (`--scene dark`): the
//!    emulated sensor has 0.1 % of its photosites hot, and the map must
//!    hold every one of them;
//! 2. `show-pattern` on FlightGear's display and `calibrate-screen
//!    --camera`: the homography must put the screen's corners within 2 px of
//!    where the camera really sees them;
//! 3. `run --fg-view` on that camera with both files and the map: it must dock, track at
//!    least 90 % of the frames after the first lock, and measure every
//!    tracked range over the approach within 5 % of the range sent to
//!    FlightGear; its `telemetry.mcap`, replayed with none of those files
//!    (the model, screen and map it carries), must measure every frame it
//!    holds as the run did;
//! 4. the same run with the homography left out (`--no-screen`) must fail
//!    that range check.
//!
//! Figures are printed (`--no-capture`); with AAR_HIL_DOCS_DIR set, the
//! pictures of docs/rig-procedure.md are copied there.
//!
//! The test build can carry the chain (Cargo.toml's `[profile.dev.package]`
//! optimises the crate and its dependencies, and the vision searches the
//! predicted window before it computes the saliency map) on a 2-core
//! machine. It runs in real time: FlightGear's software renderer, the
//! emulator and the daemon share the two cores, so under nextest it has the
//! machine to itself and two retries, and a pass on a retry is reported as
//! FLAKY (.config/nextest.toml). The emulated camera sends each picture once
//! (it lowers its frame rate when rendering falls behind, rather than
//! sending a picture again as new) and a first lock must be confirmed over
//! three frames; what still fails a run is FlightGear's window freezing
//! under the load (docs/rig-procedure.md, "What it does not cover"). When
//! it fails, its working folder (calibrations, both runs' telemetry, the
//! debug images) is kept and its path printed.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Instant;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::screen::{self, ScreenHomography};
use aar_hil::camera::defects::DefectMap;
use aar_hil::synthetic::hot_sites::distinct_positions;
use aar_hil::telemetry::Table;
use common::fgfs::{Fgfs, repo};
use nalgebra::Point2;

/// A child process of this test, stopped (by its PID) when dropped.
struct Spawned {
    child: Child,
    stdout: Option<BufReader<ChildStdout>>,
}

impl Spawned {
    fn start(cmd: &mut Command) -> Self {
        let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap();
        let stdout = child.stdout.take().map(BufReader::new);
        Self { child, stdout }
    }

    /// The next line it prints (its ready line).
    fn line(&mut self) -> String {
        let mut l = String::new();
        self.stdout.as_mut().unwrap().read_line(&mut l).unwrap();
        assert!(!l.is_empty(), "the process ended before it was ready");
        l
    }
}

impl Spawned {
    /// Stops it (SIGTERM) and returns what it printed since its ready line
    /// (the emulator's closing line: frames rendered, render time).
    fn finish(mut self) -> String {
        let _ = Command::new("kill").arg(self.child.id().to_string()).status();
        let mut rest = String::new();
        if let Some(out) = self.stdout.as_mut() {
            let _ = std::io::Read::read_to_string(out, &mut rest);
        }
        rest
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        let _ = Command::new("kill").arg(self.child.id().to_string()).status();
        let _ = self.child.wait();
    }
}

/// Hot photosites of the emulated sensor: 0.1 % of its 1292x964 sites.
const HOT_SITES: u32 = 1245;

fn screen_camera(settings: &Path, args: &[&str]) -> Spawned {
    let mut cmd = common::aar_hil();
    cmd.current_dir(repo()).args(["-q", "screen-camera", "--config"]).arg(settings).args(args);
    let mut s = Spawned::start(&mut cmd);
    let ready = s.line();
    assert!(ready.contains("\"serving\":\"127.0.0.1\"") && ready.contains("\"width\":1292"), "{ready}");
    s
}

fn run_ok(cmd: &mut Command, what: &str) -> String {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{what} failed ({}):\n{stderr}", out.status);
    String::from_utf8_lossy(&out.stdout).into_owned() + &stderr
}

fn json_number(line: &str, key: &str) -> f64 {
    let at = line.find(&format!("\"{key}\":")).unwrap_or_else(|| panic!("{key} missing in {line}"));
    let rest = &line[at + key.len() + 3..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim_matches('"').parse().unwrap_or_else(|_| panic!("{key} in {line}"))
}

/// What one `run` showed.
#[derive(Debug)]
struct RunFigures {
    frames: f64,
    sim_s: f64,
    first_lock: Option<usize>,
    tracked_share: f64,
    /// (error %, range m) of every tracked frame over the approach.
    range_err: Vec<(f64, f64)>,
    docked: bool,
    latency_p50: f64,
    latency_p99: f64,
    /// Medians over the frames: time in the vision, and waiting for it.
    vision_ms_p50: f64,
    queue_ms_p50: f64,
    /// The pictures' age at arrival (the emulator stamps each frame with
    /// its screen's capture time): median and 99th percentile, ms.
    frame_age_ms: (f64, f64),
    /// Frames the daemon found FlightGear's picture still on (not flown on).
    frames_still: f64,
    /// Before the first lock (all frames without one): the median of the
    /// LED candidates found, the most LEDs an acquisition matched and the
    /// smallest residual it reached, px: why there was no lock.
    before_lock: (f64, f64, f64),
    summary: String,
}

impl RunFigures {
    fn passes_range_check(&self) -> bool {
        self.tracked_share >= 0.90
            && self.range_err.len() >= 30
            && self.range_err.iter().all(|e| e.0.abs() <= 5.0)
    }

    fn describe(&self) -> String {
        let worst = self.range_err.iter().fold(0.0f64, |a, e| a.max(e.0.abs()));
        let mean = self.range_err.iter().map(|e| e.0).sum::<f64>() / self.range_err.len().max(1) as f64;
        let (near, far) =
            self.range_err.iter().fold((f64::INFINITY, 0.0f64), |(a, b), e| (a.min(e.1), b.max(e.1)));
        format!(
            "{} frames in {:.1} s ({:.1} frames/s); first lock at {:?}; tracked {:.1} % after lock; approach {far:.2} to {near:.2} m: \
             range error mean {mean:+.2} %, worst {worst:.2} % over {} frames; latency p50 {} ms p99 {} ms; \
             vision p50 {:.1} ms, queue p50 {:.1} ms; picture age at arrival p50 {:.1} ms p99 {:.1} ms; \
             frames on a still picture {}; docked {}; before the lock: blobs p50 {}, most LEDs matched {}, least residual {:.2} px",
            self.frames,
            self.sim_s,
            self.frames / self.sim_s,
            self.first_lock,
            self.tracked_share * 100.0,
            self.range_err.len(),
            self.latency_p50,
            self.latency_p99,
            self.vision_ms_p50,
            self.queue_ms_p50,
            self.frame_age_ms.0,
            self.frame_age_ms.1,
            self.frames_still,
            self.docked,
            self.before_lock.0,
            self.before_lock.1,
            self.before_lock.2
        )
    }
}

fn run_rig(fg: &Fgfs, config: &Path, out: &Path, duration_s: &str, extra: &[&str]) -> RunFigures {
    let stdout = run_ok(
        common::aar_hil()
            .current_dir(repo())
            .args(["run", "--config"])
            .arg(config)
            .args(["--fg-view", "--fg-telnet", &format!("127.0.0.1:{}", fg.telnet)])
            .args(["--fg-addr", &format!("127.0.0.1:{}", fg.mp_in), "--duration", duration_s])
            .args(extra)
            .arg("--out")
            .arg(out),
        "run",
    );
    let summary = stdout.lines().rfind(|l| l.starts_with("{\"final_state\"")).unwrap_or_default().to_string();
    let text = std::fs::read_to_string(out.join("telemetry.csv")).unwrap();
    let table = Table::parse(&text).unwrap();
    let status = table.texts("status");
    let scenario = table.texts("scenario");
    let col = |c: &str| table.numbers(c);
    let (tx, ty, tz) = (col("tx"), col("ty"), col("tz"));
    let (gx, gy, gz) = (col("true_tx"), col("true_ty"), col("true_tz"));
    let norm = |x: Option<f64>, y: Option<f64>, z: Option<f64>| Some((x? * x? + y? * y? + z? * z?).sqrt());
    let first_lock = status.iter().position(|s| *s == "tracking");
    let (mut tracked_share, mut range_err) = (0.0, Vec::new());
    if let Some(first) = first_lock {
        let after = &status[first..];
        tracked_share = after.iter().filter(|s| **s == "tracking").count() as f64 / after.len() as f64;
        for i in first..table.len() {
            let approach = matches!(scenario[i], "stationkeeping" | "boom_release" | "docking");
            if status[i] != "tracking" || !approach {
                continue;
            }
            let measured = norm(tx[i], ty[i], tz[i]).unwrap();
            let sent = norm(gx[i], gy[i], gz[i]).unwrap_or_else(|| panic!("row {i}: no true pose"));
            range_err.push(((measured - sent) / sent * 100.0, sent));
        }
    }
    let until = first_lock.unwrap_or(table.len());
    let before = |c: &str| col(c).into_iter().take(until).collect::<Vec<_>>();
    let before_lock = (
        median(before("blobs")),
        before("acquire_leds").into_iter().flatten().fold(f64::NAN, f64::max),
        before("acquire_rms_px").into_iter().flatten().fold(f64::NAN, f64::min),
    );
    RunFigures {
        frames: json_number(&summary, "frames"),
        sim_s: json_number(&summary, "sim_time_s"),
        first_lock,
        tracked_share,
        range_err,
        docked: summary.contains("\"docked\":true"),
        latency_p50: json_number(&summary, "latency_ms_p50"),
        latency_p99: json_number(&summary, "latency_ms_p99"),
        vision_ms_p50: median(col("vision_ms")),
        queue_ms_p50: median(col("queue_ms")),
        frame_age_ms: (quantile(col("frame_age_ms"), 0.5), quantile(col("frame_age_ms"), 0.99)),
        frames_still: json_number(&summary, "frames_still"),
        before_lock,
        summary,
    }
}

/// A replay of a run's `telemetry.mcap` given nothing of the lab's files:
/// the vision settings and LEDs of `config/fg-loop.toml` (which has no
/// `[camera]`), so the camera model, screen and defect map come from the
/// recording, against the run's own rows paired by the camera's stamp.
struct Replayed {
    /// Rows of the run, and of them those the replay has.
    run_rows: usize,
    paired: usize,
    /// Paired rows with the same status and range (to 2 µm).
    same: usize,
    stderr: String,
}

fn replay_recording(out: &Path) -> Replayed {
    let started = Instant::now();
    let output = common::aar_hil()
        .arg("replay")
        .arg(out.join("telemetry.mcap"))
        .arg("--config")
        .arg(repo().join("config/fg-loop.toml"))
        .arg("--telemetry")
        .arg(out.join("replay.csv"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "replay of the rig's recording:\n{stderr}");
    let rows = |name: &str| -> std::collections::HashMap<String, (String, f64)> {
        let table = Table::parse(&std::fs::read_to_string(out.join(name)).unwrap()).unwrap();
        let (stamp, status, tz) = (table.texts("stamp_ns"), table.texts("status"), table.numbers("tz"));
        (0..table.len())
            .map(|i| (stamp[i].to_string(), (status[i].to_string(), tz[i].unwrap_or(f64::NAN))))
            .collect()
    };
    let (run, replay) = (rows("telemetry.csv"), rows("replay.csv"));
    let same = |a: &(String, f64), b: &(String, f64)| {
        a.0 == b.0 && ((a.1.is_nan() && b.1.is_nan()) || (a.1 - b.1).abs() < 2e-6)
    };
    let paired: Vec<_> = run.iter().filter_map(|(k, r)| replay.get(k).map(|p| (r, p))).collect();
    let r = Replayed {
        run_rows: run.len(),
        paired: paired.len(),
        same: paired.iter().filter(|(r, p)| same(r, p)).count(),
        stderr,
    };
    eprintln!(
        "   replay of its telemetry.mcap alone ({:.1} s): {} of {} rows paired by stamp, {} measured as the run did",
        started.elapsed().as_secs_f64(),
        r.paired,
        r.run_rows,
        r.same
    );
    r
}

impl Replayed {
    /// `summary`: the run's summary line.
    fn check(&self, summary: &str) {
        assert!(
            self.stderr.contains("the recording's camera filmed FlightGear's screen")
                && self.stderr.contains("the one the recording was measured with")
                && self.stderr.contains("the camera model the recording carries"),
            "the replay did not take the recording's chain:\n{}",
            self.stderr
        );
        assert!(self.paired * 10 >= self.run_rows * 9, "{} of {} rows paired", self.paired, self.run_rows);
        // A frame missing from the recording (the writer behind) leaves the
        // replay's tracker in another state from there on.
        if json_number(summary, "images_dropped") == 0.0 {
            assert_eq!(self.same, self.paired, "rows the replay measured otherwise than the run");
        }
    }
}

fn median(v: Vec<Option<f64>>) -> f64 {
    quantile(v, 0.5)
}

fn quantile(v: Vec<Option<f64>>, q: f64) -> f64 {
    let mut v: Vec<f64> = v.into_iter().flatten().collect();
    v.sort_by(f64::total_cmp);
    let i = ((v.len() as f64 - 1.0) * q).round();
    v.get(i.max(0.0) as usize).copied().unwrap_or(f64::NAN)
}

fn copy_doc(from: &Path, name: &str) {
    if let Ok(docs) = std::env::var("AAR_HIL_DOCS_DIR") {
        let to = Path::new(&docs).join(name);
        std::fs::copy(from, &to).unwrap_or_else(|e| panic!("{}: {e}", from.display()));
        eprintln!("wrote {}", to.display());
    }
}

/// The pattern frame with the detected inner corners drawn (for the docs).
fn draw_corners(frame: &Path, out: &Path) {
    use aar_hil::calibration::chessboard::{self, Board, BoardSize, SubPixWindow};
    use opencv::prelude::*;
    let mut img =
        opencv::imgcodecs::imread(frame.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    let mut grey = opencv::core::Mat::default();
    opencv::imgproc::cvt_color_def(&img, &mut grey, opencv::imgproc::COLOR_BGR2GRAY).unwrap();
    let board = Board::new(BoardSize { cols: 9, rows: 6 }, 1.0);
    let det = chessboard::detect(&grey, &board, SubPixWindow::Adaptive).unwrap();
    opencv::calib3d::draw_chessboard_corners(&mut img, board.pattern_size(), &det.corners, det.found)
        .unwrap();
    assert!(!img.empty());
    opencv::imgcodecs::imwrite_def(out.to_str().unwrap(), &img).unwrap();
}

#[test]
fn the_rig_docks_through_an_emulated_camera_filming_flightgear() {
    // The emulator's lock here; FlightGear's test lock is taken by
    // `Fgfs::start` (tests/common/fgfs.rs). No other test takes both.
    let _gige = common::emulator::lock_emulator();
    let t0 = Instant::now();
    let dir = common::KeptOnFailure::temp();
    let d = |n: &str| -> PathBuf { dir.path().join(n) };
    let camera_yml = d("camera.yml");
    let screen_yml = d("screen.yml");
    let settings = common::emulator::screen_camera_settings(
        dir.path(),
        "# hot_sites = 0",
        &format!("\nhot_sites = {HOT_SITES}"),
    );

    // 1. The intrinsic calibration from the camera, while FlightGear starts.
    let board_camera = screen_camera(
        &settings,
        &["--scene", "chessboard", "--duration", "90", "--write-truth", d("truth").to_str().unwrap()],
    );
    let calibrate = common::aar_hil()
        .current_dir(repo())
        .args([
            "-q",
            "calibrate",
            "--camera",
            "127.0.0.1",
            "--board",
            "9x6",
            "--square",
            "0.02",
            "--views",
            "16",
            "--timeout",
            "60",
        ])
        .arg("--out")
        .arg(&camera_yml)
        .arg("--views-dir")
        .arg(d("views"))
        .arg("--debug-dir")
        .arg(d("corners"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let fg = Fgfs::start_with_aircraft(700, 540);
    let out = calibrate.wait_with_output().unwrap();
    assert!(out.status.success(), "calibrate --camera failed:\n{}", String::from_utf8_lossy(&out.stderr));
    drop(board_camera);
    let truth = CameraModel::load(d("truth").join("lens.yml")).unwrap();
    let cal = CameraModel::load(&camera_yml).unwrap();
    let fx_err = (cal.fx - truth.fx) / truth.fx * 100.0;
    let fy_err = (cal.fy - truth.fy) / truth.fy * 100.0;
    eprintln!(
        "1. intrinsics over GigE: fx {:.2} fy {:.2} against {:.2} ({fx_err:+.3} %, {fy_err:+.3} %) at {:.0} s",
        cal.fx,
        cal.fy,
        truth.fx,
        t0.elapsed().as_secs_f64()
    );
    assert!(fx_err.abs() < 1.0 && fy_err.abs() < 1.0, "focal length off by {fx_err:.3} % / {fy_err:.3} %");

    // The sensor's hot photosites, the lens capped, at the run's exposure.
    let dark = screen_camera(&settings, &["--scene", "dark", "--duration", "30"]);
    let line = run_ok(
        common::aar_hil()
            .current_dir(repo())
            .args(["-q", "defect-map", "--camera", "127.0.0.1", "--frames", "20", "--out"])
            .arg(d("defects.toml")),
        "defect-map --camera",
    );
    drop(dark);
    let planted = distinct_positions(1292, 964, HOT_SITES);
    let map = DefectMap::load(&d("defects.toml")).unwrap();
    let found: Vec<(u32, u32)> = map.sites.iter().map(|s| (s.x, s.y)).collect();
    eprintln!("   hot photosites: {} found of {} ({})", found.len(), planted.len(), line.trim());
    assert_eq!(found, planted, "the defect map against the emulator's hot sites");

    // 2. The screen homography: the pattern full screen on FlightGear's display.
    let mut pattern =
        Spawned::start(common::aar_hil().args(["show-pattern", "--display", &fg.display, "--board", "9x6"]));
    let shown = pattern.line();
    assert!(shown.contains("\"showing\":\"700x540\""), "{shown}");
    let screen_truth = d("screen-truth");
    let screen_cam = screen_camera(
        &settings,
        &["--display", &fg.display, "--write-truth", screen_truth.to_str().unwrap()],
    );
    run_ok(
        common::aar_hil()
            .args([
                "-q",
                "calibrate-screen",
                "--camera",
                "127.0.0.1",
                "--screen",
                "700x540",
                "--board",
                "9x6",
                "--frames",
                "3",
            ])
            .arg("--model")
            .arg(&camera_yml)
            .arg("--out")
            .arg(&screen_yml)
            .arg("--views-dir")
            .arg(d("pattern")),
        "calibrate-screen --camera",
    );
    drop(pattern);
    let measured = ScreenHomography::load(&screen_yml).unwrap();
    let true_h = ScreenHomography::load(&screen_truth.join("screen.yml")).unwrap();
    let mut worst = 0.0f64;
    for &(x, y) in &[(0.0, 0.0), (699.0, 0.0), (0.0, 539.0), (699.0, 539.0)] {
        let p = Point2::new(x, y);
        let seen = screen::camera_raw_from_screen_px(&measured, &cal, p);
        let really = screen::camera_raw_from_screen_px(&true_h, &truth, p);
        worst = worst.max((seen - really).norm());
    }
    eprintln!(
        "2. screen homography over GigE: corners within {worst:.3} px (fit RMS {:.3} px) at {:.0} s",
        measured.rms_px,
        t0.elapsed().as_secs_f64()
    );
    assert!(worst < 2.0, "screen corners off by up to {worst:.3} px");

    // 3. The rig on that camera, with both calibrations.
    let mut config = std::fs::read_to_string(repo().join("config/fg-loop.toml")).unwrap();
    // Packet to camera frame: FlightGear's 0.12 s (tests/fg_scene_live.rs)
    // plus the camera's grab, exposure and transfer [assumption: 0.05 s].
    assert!(config.contains("latency_s = 0.12"));
    config = config.replace("latency_s = 0.12", "latency_s = 0.17");
    config.push_str(
        "\n[camera]\nsource = \"aravis\"\ncalibration = \"camera.yml\"\ndefect_map = \"defects.toml\"\n\n[camera.screen]\nhomography = \"screen.yml\"\n\
         field_of_view_deg = 41.0\nsize_px = [700, 540]\n\n[camera.aravis]\naddress = \"127.0.0.1\"\npixel_format = \"BayerRG8\"\n\
         exposure_us = 8000.0\nframe_rate_hz = 30.0\npacket_size_bytes = 8192\n",
    );
    let config_path = d("rig.toml");
    std::fs::write(&config_path, config).unwrap();
    // The files the config names are relative to its folder: fg-loop.toml's
    // markers file is linked beside the copy (the calibrations are there).
    std::os::unix::fs::symlink(repo().join("config/markers.csv"), d("markers.csv")).unwrap();
    let out = d("run");
    let debug = d("debug");
    let with_h = run_rig(
        &fg,
        &config_path,
        &out,
        "30",
        &["--debug-dir", debug.to_str().unwrap(), "--debug-every", "75", "--debug-frames", "10", "--mcap"],
    );
    eprintln!("3. through the camera with H: {}\n   {}", with_h.describe(), with_h.summary);
    let replayed = replay_recording(&out);

    // 4. The same without the homography.
    let without = run_rig(&fg, &config_path, &d("run-no-h"), "15", &["--no-screen"]);
    eprintln!("4. through the camera without H: {}", without.describe());
    let served = screen_cam.child.id();
    eprintln!("   the screen camera: {}", screen_cam.finish().trim());
    drop(fg);
    eprintln!("whole test {:.0} s (screen camera pid {served})", t0.elapsed().as_secs_f64());

    copy_doc(&d("pattern").join("frame-000.png"), "rig-pattern-seen.png");
    draw_corners(&d("pattern").join("frame-000.png"), &d("pattern-corners.png"));
    copy_doc(&d("pattern-corners.png"), "rig-pattern-corners.png");
    copy_doc(&d("corners").join("view-003.png"), "rig-chessboard-corners.png");
    // Debug images are named by the camera's frame number: the third one
    // taken (about 5 s in, tracking) shows the saliency, LEDs and overlay;
    // the last (about 24 s in, at or near contact) the docking.
    let mut stems: Vec<String> = std::fs::read_dir(&debug)
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str()?.strip_suffix("_overlay.png").map(String::from))
                .collect()
        })
        .unwrap_or_default();
    stems.sort();
    if let (Some(early), Some(last)) = (stems.get(2), stems.last()) {
        for (file, name) in [
            (format!("{early}_saliency.png"), "rig-saliency.png"),
            (format!("{early}_mask.png"), "rig-leds.png"),
            (format!("{early}_overlay.png"), "rig-overlay.png"),
            (format!("{last}_overlay.png"), "rig-docking.png"),
        ] {
            copy_doc(&debug.join(file), name);
        }
    }

    assert!(with_h.first_lock.is_some(), "never locked through the camera: {}", with_h.describe());
    // A FlightGear that stops drawing under the chain's load leaves a still
    // picture, which the daemon finds and does not fly on
    // (docs/rig-procedure.md, "A still picture"): its frames are not
    // tracked ones. A short freeze the loop rides out passes; a long one
    // fails here, and the count says why.
    assert!(
        with_h.tracked_share >= 0.90,
        "tracked only {:.1} % after lock ({} frames on a still picture: FlightGear's window froze)",
        with_h.tracked_share * 100.0,
        with_h.frames_still
    );
    assert!(with_h.range_err.len() >= 30, "only {} tracked frames over the approach", with_h.range_err.len());
    let bad: Vec<_> = with_h.range_err.iter().filter(|e| e.0.abs() > 5.0).collect();
    assert!(bad.is_empty(), "range errors beyond 5 % (error %, range m): {bad:.2?}");
    assert!(with_h.docked, "did not dock: {}", with_h.summary);
    replayed.check(&with_h.summary);
    assert!(
        !without.passes_range_check(),
        "without the homography the range check passed: {}",
        without.describe()
    );
}
