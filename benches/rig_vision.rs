//! The daemon's vision on the rig's frames, on one core: what `aar-hil run`
//! does per frame when the Manta films FlightGear's monitor.
//!
//! The frames are the rig's own: the synthetic camera draws the tanker
//! camera's 700x540 view of an approach at ~18 m (the loop's first lock
//! range); the emulated screen camera (`aar-hil screen-camera`, settings
//! `config/emulator/screen-camera.toml`) films that picture on the monitor as
//! a 1292x964 BayerRG8 frame; the daemon demosaics it (`bayer::to_bgr`) and
//! the pipeline measures it through the lens model and the true screen
//! homography.
//!
//! Baselines in the same run: the same pipeline on the 700x540 picture
//! itself (the loop through FlightGear's window, no camera), and the chain
//! with the saliency map computed on every tracked frame (what it did before
//! the predicted window came first). Also priced:
//! the demosaic, the saliency map of a whole 1292x964 frame, the LED test on
//! a whole frame, and the first lock.
//!
//! `cargo bench --bench rig_vision` prints criterion's figures and then the
//! medians table.

mod common;

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::screen::ScreenHomography;
use aar_hil::camera::{Frame, bayer};
use aar_hil::emulator::scene::Monitor;
use aar_hil::emulator::screen::ScreenCamera;
use aar_hil::emulator::serve::load_lens;
use aar_hil::emulator::settings::Settings;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::camera_chain::{CameraChain, FilmedScreen};
use aar_hil::vision::leds::{BgrView, LedDetector};
use aar_hil::vision::saliency::Saliency;
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};
use criterion::Criterion;
use opencv::core::{Mat, Rect};
use opencv::prelude::*;

const GROUP: &str = "rig_vision_1292x964";
/// FlightGear's tanker camera in `config/fg-loop.toml`: 700x540, 41°.
const FG_HFOV_DEG: f64 = 41.0;

fn screen_camera() -> ScreenCamera {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/emulator/screen-camera.toml");
    let s = Settings::load(&path).expect("emulator settings");
    let model = load_lens(&s, &path).expect("emulator lens");
    let monitor =
        Monitor { width_m: s.monitor.width_m, height_m: s.monitor.height_m, width_px: 700, height_px: 540 };
    ScreenCamera::new(model, s.sensor(), monitor, s.standoff(), s.display()).expect("screen camera")
}

/// The tanker camera's pictures of 30 frames of an approach near 18 m, and
/// the rig camera's demosaiced frames of them.
fn frames(cam: &ScreenCamera) -> (Vec<Frame>, Vec<Frame>) {
    let window = CameraModel::from_hfov(700, 540, FG_HFOV_DEG);
    let n = 30;
    let fg = SyntheticCamera::new(
        &window,
        Scene::default(),
        approach_poses(n, 18.7, 17.25),
        Duration::from_millis(33),
        5,
    )
    .expect("synthetic camera");
    let shown: Vec<Frame> =
        (0..n as u64).map(|i| fg.render(i, &fg.truth(i).expect("pose")).expect("render")).collect();
    let filmed = shown
        .iter()
        .map(|s| bayer::to_bgr(&cam.render(s, 8000.0, 0.0, s.seq, 0).expect("film")).expect("demosaic"))
        .collect();
    (shown, filmed)
}

fn chain(cam: &ScreenCamera) -> CameraChain {
    let model = cam.model();
    let h = ScreenHomography {
        camera_from_screen: cam.camera_from_screen(),
        screen_width: 700,
        screen_height: 540,
        camera_width: model.width,
        camera_height: model.height,
        rms_px: 0.0,
        views: 1,
    };
    CameraChain::through_screen(model, FilmedScreen::new(h, FG_HFOV_DEG))
}

/// `Pipeline::process` while tracking, on the frames played forwards and
/// backwards (a continuous motion), after a first lock.
fn tracking(mut p: Pipeline, seq: &[Frame]) -> impl FnMut() -> aar_hil::vision::Measurement {
    let order: Vec<usize> = (0..seq.len()).chain((0..seq.len()).rev()).collect();
    let mut i = 0;
    let mut locked = false;
    for f in seq {
        locked |= p.process(f).expect("process").status == TrackStatus::Tracking;
    }
    assert!(locked, "the benchmark must measure tracking");
    let seq = seq.to_vec();
    move || {
        let m = p.process(&seq[order[i % order.len()]]).expect("process");
        i += 1;
        m
    }
}

fn bench(c: &mut Criterion) {
    let cfg = VisionConfig::default();
    let cam = screen_camera();
    let (shown, filmed) = frames(&cam);
    let mosaic = cam.render(&shown[0], 8000.0, 0.0, 0, 0).expect("film");
    let (w, h) = (filmed[0].width as usize, filmed[0].height as usize);
    let mut g = c.benchmark_group(GROUP);
    g.sample_size(30);

    let window = CameraModel::from_hfov(700, 540, FG_HFOV_DEG);
    let mut direct =
        tracking(Pipeline::new(&cfg, &window, MarkerLayout::default(), None).expect("pipeline"), &shown);
    g.bench_function("baseline_tracking_700x540_window", |b| b.iter(|| black_box(direct())));

    let mut rig = tracking(
        Pipeline::with_chain(&cfg, chain(&cam), MarkerLayout::default(), None).expect("pipeline"),
        &filmed,
    );
    g.bench_function("tracking_through_chain", |b| b.iter(|| black_box(rig())));
    // What every tracked frame cost before the window came first: the
    // saliency map of the whole frame on each one (kept for the debug
    // images, which also copies the LED mask).
    let mut p = Pipeline::with_chain(&cfg, chain(&cam), MarkerLayout::default(), None).expect("pipeline");
    p.set_keep_debug(true);
    let mut every = tracking(p, &filmed);
    g.bench_function("tracking_through_chain_map_every_frame", |b| b.iter(|| black_box(every())));
    g.bench_function("demosaic", |b| b.iter(|| bayer::to_bgr(black_box(&mosaic)).expect("demosaic")));
    let mat = Mat::new_rows_cols_with_data(h as i32, (3 * w) as i32, &filmed[0].data[..]).expect("mat");
    let bgr = mat.reshape(3, h as i32).expect("bgr").try_clone().expect("bgr");
    g.bench_function("saliency_whole_frame", |b| {
        let mut s = Saliency::new(cfg.roi_threshold, cfg.roi_margin_px);
        b.iter(|| black_box(s.compute(black_box(&bgr)).expect("saliency")));
    });
    g.bench_function("leds_whole_frame", |b| {
        let mut d = LedDetector::new(&cfg).expect("detector");
        let view = BgrView { data: &filmed[0].data, width: w, height: h };
        b.iter(|| black_box(d.detect(&view, Rect::new(0, 0, w as i32, h as i32)).expect("detect")));
    });
    g.bench_function("acquisition_through_chain", |b| {
        b.iter_with_setup(
            || Pipeline::with_chain(&cfg, chain(&cam), MarkerLayout::default(), None).expect("pipeline"),
            |mut p| black_box(p.process(&filmed[0]).expect("process")),
        );
    });
    g.finish();
}

fn main() {
    // One thread, as the daemon's vision stage runs.
    opencv::core::set_num_threads(1).expect("one OpenCV thread");
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
    common::print_medians(&[(
        GROUP,
        &[
            "baseline_tracking_700x540_window",
            "tracking_through_chain",
            "tracking_through_chain_map_every_frame",
            "demosaic",
            "saliency_whole_frame",
            "leds_whole_frame",
            "acquisition_through_chain",
        ],
    )]);
}
