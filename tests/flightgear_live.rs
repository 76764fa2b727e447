//! Acceptance against a real FlightGear 2020.3 (Debian's `fgfs`, headless
//! under Xvfb): the packets `aar-hil sim` sends create the two MP aircraft,
//! and FlightGear shows exactly what was sent.
//!
//! The daemon also sends to a UDP socket of this test, which decodes the
//! very packets FlightGear received, so every comparison is against what was
//! on the wire. The world is held still (`--hold`, zero velocities) so that
//! FlightGear's lag interpolation and extrapolation have nothing to move.

mod common;

use std::net::UdpSocket;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use aar_hil::flightgear::mp::{self, DecodedPosition, Message, Value};
use aar_hil::geometry::attitude::from_angle_axis;
use aar_hil::geometry::{Attitude, Geodetic};
use common::fgfs::Fgfs;
use nalgebra::Vector3;

/// Kills the daemon if the test fails before it exits.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The latest packet of each callsign seen on `sock` within `window`.
fn capture(sock: &UdpSocket, window: Duration) -> Vec<DecodedPosition> {
    let mut latest: Vec<DecodedPosition> = Vec::new();
    let mut buf = [0u8; 2048];
    let end = Instant::now() + window;
    sock.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    while Instant::now() < end {
        let Ok(n) = sock.recv(&mut buf) else { continue };
        if let Ok(Message::Position(p)) = mp::decode(&buf[..n]) {
            latest.retain(|q| q.header.callsign != p.header.callsign);
            latest.push(*p);
        }
    }
    latest
}

fn float_prop(p: &DecodedPosition, id: u32) -> f64 {
    match p.properties.iter().find(|q| q.id == id).map(|q| &q.value) {
        Some(Value::Float(x)) => f64::from(*x),
        other => panic!("{}: property {id} is {other:?}", p.header.callsign),
    }
}

/// Starts `aar-hil sim --hold` in one protocol with its own callsigns,
/// sending to FlightGear and to a tap socket of the test.
fn start_daemon(
    fg: &Fgfs,
    protocol: &str,
    tanker: &str,
    receiver: &str,
) -> (Daemon, UdpSocket, tempfile::TempDir) {
    let tap = common::fgfs::bind_udp_low();
    let tap_addr = tap.local_addr().unwrap();
    // Values that exercise every field: a heading off the axes, boom floats
    // that are exact in f32 so equality is meaningful.
    let (dir, config) = common::sim_config_with(&[
        ("heading_deg = 90.0", "heading_deg = 123.4"),
        ("boom_trail_elevation_deg = 30.0", "boom_trail_elevation_deg = 27.25"),
        ("boom_trail_azimuth_deg = 0.0", "boom_trail_azimuth_deg = -1.5"),
        ("boom_trail_extension_m = 0.0", "boom_trail_extension_m = 2.125"),
        ("protocol = \"v1\"", &format!("protocol = \"{protocol}\"")),
        ("callsign = \"AARTKR\"", &format!("callsign = \"{tanker}\"")),
        ("callsign = \"AARRCV\"", &format!("callsign = \"{receiver}\"")),
    ]);
    let daemon = Daemon(
        common::aar_hil()
            .args(["sim", "--hold", "--no-report", "--duration", "90", "-q", "--config"])
            .arg(&config)
            .arg("--out")
            .arg(dir.path())
            .args(["--fg-addr", &format!("127.0.0.1:{}", fg.mp_in), "--fg-addr", &tap_addr.to_string()])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    (daemon, tap, dir)
}

#[test]
fn flightgear_shows_what_the_daemon_sends() {
    let fg = Fgfs::start(&[]);
    // Both encodings at once, each under its own callsigns.
    let (mut v1, tap1, _d1) = start_daemon(&fg, "v1", "AARTKR", "AARRCV");
    let (mut v2, tap2, _d2) = start_daemon(&fg, "v2", "AARTK2", "AARRC2");
    let mut sent = capture(&tap1, Duration::from_secs(2));
    sent.extend(capture(&tap2, Duration::from_secs(2)));
    assert_eq!(sent.len(), 4, "expected four callsigns on the wire");
    assert!(sent.iter().any(|p| p.pad == mp::V2_PAD_MAGIC) && sent.iter().any(|p| p.pad == 0));
    let mut fgt = fg.telnet();

    // Wait until all entries are valid (created on the first packet).
    let t0 = Instant::now();
    let mut index = Vec::new();
    while index.len() < sent.len() {
        assert!(t0.elapsed() < Duration::from_secs(30), "MP entries did not appear");
        index = sent
            .iter()
            .filter_map(|p| {
                let i = fgt.get(&format!("/ai/models/callsigns/{}", p.header.callsign));
                let valid = !i.is_empty() && fgt.get(&format!("/ai/models/multiplayer[{i}]/valid")) == "true";
                valid.then_some((p, i))
            })
            .collect();
        std::thread::sleep(Duration::from_millis(300));
    }
    // Let FlightGear's lag filter settle on the held state.
    std::thread::sleep(Duration::from_secs(2));
    for (p, i) in &index {
        let cs = &p.header.callsign;
        let node = format!("/ai/models/multiplayer[{i}]");
        assert_eq!(fgt.get(&format!("{node}/callsign")), *cs);
        assert_eq!(fgt.get(&format!("{node}/sim/model/path")), p.position.model, "{cs}: model path");

        let e = p.position.position_ecef_m;
        let g = Geodetic::from_ecef(&Vector3::new(e[0], e[1], e[2]));
        let shown = fgt.geodetic(&node).unwrap_or_else(|| panic!("{node}/position is not a number"));
        let alt_m = shown.alt_m;
        let north_m = (shown.lat_rad - g.lat_rad) * (g.meridian_radius_m() + g.alt_m);
        let east_m = (shown.lon_rad - g.lon_rad) * (g.prime_vertical_radius_m() + g.alt_m) * g.lat_rad.cos();
        eprintln!("{cs}: north {north_m:+.3} m, east {east_m:+.3} m, up {:+.3} m", alt_m - g.alt_m);
        assert!(north_m.abs() < 1.0, "{cs}: latitude off by {north_m} m");
        assert!(east_m.abs() < 1.0, "{cs}: longitude off by {east_m} m");
        assert!((alt_m - g.alt_m).abs() < 1.0, "{cs}: altitude {alt_m} m vs sent {} m", g.alt_m);

        let aa = p.position.orientation_aa_rad;
        let q = from_angle_axis(&Vector3::new(f64::from(aa[0]), f64::from(aa[1]), f64::from(aa[2])));
        let sent_heading = Attitude::from_ecef(&q, &g).heading_rad.to_degrees();
        let shown = fgt.get_f64(&format!("{node}/orientation/true-heading-deg"));
        let dh = (shown - sent_heading + 180.0).rem_euclid(360.0) - 180.0;
        eprintln!("{cs}: heading shown {shown:.4} sent {sent_heading:.4}");
        assert!(dh.abs() < 0.5, "{cs}: heading {shown} vs sent {sent_heading}");
    }

    // The tankers: flagged, and the boom floats as sent; the receivers not flagged.
    for (p, i) in &index {
        let node = format!("/ai/models/multiplayer[{i}]");
        let is_tanker = p.properties.iter().any(|q| q.id == 1300);
        assert_eq!(fgt.get(&format!("{node}/tanker")), if is_tanker { "true" } else { "false" });
        if !is_tanker {
            continue;
        }
        for (id, slot) in [(10200, "float[0]"), (10201, "float[1]"), (10202, "float[2]")] {
            let shown = fgt.get_f64(&format!("{node}/sim/multiplay/generic/{slot}"));
            assert_eq!(shown, float_prop(p, id), "{}: generic/{slot}", p.header.callsign);
        }
        assert_eq!(float_prop(p, 10200), 27.25);
        assert_eq!(fgt.get(&format!("{node}/sim/multiplay/generic/int[0]")), "0");
    }

    // FlightGear's own outgoing packets (it sends them from its MP input
    // socket to the --multiplay=out port) decode completely: every property
    // id it uses is in our table, and the protocol is V2 as 2020.3 defaults to.
    let own = std::net::UdpSocket::bind(("127.0.0.1", fg.mp_out)).unwrap();
    let theirs = capture(&own, Duration::from_secs(2));
    let fgfs_own = theirs.iter().find(|p| p.header.callsign == "FGHIL").expect("a packet from fgfs itself");
    eprintln!(
        "fgfs's own packet: {} bytes, pad {:#x}, {} properties, model {}",
        fgfs_own.header.msg_len,
        fgfs_own.pad,
        fgfs_own.properties.len(),
        fgfs_own.position.model
    );
    assert_eq!(fgfs_own.pad, mp::V2_PAD_MAGIC);
    assert_eq!(fgfs_own.stopped_at_unknown_id, None, "an id of FlightGear's own is missing from our table");
    assert_eq!(fgfs_own.properties.first().map(|p| p.id), Some(10));
    assert!(fgfs_own.position.model.contains("ufo"), "{}", fgfs_own.position.model);
    assert!((fgfs_own.position.lag_s - 0.1).abs() < 1e-9, "fgfs sends lag = 1/10 Hz");

    // Stop the daemons; FlightGear expires a callsign silent for more than 10 s.
    for daemon in [&mut v1, &mut v2] {
        let _ = std::process::Command::new("kill").arg(daemon.0.id().to_string()).status();
        let status = daemon.0.wait().unwrap();
        assert!(status.success(), "daemon exit on SIGTERM: {status}");
    }
    let stopped = Instant::now();
    let mut gone = Vec::new();
    while gone.len() < index.len() {
        let elapsed = stopped.elapsed();
        assert!(
            elapsed < Duration::from_secs(20),
            "entries still valid {elapsed:?} after the daemon stopped"
        );
        gone = index
            .iter()
            .filter(|(_, i)| fgt.get(&format!("/ai/models/multiplayer[{i}]/valid")) != "true")
            .collect();
        std::thread::sleep(Duration::from_millis(250));
    }
    let expiry_s = stopped.elapsed().as_secs_f64();
    eprintln!("valid turned false {expiry_s:.1} s after the daemon stopped");
    assert!(expiry_s > 5.0, "expired too early ({expiry_s} s): was something else stopping them?");
}
