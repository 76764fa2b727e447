//! Per-frame cost of the vision pipeline on a 700x540 BGR frame, on one core
//! (OpenCV is pinned to one thread), with a baseline measured in the same run.
//!
//! Run: `cargo bench --bench vision`. The budget: whole pipeline median
//! ≤ 3 ms, saliency ≤ 1.5 ms of it.
//!
//! Benchmarks:
//! - `baseline/cvt_color_bgr2hsv`: OpenCV's full-frame BGR→HSV, a fixed
//!   yardstick for the machine's speed.
//! - `saliency`: the Itti saliency map and ROI of one frame.
//! - `leds/whole_frame/{chroma,hsi}`: segmentation and centroids on the
//!   whole frame, with each colour test (`[vision] detector`).
//! - `pipeline/tracking/{chroma,hsi}`: `Pipeline::process` while tracking, on
//!   30 frames of an approach at ~20 m played forwards and backwards (a
//!   continuous motion).
//! - `pipeline/acquisition/{chroma,hsi}`: the first lock from the default
//!   rough guess on a stream's first frame, which also allocates the
//!   pipeline's buffers and measures the block grid.
//! - `pipeline/reacquisition/{chroma,hsi}`: the same first lock by a
//!   pipeline that lost its track (buffers in place): the cost of each
//!   acquisition after the first.
//! - `pipeline/searching/chroma_receiver_out_of_view`: a frame searched
//!   for a first lock with no receiver in view (the red beacon and the sun
//!   glint still are): the saliency region and then the whole frame.
//! - `pipeline/tracking/chroma_jpeg85`: tracking on the same frames through
//!   JPEG at quality 85, where the default averages each LED's chroma and
//!   luminance centroids and fits its luminance spot; `.._at_9m` the same
//!   near the tanker, where each LED covers about five times the pixels.
//! - `pipeline/acquisition/chroma_jpeg85`: the first lock on the JPEG
//!   stream's first frame, whose saliency region the detector's second
//!   tier (faint LEDs found by their luminance) also searches.
//! - `pipeline/acquisition/chroma_jpeg75_far`, `pipeline/tracking/chroma_jpeg75_far`:
//!   the same on far LEDs the codec leaves faint in colour (an S 0.5 glow
//!   at 31-29.5 m through JPEG 75), on frames that need the second tier.
//! - `pipeline/tracking/chroma_overexposed_17m`: tracking over-exposed
//!   LEDs whose red halos are wider than the top-hat's square assumes
//!   (random mixture 2.1 at 17.5-16.5 m), frames whose window is searched
//!   twice, the second time with a wider square.
//! - `pipeline/tracking/chroma_lateral_colour`,
//!   `pipeline/searching/chroma_lateral_colour_receiver_out_of_view`: the
//!   tracking and the search above with `[vision] lateral_colour` set
//!   (Imatest's "serious" lens), whose frames' red and blue planes are
//!   resampled onto the green one first.
//! - `pipeline/tracking/chroma_boom_told`: that tracking with the boom
//!   told to the pipeline (`Pipeline::set_occluders`) reaching over the
//!   receptacle: its silhouette projected each frame, the LEDs it touches
//!   trusted less.
//! - `pipeline/reacquisition/chroma_boom_told`: the first lock found again
//!   with that boom told, which takes its pose from the blobs clear of the
//!   boom's silhouette (`Pipeline::acquire_beside_boom`).
//! - `block_grid`: the JPEG block-grid statistic of one frame, which the
//!   default `[vision] luminance_centroid = "auto"` takes on a stream's
//!   first frame and every 32nd after.
//!
//! After the timings it prints the measurement model the control loop's
//! Monte Carlo needs: per-axis noise of the position vs range, and the
//! dropout rate, over full 30 fps approaches (see `measurement_model`).

use std::hint::black_box;
use std::time::{Duration, Instant};

use aar_hil::calibration::CameraModel;
use aar_hil::camera::Frame;
use aar_hil::report::mixtures;
use aar_hil::synthetic::appearance::{Appearance, LedProfile};
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::config::DetectorMode;
use aar_hil::vision::leds::{BgrView, LedDetector};
use aar_hil::vision::occluder::Occluder;
use aar_hil::vision::saliency::Saliency;
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3};
use opencv::core::{Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

fn model() -> CameraModel {
    let mut m = CameraModel::from_hfov(700, 540, 41.0);
    m.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    m
}

fn frames(scene: Scene, n: usize, from_m: f64, to_m: f64, seed: u64) -> (SyntheticCamera, Vec<Frame>) {
    let model = model();
    let cam =
        SyntheticCamera::new(&model, scene, approach_poses(n, from_m, to_m), Duration::from_millis(33), seed)
            .expect("synthetic camera");
    let f = (0..n as u64).map(|i| cam.render(i, &cam.truth(i).expect("pose")).expect("render")).collect();
    (cam, f)
}

fn bench(c: &mut Criterion) {
    opencv::core::set_num_threads(1).expect("one OpenCV thread");
    let cfg = VisionConfig::default();
    // 30 frames around 20 m, 1.5 m/s closing at 30 fps: 5 cm per frame.
    let (cam, seq) = frames(Scene::with_distractors(), 30, 20.7, 19.25, 3);
    let frame = &seq[0];
    let mat = Mat::new_rows_cols_with_data(540, 700 * 3, &frame.data[..]).expect("mat");
    let bgr = mat.reshape(3, 540).expect("bgr").try_clone().expect("bgr");

    c.bench_function("baseline/cvt_color_bgr2hsv", |b| {
        let mut hsv = Mat::default();
        b.iter(|| imgproc::cvt_color(black_box(&bgr), &mut hsv, imgproc::COLOR_BGR2HSV, 0).expect("cvt"));
    });
    c.bench_function("block_grid", |b| {
        let view = BgrView { data: &frame.data, width: 700, height: 540 };
        b.iter(|| black_box(aar_hil::vision::block_grid::measure(black_box(&view))));
    });
    c.bench_function("saliency", |b| {
        let mut s = Saliency::new(cfg.roi_threshold, cfg.roi_margin_px);
        b.iter(|| black_box(s.compute(black_box(&bgr)).expect("saliency")));
    });
    // Both colour tests (`[vision] detector`): the default chroma and the paper's HSI.
    for mode in [DetectorMode::Chroma, DetectorMode::Hsi] {
        let cfg = VisionConfig { detector: mode, ..VisionConfig::default() };
        let m = mode.as_str();
        c.bench_function(&format!("leds/whole_frame/{m}"), |b| {
            let mut d = LedDetector::new(&cfg).expect("detector");
            let view = BgrView { data: &frame.data, width: 700, height: 540 };
            b.iter(|| black_box(d.detect(&view, Rect::new(0, 0, 700, 540)).expect("detect")));
        });
        bench_tracking(c, &format!("pipeline/tracking/{m}"), &cfg, &seq, None, &[]);
        c.bench_function(&format!("pipeline/acquisition/{m}"), |b| {
            b.iter_with_setup(
                || Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).expect("pipeline"),
                |mut p| black_box(p.process(frame).expect("process")),
            );
        });
        bench_reacquisition(c, &format!("pipeline/reacquisition/{m}"), &cfg, frame, &[]);
    }
    // The receiver 7 m below where it was, out of view, the red beacon and
    // the sun glint still in it: each frame is a search of the saliency
    // region and of the whole frame that finds too few LEDs.
    let mut gone = cam.truth(0).expect("pose");
    gone.translation.vector.y += 7.0;
    let out_of_view = cam.render(0, &gone).expect("render");
    c.bench_function("pipeline/searching/chroma_receiver_out_of_view", |b| {
        let mut p = Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).expect("pipeline");
        let m = p.process(&out_of_view).expect("process");
        assert!(m.status == TrackStatus::Lost && m.confirming == 0, "the benchmark must time a search");
        b.iter(|| black_box(p.process(&out_of_view).expect("process")));
    });
    // A lens with lateral colour told to the pipeline: every frame's red
    // and blue planes are resampled before anything else.
    let lateral = VisionConfig { lateral_colour: [1.00075, 0.99925], ..VisionConfig::default() };
    bench_tracking(c, "pipeline/tracking/chroma_lateral_colour", &lateral, &seq, None, &[]);
    // The boom told to the pipeline, reaching over the receptacle: each
    // frame projects its silhouette and trusts the LEDs it touches less.
    let rcv = cam.truth(0).expect("pose");
    let boom = Occluder {
        a_cam: Point3::new(0.0, -3.0, 0.6),
        b_cam: rcv * Point3::new(0.3, 0.9, 0.15),
        radius_m: aar_hil::synthetic::camera::BOOM_RADIUS_M,
    };
    bench_tracking(c, "pipeline/tracking/chroma_boom_told", &cfg, &seq, None, &[boom]);
    bench_reacquisition(c, "pipeline/reacquisition/chroma_boom_told", &cfg, frame, &[boom]);
    c.bench_function("pipeline/searching/chroma_lateral_colour_receiver_out_of_view", |b| {
        let mut p = Pipeline::new(&lateral, &model(), MarkerLayout::default(), None).expect("pipeline");
        b.iter(|| black_box(p.process(&out_of_view).expect("process")));
    });
    // The same frames through JPEG at quality 85: the luminance centroids,
    // their spot fits and the averaging that JPEG frames take.
    let jpeg = Scene {
        appearance: Appearance { jpeg_quality: Some(85), ..Appearance::default() },
        ..Scene::with_distractors()
    };
    let (_, seq_jpeg) = frames(jpeg.clone(), 30, 20.7, 19.25, 3);
    bench_tracking(c, "pipeline/tracking/chroma_jpeg85", &cfg, &seq_jpeg, None, &[]);
    c.bench_function("pipeline/acquisition/chroma_jpeg85", |b| {
        b.iter_with_setup(
            || Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).expect("pipeline"),
            |mut p| black_box(p.process(&seq_jpeg[0]).expect("process")),
        );
    });
    // Far LEDs the codec leaves faint in colour: the corpus's S 0.5 glow at
    // 31 m through JPEG 75, where the first tier finds none to three of
    // the seven and every frame searches the second tier too.
    let faint = Scene {
        appearance: Appearance {
            led_profile: LedProfile::Glow { rgb: [255.0, 128.0, 128.0] },
            jpeg_quality: Some(75),
            ..Appearance::default()
        },
        ..Scene::with_distractors()
    };
    let (cam_far, seq_far) = frames(faint, 30, 31.0, 29.5, 3);
    c.bench_function("pipeline/acquisition/chroma_jpeg75_far", |b| {
        b.iter_with_setup(
            || Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).expect("pipeline"),
            |mut p| black_box(p.process(&seq_far[0]).expect("process")),
        );
    });
    let first_far = cam_far.truth(0).expect("pose");
    bench_tracking(c, "pipeline/tracking/chroma_jpeg75_far", &cfg, &seq_far, Some(first_far), &[]);
    // Near the tanker the LEDs cover five times the pixels the fits read.
    // The default first guess is for the far end of the approach: start
    // from the first frame's pose (this times tracking, not acquisition).
    let (cam_near, seq_near) = frames(jpeg, 30, 10.0, 9.0, 3);
    let first = cam_near.truth(0).expect("pose");
    bench_tracking(c, "pipeline/tracking/chroma_jpeg85_at_9m", &cfg, &seq_near, Some(first), &[]);
    // Over-exposed LEDs whose red halos are wider than the top-hat's square
    // assumes (random mixture 2.1 at 17.5-16.5 m): the first search of the
    // window round them finds too few and each frame searches the window
    // again with a wider square.
    let (cam_bright, seq_bright) = frames(mixtures::mixture(2, 1).scene, 30, 17.5, 16.5, 3);
    let first_bright = cam_bright.truth(0).expect("pose");
    bench_tracking(c, "pipeline/tracking/chroma_overexposed_17m", &cfg, &seq_bright, Some(first_bright), &[]);
    measurement_model();
}

/// `Pipeline::process` while tracking on `seq` played forwards and
/// backwards, from the first guess `initial` (`None`: the default).
fn bench_tracking(
    c: &mut Criterion,
    name: &str,
    cfg: &VisionConfig,
    seq: &[Frame],
    initial: Option<Isometry3<f64>>,
    occluders: &[Occluder],
) {
    c.bench_function(name, |b| {
        let mut p = Pipeline::new(cfg, &model(), MarkerLayout::default(), initial).expect("pipeline");
        p.set_occluders(occluders);
        let order: Vec<usize> = (0..seq.len()).chain((0..seq.len()).rev()).collect();
        // A first lock is confirmed over the next frames
        // (`[vision] lock_confirm_frames`): lock before timing, so every
        // timed frame is a tracking one, however few the sample has.
        let mut i = 0;
        while p.process(&seq[order[i % order.len()]]).expect("process").status != TrackStatus::Tracking {
            i += 1;
            assert!(i < order.len(), "no lock on the benchmark's frames");
        }
        i += 1;
        b.iter(|| {
            let m = p.process(&seq[order[i % order.len()]]).expect("process");
            i += 1;
            black_box(m)
        });
        let m = p.process(&seq[order[i % order.len()]]).expect("process");
        assert_eq!(m.status, TrackStatus::Tracking, "the benchmark must measure tracking");
    });
}

/// A first lock found again by a pipeline that lost its track: the
/// acquisition a stream pays each time it searches, with the buffers a
/// stream's first frame allocates already in place. Between timed frames a
/// black frame makes the candidate lock fail its confirmation, which sends
/// the pipeline back to searching from the default rough guess.
fn bench_reacquisition(
    c: &mut Criterion,
    name: &str,
    cfg: &VisionConfig,
    frame: &Frame,
    occluders: &[Occluder],
) {
    let black = Frame { data: vec![0u8; frame.data.len()].into(), ..frame.clone() };
    c.bench_function(name, |b| {
        let mut p = Pipeline::new(cfg, &model(), MarkerLayout::default(), None).expect("pipeline");
        p.set_occluders(occluders);
        p.process(frame).expect("process");
        b.iter_custom(|iters| {
            let mut timed = Duration::ZERO;
            for _ in 0..iters {
                let lost = p.process(&black).expect("process");
                assert!(lost.status == TrackStatus::Lost && lost.confirming == 0, "the lock was not dropped");
                let start = Instant::now();
                let m = black_box(p.process(frame).expect("process"));
                timed += start.elapsed();
                assert_eq!(m.confirming, 1, "the benchmark must time a first lock");
            }
            timed
        });
    });
}

/// Per-axis std of the position error vs range, and the dropout rate, over
/// three full approaches (31 → 9 m at 1.5 m/s closing, 30 fps: 440 frames
/// each; seeds 1-3), with both distractors in view. Dropout = frames whose
/// status is not `tracking`.
fn measurement_model() {
    let cfg = VisionConfig::default();
    let bins = [(9.0, 13.0), (13.0, 17.0), (17.0, 21.0), (21.0, 25.0), (25.0, 29.0), (29.0, 31.01)];
    let mut errs: Vec<Vec<[f64; 3]>> = vec![Vec::new(); bins.len()];
    let (mut total, mut dropped) = (0usize, 0usize);
    for seed in 1..=3 {
        let (cam, seq) = frames(Scene::with_distractors(), 440, 31.0, 9.0, seed);
        let mut p = Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).expect("pipeline");
        for f in &seq {
            let m = p.process(f).expect("process");
            total += 1;
            let truth = cam.truth(f.seq).expect("truth");
            match (m.status, m.cam_from_rcv) {
                (TrackStatus::Tracking, Some(pose)) => {
                    let e = pose.translation.vector - truth.translation.vector;
                    let z = truth.translation.vector.z;
                    if let Some(b) = bins.iter().position(|(lo, hi)| (*lo..*hi).contains(&z)) {
                        errs[b].push([e.x, e.y, e.z]);
                    }
                }
                _ => dropped += 1,
            }
        }
    }
    println!("\nmeasurement model (3 approaches x 440 frames, distractors in view):");
    println!("| range m | frames | std x m | std y m | std z m | mean z m |");
    println!("|---|---|---|---|---|---|");
    for ((lo, hi), e) in bins.iter().zip(&errs) {
        let n = e.len().max(1) as f64;
        let mean: [f64; 3] = std::array::from_fn(|k| e.iter().map(|v| v[k]).sum::<f64>() / n);
        let std: [f64; 3] = std::array::from_fn(|k| {
            (e.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt()
        });
        println!(
            "| {lo:.0}-{:.0} | {} | {:.5} | {:.5} | {:.4} | {:+.4} |",
            hi.floor(),
            e.len(),
            std[0],
            std[1],
            std[2],
            mean[2]
        );
    }
    println!(
        "dropout: {dropped} of {total} frames not tracking ({:.2} %)",
        100.0 * dropped as f64 / total as f64
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(40).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
