//! Replay through the whole measurement pipeline, as fast as possible:
//! `aar_hil::replay::run` (MCAP reader → Itti saliency → LEDs → matching →
//! GLSDC → telemetry CSV) over 300 synthetic 700x540 BGR8 approach frames
//! with the red beacon and the sun glint in view. The target is at least
//! 300 frames/s.
//!
//! Baseline in the same run: reading the same recording without the vision
//! (what the source alone costs).
//!
//! Run: `cargo bench --bench replay_pipeline`; prints the median of 5 passes.

use std::time::{Duration, Instant};

use aar_hil::calibration::CameraModel;
use aar_hil::camera::recorder::McapRecorder;
use aar_hil::camera::replay::{self, Pace, ReplayOptions};
use aar_hil::replay::{ReplayJob, run};
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::VisionConfig;

const FRAMES: usize = 300;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("approach.mcap");
    let model = CameraModel::from_hfov(700, 540, 41.0);
    let poses = approach_poses(FRAMES, 31.0, 9.0);
    let cam =
        SyntheticCamera::new(&model, Scene::with_distractors(), poses.clone(), Duration::from_millis(33), 7)
            .expect("synthetic camera");
    let mut rec = McapRecorder::create(&path, None).expect("recorder");
    for (i, p) in poses.iter().enumerate() {
        rec.write(&cam.render(i as u64, p).expect("render")).expect("write");
    }
    rec.finish().expect("finish");

    let mut read_fps = Vec::new();
    let mut pipeline_fps = Vec::new();
    let mut tracking = 0;
    for pass in 0..5 {
        let t0 = Instant::now();
        let mut src = replay::open(&path, &ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() })
            .expect("open");
        let mut n = 0;
        while let Some(f) = src.next_frame().expect("frame") {
            std::hint::black_box(&f.data);
            n += 1;
        }
        read_fps.push(n as f64 / t0.elapsed().as_secs_f64());

        let job = ReplayJob {
            source: path.clone(),
            topic: None,
            sample_bits: 16,
            calibration: None,
            defect_map: None,
            markers: None,
            initial_pose: None,
            telemetry: dir.path().join(format!("t{pass}.csv")),
            debug_dir: None,
            debug_frames: 0,
            vision: VisionConfig::default(),
            pace: Pace::Fast,
            screen: aar_hil::replay::ScreenChoice::Off,
            recorded_boom: true,
        };
        let t0 = Instant::now();
        let s = run(&job, |_| {}).expect("replay");
        pipeline_fps.push(s.frames as f64 / t0.elapsed().as_secs_f64());
        tracking = s.tracking;
    }
    println!("replay_pipeline: {FRAMES} frames 700x540 BGR8, {tracking} tracking");
    println!("  baseline, reading only:        median {:.0} frames/s", median(read_fps));
    println!("  replay through the pipeline:   median {:.0} frames/s (target: >= 300)", median(pipeline_fps));
}
