//! `aar-hil record` as a process: SIGINT finishes the file properly, and a
//! SIGKILLed recording stays readable up to its last complete chunk. The
//! source is an image-folder replay (no camera needed), looped in real time.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use aar_hil::camera::replay::{self, Pace, ReplayOptions};
use aar_hil::camera::{CameraError, Frame};
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;

const W: usize = 320;
const H: usize = 240;
const IMAGES: usize = 8;

/// A recorder process, killed (by PID) if the test leaves it running.
struct Recorder(Child);

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A folder of noise images (noise, so that chunks compress little and a
/// couple of seconds of recording spans many chunks) and a config replaying it.
fn setup(name: &str) -> (PathBuf, PathBuf, Vec<Vec<u8>>) {
    let dir = std::env::temp_dir().join(format!("aar-hil-rec-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    let mut state = 0x2545_f491_u32 ^ name.len() as u32;
    let mut all = Vec::new();
    for i in 0..IMAGES {
        let px: Vec<u8> = (0..W * H * 3)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                (state >> 24) as u8
            })
            .collect();
        let mat = Mat::new_rows_cols_with_data::<u8>(H as i32, (W * 3) as i32, &px).unwrap();
        let mat = mat.reshape(3, H as i32).unwrap();
        let mut buf = Vector::<u8>::new();
        assert!(imgcodecs::imencode_def(".png", &mat, &mut buf).unwrap());
        std::fs::write(images.join(format!("{i:04}.png")), buf.as_slice()).unwrap();
        all.push(px);
    }
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
    let mut text = std::fs::read_to_string(&shipped).unwrap();
    text.push_str(&format!(
        "\n[camera]\nsource = \"replay\"\n\n[camera.replay]\npath = \"{}\"\npace = \"real_time\"\nlooping = true\nframe_rate_hz = 30.0\n",
        images.display()
    ));
    let config = dir.join("record.toml");
    // The config's files are named relative to it: the LED layout beside it.
    std::fs::copy(shipped.with_file_name("markers.csv"), dir.join("markers.csv")).unwrap();
    std::fs::write(&config, text).unwrap();
    (dir, config, all)
}

fn start(config: &Path, out: &Path) -> Recorder {
    let child = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "record", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    Recorder(child)
}

/// Reads a recording back as fast as possible: the frames, and how it ended.
fn read_back(path: &Path) -> (Vec<Frame>, Option<CameraError>) {
    let opts = ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() };
    let mut src = replay::open(path, &opts).unwrap();
    let mut frames = Vec::new();
    loop {
        match src.next_frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => return (frames, None),
            Err(e) => return (frames, Some(e)),
        }
    }
}

/// Every frame in the file is the folder's image it claims to be, in order.
fn check_frames(frames: &[Frame], images: &[Vec<u8>]) {
    for (i, f) in frames.iter().enumerate() {
        assert_eq!((f.width as usize, f.height as usize), (W, H));
        assert!(f.data[..] == images[i % IMAGES][..], "frame {i} pixels differ from image {}", i % IMAGES);
    }
    assert!(frames.windows(2).all(|w| w[1].stamp_ns > w[0].stamp_ns), "timestamps must increase");
}

fn wait_for_file(path: &Path, min_len: u64) {
    let t0 = Instant::now();
    while std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) < min_len {
        assert!(t0.elapsed() < Duration::from_secs(20), "the recorder wrote nothing");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_sigkilled_recording_is_readable_up_to_its_last_complete_chunk() {
    let (dir, config, images) = setup("kill");
    let out = dir.join("killed.mcap");
    let mut rec = start(&config, &out);
    // Several chunks (about 1 MiB uncompressed, ~4 frames each) on disk, then SIGKILL.
    wait_for_file(&out, 6 << 20);
    rec.0.kill().unwrap();
    rec.0.wait().unwrap();
    let size = std::fs::metadata(&out).unwrap().len();
    let (frames, end) = read_back(&out);
    println!("killed at {size} bytes: {} frames readable, then {end:?}", frames.len());
    assert!(frames.len() >= 20, "{} frames", frames.len());
    check_frames(&frames, &images);
    // No summary or end magic was written: the reader says so, naming the file and frame.
    let end = end.expect("a killed file has no end marker").to_string();
    assert!(end.contains("truncated") && end.contains("killed.mcap"), "{end}");
    assert!(end.contains(&format!("(frame {})", frames.len())), "{end}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigint_finishes_the_file_properly() {
    let (dir, config, images) = setup("int");
    let out = dir.join("interrupted.mcap");
    let mut rec = start(&config, &out);
    wait_for_file(&out, 2 << 20);
    let pid = rec.0.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let t0 = Instant::now();
    let output = loop {
        if let Some(status) = rec.0.try_wait().unwrap() {
            break status;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "the recorder did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(output.success(), "{output:?}");
    let mut stdout = String::new();
    std::io::Read::read_to_string(rec.0.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    let line = stdout.lines().last().unwrap_or_default().to_string();
    let at = line.find("\"frames_written\":").unwrap() + "\"frames_written\":".len();
    let written: usize = line[at..].split(',').next().unwrap().parse().unwrap();
    let (frames, end) = read_back(&out);
    println!("SIGINT after {written} frames: {line}");
    assert!(end.is_none(), "a finished file ends cleanly: {end:?}");
    assert_eq!(frames.len(), written);
    check_frames(&frames, &images);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_camera_model_is_recorded_alongside_as_camera_info() {
    let (dir, config, _images) = setup("info");
    let out = dir.join("with-info.mcap");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/nominal-700x540.yml");
    let status = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["-q", "record", "--duration", "1", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .arg("--calibration")
        .arg(&model)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a finished file has a summary");
    let info = summary
        .channels
        .values()
        .find(|c| c.topic == "/camera/camera_info")
        .expect("a /camera/camera_info channel");
    assert_eq!(info.schema.as_ref().map(|s| s.name.as_str()), Some("sensor_msgs/msg/CameraInfo"));
    let stats = summary.stats.expect("statistics");
    assert!(stats.channel_message_counts.get(&info.id).copied().unwrap_or(0) >= 1);
    std::fs::remove_dir_all(&dir).unwrap();
}
