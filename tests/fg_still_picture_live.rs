//! A FlightGear that stops drawing, against the daemon that flies on its
//! picture: `aar-hil sim --camera flightgear` on a real FlightGear 2020.3
//! under Xvfb, and FlightGear stopped (SIGSTOP) for a few seconds once the
//! scenario is stationkeeping. Xvfb keeps showing its last picture, so the
//! daemon's capture goes on delivering frames in which the vision tracks
//! every LED, at a pose that no longer moves: what a frozen FlightGear does
//! on the rig (docs/rig-procedure.md, "A still picture").
//!
//! What it asserts, from the daemon's telemetry and log: no frame before
//! the stop is taken as still; every frame captured from 2 s after the stop
//! until FlightGear goes on is still, lost or held (none flown on); the
//! daemon warned once and said when the picture moved again; after
//! FlightGear goes on, frames are tracked again, each from 1 s after it
//! within 5 % of the range sent; the summary counts the still frames.
//! Only the processes this test started are stopped.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use aar_hil::telemetry::Table;
use common::fgfs::Fgfs;

fn now_ns() -> u64 {
    u64::try_from(SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos()).unwrap()
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill").args([sig, &pid.to_string()]).status().is_ok_and(|s| s.success());
    assert!(ok, "kill {sig} {pid} failed");
}

/// How long FlightGear is stopped, s.
const STOPPED_S: f64 = 4.0;

/// How long the daemon may take to find the picture still, s: the
/// receptacle sent must move 0.5 m (`SENT_MOVED_M`), which at the closing
/// rates of stationkeeping takes well under a second.
const FOUND_WITHIN_S: f64 = 2.0;

#[test]
fn a_stopped_flightgear_is_not_flown_on() {
    let fg = Fgfs::start_with_aircraft(700, 540);
    let out_dir = common::KeptOnFailure::temp();
    let mut child = fg
        .sim_on_window("config/fg-loop.toml", "14")
        .arg("--out")
        .arg(out_dir.path())
        .arg("--no-report")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The log, line by line, to a channel (and kept for the assertions).
    let (tx, rx) = mpsc::channel::<String>();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut log = Vec::new();
    let t0 = Instant::now();
    // Stationkeeping starts at the first lock; the receiver then closes
    // from about 34 m towards the docking point.
    loop {
        let line = rx.recv_timeout(Duration::from_secs(30)).expect("no stationkeeping within 30 s");
        let found = line.contains("scenario transition") && line.contains("stationkeeping");
        log.push(line);
        if found {
            break;
        }
    }
    eprintln!("stationkeeping {:.1} s after launch", t0.elapsed().as_secs_f64());
    std::thread::sleep(Duration::from_millis(1500));
    let stopped_ns = now_ns();
    signal(fg.fgfs_pid(), "-STOP");
    std::thread::sleep(Duration::from_secs_f64(STOPPED_S));
    let resumed_ns = now_ns();
    signal(fg.fgfs_pid(), "-CONT");
    let run = child.wait_with_output().unwrap();
    reader.join().unwrap();
    log.extend(rx.try_iter());
    let log = log.join("\n");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "sim failed ({}):\n{log}", run.status);
    let summary = stdout.lines().last().unwrap_or_default().to_string();
    eprintln!("{summary}");

    let table =
        Table::parse(&std::fs::read_to_string(out_dir.path().join("telemetry.csv")).unwrap()).unwrap();
    let status = table.texts("status");
    let stamp = table.numbers("stamp_ns");
    let secs = |i: usize| (stamp[i].unwrap_or(0.0) - stopped_ns as f64) * 1e-9;
    let resumed_s = (resumed_ns - stopped_ns) as f64 * 1e-9;
    let count = |from: f64, to: f64, what: &str| {
        (0..table.len()).filter(|&i| (from..to).contains(&secs(i)) && status[i] == what).count()
    };
    let before = (0..table.len()).filter(|&i| secs(i) < 0.0).count();
    let first_still = (0..table.len()).find(|&i| status[i] == "still").map(secs);
    eprintln!(
        "FlightGear stopped for {resumed_s:.2} s; frames before: {before} ({} tracking, {} still); \
         first still frame captured {first_still:.2?} s after the stop; while stopped from {FOUND_WITHIN_S} s: \
         {} still, {} tracking; after: {} tracking, {} still",
        count(f64::NEG_INFINITY, 0.0, "tracking"),
        count(f64::NEG_INFINITY, 0.0, "still"),
        count(FOUND_WITHIN_S, resumed_s, "still"),
        count(FOUND_WITHIN_S, resumed_s, "tracking"),
        count(resumed_s, f64::INFINITY, "tracking"),
        count(resumed_s, f64::INFINITY, "still"),
    );
    for l in log.lines().filter(|l| l.contains("picture")) {
        eprintln!("{l}");
    }
    assert!(count(f64::NEG_INFINITY, 0.0, "tracking") > 20, "too few tracked frames before the stop");
    assert_eq!(count(f64::NEG_INFINITY, 0.0, "still"), 0, "a moving picture was taken as still");
    let first_still = first_still.expect("no frame was taken as still");
    assert!(
        (0.0..FOUND_WITHIN_S).contains(&first_still),
        "first still frame {first_still:.2} s after the stop"
    );
    assert!(count(FOUND_WITHIN_S, resumed_s, "still") > 20, "too few still frames while stopped");
    assert_eq!(count(FOUND_WITHIN_S, resumed_s, "tracking"), 0, "a still picture was flown on");
    assert!(
        count(resumed_s + 2.0, f64::INFINITY, "tracking") > 20,
        "not tracked again after FlightGear went on"
    );
    assert_eq!(count(resumed_s + 2.0, f64::INFINITY, "still"), 0, "still after FlightGear went on");
    // What is tracked after FlightGear goes on is the receiver: a first
    // lock on the boom's red bands (three times the true range) was what
    // came of the picture's jump before the acquisition left the boom out.
    // From 1 s after it: FlightGear's first pictures show its catch-up
    // (once, one frame 0.02 s after it went on, 17.28 m measured against
    // 12.92 m sent, the still picture shifted by 5 cm), which moves and so
    // is not still.
    let columns = |names: [&str; 3]| names.map(|n| table.numbers(n));
    let (measured, sent) = (columns(["tx", "ty", "tz"]), columns(["true_tx", "true_ty", "true_tz"]));
    let range = |c: &[Vec<Option<f64>>; 3], i: usize| {
        Some((c[0][i]?.powi(2) + c[1][i]?.powi(2) + c[2][i]?.powi(2)).sqrt())
    };
    let off: Vec<(f64, f64, f64)> = (0..table.len())
        .filter(|&i| secs(i) > resumed_s + 1.0 && status[i] == "tracking")
        .filter_map(|i| {
            let (m, t) = (range(&measured, i)?, range(&sent, i)?);
            ((m - t).abs() > 0.05 * t).then_some((secs(i), m, t))
        })
        .collect();
    assert!(
        off.is_empty(),
        "tracked ranges beyond 5 % after FlightGear went on (s, measured m, sent m): {off:.2?}"
    );
    assert_eq!(log.matches("has stopped following the scene").count(), 1, "{log}");
    assert!(log.contains("moves with the scene again"), "{log}");
    let frames_still = summary
        .split("\"frames_still\":")
        .nth(1)
        .and_then(|r| r.split([',', '}']).next())
        .and_then(|n| n.parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no frames_still in {summary}"));
    assert_eq!(frames_still as usize, status.iter().filter(|s| **s == "still").count());
    drop(fg);
}
