//! The Aravis source against the real GigE Vision emulator
//! (`arv-fake-gv-camera-0.8`, Debian package aravis-tools) on 127.0.0.1:
//! frame rate, settings read back, recording and replay, disconnect and
//! reconnect, and a 60 s recording at the Manta's format and rate.
//!
//! Every test starts its own emulator and kills only that process (a Drop
//! guard, so also on failure). The emulators all bind 127.0.0.1:3956, so the
//! tests run one at a time: a nextest test group (`.config/nextest.toml`)
//! and, for plain `cargo test`, an exclusive file lock.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

use aar_hil::camera::aravis::AravisCamera;
use aar_hil::camera::config::{AravisConfig, Region};
use aar_hil::camera::recorder::{self, McapRecorder};
use aar_hil::camera::replay::{self, Pace, ReplayOptions};
use aar_hil::camera::{CameraError, Frame, FrameSource, PixelFormat, bayer};

use common::emulator::{Emulator, lock_emulator};

/// The rig's format and rate, on the emulator's sensor cut to the Manta's 1292x964.
fn manta_like() -> AravisConfig {
    AravisConfig {
        address: "127.0.0.1".into(),
        pixel_format: "BayerRG8".into(),
        exposure_us: 5000.0,
        frame_rate_hz: 30.0,
        region: Some(Region { x: 0, y: 0, width: 1292, height: 964 }),
        ..AravisConfig::default()
    }
}

/// The next frame, skipping loss reports, within `limit`.
fn first_frame(cam: &mut AravisCamera, limit: Duration) -> Frame {
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < limit, "no frame from the emulator within {limit:?}");
        match cam.next_frame() {
            Ok(Some(f)) => return f,
            Ok(None) => panic!("the camera source ended"),
            Err(CameraError::Lost { .. }) => {}
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn emulator_streams_at_30_fps_with_the_configured_settings() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("AARFPS");
    let cfg = AravisConfig { packet_size_bytes: Some(4000), gain_db: 3.0, ..manta_like() };
    let mut cam = AravisCamera::open(&cfg).unwrap();
    let first = first_frame(&mut cam, Duration::from_secs(10));
    assert_eq!((first.width, first.height, first.format), (1292, 964, PixelFormat::BayerRg8));

    let rb = cam.read_back().expect("settings read back at connection");
    println!("read back: {rb:?}");
    assert_eq!(rb.pixel_format, "BayerRG8");
    assert_eq!(rb.region, [0, 0, 1292, 964]);
    assert!((rb.exposure_us - 5000.0).abs() < 1.0, "{}", rb.exposure_us);
    assert!((rb.gain_db - 3.0).abs() < 0.01, "{}", rb.gain_db);
    assert!((rb.frame_rate_hz - 30.0).abs() < 0.1, "{}", rb.frame_rate_hz);
    assert_eq!(rb.packet_size_bytes, Some(4000));
    assert_eq!(rb.payload_bytes, 1292 * 964);
    // The emulator has no FixedRate trigger source, so it must be left free-running.
    assert_eq!(rb.trigger, "free run");

    let window = Duration::from_secs(4);
    let t0 = Instant::now();
    let (mut n, mut last_stamp) = (0u64, first.stamp_ns);
    while t0.elapsed() < window {
        let f = cam.next_frame().unwrap().unwrap();
        assert!(f.stamp_ns > last_stamp, "timestamps must increase");
        last_stamp = f.stamp_ns;
        n += 1;
    }
    let fps = n as f64 / t0.elapsed().as_secs_f64();
    let counters = cam.counters();
    println!("received {n} frames in {:?}: {fps:.2} frames/s; counters {counters:?}", t0.elapsed());
    assert!(fps >= 25.0, "{fps:.2} frames/s");
    assert!(counters.completed >= n);

    // An emulator frame demosaics to BGR of the same size.
    let bgr = bayer::to_bgr(&first).unwrap();
    assert_eq!((bgr.width, bgr.height, bgr.data.len()), (1292, 964, 1292 * 964 * 3));
}

/// Passes frames through and keeps them, to compare with the replay.
struct Tee<'a> {
    inner: &'a mut dyn FrameSource,
    seen: Vec<Frame>,
}

impl FrameSource for Tee<'_> {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        let f = self.inner.next_frame()?;
        if let Some(f) = &f {
            self.seen.push(f.clone());
        }
        Ok(f)
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
}

fn tmp_file(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("aar-hil-emu-{name}-{}.mcap", std::process::id()))
}

#[test]
fn a_recording_from_the_emulator_replays_frame_for_frame() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("AARREC");
    let mut cam = AravisCamera::open(&manta_like()).unwrap();
    first_frame(&mut cam, Duration::from_secs(10));
    let path = tmp_file("replay");
    let mut tee = Tee { inner: &mut cam, seen: Vec::new() };
    let rec = McapRecorder::create(&path, None).unwrap();
    let stats = recorder::record(
        &mut tee,
        rec,
        Some(Duration::from_secs(2)),
        &tokio_util::sync::CancellationToken::new(),
    )
    .unwrap();
    println!("recorded {stats:?}");
    assert_eq!(stats.dropped_in_recorder, 0);
    assert_eq!(stats.frames_written, tee.seen.len() as u64);
    assert!(stats.frames_written >= 45, "{stats:?}");

    let opts = ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() };
    let mut replayed = replay::open(&path, &opts).unwrap();
    for (i, want) in tee.seen.iter().enumerate() {
        let got = replayed.next_frame().unwrap().unwrap_or_else(|| panic!("replay ended at frame {i}"));
        assert_eq!(got.stamp_ns, want.stamp_ns, "frame {i} timestamp");
        assert_eq!((got.width, got.height, got.format), (want.width, want.height, want.format));
        assert!(got.data == want.data, "frame {i} pixels differ");
    }
    assert!(replayed.next_frame().unwrap().is_none());
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_killed_emulator_is_reported_and_frames_resume_after_its_restart() {
    let t_start = Instant::now();
    let _lock = lock_emulator();
    println!("lock after {:?}", t_start.elapsed());
    let emu = Emulator::start("AARDIS");
    let cfg = AravisConfig {
        frame_timeout_ms: 1000,
        reconnect_initial_ms: 200,
        reconnect_max_ms: 1000,
        region: Some(Region { x: 0, y: 0, width: 640, height: 480 }),
        ..manta_like()
    };
    let mut cam = AravisCamera::open(&cfg).unwrap();
    first_frame(&mut cam, Duration::from_secs(10));
    println!("first frame after {:?}", t_start.elapsed());
    for _ in 0..10 {
        cam.next_frame().unwrap().unwrap();
    }

    drop(emu);
    let killed_at = Instant::now();
    let reason = loop {
        assert!(killed_at.elapsed() < Duration::from_secs(10), "the loss was not reported");
        match cam.next_frame() {
            Ok(Some(_)) => {} // frames already in flight
            Err(CameraError::Lost { reason, .. }) => break reason,
            other => panic!("unexpected {other:?}"),
        }
    };
    let reported_after = killed_at.elapsed();
    println!("loss reported {reported_after:?} after the kill: {reason}");

    // While it is away the source keeps returning control to the caller,
    // with the reason, and keeps retrying in the background.
    let away = Instant::now();
    let mut outage_reports = Vec::new();
    while away.elapsed() < Duration::from_secs(3) {
        let t = Instant::now();
        match cam.next_frame() {
            Err(CameraError::Lost { reason, .. }) => outage_reports.push((t.elapsed(), reason)),
            other => panic!("unexpected while the emulator is away: {other:?}"),
        }
        assert!(t.elapsed() < Duration::from_millis(2500), "next_frame blocked {:?}", t.elapsed());
    }
    println!("while away: {outage_reports:?}");
    assert!(!outage_reports.is_empty());

    let _emu = Emulator::start("AARDIS");
    let restarted_at = Instant::now();
    let mut lost_reports = 0;
    let frame = loop {
        assert!(restarted_at.elapsed() < Duration::from_secs(10), "frames did not resume within 10 s");
        match cam.next_frame() {
            Ok(Some(f)) => break f,
            Err(CameraError::Lost { reason, .. }) => {
                lost_reports += 1;
                println!("  while reconnecting: {reason}");
            }
            other => panic!("unexpected {other:?}"),
        }
    };
    let resumed_after = restarted_at.elapsed();
    let counters = cam.counters();
    println!(
        "frames resumed {resumed_after:?} after the restart ({lost_reports} more loss reports); frame {}x{}; counters {counters:?}",
        frame.width, frame.height
    );
    assert!(counters.losses >= 1 && counters.connects >= 2, "{counters:?}");
    // And it keeps streaming.
    for _ in 0..5 {
        cam.next_frame().unwrap().unwrap();
    }
    let t = Instant::now();
    drop(cam);
    println!("source closed in {:?}", t.elapsed());
}

/// The shipped rig config, pointed at the emulator with the Manta's region.
fn emulator_config(dir: &Path) -> PathBuf {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/hil.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let text = text.replace(
        "address = \"192.168.10.20\"",
        "address = \"127.0.0.1\"\nregion = { x = 0, y = 0, width = 1292, height = 964 }",
    );
    assert!(text.contains("127.0.0.1"));
    let path = dir.join("hil.toml");
    // The config's files are named relative to it: the LED layout beside it.
    std::fs::write(
        &path,
        text.replace("\"markers.csv\"", &format!("\"{}\"", shipped.with_file_name("markers.csv").display())),
    )
    .unwrap();
    path
}

fn json_u64(line: &str, key: &str) -> u64 {
    let at = line.find(&format!("\"{key}\":")).unwrap_or_else(|| panic!("{key} not in {line}"));
    let rest = &line[at + key.len() + 3..];
    rest[..rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len())].parse().unwrap()
}

/// The recorder's acceptance figure: 60 s at 30 fps, 1292x964 BayerRG8, no frame dropped in the recorder.
#[test]
fn sixty_seconds_of_bayer_at_30_fps_record_without_a_drop() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("AAR60S");
    let dir = tempfile::tempdir().unwrap();
    let config = emulator_config(dir.path());
    let out = tmp_file("60s");
    let t0 = Instant::now();
    let output = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "record", "--duration", "60", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "{:?}", output.status);
    println!("record took {:?}", t0.elapsed());
    let line = stdout.lines().last().unwrap();
    let written = json_u64(line, "frames_written");
    assert_eq!(json_u64(line, "dropped_in_recorder"), 0, "{line}");
    assert_eq!(json_u64(line, "dropped_downstream"), 0, "{line}");
    assert_eq!(
        json_u64(line, "completed"),
        written,
        "every frame the camera delivered is in the file: {line}"
    );
    assert!(written >= 60 * 25, "{written} frames in 60 s");
    let size = std::fs::metadata(&out).unwrap().len();
    // The file's summary counts every one of them on the image topic. (The
    // frame-for-frame check is the 2 s test: decoding 1.2 GB here in a debug
    // build would take longer than the recording.)
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a finished file has a summary");
    let stats = summary.stats.expect("statistics record");
    let image_channel = summary.channels.values().find(|c| c.topic == "/camera/image").unwrap().id;
    assert_eq!(stats.channel_message_counts.get(&image_channel).copied(), Some(written));
    let span_s = (stats.message_end_time - stats.message_start_time) as f64 / 1e9;
    println!("{written} frames, {size} bytes, log times spanning {span_s:.2} s");
    assert!(span_s > 58.0, "{span_s}");
    std::fs::remove_file(&out).unwrap();
}

#[test]
fn cameras_lists_the_emulator_with_its_serial_and_address() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("AARLIST");
    let t0 = Instant::now();
    let listed = loop {
        let out = Command::new(env!("CARGO_BIN_EXE_aar-hil")).args(["-q", "cameras"]).output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        if text.contains("AARLIST") || t0.elapsed() > Duration::from_secs(10) {
            break text;
        }
    };
    println!("{listed}");
    let line = listed.lines().find(|l| l.contains("serial AARLIST")).expect("the emulator is listed");
    assert!(line.starts_with("Aravis\tFake\t") && line.contains("\t127.0.0.1\t"), "{line}");
}

/// A camera named by the serial number on its label (`--camera PROBE1`,
/// `[camera.aravis] address = "PROBE1"`) is found through discovery, for
/// the source and for `record`; an unknown serial says which cameras answered.
#[test]
fn a_camera_is_found_by_its_serial_number() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("PROBE1");
    let cfg = AravisConfig { address: "PROBE1".into(), ..manta_like() };
    let mut cam = AravisCamera::open(&cfg).unwrap();
    let f = first_frame(&mut cam, Duration::from_secs(15));
    assert_eq!((f.width, f.height), (1292, 964));
    assert_eq!(cam.read_back().expect("settings read back").serial, "PROBE1");
    drop(cam);

    let out = tmp_file("serial");
    let output = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "record", "--duration", "5", "--camera", "PROBE1", "--config"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/hil.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}{}", String::from_utf8_lossy(&output.stderr));
    let written = json_u64(stdout.lines().last().unwrap(), "frames_written");
    std::fs::remove_file(&out).ok();
    // Discovery and opening take part of the 5 s; frames must then flow.
    assert!(written >= 5, "{written} frames in 5 s from the camera named by its serial: {stdout}");

    let mut cam = AravisCamera::open(&AravisConfig { address: "NOSUCH".into(), ..manta_like() }).unwrap();
    match cam.next_frame() {
        Err(CameraError::Lost { reason, .. }) => {
            assert!(reason.contains("\"NOSUCH\"") && reason.contains("serial PROBE1"), "{reason}")
        }
        other => panic!("expected the camera lost, got {other:?}"),
    }
}

/// Starts `aar-hil screen-camera --scene SCENE` for `seconds` on the
/// shipped settings with `from` replaced by `to`
/// ([`common::emulator::screen_camera_settings`]), and waits for its
/// serving line.
fn start_screen_camera(dir: &Path, scene: &str, seconds: &str, from: &str, to: &str) -> std::process::Child {
    let settings = common::emulator::screen_camera_settings(dir, from, to);
    let mut camera = std::process::Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "screen-camera", "--scene", scene, "--duration", seconds, "--config"])
        .arg(&settings)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap();
    let mut ready = String::new();
    let mut stdout = std::io::BufReader::new(camera.stdout.take().unwrap());
    std::io::BufRead::read_line(&mut stdout, &mut ready).unwrap();
    assert!(ready.contains("\"serving\":\"127.0.0.1\""), "{ready}");
    camera
}

/// The rig's calibration through a camera whose lens has lateral colour:
/// `aar-hil screen-camera` shows its chessboard to a lens that images red
/// 0.1 % larger than green and blue 0.1 % smaller, and sends the Bayer
/// frames over GVCP/GVSP on 127.0.0.1; `aar-hil calibrate --camera` picks
/// views from that stream, demosaics them and must measure both
/// magnifications and print the `[vision]` line that corrects them.
#[test]
fn calibrating_through_the_camera_measures_its_lens_lateral_colour() {
    let _lock = lock_emulator();
    let dir = tempfile::tempdir().unwrap();
    let mut camera = start_screen_camera(
        dir.path(),
        "chessboard",
        "90",
        "defocus_sigma_px = 0.8",
        "defocus_sigma_px = 0.8\nlateral_colour = 0.001",
    );

    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "calibrate", "--camera", "127.0.0.1", "--board", "9x6", "--square", "0.02"])
        .args(["--views", "12", "--timeout", "60", "--out"])
        .arg(dir.path().join("camera.yml"))
        .arg("--views-dir")
        .arg(dir.path().join("views"))
        .output()
        .unwrap();
    let _ = camera.kill();
    let _ = camera.wait();
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "calibrate --camera failed:\n{report}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{report}");
    let line = report.lines().find(|l| l.starts_with("lateral colour red x")).expect("a lateral colour line");
    let number_after = |key: &str| -> f64 {
        let rest = &line[line.find(key).unwrap() + key.len()..];
        rest.split([',', ' ']).next().unwrap().parse().unwrap()
    };
    let (red, blue) = (number_after("red x"), number_after("blue x"));
    // Demosaicing and the sensor's noise on a 20 mm board at 0.55-0.9 m:
    // a twentieth of the effect is the tolerance.
    assert!((red - 1.001).abs() < 5e-5, "red {red} against 1.001");
    assert!((blue - 0.999).abs() < 5e-5, "blue {blue} against 0.999");
    assert!(report.contains("lateral_colour = [1.00"), "{report}");
}

/// A sensor with hot photosites, the lens capped: `aar-hil screen-camera
/// --scene dark` plants 400 hot sites in its mosaic (each 120-255 DN at the
/// 8 ms the rig's config sets); `aar-hil defect-map --camera` takes 20 dark
/// frames over GVCP/GVSP on 127.0.0.1 and must find every one of them and
/// nothing else; the map must then clear a fresh frame of them.
#[test]
fn the_hot_sites_of_a_capped_camera_are_mapped_and_replaced() {
    use aar_hil::camera::defects::DefectMap;
    use aar_hil::synthetic::hot_sites::distinct_positions;

    let _lock = lock_emulator();
    let dir = tempfile::tempdir().unwrap();
    let mut camera = start_screen_camera(dir.path(), "dark", "60", "# hot_sites = 0", "\nhot_sites = 400");

    let map_path = dir.path().join("defects.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "defect-map", "--camera", "127.0.0.1", "--frames", "20", "--config"])
        .arg(emulator_config(dir.path()))
        .arg("--out")
        .arg(&map_path)
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "defect-map failed:\n{line}{}", String::from_utf8_lossy(&out.stderr));
    println!("{line}");
    let map = DefectMap::load(&map_path).unwrap();
    assert_eq!((map.width_px, map.height_px, map.pixel_format), (1292, 964, PixelFormat::BayerRg8));
    let planted = distinct_positions(1292, 964, 400);
    let found: Vec<(u32, u32)> = map.sites.iter().map(|s| (s.x, s.y)).collect();
    assert_eq!(found, planted, "the map's sites against the emulator's");
    assert!(line.contains(&format!("\"hot_sites\":{}", planted.len())), "{line}");

    // A fresh frame at the same settings: hot before, dark after.
    let mut cam = AravisCamera::open(&AravisConfig { exposure_us: 8000.0, ..manta_like() }).unwrap();
    let frame = first_frame(&mut cam, Duration::from_secs(10));
    drop(cam);
    let _ = camera.kill();
    let _ = camera.wait();
    let brightest = |f: &Frame| f.data.iter().copied().max().unwrap();
    assert!(brightest(&frame) >= 250, "the raw frame's brightest site reads {}", brightest(&frame));
    let cleared = map.correct(&frame).unwrap();
    assert!(brightest(&cleared) <= 10, "after the map the brightest site reads {}", brightest(&cleared));
}

/// How much a demosaiced picture changes from each pixel to its neighbour
/// one up and one right, DN per channel. Aravis's fake camera draws a jet
/// colour map of a ramp in x + y, so the picture is the same along each such
/// diagonal, where the mosaic's sites alternate red and blue (or green and
/// green): read with the green sites where they are it stays the same
/// there, read with them a pixel off it alternates.
fn diagonal_change_dn(bgr: &Frame) -> f64 {
    let (w, h) = (bgr.width as usize, bgr.height as usize);
    let (mut sum, mut n) = (0.0, 0usize);
    for y in (9..h - 8).step_by(5) {
        for x in 8..w - 9 {
            for c in 0..3 {
                let a = f64::from(bgr.data[(y * w + x) * 3 + c]);
                let b = f64::from(bgr.data[((y - 1) * w + x + 1) * 3 + c]);
                sum += (a - b).abs();
                n += 1;
            }
        }
    }
    sum / n as f64
}

/// How red changes from each pixel to the next one of its row, DN, where
/// the jet map runs from cyan to yellow (green full, red and blue between):
/// the ramp rises along x, so red rises there when red and blue are where
/// they should be, and falls when they are swapped.
fn red_slope_dn(bgr: &Frame) -> f64 {
    let (w, h) = (bgr.width as usize, bgr.height as usize);
    let px = |x: usize, y: usize, c: usize| f64::from(bgr.data[(y * w + x) * 3 + c]);
    let (mut sum, mut n) = (0.0, 0usize);
    for y in (8..h - 8).step_by(3) {
        for x in 8..w - 9 {
            let mid = |v: f64| (40.0..=215.0).contains(&v);
            if px(x, y, 1) >= 250.0 && px(x + 1, y, 1) >= 250.0 && mid(px(x, y, 2)) && mid(px(x, y, 0)) {
                sum += px(x + 1, y, 2) - px(x, y, 2);
                n += 1;
            }
        }
    }
    assert!(n > 1000, "only {n} pixels between cyan and yellow");
    sum / n as f64
}

#[test]
fn each_bayer_order_of_the_emulator_is_read_as_genicam_names_it() {
    let _lock = lock_emulator();
    let _emu = Emulator::start("AARCFA");
    // (name, format, whether the emulator draws red where GenICam puts red)
    let orders = [
        ("BayerRG8", PixelFormat::BayerRg8, false),
        ("BayerGR8", PixelFormat::BayerGr8, true),
        ("BayerGB8", PixelFormat::BayerGb8, true),
        ("BayerBG8", PixelFormat::BayerBg8, false),
    ];
    for (name, format, red_where_named) in orders {
        let cfg = AravisConfig { pixel_format: name.into(), ..manta_like() };
        let mut cam = AravisCamera::open(&cfg).unwrap();
        let raw = first_frame(&mut cam, Duration::from_secs(10));
        assert_eq!(raw.format, format, "{name}");
        assert_eq!(cam.read_back().unwrap().pixel_format, name);
        let bgr = bayer::to_bgr(&raw).unwrap();
        let (along, slope) = (diagonal_change_dn(&bgr), red_slope_dn(&bgr));
        // The same bytes read with the green sites a pixel off.
        let off = orders
            .iter()
            .filter(|(_, f, _)| (f.genicam_name().starts_with("BayerG")) != name.starts_with("BayerG"))
            .map(|(_, f, _)| {
                let other =
                    Frame::new(raw.seq, raw.width, raw.height, *f, raw.data.clone(), raw.stamp_ns).unwrap();
                diagonal_change_dn(&bayer::to_bgr(&other).unwrap())
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "{name}: {along:.2} DN along the diagonals ({off:.2} with the green sites a pixel off); \
             red {slope:+.2} DN a pixel from cyan to yellow"
        );
        assert!(along * 4.0 < off, "{name}: {along:.2} against {off:.2} DN");
        // Aravis 0.8's fake camera draws its BayerRG8 and BayerBG8 mosaics
        // with red and blue swapped (docs/aravis.md, "The fake cameras").
        let sign = if red_where_named { 1.0 } else { -1.0 };
        assert!(slope * sign > 1.0, "{name}: red changes {slope:+.2} DN a pixel");
    }
}
