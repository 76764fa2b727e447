//! Where the rig chain's per-frame time goes on the emulator's side and at
//! the daemon's door: the emulated camera forming one 1292x964 BayerRG8
//! frame of a 700x540 screen (`aar-hil screen-camera`), and the daemon
//! demosaicing it to BGR before the vision.
//!
//! Baselines in the same run: the sensor noise's deviates drawn fresh
//! (`cv::randn` over the four 646x482 site planes, what the renderer did
//! before its noise bank) against reading them from the bank; the demosaic's
//! BGR bytes collected pixel by pixel (what `bayer::to_bgr` did) against one
//! copy, with the bare `cvtColor` beside them; and the same demosaic after
//! a defect map of 0.1 % of the sites has replaced them.
//!
//! `cargo bench --bench emulator` prints criterion's figures and, at the
//! end, the median of each benchmark (from criterion's own estimates).

mod common;

use std::hint::black_box;
use std::path::Path;

use aar_hil::camera::bayer;
use aar_hil::camera::{Frame, PixelFormat};
use aar_hil::emulator::noise::{BANK_LEN, NoiseBank};
use aar_hil::emulator::render::Texture;
use aar_hil::emulator::scene::Monitor;
use aar_hil::emulator::screen::ScreenCamera;
use aar_hil::emulator::serve::load_lens;
use aar_hil::emulator::settings::Settings;
use aar_hil::synthetic::appearance::Appearance;
use criterion::Criterion;
use opencv::core::{self, Mat, Scalar, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;

const GROUP: &str = "screen_camera_1292x964";
const DAEMON: &str = "daemon_demosaic_1292x964";

/// A 700x540 screen with structure everywhere (a colour ramp and a grid).
fn screen() -> Frame {
    let (w, h) = (700usize, 540usize);
    let mut bgr = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let grid = if x % 50 < 2 || y % 50 < 2 { 255 } else { 0 };
            bgr.extend_from_slice(&[(x * 255 / w) as u8, (y * 255 / h) as u8, grid]);
        }
    }
    Frame::new(0, w as u32, h as u32, PixelFormat::Bgr8, bgr, 0).unwrap()
}

fn camera() -> ScreenCamera {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/emulator/screen-camera.toml");
    let s = Settings::load(&path).unwrap();
    let model = load_lens(&s, &path).unwrap();
    let monitor =
        Monitor { width_m: s.monitor.width_m, height_m: s.monitor.height_m, width_px: 700, height_px: 540 };
    ScreenCamera::new(model, s.sensor(), monitor, s.standoff(), s.display()).unwrap()
}

fn emulator_benches(c: &mut Criterion) {
    let cam = camera();
    let shown = screen();
    let site = Mat::new_rows_cols_with_default(482, 646, core::CV_32FC1, Scalar::all(0.0)).unwrap();
    let mut fresh = site.clone();
    let mut bank = NoiseBank::new(BANK_LEN, 1);
    let n = 482 * 646;
    let d = cam.display();
    let mut g = c.benchmark_group(GROUP);
    g.sample_size(20);
    g.bench_function("baseline_randn_four_site_planes", |b| {
        b.iter(|| {
            for _ in 0..4 {
                core::randn(&mut fresh, &Scalar::all(0.0), &Scalar::all(1.0)).unwrap();
            }
            black_box(&fresh);
        });
    });
    g.bench_function("noise_bank_four_site_planes", |b| {
        b.iter(|| {
            for _ in 0..4 {
                black_box(bank.draw(n).first());
            }
        });
    });
    g.bench_function("texture_from_display_700x540", |b| {
        b.iter(|| {
            Texture::from_display(
                &shown.data,
                700,
                540,
                d.gamma,
                d.brightness,
                d.layout,
                cam.monitor().grid(),
                d.surround,
            )
            .unwrap()
        });
    });
    g.bench_function("render_frame", |b| b.iter(|| cam.render(&shown, 8000.0, 0.0, 0, 0).unwrap()));
    g.finish();

    let mosaic = cam.render(&shown, 8000.0, 0.0, 0, 0).unwrap();
    let mut g = c.benchmark_group(DAEMON);
    g.sample_size(20);
    g.bench_function("baseline_per_pixel_collect", |b| {
        b.iter(|| {
            let src = Mat::new_rows_cols_with_data::<u8>(964, 1292, &mosaic.data).unwrap();
            let mut dst = Mat::default();
            imgproc::cvt_color_def(&src, &mut dst, bayer::CV_RGGB_TO_BGR).unwrap();
            let v: Vec<u8> = dst.data_typed::<Vec3b>().unwrap().iter().flat_map(|p| p.0).collect();
            v
        });
    });
    g.bench_function("cvt_color_only", |b| {
        b.iter(|| {
            let src = Mat::new_rows_cols_with_data::<u8>(964, 1292, &mosaic.data).unwrap();
            let mut dst = Mat::default();
            imgproc::cvt_color_def(&src, &mut dst, bayer::CV_RGGB_TO_BGR).unwrap();
            dst
        });
    });
    g.bench_function("to_bgr", |b| b.iter(|| bayer::to_bgr(&mosaic).unwrap()));
    // A map of 0.1 % of the sites (1245), as `defect-map` makes it, applied
    // before the demosaic (`VisionStage`).
    let sensor = Appearance { bayer: true, hot_pixels: 1245, ..Appearance::default() };
    let map = sensor.dark_frame_map(1292, 964, 1.0, 5, 1).unwrap();
    g.bench_function("defect_map_then_to_bgr", |b| {
        b.iter(|| bayer::to_bgr(&map.correct(&mosaic).unwrap()).unwrap())
    });
    g.finish();
}

fn main() {
    // One thread, as the daemon's vision and the emulator's render loop run.
    opencv::core::set_num_threads(1).unwrap();
    let mut c = Criterion::default().configure_from_args();
    emulator_benches(&mut c);
    c.final_summary();
    let groups: [(&str, &[&str]); 2] = [
        (
            GROUP,
            &[
                "baseline_randn_four_site_planes",
                "noise_bank_four_site_planes",
                "texture_from_display_700x540",
                "render_frame",
            ],
        ),
        (DAEMON, &["baseline_per_pixel_collect", "cvt_color_only", "to_bgr", "defect_map_then_to_bgr"]),
    ];
    common::print_medians(&groups);
}
