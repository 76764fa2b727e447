//! What the live view costs the loop: the frame-to-command latency p99 of
//! `sim` (the digital simulation, in this process, on the shipped
//! config/sim.toml) with `--foxglove` and a client subscribed to every
//! channel and reading all it is sent, against the same run with no live
//! view at all, in alternating pairs so both see the same machine.
//!
//! The client is a plain WebSocket (tungstenite) that subscribes with the
//! protocol's JSON `subscribe` and reads every frame until the run ends.
//!
//! Run: `cargo bench --bench live_latency` (RUNS pairs of SECONDS each,
//! default 3 × 10 s); prints each run's p50/p99 and the medians.

use std::net::{TcpListener, TcpStream, UdpSocket};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use aar_hil::config::Config;
use aar_hil::daemon::{self, DaemonOptions, FrameInput, RunSummary};
use aar_hil::live::LiveOptions;
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn run_sim(seconds: u64, out: &Path, fg: &str, live: Option<LiveOptions>) -> RunSummary {
    let cfg = Config::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml").as_path())
        .expect("config/sim.toml");
    let opts = DaemonOptions {
        input: FrameInput::SyntheticWorld { frame_rate_hz: 30.0 },
        duration: Some(Duration::from_secs(seconds)),
        fg_hosts: vec![fg.to_string()],
        hold: false,
        out_dir: out.to_path_buf(),
        model: None,
        screen: None,
        mode: "bench",
        mcap: false,
        debug: None,
        live,
        defects: None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("runtime");
    rt.block_on(daemon::run(cfg, opts, tokio_util::sync::CancellationToken::new())).expect("sim")
}

/// Connects to the live view, subscribes to every channel and reads until
/// `stop`; counts the binary messages read.
fn client(port: u16, stop: Arc<AtomicBool>, read: Arc<AtomicU64>) {
    let deadline = Instant::now() + Duration::from_secs(20);
    let tcp = loop {
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(t) => break t,
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("live view on {port}: {e}"),
        }
    };
    tcp.set_read_timeout(Some(Duration::from_millis(200))).expect("timeout");
    let mut req = format!("ws://127.0.0.1:{port}/").into_client_request().expect("request");
    req.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static("foxglove.sdk.v1"));
    let (mut ws, _) = tungstenite::client(req, tcp).expect("handshake");
    let mut subscribed = false;
    while !stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) if !subscribed => {
                let v: serde_json::Value = serde_json::from_str(&t).expect("json");
                if v["op"] == "advertise" {
                    let subs: Vec<serde_json::Value> = v["channels"]
                        .as_array()
                        .expect("channels")
                        .iter()
                        .enumerate()
                        .map(|(i, c)| serde_json::json!({"id": i + 1, "channelId": c["id"]}))
                        .collect();
                    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                    ws.send(Message::text(msg.to_string())).expect("subscribe");
                    subscribed = true;
                }
            }
            Ok(Message::Binary(_)) => {
                read.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
}

fn main() {
    let (runs, seconds) = (env_or("RUNS", 3), env_or("SECONDS", 10));
    let out = tempfile::tempdir().expect("temp dir");
    // FlightGear's port: bound and never read, so the packets go nowhere;
    // below 32768, as the MP config requires.
    let fg = (30_000..32_000)
        .find_map(|p| UdpSocket::bind(("127.0.0.1", p)).ok())
        .expect("a free UDP port below 32000");
    let fg = fg.local_addr().expect("addr").to_string();
    let (mut without, mut with) = (Vec::new(), Vec::new());
    for i in 0..runs {
        let s = run_sim(seconds, out.path(), &fg, None);
        println!(
            "run {i} without live view: p50 {:.3} ms, p99 {:.3} ms, {} frames",
            s.latency_ms_p50, s.latency_ms_p99, s.frames
        );
        without.push(s.latency_ms_p99);

        let port = TcpListener::bind("127.0.0.1:0").expect("port").local_addr().expect("addr").port();
        let (stop, read) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let c = {
            let (stop, read) = (stop.clone(), read.clone());
            std::thread::spawn(move || client(port, stop, read))
        };
        let s = run_sim(seconds, out.path(), &fg, Some(LiveOptions::new("127.0.0.1".into(), port)));
        stop.store(true, Ordering::Relaxed);
        let _ = c.join();
        let live = s.live.unwrap_or_default();
        println!(
            "run {i} with a subscribed client: p50 {:.3} ms, p99 {:.3} ms, {} frames; {} images, {} states published, {} dropped, {} messages read",
            s.latency_ms_p50,
            s.latency_ms_p99,
            s.frames,
            live.images,
            live.states,
            live.dropped,
            read.load(Ordering::Relaxed)
        );
        with.push(s.latency_ms_p99);
    }
    let (a, b) = (median(without), median(with));
    println!(
        "frame-to-command latency p99, median of {runs} runs of {seconds} s: without {a:.3} ms, with a subscribed client {b:.3} ms, difference {:+.3} ms",
        b - a
    );
}
