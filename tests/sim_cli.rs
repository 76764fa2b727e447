//! `aar-hil sim` as a user runs it, against loopback UDP sockets that decode
//! what it sends: rate, packet invariants, a host that is not listening, and
//! bad configs.

mod common;

use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

use aar_hil::flightgear::mp::{self, Message};

#[test]
fn sends_both_aircraft_at_the_configured_rate_with_valid_packets() {
    let out_dir = tempfile::tempdir().unwrap();
    let sock = common::fgfs::bind_udp_low();
    let addr = sock.local_addr().unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let mut child = common::aar_hil()
        .args([
            "sim",
            "-q",
            "--no-report",
            "--out",
            out_dir.path().to_str().unwrap(),
            "--duration",
            "3",
            "--fg-addr",
            &addr.to_string(),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();

    let mut per_callsign: HashMap<String, Vec<(Instant, mp::DecodedPosition)>> = HashMap::new();
    let mut buf = [0u8; 2048];
    let end = Instant::now() + Duration::from_secs(6);
    while Instant::now() < end {
        let Ok(n) = sock.recv(&mut buf) else {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            continue;
        };
        assert!(n <= mp::MAX_PACKET_LEN);
        match mp::decode(&buf[..n]).unwrap_or_else(|e| panic!("undecodable packet: {e}")) {
            Message::Position(p) => {
                assert_eq!(p.header.msg_len as usize, n);
                assert_eq!(p.stopped_at_unknown_id, None, "every id is known to FlightGear");
                per_callsign.entry(p.header.callsign.clone()).or_default().push((Instant::now(), *p));
            }
            other => panic!("unexpected message {other:?}"),
        }
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let summary = String::from_utf8(out.stdout).unwrap();
    assert!(summary.trim_end().lines().last().unwrap().starts_with('{'), "last line is JSON: {summary}");

    assert_eq!(per_callsign.len(), 2, "{:?}", per_callsign.keys());
    for (cs, packets) in &per_callsign {
        // 3 s at 20 Hz; allow for start-up and the last tick.
        assert!((55..=62).contains(&packets.len()), "{cs}: {} packets in 3 s", packets.len());
        let ids: Vec<u32> = packets[0].1.properties.iter().map(|p| p.id).collect();
        for w in packets.windows(2) {
            let (a, b) = (&w[0].1.position, &w[1].1.position);
            assert!(b.time_s > a.time_s, "{cs}: time went from {} to {}", a.time_s, b.time_s);
        }
        // The MP clock advances in real time: over the run it spans what the
        // receiving clock spans (single steps jitter with the scheduler).
        let (first, last) = (&packets[0], &packets[packets.len() - 1]);
        let mp_span = last.1.position.time_s - first.1.position.time_s;
        let rx_span = (last.0 - first.0).as_secs_f64();
        assert!((mp_span - rx_span).abs() < 0.05, "{cs}: MP clock {mp_span:.3} s vs {rx_span:.3} s received");
        for (_, p) in packets {
            assert_eq!(p.position.lag_s, 1.0 / 20.0, "lag = 1/rate");
            assert_eq!(
                p.properties.iter().map(|q| q.id).collect::<Vec<_>>(),
                ids,
                "{cs}: same set every packet"
            );
            assert!(p.position.position_ecef_m.iter().all(|x| x.is_finite() && x.abs() > 1e6));
        }
        let duration = packets.last().unwrap().0 - packets[0].0;
        let rate = (packets.len() - 1) as f64 / duration.as_secs_f64();
        assert!((rate - 20.0).abs() < 1.0, "{cs}: {rate:.2} packets/s");
    }
    assert!(per_callsign["AARTKR"][0].1.properties.iter().any(|p| p.id == 1300));
}

#[test]
fn a_flightgear_that_is_not_listening_never_stops_the_daemon() {
    let out_dir = tempfile::tempdir().unwrap();
    // Bind and drop: nothing listens on this port afterwards.
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let out = common::aar_hil()
        .args([
            "sim",
            "--no-report",
            "--out",
            out_dir.path().to_str().unwrap(),
            "--duration",
            "3",
            "--fg-addr",
            &closed.to_string(),
        ])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary: serde_json::Value = serde_json::from_str(stdout.trim_end().lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("last line is not JSON ({e}): {stdout}"));
    let refused = summary["refused"].as_u64().unwrap_or_else(|| panic!("no refused count in {stdout}"));
    // Each ICMP error surfaces on the next send, so about half of the
    // 2 × 20 Hz × 3 s sends report it.
    assert!(refused > 50, "{refused} refused sends in 3 s at 2 × 20 Hz");
    // Rate-limited: one warning for the whole run, not one per packet, and
    // the host is never announced as back while it keeps refusing.
    assert_eq!(stderr.matches("not listening").count(), 1, "{stderr}");
    assert!(!stderr.contains("reachable again"), "{stderr}");
}

/// The addresses these tests send to: under `cargo test` the tests of this
/// binary are threads of one process, and no two of them may get the same
/// port, not even one that was closed again (an address nobody listens on).
#[test]
fn no_two_tests_of_a_process_get_the_same_port() {
    let threads: Vec<_> = (0..4)
        .map(|_| {
            std::thread::spawn(|| {
                (0..40).map(|_| common::fgfs::bind_udp_low().local_addr().unwrap().port()).collect::<Vec<_>>()
            })
        })
        .collect();
    let ports: Vec<u16> = threads.into_iter().flat_map(|t| t.join().unwrap()).collect();
    let distinct: HashSet<u16> = ports.iter().copied().collect();
    assert_eq!(distinct.len(), ports.len(), "a port handed out twice: {ports:?}");
    assert!(ports.iter().all(|&p| p <= 32_767), "{ports:?}");
}

fn run_with_config(replacements: &[(&str, &str)]) -> std::process::Output {
    let (_dir, config) = common::sim_config_with(replacements);
    common::aar_hil().args(["sim", "--duration", "1", "--config"]).arg(&config).output().unwrap()
}

#[test]
fn bad_config_exits_2_naming_file_and_every_bad_key() {
    let out = run_with_config(&[
        ("callsign = \"AARTKR\"", "callsign = \"KC135TANKER\""),
        ("rate_hz = 20.0", "rate_hz = 0.0"),
        ("\"127.0.0.1:5000\"", "\"127.0.0.1:40000\""),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sim.toml"), "{err}");
    assert!(err.contains("flightgear.tanker.callsign = \"KC135TANKER\": must be at most 7"), "{err}");
    assert!(err.contains("flightgear.rate_hz = 0.0"), "{err}");
    assert!(err.contains("flightgear.hosts[0]") && err.contains("32767"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("backtrace"), "{err}");
}

#[test]
fn unknown_key_exits_2_with_its_path_and_line() {
    let out = run_with_config(&[("rate_hz = 20.0", "rate_hz = 20.0\nrate_khz = 1.0")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("flightgear") && err.contains("rate_khz") && err.contains("line"), "{err}");
}

#[test]
fn missing_config_exits_2() {
    let out = common::aar_hil().args(["sim", "--config", "/nonexistent/sim.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/sim.toml"));
}

/// The lines on stderr that begin `error: `.
fn error_lines(stderr: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(stderr).lines().filter(|l| l.starts_with("error: ")).map(String::from).collect()
}

#[test]
fn an_error_is_told_once_and_its_status_says_bad_input_or_failed_run() {
    // A config that is not there is the operator's to fix: 2, which the
    // systemd unit does not restart.
    let out = common::aar_hil().args(["sim", "--config", "/nonexistent/sim.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let errors = error_lines(&out.stderr);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("/nonexistent/sim.toml"), "{errors:?}");
    // A run directory that cannot be made is a failed run: 1.
    let blocker = tempfile::NamedTempFile::new().unwrap();
    let out = common::aar_hil()
        .current_dir(common::fgfs::repo())
        .args(["sim", "-q", "--no-report", "--duration", "1", "--runs-in"])
        .arg(blocker.path().join("runs"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let errors = error_lines(&out.stderr);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].contains("--runs-in") && errors[0].contains("cannot make this run's directory"),
        "{errors:?}"
    );
}

#[test]
fn help_says_what_sim_does_and_needs() {
    let out = common::aar_hil().args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for needle in ["--duration", "--fg-addr", "--config", "FlightGear"] {
        assert!(help.contains(needle), "sim --help lacks {needle}:\n{help}");
    }
}

fn sim_fg_camera(display: &str) -> std::process::Output {
    common::aar_hil()
        .current_dir(common::fgfs::repo())
        .args(["sim", "--config", "config/fg-loop.toml", "--camera", "flightgear", "--duration", "1"])
        .args(["--fg-display", display])
        .output()
        .unwrap()
}

#[test]
fn flightgear_camera_without_flightgear_says_how_to_start_it() {
    let out = sim_fg_camera(":4242");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("FlightGear's window") && err.contains(":4242"), "{err}");
    assert!(err.contains("start FlightGear first"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn an_impossible_display_number_is_refused_not_a_panic() {
    let out = sim_fg_camera(":59999");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(":59999") && err.contains("at most 59535"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_marker_file_exits_2_naming_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let malformed = dir.path().join("leds.csv");
    std::fs::write(&malformed, "x,y,z\n0.1,0.2\n").unwrap();
    // Parses, but three LEDs are too few for a pose.
    let three = dir.path().join("three.csv");
    std::fs::write(&three, "x,y,z\n0.5,0,0\n-0.5,0,0\n0,0.5,0\n").unwrap();
    for (file, says) in [
        ("/nonexistent/leds.csv".to_string(), "cannot read"),
        (malformed.display().to_string(), "line 2"),
        (three.display().to_string(), "LED"),
    ] {
        let out = run_with_config(&[("markers_csv = \"markers.csv\"", &format!("markers_csv = \"{file}\""))]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains("vision.markers_csv") && err.contains(&file), "{file}: {err}");
        assert!(err.contains(says), "{file}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
