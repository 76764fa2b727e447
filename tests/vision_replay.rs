//! `aar-hil replay` end to end on a PNG folder rendered by the synthetic
//! camera, with a calibration file, a marker CSV, a debug directory, and
//! bad frames in the folder (black, a different size).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;

fn write_png(path: &Path, data: &[u8], w: i32, h: i32) {
    let m = Mat::new_rows_cols_with_data(h, 3 * w, data).unwrap();
    let m = m.reshape(3, h).unwrap();
    assert!(imgcodecs::imwrite(path.to_str().unwrap(), &m, &Vector::new()).unwrap());
}

#[test]
fn replay_writes_one_row_per_frame_with_the_fixed_columns() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let mut model = CameraModel::from_hfov(700, 540, 41.0);
    model.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    let cal = dir.path().join("camera.yml");
    model.save_opencv(&cal, Some(0.2)).unwrap();
    let poses = approach_poses(120, 31.0, 9.0)[..8].to_vec();
    let cam =
        SyntheticCamera::new(&model, Scene::with_distractors(), poses, Duration::from_millis(33), 5).unwrap();
    for i in 0..8u64 {
        let f = cam.render(i, &cam.truth(i).unwrap()).unwrap();
        write_png(&frames.join(format!("f{:03}.png", 2 * i)), &f.data, 700, 540);
    }
    // A black frame between f004 and f006, and a frame of another size at the
    // end (the folder reader ends a clip at its first unreadable image).
    write_png(&frames.join("f005.png"), &vec![0u8; 700 * 540 * 3], 700, 540);
    write_png(&frames.join("f099.png"), &vec![90u8; 320 * 240 * 3], 320, 240);
    let csv = dir.path().join("out.csv");
    let debug = dir.path().join("debug");
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("replay")
        .arg(&frames)
        .arg("--calibration")
        .arg(&cal)
        .arg("--markers")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/markers.csv"))
        .arg("--telemetry")
        .arg(&csv)
        .arg("--debug-dir")
        .arg(&debug)
        .args(["--debug-frames", "2"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(stdout.contains("\"frames\":10"), "{stdout}\n{text}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("frame,stamp_ns,status,markers,tx,ty,tz,rx,ry,rz"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 10);
    let status: Vec<&str> = rows.iter().map(|r| r[2]).collect();
    // The first lock is reported once found in three frames in a row (the
    // default `lock_confirm_frames`); the two before say so in `confirming`.
    assert_eq!(&status[..3], ["lost", "lost", "tracking"], "{status:?}");
    let confirming: Vec<&str> = rows.iter().map(|r| r[15]).collect();
    assert_eq!(&confirming[..3], ["1", "2", ""], "{confirming:?}");
    assert_eq!(status[3], "held", "the black frame holds the last pose: {status:?}");
    assert_eq!(status[9], "lost", "the odd-sized frame is a per-frame error: {status:?}");
    assert!(rows[9].last().unwrap().contains("320"), "{:?}", rows[9]);
    for (i, r) in rows.iter().enumerate() {
        if r[2] == "tracking" {
            assert_eq!(r[3], "7", "row {i}: {r:?}");
            let tz: f64 = r[6].parse().unwrap();
            let truth = cam.truth([0, 1, 2, 0, 3, 4, 5, 6, 7, 0][i]).unwrap().translation.vector.z;
            assert!((tz - truth).abs() < 0.1, "row {i}: tz {tz} vs {truth}");
        }
    }
    assert_eq!(status.iter().filter(|s| **s == "tracking").count(), 6, "{status:?}");
    for name in ["000000_saliency.png", "000000_mask.png", "000000_overlay.png", "000001_overlay.png"] {
        assert!(debug.join(name).is_file(), "{name} missing");
    }
    assert!(!debug.join("000002_overlay.png").exists());
}

#[test]
fn missing_inputs_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["replay", "/nonexistent/frames", "--telemetry"])
        .arg(dir.path().join("t.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/frames"));
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["replay", ".", "--calibration", "/nonexistent/cam.yml", "--telemetry"])
        .arg(dir.path().join("t.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/cam.yml"));
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["replay", ".", "--initial-pose", "1,2,-3,0,0,0", "--telemetry", "x.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// Footage of a Bayer sensor with 0.5 % of its photosites hot, demosaiced
/// into PNGs (the camera's own processing): `defect-map` finds them in ten
/// dark frames of the same camera (spread by the demosaic over their
/// neighbours), refuses the lit footage as dark frames, and `replay
/// --defect-map` measures the approach within the corpus's bounds, where
/// without the map the hot spots are taken for LEDs.
#[test]
fn footage_with_hot_sites_is_measured_through_its_dark_frame_map() {
    use aar_hil::report::scorecard::GLOW_RGB;
    use aar_hil::synthetic::appearance::{Appearance, LedProfile};

    let dir = tempfile::tempdir().unwrap();
    let (frames, dark) = (dir.path().join("frames"), dir.path().join("dark"));
    std::fs::create_dir(&frames).unwrap();
    std::fs::create_dir(&dark).unwrap();
    let model = CameraModel::from_hfov(700, 540, 41.0);
    let appearance = Appearance {
        led_profile: LedProfile::Glow { rgb: GLOW_RGB },
        bayer: true,
        hot_pixels: 1890,
        ..Appearance::default()
    };
    let scene = Scene { appearance: appearance.clone(), ..Scene::default() };
    let poses = approach_poses(90, 31.0, 9.0);
    let cam = SyntheticCamera::new(&model, scene.clone(), poses, Duration::from_millis(33), 3).unwrap();
    for i in 0..90u64 {
        let f = cam.render(i, &cam.truth(i).unwrap()).unwrap();
        write_png(&frames.join(format!("f{i:03}.png")), &f.data, 700, 540);
    }
    let black = Mat::new_rows_cols_with_default(540, 700, opencv::core::CV_8UC3, 0.into()).unwrap();
    for seed in 0..10u64 {
        let f = appearance.sensor(&black, scene.noise_sigma_dn, 100 + seed).unwrap();
        write_png(&dark.join(format!("d{seed:02}.png")), f.data_bytes().unwrap(), 700, 540);
    }
    let aar = || Command::new(env!("CARGO_BIN_EXE_aar-hil"));
    let map = dir.path().join("defects.toml");
    let out = aar()
        .args(["-q", "defect-map", "--frames", "10", "--recording"])
        .arg(&dark)
        .arg("--out")
        .arg(&map)
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{line}{}", String::from_utf8_lossy(&out.stderr));
    assert!(line.contains("\"pixel_format\":\"BGR8\""), "{line}");
    let lit = aar()
        .args(["-q", "defect-map", "--frames", "10", "--recording"])
        .arg(&frames)
        .arg("--out")
        .arg(dir.path().join("lit.toml"))
        .output()
        .unwrap();
    assert_eq!(lit.status.code(), Some(2), "lit frames taken as dark");
    assert!(
        String::from_utf8_lossy(&lit.stderr).contains("not dark"),
        "{}",
        String::from_utf8_lossy(&lit.stderr)
    );

    // Range RMS after the first lock (m) and the share of those frames tracked.
    let replay = |defects: Option<&Path>| -> (f64, f64) {
        let csv = dir.path().join("out.csv");
        let mut cmd = aar();
        cmd.arg("-q").arg("replay").arg(&frames).arg("--telemetry").arg(&csv);
        if let Some(m) = defects {
            cmd.arg("--defect-map").arg(m);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        let rows: Vec<Vec<String>> =
            text.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect();
        let first = rows.iter().position(|r| r[2] == "tracking").expect("a first lock");
        let (mut sq, mut n) = (0.0, 0usize);
        for (i, r) in rows.iter().enumerate().skip(first).filter(|(_, r)| r[2] == "tracking") {
            let tz: f64 = r[6].parse().unwrap();
            sq += (tz - cam.truth(i as u64).unwrap().translation.vector.z).powi(2);
            n += 1;
        }
        ((sq / n as f64).sqrt(), n as f64 / (rows.len() - first) as f64)
    };
    let (rms_without, tracked_without) = replay(None);
    let (rms_with, tracked_with) = replay(Some(&map));
    println!(
        "{line}without the map: range RMS {:.1} mm, {:.1} % tracked; with it: {:.1} mm, {:.1} %",
        rms_without * 1e3,
        tracked_without * 100.0,
        rms_with * 1e3,
        tracked_with * 100.0
    );
    assert!(tracked_with >= 0.95 && rms_with <= 0.03, "with the map: {rms_with} m, {tracked_with}");
    assert!(rms_without > 2.0 * rms_with, "the hot spots did not disturb: {rms_without} m without the map");
}

/// A camera driver's `sensor_msgs/msg/CompressedImage` recording (JPEG, as
/// `image_transport`'s `compressed` records it) replays as the same JPEG
/// files in a folder do: the same decoded pixels, marked JPEG by their
/// bytes, row for row the same measurement.
#[test]
fn compressed_images_in_an_mcap_file_replay_as_the_same_jpeg_files() {
    use aar_hil::camera::ros2;
    use aar_hil::report::scorecard::GLOW_RGB;
    use aar_hil::synthetic::appearance::{Appearance, LedProfile};

    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("jpeg");
    std::fs::create_dir(&folder).unwrap();
    let model = CameraModel::from_hfov(700, 540, 41.0);
    let appearance = Appearance { led_profile: LedProfile::Glow { rgb: GLOW_RGB }, ..Appearance::default() };
    let scene = Scene { appearance, ..Scene::default() };
    let n = 60u64;
    let poses = approach_poses(n as usize, 31.0, 9.0);
    let cam = SyntheticCamera::new(&model, scene, poses, Duration::from_millis(33), 4).unwrap();
    let mcap = dir.path().join("compressed.mcap");
    let file = std::fs::File::create(&mcap).unwrap();
    let mut w = mcap::WriteOptions::new().create(std::io::BufWriter::new(file)).unwrap();
    let topic = "/front/image_raw/compressed";
    let channel = aar_hil::camera::recorder::add_compressed_image_channel(&mut w, topic).unwrap();
    let quality = Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 85]);
    for i in 0..n {
        let f = cam.render(i, &cam.truth(i).unwrap()).unwrap();
        let m = Mat::new_rows_cols_with_data(540, 3 * 700, &f.data)
            .unwrap()
            .reshape(3, 540)
            .unwrap()
            .clone_pointee();
        let mut jpeg = Vector::<u8>::new();
        assert!(imgcodecs::imencode(".jpg", &m, &mut jpeg, &quality).unwrap());
        std::fs::write(folder.join(format!("f{i:03}.jpg")), jpeg.as_slice()).unwrap();
        let stamp_ns = 1_700_000_000_000_000_000 + i * 33_333_333;
        let msg = ros2::encode_compressed_image(stamp_ns, "front", "jpeg", jpeg.as_slice());
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: stamp_ns,
            publish_time: stamp_ns,
        };
        w.write_to_known_channel(&header, &msg).unwrap();
    }
    w.finish().unwrap();
    drop(w);

    let rows = |source: &Path, csv: &str, topic: Option<&str>| -> Vec<Vec<String>> {
        let csv = dir.path().join(csv);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_aar-hil"));
        cmd.arg("-q").arg("replay").arg(source).arg("--telemetry").arg(&csv);
        if let Some(t) = topic {
            cmd.args(["--topic", t]);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        // Everything but the stamp: the folder's frames are stamped at 30 fps from 0.
        text.lines()
            .skip(1)
            .map(|l| l.split(',').enumerate().filter(|(k, _)| *k != 1).map(|(_, c)| c.to_string()).collect())
            .collect()
    };
    let from_folder = rows(&folder, "folder.csv", None);
    let from_mcap = rows(&mcap, "mcap.csv", Some(topic));
    assert_eq!(from_mcap.len(), n as usize);
    assert_eq!(from_mcap, from_folder);
    let tracked = from_mcap.iter().filter(|r| r[1] == "tracking").count();
    assert!(tracked >= n as usize - 5, "{tracked} of {n} tracked");
}

/// BT.601 studio-range Y, Cb, Cr of an 8-bit R, G, B (ITU-R BT.601's
/// coefficients, Y 16-235 and chroma 16-240 about 128).
fn ycbcr(r: f64, g: f64, b: f64) -> (f64, f64, f64) {
    (
        16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0,
        128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0,
        128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0,
    )
}

#[test]
fn other_drivers_raw_encodings_replay_twelve_bit_bayer_as_eight_and_four_two_two_within_the_bounds() {
    use aar_hil::camera::bayer::mosaic_rggb_from_bgr;
    use aar_hil::camera::recorder::add_image_channel;
    use aar_hil::camera::ros2::ImageMsg;
    use aar_hil::report::scorecard::GLOW_RGB;
    use aar_hil::synthetic::appearance::{Appearance, LedProfile};

    // The corpus's glow approach, written as a 12-bit Bayer camera's driver
    // writes it (bayer_rggb16, the 8-bit mosaic times 16 plus low bits that
    // only a 12-bit reading drops), as its 8-bit mosaic, and as a 4:2:2 UVC
    // camera's (yuv422_yuy2, each pair's chroma averaged), beside bgr8.
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (700usize, 540usize);
    let model = CameraModel::from_hfov(w as u32, h as u32, 41.0);
    let appearance = Appearance { led_profile: LedProfile::Glow { rgb: GLOW_RGB }, ..Appearance::default() };
    let scene = Scene { appearance, ..Scene::default() };
    let n = 60u64;
    let poses = approach_poses(n as usize, 31.0, 9.0);
    let cam = SyntheticCamera::new(&model, scene, poses.clone(), Duration::from_millis(33), 4).unwrap();
    let mcap = dir.path().join("drivers.mcap");
    let file = std::fs::File::create(&mcap).unwrap();
    let mut writer = mcap::WriteOptions::new().create(std::io::BufWriter::new(file)).unwrap();
    let topics = ["/bgr8", "/bayer8", "/bayer12", "/yuyv"];
    let channels: Vec<u16> = topics.iter().map(|t| add_image_channel(&mut writer, t).unwrap()).collect();
    for i in 0..n {
        let f = cam.render(i, &cam.truth(i).unwrap()).unwrap();
        let mosaic = mosaic_rggb_from_bgr(&f.data, w, h);
        let bayer12: Vec<u8> = mosaic
            .iter()
            .enumerate()
            .flat_map(|(k, &v)| (u16::from(v) * 16 + (k % 16) as u16).to_le_bytes())
            .collect();
        let mut yuyv = Vec::with_capacity(w * h * 2);
        for pair in f.data.chunks_exact(6) {
            let (y0, cb0, cr0) = ycbcr(f64::from(pair[2]), f64::from(pair[1]), f64::from(pair[0]));
            let (y1, cb1, cr1) = ycbcr(f64::from(pair[5]), f64::from(pair[4]), f64::from(pair[3]));
            let q = |v: f64| v.round().clamp(0.0, 255.0) as u8;
            yuyv.extend_from_slice(&[q(y0), q((cb0 + cb1) / 2.0), q(y1), q((cr0 + cr1) / 2.0)]);
        }
        let stamp_ns = 1_700_000_000_000_000_000 + i * 33_333_333;
        let bodies: [(&str, u32, &[u8]); 4] = [
            ("bgr8", 3, &f.data),
            ("bayer_rggb8", 1, &mosaic),
            ("bayer_rggb16", 2, &bayer12),
            ("yuv422_yuy2", 2, &yuyv),
        ];
        for (&channel_id, (encoding, bytes_per_px, data)) in channels.iter().zip(bodies) {
            let msg = ImageMsg {
                stamp_ns,
                frame_id: "camera".into(),
                height: h as u32,
                width: w as u32,
                encoding: encoding.into(),
                is_bigendian: false,
                step: w as u32 * bytes_per_px,
                data,
            };
            let header = mcap::records::MessageHeader {
                channel_id,
                sequence: i as u32,
                log_time: stamp_ns,
                publish_time: stamp_ns,
            };
            writer.write_to_known_channel(&header, &msg.encode()).unwrap();
        }
    }
    writer.finish().unwrap();
    drop(writer);

    // (stderr, rows: every column but the frame index).
    let replay = |topic: &str, extra: &[&str]| -> (String, Vec<Vec<String>>) {
        let csv = dir.path().join(format!("{}.csv", topic.trim_start_matches('/')));
        let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
            .arg("replay")
            .arg(&mcap)
            .args(["--topic", topic])
            .args(extra)
            .arg("--telemetry")
            .arg(&csv)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{topic}: {stderr}");
        let text = std::fs::read_to_string(&csv).unwrap();
        (stderr, text.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect())
    };
    let (_, bayer8) = replay("/bayer8", &[]);
    let (_, bayer12) = replay("/bayer12", &["--sample-bits", "12"]);
    assert_eq!(bayer12, bayer8, "12-bit samples read as 12 bits are the 8-bit mosaic");
    let (stderr, as_sixteen) = replay("/bayer12", &[]);
    assert!(stderr.contains("--sample-bits"), "no hint to the 12-bit samples read as 16:\n{stderr}");
    let tracked = |rows: &[Vec<String>]| rows.iter().filter(|r| r[2] == "tracking").count();
    assert_eq!(tracked(&as_sixteen), 0, "an almost black mosaic was tracked");

    // 4:2:2 halves the chroma's horizontal resolution: within the corpus's
    // bounds of the truth, like the bgr8 frames it was made from.
    let (_, bgr8) = replay("/bgr8", &[]);
    let (_, yuyv) = replay("/yuyv", &[]);
    let range_rms = |rows: &[Vec<String>]| {
        let e: Vec<f64> = rows
            .iter()
            .zip(&poses)
            .filter(|(r, _)| r[2] == "tracking")
            .map(|(r, p)| r[6].parse::<f64>().unwrap() - p.translation.vector.z)
            .collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt()
    };
    let (rms_bgr, rms_yuyv, rms_bayer) = (range_rms(&bgr8), range_rms(&yuyv), range_rms(&bayer8));
    println!(
        "bgr8 {} tracked, range RMS {:.1} mm; yuv422_yuy2 {} tracked, {:.1} mm; bayer_rggb16 at 12 bits as bayer_rggb8 {} tracked, {:.1} mm",
        tracked(&bgr8),
        rms_bgr * 1e3,
        tracked(&yuyv),
        rms_yuyv * 1e3,
        tracked(&bayer8),
        rms_bayer * 1e3
    );
    assert!(tracked(&yuyv) >= n as usize - 5, "yuv422_yuy2: {} of {n} tracked", tracked(&yuyv));
    assert!(rms_yuyv < 0.03, "yuv422_yuy2: range RMS {:.1} mm", rms_yuyv * 1e3);
    assert!(tracked(&bayer8) >= n as usize - 5, "bayer: {} of {n} tracked", tracked(&bayer8));
}
