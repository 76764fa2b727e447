//! `sim --foxglove`: the live view seen by an independent client, written
//! here from the Foxglove WebSocket protocol's specification
//! (`foxglove.websocket.v1`: JSON text frames `serverInfo`, `advertise`,
//! `subscribe`; binary frames of opcode 0x01, a u32 subscription id, a u64
//! log time, then the message) over a plain WebSocket (tungstenite), and the
//! message bodies decoded from the protobuf wire format by hand.
//!
//! The server (the `foxglove` crate) negotiates that protocol under its
//! newer subprotocol name `foxglove.sdk.v1` only (docs/foxglove.md), so the
//! client asks for that name, and one test pins that the old name alone is
//! refused.

mod common;

use std::collections::HashMap;
use std::net::TcpStream;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Starts `aar-hil sim --foxglove 127.0.0.1:PORT` with `extra` arguments.
fn sim(port: u16, out: &std::path::Path, extra: &[&str]) -> Child {
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    common::aar_hil()
        .args(["-q", "sim", "--no-report", "--fg-addr", &closed.to_string(), "--foxglove"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Connects (retrying while the daemon starts, 30 s at most) asking for the
/// protocol; checks the server agreed to it.
fn connect(port: u16) -> WebSocket<TcpStream> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let mut req = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static(SUBPROTOCOL));
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(tcp) => {
                tcp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
                let (ws, resp) = tungstenite::client(req, tcp).expect("WebSocket handshake");
                let agreed =
                    resp.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_owned());
                assert_eq!(
                    agreed.as_deref(),
                    Some(SUBPROTOCOL),
                    "the server must answer with the subprotocol"
                );
                return ws;
            }
            Err(e) => {
                assert!(Instant::now() < deadline, "no server on port {port} after 30 s: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// One advertised channel.
#[derive(Debug, Clone)]
struct Advertised {
    id: u64,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: String,
}

/// Reads text frames until `serverInfo` and an `advertise` naming `topics` have come.
fn read_advertised(ws: &mut WebSocket<TcpStream>, topics: &[&str]) -> HashMap<String, Advertised> {
    let mut channels = HashMap::new();
    let mut server_info = false;
    let deadline = Instant::now() + Duration::from_secs(10);
    while !(server_info && topics.iter().all(|t| channels.contains_key(*t))) {
        assert!(Instant::now() < deadline, "advertised so far: {:?}", channels.keys().collect::<Vec<_>>());
        let Message::Text(text) = ws.read().unwrap() else { continue };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => {
                server_info = true;
                assert!(v["name"].is_string(), "{v}");
            }
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    let s = |k: &str| c[k].as_str().unwrap_or_default().to_string();
                    channels.insert(
                        s("topic"),
                        Advertised {
                            id: c["id"].as_u64().unwrap(),
                            encoding: s("encoding"),
                            schema_name: s("schemaName"),
                            schema_encoding: s("schemaEncoding"),
                            schema: s("schema"),
                        },
                    );
                }
            }
            _ => {}
        }
    }
    channels
}

fn subscribe(ws: &mut WebSocket<TcpStream>, subs: &[(u32, u64)]) {
    let subscriptions: Vec<serde_json::Value> =
        subs.iter().map(|(id, ch)| serde_json::json!({"id": id, "channelId": ch})).collect();
    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::text(msg.to_string())).unwrap();
}

/// A protobuf field: its number and its value (varint, fixed or bytes).
#[derive(Debug, Clone)]
enum Field<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32,
}

fn varint(b: &[u8], i: &mut usize) -> u64 {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = b[*i];
        *i += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            break;
        }
    }
    v
}

/// The fields of one protobuf message, in wire order (the wire format:
/// each field a varint key `number << 3 | wire type`, then its value).
fn fields(b: &[u8]) -> Vec<(u64, Field<'_>)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let key = varint(b, &mut i);
        let f = match key & 7 {
            0 => Field::Varint(varint(b, &mut i)),
            1 => {
                i += 8;
                Field::Fixed64(u64::from_le_bytes(b[i - 8..i].try_into().unwrap()))
            }
            2 => {
                let n = varint(b, &mut i) as usize;
                i += n;
                Field::Bytes(&b[i - n..i])
            }
            5 => {
                i += 4;
                Field::Fixed32
            }
            t => panic!("wire type {t} at byte {i}"),
        };
        out.push((key >> 3, f));
    }
    out
}

fn bytes_of<'a>(f: &[(u64, Field<'a>)], number: u64) -> Vec<&'a [u8]> {
    f.iter()
        .filter(|(n, _)| *n == number)
        .filter_map(|(_, v)| if let Field::Bytes(b) = v { Some(*b) } else { None })
        .collect()
}

fn string_of(f: &[(u64, Field<'_>)], number: u64) -> String {
    bytes_of(f, number).first().map(|b| String::from_utf8(b.to_vec()).unwrap()).unwrap_or_default()
}

fn double_of(f: &[(u64, Field<'_>)], number: u64) -> f64 {
    f.iter()
        .find_map(|(n, v)| match v {
            Field::Fixed64(x) if *n == number => Some(f64::from_bits(*x)),
            _ => None,
        })
        .unwrap_or(0.0)
}

/// The `summary` JSON last line of a run that ends within 90 s (killed
/// and failed otherwise, so a hung shutdown fails the test instead of hanging it).
fn summary(mut child: Child) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(90);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the daemon did not end within 90 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim_end().lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn an_independent_client_sees_the_image_its_annotations_and_the_formation() {
    let port = common::ports::free();
    let out = tempfile::tempdir().unwrap();
    let child = sim(port, out.path(), &["--duration", "12"]);
    let mut ws = connect(port);
    let (image, annotations, tf, state) =
        ("/camera/image/compressed", "/camera/annotations", "/tf", "/aar_hil/telemetry");
    let channels = read_advertised(&mut ws, &[image, annotations, tf, state]);
    for (topic, schema) in [
        (image, "foxglove.CompressedImage"),
        (annotations, "foxglove.ImageAnnotations"),
        (tf, "foxglove.FrameTransforms"),
    ] {
        let c = &channels[topic];
        assert_eq!(
            (c.encoding.as_str(), c.schema_name.as_str(), c.schema_encoding.as_str()),
            ("protobuf", schema, "protobuf")
        );
        assert!(!c.schema.is_empty(), "{topic}: the schema (a FileDescriptorSet) is sent along");
    }
    assert_eq!(channels[state].encoding, "json");
    assert_eq!(channels[state].schema_encoding, "jsonschema");
    let schema: serde_json::Value = serde_json::from_str(&channels[state].schema).unwrap();
    assert!(schema["properties"]["boom_cmd"].is_object(), "{schema}");

    let by_sub: HashMap<u32, &str> = HashMap::from([(1, image), (2, annotations), (3, tf), (4, state)]);
    subscribe(
        &mut ws,
        &[
            (1, channels[image].id),
            (2, channels[annotations].id),
            (3, channels[tf].id),
            (4, channels[state].id),
        ],
    );

    let mut seen: HashMap<&str, u64> = HashMap::new();
    let mut image_log_times = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while by_sub.values().any(|t| !seen.contains_key(t)) {
        assert!(Instant::now() < deadline, "decoded so far: {seen:?}");
        let Message::Binary(b) = ws.read().unwrap() else { continue };
        assert_eq!(b[0], 0x01, "opcode Message Data");
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let log_time_ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
        let body = &b[13..];
        let topic = by_sub[&sub];
        let now_ns =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
        assert!(
            now_ns.abs_diff(log_time_ns) < 10_000_000_000,
            "{topic}: log time {log_time_ns} is not the wall clock"
        );
        match topic {
            "/camera/image/compressed" => {
                let f = fields(body);
                assert_eq!(string_of(&f, 3), "jpeg");
                assert_eq!(string_of(&f, 4), "camera");
                let jpeg = bytes_of(&f, 2)[0];
                let mat = opencv::imgcodecs::imdecode(
                    &opencv::core::Vector::<u8>::from_slice(jpeg),
                    opencv::imgcodecs::IMREAD_COLOR,
                )
                .unwrap();
                use opencv::prelude::MatTraitConst;
                assert_eq!((mat.cols(), mat.rows()), (700, 540), "the nominal camera's frame");
                image_log_times.push(log_time_ns);
            }
            "/camera/annotations" => {
                let f = fields(body);
                let circles = bytes_of(&f, 1);
                let texts = bytes_of(&f, 3);
                assert_eq!(texts.len(), 1, "the track state");
                let text = string_of(&fields(texts[0]), 3);
                if !text.starts_with("tracking") {
                    continue; // the first frames may still be acquiring
                }
                assert!(circles.len() >= 4, "{} detected LEDs drawn while {text}", circles.len());
                // Reprojected LEDs as POINTS (1), the saliency region as a LINE_LOOP (2).
                let kinds: Vec<u64> = bytes_of(&f, 2)
                    .iter()
                    .map(|p| {
                        fields(p)
                            .iter()
                            .find_map(|(n, v)| match v {
                                Field::Varint(k) if *n == 2 => Some(*k),
                                _ => None,
                            })
                            .unwrap_or(0)
                    })
                    .collect();
                assert!(kinds.contains(&1), "no reprojected LEDs: {kinds:?}");
                for c in circles {
                    let pos = fields(bytes_of(&fields(c), 2)[0]);
                    let (x, y) = (double_of(&pos, 1), double_of(&pos, 2));
                    assert!((0.0..700.0).contains(&x) && (0.0..540.0).contains(&y), "LED at ({x}, {y})");
                }
            }
            "/tf" => {
                let mut children = HashMap::new();
                for t in bytes_of(&fields(body), 1) {
                    let t = fields(t);
                    let v = fields(bytes_of(&t, 4)[0]);
                    children.insert(
                        string_of(&t, 3),
                        (string_of(&t, 2), [double_of(&v, 1), double_of(&v, 2), double_of(&v, 3)]),
                    );
                }
                assert_eq!(children["camera"].0, "tanker");
                assert_eq!(children["boom_tip"].0, "tanker");
                // The truth of a frame is known once the world has stepped past it.
                let Some((parent, t)) = children.get("receiver_true") else { continue };
                assert_eq!(parent, "camera");
                // The receptacle starts 33.5 m behind and 8 m below: along the boresight (z).
                assert!(t[2] > 10.0 && t[2] < 45.0, "receiver at {t:?} in the camera frame");
            }
            _ => {
                let v: serde_json::Value = serde_json::from_slice(body).unwrap();
                assert!(v["scenario"].is_string() && v["latency_ms"].is_number(), "{v}");
            }
        }
        *seen.entry(topic).or_default() += 1;
    }
    drop(ws);
    let s = summary(child);
    assert!(s["foxglove"]["images"].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["foxglove"]["port"].as_u64().unwrap(), u64::from(port), "{s}");
}

/// The daemon's resident memory, kB (`VmRSS` of /proc/PID/status).
fn vm_rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The bound on the memory a client that never reads may cost the daemon:
/// the server's backlog of 256 messages per client (at most 256 JPEGs of
/// about 60 kB, 15 MB) and the kernel's socket buffers, with margin: 64 MB
/// over the resident size measured just before the client subscribes (the
/// run without a client peaks at about 80 MB).
const STALLED_CLIENT_BOUND_KB: u64 = 64 * 1024;

#[test]
fn a_client_that_never_reads_costs_bounded_memory_and_the_run_still_docks() {
    let port = common::ports::free();
    let out = tempfile::tempdir().unwrap();
    let child = sim(port, out.path(), &["--foxglove-image-rate", "30"]);
    let pid = child.id();
    let mut ws = connect(port);
    let channels = read_advertised(&mut ws, &["/camera/image/compressed", "/camera/annotations", "/tf"]);
    let subs: Vec<(u32, u64)> = channels.values().enumerate().map(|(i, c)| (i as u32 + 1, c.id)).collect();
    let baseline = vm_rss_kb(pid).expect("the daemon runs");
    subscribe(&mut ws, &subs);
    // From here on the client never reads: the socket's buffers fill and the
    // server's backlog for it with them.
    let mut peak = baseline;
    // The run docks after about 20 s; sample until it has ended (or 90 s).
    let deadline = Instant::now() + Duration::from_secs(90);
    while let (Some(kb), true) = (vm_rss_kb(pid), Instant::now() < deadline) {
        peak = peak.max(kb);
        std::thread::sleep(Duration::from_millis(250));
    }
    let s = summary(child);
    assert_eq!(s["docked"], true, "{s}");
    assert!(
        peak - baseline < STALLED_CLIENT_BOUND_KB,
        "VmRSS grew from {baseline} kB to {peak} kB with a client that never reads"
    );
    eprintln!("stalled client: VmRSS {baseline} kB before subscribing, peak {peak} kB; summary {s}");
    drop(ws);
}

#[test]
fn a_client_offering_only_the_old_subprotocol_name_is_refused() {
    let port = common::ports::free();
    let out = tempfile::tempdir().unwrap();
    let mut child = sim(port, out.path(), &["--duration", "3"]);
    drop(connect(port)); // up and serving
    let mut req = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static("foxglove.websocket.v1"));
    let tcp = TcpStream::connect(("127.0.0.1", port)).unwrap();
    match tungstenite::client(req, tcp) {
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(resp))) => {
            assert_eq!(resp.status(), 400);
        }
        other => panic!("expected a 400 refusal, got {:?}", other.map(|(_, r)| r.status())),
    }
    assert!(child.wait().unwrap().success());
}

#[test]
fn telemetry_mcap_carries_the_view_channels_with_their_schemas() {
    let out = tempfile::tempdir().unwrap();
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let run = common::aar_hil()
        .args([
            "-q",
            "sim",
            "--no-report",
            "--mcap",
            "--duration",
            "3",
            "--fg-addr",
            &closed.to_string(),
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    // Read back with the mcap crate's reader, not the writer's own code.
    let bytes = std::fs::read(out.path().join("telemetry.mcap")).unwrap();
    let mut schema_of = HashMap::new();
    let mut count: HashMap<String, u64> = HashMap::new();
    let mut image_times = HashMap::new();
    let mut annotation_times = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        schema_of.insert(m.channel.topic.clone(), (schema.name.clone(), m.channel.message_encoding.clone()));
        *count.entry(m.channel.topic.clone()).or_default() += 1;
        assert_eq!(m.log_time, m.publish_time, "{}", m.channel.topic);
        match m.channel.topic.as_str() {
            "/camera/image/compressed" => {
                let f = fields(&m.data);
                assert_eq!(string_of(&f, 3), "jpeg");
                assert_eq!(&bytes_of(&f, 2)[0][..2], &[0xFF, 0xD8]);
                image_times.insert(m.sequence, m.log_time);
            }
            "/camera/annotations" => {
                annotation_times.insert(m.sequence, m.log_time);
            }
            _ => {}
        }
    }
    for (topic, schema, encoding) in [
        ("/camera/image", "sensor_msgs/msg/Image", "cdr"),
        ("/camera/image/compressed", "foxglove.CompressedImage", "protobuf"),
        ("/camera/calibration", "foxglove.CameraCalibration", "protobuf"),
        ("/camera/annotations", "foxglove.ImageAnnotations", "protobuf"),
        ("/tf", "foxglove.FrameTransforms", "protobuf"),
        ("/receiver/pose_measured", "foxglove.PoseInFrame", "protobuf"),
        ("/receiver/pose_true", "foxglove.PoseInFrame", "protobuf"),
        ("/aar_hil/telemetry", "aar_hil/FrameRecord", "json"),
    ] {
        assert_eq!(
            schema_of.get(topic),
            Some(&(schema.to_string(), encoding.to_string())),
            "{topic}: {schema_of:?}"
        );
    }
    // 10 images a second of 3 s (a debug build on a loaded machine measures fewer frames).
    let jpegs = count["/camera/image/compressed"];
    assert!((10..=31).contains(&jpegs), "{count:?}");
    assert!(jpegs < count["/camera/image"], "{count:?}");
    // An image and its annotations carry one time.
    assert_eq!(image_times, annotation_times);
}

/// Runs `aar-hil overlay ARGS --out PNG RECORDING`, which must succeed;
/// returns its JSON line.
fn overlay(args: &[&str], png: &std::path::Path, recording: &std::path::Path) -> serde_json::Value {
    let run =
        common::aar_hil().arg("overlay").args(args).arg("--out").arg(png).arg(recording).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    serde_json::from_str(String::from_utf8_lossy(&run.stdout).trim_end().lines().last().unwrap()).unwrap()
}

/// Runs `sim --mcap` for 3 s into `out`; returns its telemetry.mcap.
fn record_sim(out: &std::path::Path) -> std::path::PathBuf {
    let closed = common::fgfs::bind_udp_low().local_addr().unwrap();
    let run = common::aar_hil()
        .args(["-q", "sim", "--no-report", "--mcap", "--duration", "3", "--fg-addr", &closed.to_string()])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    out.join("telemetry.mcap")
}

/// Where the annotations of one message draw, in Foxglove's image
/// coordinates: circles (centre, diameter) and polylines (points, closed).
#[derive(Debug, Default, Clone)]
struct Marks {
    circles: Vec<(f64, f64, f64)>,
    dots: Vec<(f64, f64)>,
    loops: Vec<Vec<(f64, f64)>>,
    text: String,
}

fn marks(body: &[u8]) -> Marks {
    let f = fields(body);
    let xy = |b: &[u8]| {
        let p = fields(b);
        (double_of(&p, 1), double_of(&p, 2))
    };
    let mut m = Marks::default();
    for c in bytes_of(&f, 1) {
        let c = fields(c);
        let (x, y) = xy(bytes_of(&c, 2)[0]);
        m.circles.push((x, y, double_of(&c, 3)));
    }
    for p in bytes_of(&f, 2) {
        let p = fields(p);
        let kind =
            p.iter().find_map(|(n, v)| if let (2, Field::Varint(k)) = (n, v) { Some(*k) } else { None });
        let pts: Vec<(f64, f64)> = bytes_of(&p, 3).into_iter().map(xy).collect();
        match kind {
            Some(1) => m.dots.extend(pts),
            Some(2) => m.loops.push(pts),
            other => panic!("unexpected points type {other:?}"),
        }
    }
    m.text = bytes_of(&f, 3).first().map(|t| string_of(&fields(t), 3)).unwrap_or_default();
    m
}

fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// Whether pixel (x, y) of OpenCV's (its centre at Foxglove's (x + ½, y + ½))
/// is within reach of an annotation: a circle's ring, a dot, a loop's edge,
/// or the label's band at the top.
fn near_a_mark(m: &Marks, x: i32, y: i32) -> bool {
    let p = (f64::from(x) + 0.5, f64::from(y) + 0.5);
    let d = |q: (f64, f64)| ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt();
    y < 40
        // A ring 2 px wide, whose anti-aliased fringe (a few levels of
        // green) reaches 3 px past its outer edge.
        || m.circles.iter().any(|&(cx, cy, dia)| d((cx, cy)) <= dia / 2.0 + 4.0)
        || m.dots.iter().any(|&q| d(q) <= 5.0)
        || m.loops
            .iter()
            .any(|l| (0..l.len()).any(|i| segment_distance(p, l[i], l[(i + 1) % l.len()]) <= 3.0))
}

#[test]
fn the_overlay_draws_a_recordings_annotations_onto_its_image() {
    use opencv::core::Vec3b;
    use opencv::prelude::MatTraitConst;
    let out = tempfile::tempdir().unwrap();
    let recording = record_sim(out.path());
    // The test's own pairing, from the independent reader: the first
    // tracking annotations with their JPEG of the same log time.
    let bytes = std::fs::read(&recording).unwrap();
    let mut jpegs: HashMap<u64, Vec<u8>> = HashMap::new();
    let mut chosen: Option<(u32, u64, Marks)> = None;
    let mut last_frame = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/camera/image/compressed" => {
                jpegs.insert(m.log_time, bytes_of(&fields(&m.data), 2)[0].to_vec());
            }
            "/camera/annotations" => {
                last_frame = Some(m.sequence);
                let marks = marks(&m.data);
                if chosen.is_none() && marks.text.starts_with("tracking") && marks.circles.len() >= 4 {
                    chosen = Some((m.sequence, m.log_time, marks));
                }
            }
            _ => {}
        }
    }
    let (frame, log_time, marks) = chosen.expect("no tracking annotations in 3 s of sim");
    let png = out.path().join("overlay.png");
    let line = overlay(&["--frame", &frame.to_string()], &png, &recording);
    assert_eq!(line["frame"], u64::from(frame), "{line}");
    assert_eq!(line["log_time_ns"], log_time, "{line}");
    assert_eq!(line["circles"], marks.circles.len(), "{line}");

    let drawn = opencv::imgcodecs::imread(png.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    let plain = opencv::imgcodecs::imdecode(
        &opencv::core::Vector::<u8>::from_slice(&jpegs[&log_time]),
        opencv::imgcodecs::IMREAD_COLOR,
    )
    .unwrap();
    assert_eq!((drawn.cols(), drawn.rows()), (700, 540));
    assert_eq!((plain.cols(), plain.rows()), (700, 540));
    let px = |img: &opencv::core::Mat, x: i32, y: i32| img.at_2d::<Vec3b>(y, x).unwrap().0;
    // Each detected LED's ring is green (0.1, 1, 0.2) at its left, right,
    // top and bottom (three of four at least: rings of LEDs close together overlap).
    for &(cx, cy, dia) in &marks.circles {
        let r = dia / 2.0;
        let green = [(r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r)]
            .iter()
            .filter(|(dx, dy)| {
                let (x, y) = ((cx - 0.5 + dx).round() as i32, (cy - 0.5 + dy).round() as i32);
                let [b, g, r] = px(&drawn, x, y);
                g > 200 && b < 110 && r < 110
            })
            .count();
        assert!(green >= 3, "the ring at ({cx}, {cy}) is green at {green} of 4 points");
    }
    // Every pixel the drawing changed is on an annotation; it changed some.
    let (mut changed, mut stray) = (0, Vec::new());
    for y in 0..540 {
        for x in 0..700 {
            if px(&drawn, x, y) != px(&plain, x, y) {
                changed += 1;
                if !near_a_mark(&marks, x, y) {
                    stray.push((x, y, px(&drawn, x, y), px(&plain, x, y)));
                }
            }
        }
    }
    assert!(changed > 100 * marks.circles.len(), "only {changed} pixels drawn");
    assert!(
        stray.is_empty(),
        "{} pixels changed away from every annotation, e.g. {:?}",
        stray.len(),
        &stray[..stray.len().min(10)]
    );

    // Without --frame: the last view image of the file; --scale halves it.
    let half = out.path().join("half.png");
    let line = overlay(&["--scale", "0.5"], &half, &recording);
    assert_eq!(line["frame"], u64::from(last_frame.unwrap()), "{line}");
    let img = opencv::imgcodecs::imread(half.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!((img.cols(), img.rows()), (350, 270));
}

#[test]
fn the_overlay_of_a_file_that_is_no_such_recording_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "this is not an MCAP file\n").unwrap();
    // A real MCAP file with a channel, but not the live view's.
    let no_view = dir.path().join("frames-only.mcap");
    {
        let mut w =
            mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&no_view).unwrap())).unwrap();
        let schema = w.add_schema("aar_hil/FrameRecord", "jsonschema", b"{}").unwrap();
        let ch = w.add_channel(schema, "/aar_hil/telemetry", "json", &Default::default()).unwrap();
        let header =
            mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 1, publish_time: 1 };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
    }
    let missing = dir.path().join("missing.mcap");
    for (file, says) in
        [(&not_mcap, "not an MCAP file"), (&no_view, "/camera/image/compressed"), (&missing, "No such file")]
    {
        let png = dir.path().join("o.png");
        let run = common::aar_hil().args(["overlay", "--out"]).arg(&png).arg(file).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{}: {err}", file.display());
        assert!(err.contains(&file.display().to_string()) && err.contains(says), "{err}");
        assert!(!png.exists());
    }
}
