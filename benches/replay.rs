//! Replay throughput: reading a 700x540 BGR8 MCAP recording (our recorder's
//! format: ROS 2 Image in CDR, zstd chunks) as fast as possible. The target
//! is more than 1000 frames/s on a 2-core machine. Two recordings:
//! "rendered" (a clean moving gradient, like the synthetic camera's frames)
//! and "noisy" (the same with 3 bits of noise in every byte, the worst case
//! for any compressor).
//!
//! Baseline in the same run: reading the same file's bytes with `std::fs::read`
//! (page cache to memory), the floor any reader pays.
//!
//! Run: `cargo bench --bench replay`. Besides criterion's report it prints
//! the median frames/s of its own passes, so the figure is one line.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use criterion::{Criterion, Throughput};

use aar_hil::camera::recorder::McapRecorder;
use aar_hil::camera::replay::{self, Pace, ReplayOptions};
use aar_hil::camera::{Frame, PixelFormat};

const W: u32 = 700;
const H: u32 = 540;
const FRAMES: u64 = 300;

/// A sky-like gradient that moves from frame to frame; with `noise`, the low
/// 3 bits carry pseudo-random sensor noise, which LZ4 cannot compress (the
/// worst case: the file is nearly as big as the pixels).
fn make_recording(path: &Path, noise: bool) {
    let mut rec = McapRecorder::create(path, None).unwrap();
    let mut state = 0x9e37_79b9_u32;
    for i in 0..FRAMES {
        let mut data = Vec::with_capacity((W * H * 3) as usize);
        for y in 0..H {
            for x in 0..W {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                let noise = if noise { (state >> 29) as u8 } else { 0 };
                let g = ((x + y + i as u32 * 3) / 5) as u8;
                data.extend_from_slice(&[
                    200u8.wrapping_sub(g / 4) ^ noise,
                    150u8.wrapping_add(g / 8) ^ noise,
                    g ^ noise,
                ]);
            }
        }
        let frame = Frame::new(i, W, H, PixelFormat::Bgr8, data, i * 33_333_333).unwrap();
        rec.write(&frame).unwrap();
    }
    rec.finish().unwrap();
}

fn replay_all(path: &Path) -> u64 {
    let opts = ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() };
    let mut src = replay::open(path, &opts).unwrap();
    let mut n = 0;
    while let Some(f) = src.next_frame().unwrap() {
        black_box(&f.data);
        n += 1;
    }
    assert_eq!(n, FRAMES);
    n
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut c = Criterion::default().sample_size(10).configure_from_args();
    let mut figures = Vec::new();
    for (name, noise) in [("rendered", false), ("noisy", true)] {
        let path: PathBuf =
            std::env::temp_dir().join(format!("aar-hil-bench-replay-{name}-{}.mcap", std::process::id()));
        make_recording(&path, noise);
        let size = std::fs::metadata(&path).unwrap().len();
        println!(
            "{name} recording: {FRAMES} frames {W}x{H} bgr8, {:.1} MB on disk ({:.1} MB of pixels)",
            size as f64 / 1e6,
            (FRAMES * u64::from(W * H * 3)) as f64 / 1e6
        );
        let mut group = c.benchmark_group(format!("replay_700x540_bgr8_{name}"));
        group.throughput(Throughput::Elements(FRAMES));
        group.bench_function("baseline_fs_read", |b| {
            b.iter(|| black_box(std::fs::read(&path).unwrap().len()))
        });
        group.bench_function("mcap_replay_fast", |b| b.iter(|| black_box(replay_all(&path))));
        group.finish();
        let passes: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                let n = replay_all(&path);
                n as f64 / t.elapsed().as_secs_f64()
            })
            .collect();
        let base: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                black_box(std::fs::read(&path).unwrap().len());
                FRAMES as f64 / t.elapsed().as_secs_f64()
            })
            .collect();
        figures.push(format!(
            "{name}: median of 7 passes: mcap replay {:.0} frames/s; baseline fs::read of the same file {:.0} frames/s",
            median(passes),
            median(base)
        ));
        let _ = std::fs::remove_file(&path);
    }
    c.final_summary();
    for f in figures {
        println!("{f}");
    }
}
