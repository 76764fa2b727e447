//! The whole hardware-in-the-loop chain on one machine, with no camera:
//! `aar-hil sim --camera flightgear` against a real FlightGear 2020.3 under
//! Xvfb. The daemon sends the formation as MP packets and puts FlightGear's
//! view at the tanker camera; FlightGear draws the receiver with its LEDs;
//! the daemon reads FlightGear's window as its camera, measures the pose
//! with the vision, controls on that measurement, and moves the scene again.
//!
//! What it asserts, from the daemon's own telemetry: the loop ran at least
//! 20 s of the scenario; after the first lock the vision tracked at least
//! 90 % of the frames; over the approach (stationkeeping, boom release,
//! docking) every measured range is within 5 % of the range the daemon sent
//! FlightGear (the true pose of the world a frame shows, taken
//! `[flightgear.window] latency_s` before it arrived); the scenario reached
//! boom release; after it, blobs were taken as cut by the boom the daemon
//! tells the vision of; no frame was taken as on a still picture; and
//! `aar-hil replay` of the run's `telemetry.mcap`, told of the boom as the
//! recording says, measures every frame as the run did (when the recording
//! lost no frame), and untold takes no blob as cut. Only the processes this
//! test started are stopped.
//!
//! Figures are printed (`--no-capture` shows them).

mod common;

use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use aar_hil::config::Config;
use aar_hil::geometry::Geodetic;
use aar_hil::telemetry::Table;
use common::fgfs::{Fgfs, Telnet, repo};

/// What FlightGear itself showed at one moment of the run, read from its
/// property server: the basis for telling a wrong measurement from a wrong
/// picture when the test fails.
struct Shown {
    wall_s: f64,
    /// Distance from the own aircraft (`/position`, where the daemon puts
    /// the camera) to the receiver model's origin as FlightGear places it
    /// (after its MP lag handling), m.
    range_m: Option<f64>,
    /// The same from the eye FlightGear renders from
    /// (`/sim/current-view/viewer-{x,y,z}-m`, ECEF), m: differs from
    /// `range_m` only if the view is not at the own aircraft.
    eye_range_m: Option<f64>,
    /// Distance between the tanker and the receiver MP models' origins, m:
    /// where FlightGear put the formation, whatever the eye.
    formation_m: Option<f64>,
    /// How many MP entries FlightGear lists (2: the tanker and the receiver).
    mp_entries: usize,
    fov_deg: String,
    frame_rate: String,
}

/// Samples what FlightGear shows every 250 ms until `stop`.
fn watch(mut fg: Telnet, callsigns: [String; 2], t0: Instant, stop: &AtomicBool) -> Vec<Shown> {
    let mut shown = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        // Listed afresh each time: FlightGear renumbers entries that come and go.
        let entries: Vec<(String, String)> = (0..6)
            .map(|i| format!("/ai/models/multiplayer[{i}]"))
            .map(|r| (fg.get(&format!("{r}/callsign")), r))
            .filter(|(c, _)| !c.is_empty())
            .collect();
        let root = |c: &str| entries.iter().find(|(n, _)| n == c).map(|(_, r)| r.clone());
        let (tanker, receiver) = (root(&callsigns[0]), root(&callsigns[1]));
        let own = fg.geodetic("");
        let tanker = tanker.and_then(|r| fg.geodetic(&r));
        let receiver = receiver.and_then(|r| fg.geodetic(&r));
        let mut v = |p: &str| fg.get(&format!("/sim/current-view/viewer-{p}-m")).parse::<f64>().ok();
        let eye = (|| Some(nalgebra::Vector3::new(v("x")?, v("y")?, v("z")?)))();
        let dist = |a: Option<Geodetic>, b: Option<Geodetic>| {
            a.zip(b).map(|(a, b)| (a.to_ecef() - b.to_ecef()).norm())
        };
        shown.push(Shown {
            wall_s: t0.elapsed().as_secs_f64(),
            range_m: dist(own, receiver),
            eye_range_m: eye.zip(receiver).map(|(e, r)| (e - r.to_ecef()).norm()),
            formation_m: dist(tanker, receiver),
            mp_entries: entries.len(),
            fov_deg: fg.get("/sim/current-view/field-of-view"),
            frame_rate: fg.get("/sim/frame-rate"),
        });
        std::thread::sleep(Duration::from_millis(250));
    }
    shown
}

fn json_number(line: &str, key: &str) -> f64 {
    let at = line.find(&format!("\"{key}\":")).unwrap_or_else(|| panic!("{key} missing in {line}"));
    let rest = &line[at + key.len() + 3..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim_matches('"').parse().unwrap_or_else(|_| panic!("{key} in {line}"))
}

/// A CSV's rows by their `stamp_ns` (the camera's timestamp, which the run's
/// telemetry and a replay of its recording both carry): the range `tz` (m,
/// NaN when lost) and the blobs taken as cut.
fn rows_by_stamp(path: &std::path::Path) -> std::collections::HashMap<String, (f64, u32)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name}"));
    let (stamp, tz, occluded) = (col("stamp_ns"), col("tz"), col("occluded"));
    lines
        .map(|l| {
            let r: Vec<&str> = l.split(',').collect();
            (r[stamp].to_string(), (r[tz].parse().unwrap_or(f64::NAN), r[occluded].parse().unwrap_or(0)))
        })
        .collect()
}

/// The run's `telemetry.mcap` keeps what the vision was told of the boom in
/// each frame; `aar-hil replay` tells the pipeline the same, so a replay
/// of a complete recording measures every frame as the run did.
fn replay_measures_as_the_run_did(out: &std::path::Path, summary: &str) {
    let replay = |csv: &str, extra: &[&str]| {
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_aar-hil"))
            .arg("replay")
            .arg(out.join("telemetry.mcap"))
            .arg("--config")
            .arg(repo().join("config/fg-loop.toml"))
            .arg("--telemetry")
            .arg(out.join(csv))
            .args(extra)
            .output()
            .unwrap();
        assert!(run.status.success(), "replay: {}", String::from_utf8_lossy(&run.stderr));
        rows_by_stamp(&out.join(csv))
    };
    let live = rows_by_stamp(&out.join("telemetry.csv"));
    let (told, untold) = (replay("told.csv", &[]), replay("untold.csv", &["--no-recorded-boom"]));
    let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || (a - b).abs() < 2e-6;
    let (mut paired, mut same_told, mut same_untold, mut cut_live, mut cut_told) = (0, 0, 0, 0, 0);
    for (stamp, &(tz, cut)) in &live {
        let (Some(&(told_tz, told_cut)), Some(&(untold_tz, _))) = (told.get(stamp), untold.get(stamp)) else {
            continue;
        };
        paired += 1;
        same_told += usize::from(same(tz, told_tz) && cut == told_cut);
        same_untold += usize::from(same(tz, untold_tz));
        cut_live += usize::from(cut > 0);
        cut_told += usize::from(told_cut > 0);
    }
    assert!(untold.values().all(|&(_, cut)| cut == 0), "untold, blobs were taken as cut");
    eprintln!(
        "replay of telemetry.mcap: {paired} frames paired with the run's by stamp; told of the boom \
         {same_told} measured as the run did, untold {same_untold}; frames with blobs taken as cut: \
         run {cut_live}, replay {cut_told}"
    );
    assert!(paired * 10 >= live.len() * 9, "{paired} of {} rows paired", live.len());
    assert!(cut_told > 0, "the replay was not told of the boom");
    // A frame missing from the recording (dropped on a busy disk) leaves the
    // replay's tracker in another state from there on.
    if json_number(summary, "images_dropped") == 0.0 {
        assert_eq!(same_told, paired, "frames the replay measured otherwise than the run");
    }
}

#[test]
fn the_loop_closes_through_flightgears_window() {
    let fg = Fgfs::start_with_aircraft(700, 540);
    let out_dir = tempfile::tempdir().unwrap();
    let debug_dir = out_dir.path().join("debug");
    let t0 = Instant::now();
    // 30 s: the scenario docks at about 21 s on this config; --duration keeps
    // the run at least 20 s long whatever happens.
    let child = fg
        .sim_on_window("config/fg-loop.toml", "30")
        .arg("--out")
        .arg(out_dir.path())
        .arg("--debug-dir")
        .arg(&debug_dir)
        .args(["--debug-every", "60", "--debug-frames", "8", "--no-report", "--mcap"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let fg_cfg = Config::load(&repo().join("config/fg-loop.toml")).unwrap().flightgear;
        let callsigns = [fg_cfg.tanker.callsign, fg_cfg.receiver.callsign];
        let (telnet, stop) = (fg.telnet(), Arc::clone(&stop));
        std::thread::spawn(move || watch(telnet, callsigns, t0, &stop))
    };
    let run = child.wait_with_output().unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    // A FlightGear that stops answering ends the watcher, not the test.
    let shown = watcher.join().unwrap_or_default();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "sim failed ({}):\n{stderr}", run.status);
    let summary = stdout.lines().last().unwrap_or_default().to_string();
    eprintln!("{summary}");
    for l in stderr.lines().filter(|l| l.contains("transition") || l.contains("docked")) {
        eprintln!("{l}");
    }

    let text = std::fs::read_to_string(out_dir.path().join("telemetry.csv")).unwrap();
    let table = Table::parse(&text).unwrap();
    let status = table.texts("status");
    let scenario = table.texts("scenario");
    let t_s = table.numbers("t_s");
    let col = |c: &str| table.numbers(c);
    let (tx, ty, tz) = (col("tx"), col("ty"), col("tz"));
    let (gx, gy, gz) = (col("true_tx"), col("true_ty"), col("true_tz"));
    let norm = |x: Option<f64>, y: Option<f64>, z: Option<f64>| Some((x? * x? + y? * y? + z? * z?).sqrt());

    let sim_s = json_number(&summary, "sim_time_s");
    let frames = json_number(&summary, "frames");
    assert!(sim_s >= 20.0, "the loop ran only {sim_s} s");
    let first_lock =
        status.iter().position(|s| *s == "tracking").unwrap_or_else(|| panic!("never locked:\n{stderr}"));
    let after = &status[first_lock..];
    let tracked = after.iter().filter(|s| **s == "tracking").count();
    let tracked_share = tracked as f64 / after.len() as f64;

    let mut range_err_pct = Vec::new();
    for i in first_lock..table.len() {
        let approach = matches!(scenario[i], "stationkeeping" | "boom_release" | "docking");
        if status[i] != "tracking" || !approach {
            continue;
        }
        let measured = norm(tx[i], ty[i], tz[i]).unwrap();
        let sent = norm(gx[i], gy[i], gz[i]).unwrap_or_else(|| panic!("row {i}: no true pose"));
        range_err_pct.push(((measured - sent) / sent * 100.0, sent, t_s[i].unwrap_or(f64::NAN)));
    }
    let worst = range_err_pct.iter().fold(0.0f64, |a, e| a.max(e.0.abs()));
    let mean = range_err_pct.iter().map(|e| e.0).sum::<f64>() / range_err_pct.len().max(1) as f64;
    let ranges = range_err_pct.iter().map(|e| e.1);
    let (near, far) = ranges.fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r), b.max(r)));
    eprintln!(
        "through FlightGear's window: {frames} frames in {sim_s:.1} s ({:.1} frames/s), wall {wall_s:.1} s; \
         first lock at frame {first_lock} (t {:.2} s); tracked {tracked}/{} after lock ({:.1} %); \
         approach range {far:.2} to {near:.2} m: error mean {mean:+.2} %, worst {worst:.2} % over {} frames; \
         latency p50 {} ms p99 {} ms",
        frames / sim_s,
        t_s[first_lock].unwrap_or(f64::NAN),
        after.len(),
        tracked_share * 100.0,
        range_err_pct.len(),
        json_number(&summary, "latency_ms_p50"),
        json_number(&summary, "latency_ms_p99"),
    );
    // One line a second: the daemon's status and ranges beside what
    // FlightGear showed then (nextest prints it when the test fails).
    eprintln!(
        "t s | status | LEDs | measured m | sent m | FlightGear about then (wall s since launch): \
         own aircraft and eye to receiver model origin m, tanker to receiver m, MP entries, fov deg, frames/s"
    );
    for second in 0..sim_s as usize {
        let Some(i) = t_s.iter().position(|t| t.is_some_and(|t| t >= second as f64)) else { break };
        let range = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.2}"));
        let fg_line = shown
            .iter()
            .min_by(|a, b| (a.wall_s - second as f64).abs().total_cmp(&(b.wall_s - second as f64).abs()));
        eprintln!(
            "{second:>3} | {} | {} | {} | {} | {}",
            status[i],
            table.numbers("markers")[i].unwrap_or(0.0),
            range(norm(tx[i], ty[i], tz[i])),
            range(norm(gx[i], gy[i], gz[i])),
            fg_line.map_or("-".to_string(), |f| format!(
                "{}, {}, {}, {}, {}, {}",
                range(f.range_m),
                range(f.eye_range_m),
                range(f.formation_m),
                f.mp_entries,
                f.fov_deg,
                f.frame_rate
            )),
        );
    }
    // The watch for a frozen FlightGear must not take a moving picture as
    // still (tests/fg_still_picture_live.rs stops FlightGear to see it find one).
    let still = json_number(&summary, "frames_still");
    assert!(still == 0.0, "{still} frames taken as on a still picture: {summary}");
    assert!(tracked_share >= 0.90, "tracked only {:.1} % of frames after lock", tracked_share * 100.0);
    assert!(range_err_pct.len() >= 30, "only {} measured frames over the approach", range_err_pct.len());
    let bad: Vec<_> = range_err_pct.iter().filter(|e| e.0.abs() > 5.0).collect();
    assert!(bad.is_empty(), "range errors beyond 5 % (error %, range m, t s): {bad:.2?}");
    assert!(
        scenario.iter().any(|s| matches!(*s, "boom_release" | "docking" | "contact")),
        "the scenario never reached boom release:\n{stderr}"
    );
    // The daemon tells the vision where the boom FlightGear draws is: once
    // the boom is released its telescope's red bands come into view beside
    // the LEDs and are found as blobs smaller than the LEDs, which its
    // silhouette marks as cut.
    let occluded = table.numbers("occluded");
    let marked = scenario
        .iter()
        .zip(&occluded)
        .filter(|(s, o)| matches!(**s, "boom_release" | "docking" | "contact") && o.is_some_and(|o| o > 0.0))
        .count();
    eprintln!("frames with blobs taken as cut by the boom after boom release: {marked}");
    assert!(marked > 0, "no blob after boom release was taken as cut by the boom");
    replay_measures_as_the_run_did(out_dir.path(), &summary);
    let overlays = std::fs::read_dir(&debug_dir)
        .unwrap()
        .filter(|e| e.as_ref().is_ok_and(|e| e.file_name().to_string_lossy().ends_with("_overlay.png")))
        .count();
    assert!(overlays >= 3, "{overlays} debug overlays written");
    if let Ok(docs) = std::env::var("AAR_HIL_DOCS_DIR") {
        // A frame around boom release (about 7 s in; the ninth second at 30 fps).
        let src = debug_dir.join("000240_overlay.png");
        let dst = std::path::Path::new(&docs).join("fg-loop-overlay.png");
        std::fs::copy(&src, &dst).unwrap();
        eprintln!("overlay written to {}", dst.display());
    }
    drop(fg);
}
