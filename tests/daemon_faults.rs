//! Faults the rig survives, against real peers: the GigE camera (emulator)
//! disappears and comes back while `aar-hil run` keeps FlightGear fed.

mod common;

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::emulator::{Emulator, lock_emulator};

struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Counts MP packets arriving on `sock` in a background thread.
fn count_packets(sock: UdpSocket) -> Arc<Mutex<Vec<Instant>>> {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let out = seen.clone();
    sock.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        let end = Instant::now() + Duration::from_secs(60);
        while Instant::now() < end {
            if sock.recv(&mut buf).is_ok() {
                out.lock().unwrap().push(Instant::now());
            }
        }
    });
    seen
}

#[test]
fn camera_loss_is_survived_and_frames_resume_after_the_camera_returns() {
    let _lock = lock_emulator();
    let mut emulator = Some(Emulator::start("GV01"));
    std::thread::sleep(Duration::from_millis(500));
    let (_dir, config) = common::sim_config_with(&[]);
    // The rig's config, pointed at the emulator on loopback with a small
    // frame timeout so the loss is seen quickly.
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str(
        "\n[camera]\nsource = \"aravis\"\n\n[camera.aravis]\naddress = \"127.0.0.1\"\npixel_format = \"BayerRG8\"\n\
         frame_rate_hz = 30.0\nframe_timeout_ms = 1000\nreconnect_initial_ms = 200\nreconnect_max_ms = 1000\n",
    );
    std::fs::write(&config, text).unwrap();
    let tap = common::fgfs::bind_udp_low();
    let tap_addr = tap.local_addr().unwrap().to_string();
    let packets = count_packets(tap);
    let out_dir = tempfile::tempdir().unwrap();
    let mut daemon = Daemon(
        common::aar_hil()
            .args(["run", "--duration", "40", "--fg-addr", &tap_addr, "--out"])
            .arg(out_dir.path())
            .arg("--config")
            .arg(&config)
            .env("RUST_LOG", "info")
            .env("NO_COLOR", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Log lines with the time they were seen.
    let lines: Arc<Mutex<Vec<(Instant, String)>>> = Arc::default();
    {
        let lines = lines.clone();
        let stderr = daemon.0.stderr.take().unwrap();
        std::thread::spawn(move || {
            for l in BufReader::new(stderr).lines().map_while(Result::ok) {
                lines.lock().unwrap().push((Instant::now(), l));
            }
        });
    }
    let wait_for = |what: &str, after: Instant, limit: Duration| -> Instant {
        let t0 = Instant::now();
        loop {
            if let Some((t, _)) = lines.lock().unwrap().iter().find(|(t, l)| *t >= after && l.contains(what))
            {
                return *t;
            }
            assert!(
                t0.elapsed() < limit,
                "no log line with {what:?} within {limit:?}: {:#?}",
                lines.lock().unwrap()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    };
    let started = Instant::now();
    wait_for("camera streaming", started, Duration::from_secs(15));
    std::thread::sleep(Duration::from_secs(2));

    drop(emulator.take()); // the camera disappears
    let killed = Instant::now();
    let lost_at = wait_for("camera-lost", killed, Duration::from_secs(10));
    eprintln!("camera-lost reported {:.2} s after the emulator died", (lost_at - killed).as_secs_f64());
    std::thread::sleep(Duration::from_secs(2));
    let during = packets.lock().unwrap().iter().filter(|t| **t > lost_at).count();
    assert!(during > 40, "FlightGear got {during} packets in 2 s of camera loss");

    let _back = Emulator::start("GV01");
    let restarted = Instant::now();
    let resumed = wait_for("camera streaming", restarted, Duration::from_secs(10));
    eprintln!("streaming again {:.2} s after the emulator restarted", (resumed - restarted).as_secs_f64());
    // Frames are processed again: a periodic summary after the return counts more.
    let frames_in = |l: &str| -> Option<u64> {
        l.split("frames=").nth(1)?.split_whitespace().next()?.trim_matches('"').parse().ok()
    };
    let before: u64 = lines
        .lock()
        .unwrap()
        .iter()
        .filter(|(t, _)| *t <= resumed)
        .rev()
        .find_map(|(_, l)| l.contains(" running ").then(|| frames_in(l)).flatten())
        .unwrap_or(0);
    let t0 = Instant::now();
    loop {
        let after = lines
            .lock()
            .unwrap()
            .iter()
            .filter(|(t, _)| *t > resumed)
            .rev()
            .find_map(|(_, l)| l.contains(" running ").then(|| frames_in(l)).flatten());
        if after.is_some_and(|n| n > before + 30) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "frames not processed within 10 s of the camera's return"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = std::process::Command::new("kill").arg(daemon.0.id().to_string()).status();
    let status = daemon.0.wait().unwrap();
    assert!(status.success(), "{status}");
    // The stream counters (of the current connection) reach the summary.
    let mut stdout = String::new();
    std::io::Read::read_to_string(daemon.0.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(stdout.trim_end().lines().last().unwrap_or("")).unwrap();
    eprintln!("summary: {summary}");
    assert!(summary["camera"]["completed"].as_u64().unwrap_or(0) > 0, "{summary}");
}
