//! GLSDC against LHM and OpenCV's solvePnP (SQPNP, then Levenberg-Marquardt
//! refinement) on the same detections: accuracy and time per pose.
//!
//! Run: `cargo bench --bench pose`. Prints a table (markdown) and the
//! criterion timings of one solve per method.
//!
//! Detections: the synthetic camera renders the seven LEDs (700x540, 41°,
//! noise σ 2 DN, lens distortion) at 10, 20 and 30 m, 60 frames per range
//! with different noise seeds and small pose changes; the LED detector finds
//! the blobs, their centroids are undistorted, and each is paired with its
//! LED by the true projection (so every method sees identical,
//! correctly matched points). Starts: GLSDC from the previous frame's truth
//! offset by 5 cm and 1° (the tracking case); LHM from its weak-perspective
//! guess, run to a relative tolerance of 1e-12 (cap 2000 iterations); SQPNP
//! needs no start. GLSDC weights each LED by its centroid's estimated 1/σ²;
//! LHM and OpenCV are unweighted.

use std::hint::black_box;
use std::time::{Duration, Instant};

use aar_hil::calibration::CameraModel;
use aar_hil::calibration::Pinhole;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::leds::{BgrView, LedDetector};
use aar_hil::vision::pose::from_rodrigues;
use aar_hil::vision::pose::glsdc::{self, GlsdcSettings};
use aar_hil::vision::pose::lhm::{self, LhmSettings};
use aar_hil::vision::{MarkerLayout, VisionConfig};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point2, Point3, UnitQuaternion, Vector3};
use opencv::calib3d;
use opencv::core::{self, Mat, Point2d, Point3d, Rect, TermCriteria, Vector};
use opencv::prelude::*;

struct Case {
    range_m: f64,
    truth: Isometry3<f64>,
    start: Isometry3<f64>,
    objects: Vec<Point3<f64>>,
    images: Vec<Point2<f64>>,
    weights: Vec<f64>,
}

fn cases() -> Vec<Case> {
    let mut model = CameraModel::from_hfov(700, 540, 41.0);
    model.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    let layout = MarkerLayout::default();
    let mut det = LedDetector::new(&VisionConfig::default()).expect("detector");
    let mut out = Vec::new();
    for (r, range) in [10.0, 20.0, 30.0].into_iter().enumerate() {
        let poses = approach_poses(60, range + 0.5, range - 0.5);
        let cam =
            SyntheticCamera::new(&model, Scene::default(), poses.clone(), Duration::ZERO, 100 + r as u64)
                .expect("camera");
        for (i, truth) in poses.iter().enumerate() {
            let f = cam.render(i as u64, truth).expect("render");
            let view = BgrView { data: &f.data, width: 700, height: 540 };
            let blobs = det.detect(&view, Rect::new(0, 0, 700, 540)).expect("detect");
            let (mut objects, mut images, mut weights) = (Vec::new(), Vec::new(), Vec::new());
            for p in &layout.leds_m {
                let Some(q) = model.project(&(truth * p)) else { continue };
                if let Some(b) = blobs.iter().find(|b| (b.centroid_px - q).norm() < 3.0) {
                    objects.push(*p);
                    images.push(model.undistort_pixel(b.centroid_px));
                    weights.push(1.0 / (b.sigma_px * b.sigma_px));
                }
            }
            if objects.len() < 6 {
                continue;
            }
            let start = Isometry3::from_parts(
                (truth.translation.vector + Vector3::new(0.05, -0.03, 0.04)).into(),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 1f64.to_radians(), 0.0)) * truth.rotation,
            );
            out.push(Case { range_m: range, truth: *truth, start, objects, images, weights });
        }
    }
    out
}

fn k() -> Pinhole {
    let m = CameraModel::from_hfov(700, 540, 41.0);
    Pinhole::of(&m)
}

fn run_glsdc(c: &Case) -> Isometry3<f64> {
    glsdc::solve(&k(), &c.objects, &c.images, &c.weights, &c.start, &GlsdcSettings::default())
        .expect("glsdc")
        .estimate
        .cam_from_rcv
}

fn run_glsdc_unweighted(c: &Case) -> Isometry3<f64> {
    let w = vec![1.0; c.objects.len()];
    glsdc::solve(&k(), &c.objects, &c.images, &w, &c.start, &GlsdcSettings::default())
        .expect("glsdc")
        .estimate
        .cam_from_rcv
}

fn run_lhm(c: &Case) -> Isometry3<f64> {
    let s = LhmSettings { max_iterations: 2000, tolerance: 1e-12 };
    lhm::solve(&k(), &c.objects, &c.images, None, &s).expect("lhm").cam_from_rcv
}

fn run_opencv(c: &Case) -> Isometry3<f64> {
    let kk = k();
    let obj: Vector<Point3d> = c.objects.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
    let img: Vector<Point2d> = c.images.iter().map(|p| Point2d::new(p.x, p.y)).collect();
    let km = Mat::from_slice_2d(&[[kk.fx, 0.0, kk.cx], [0.0, kk.fy, kk.cy], [0.0, 0.0, 1.0]]).expect("K");
    let dist = Mat::default();
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    calib3d::solve_pnp(&obj, &img, &km, &dist, &mut rvec, &mut tvec, false, calib3d::SOLVEPNP_SQPNP)
        .expect("sqpnp");
    let crit =
        TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 50, 1e-12).expect("criteria");
    calib3d::solve_pnp_refine_lm(&obj, &img, &km, &dist, &mut rvec, &mut tvec, crit).expect("refine");
    let at = |m: &Mat, i: i32| *m.at::<f64>(i).expect("vec");
    from_rodrigues([at(&tvec, 0), at(&tvec, 1), at(&tvec, 2)], [at(&rvec, 0), at(&rvec, 1), at(&rvec, 2)])
}

type Solver = fn(&Case) -> Isometry3<f64>;

const METHODS: [(&str, Solver); 4] = [
    ("GLSDC", run_glsdc),
    ("GLSDC unweighted", run_glsdc_unweighted),
    ("LHM", run_lhm),
    ("OpenCV SQPNP+LM", run_opencv),
];

/// Median time of one call, µs, over batches of the given cases.
fn median_us(f: Solver, cases: &[Case]) -> f64 {
    let mut t: Vec<f64> = (0..15)
        .map(|_| {
            let t0 = Instant::now();
            for c in cases {
                black_box(f(black_box(c)));
            }
            t0.elapsed().as_secs_f64() * 1e6 / cases.len() as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn table(cases: &[Case]) {
    println!("\npose solvers on identical detections ({} frames):", cases.len());
    println!("| range m | method | RMS x mm | RMS y mm | RMS z mm | RMS rot deg | median µs/pose |");
    println!("|---|---|---|---|---|---|---|");
    for range in [10.0, 20.0, 30.0] {
        let sel: Vec<&Case> = cases.iter().filter(|c| c.range_m == range).collect();
        let owned: Vec<Case> = sel
            .iter()
            .map(|c| Case {
                range_m: c.range_m,
                truth: c.truth,
                start: c.start,
                objects: c.objects.clone(),
                images: c.images.clone(),
                weights: c.weights.clone(),
            })
            .collect();
        for (name, f) in METHODS {
            let mut se = [0.0; 4];
            for c in &owned {
                let est = f(c);
                let e = est.translation.vector - c.truth.translation.vector;
                se[0] += e.x * e.x;
                se[1] += e.y * e.y;
                se[2] += e.z * e.z;
                se[3] += est.rotation.angle_to(&c.truth.rotation).to_degrees().powi(2);
            }
            let n = owned.len() as f64;
            let rms: Vec<f64> = se.iter().map(|s| (s / n).sqrt()).collect();
            println!(
                "| {range:.0} | {name} | {:.2} | {:.2} | {:.1} | {:.4} | {:.1} |",
                rms[0] * 1e3,
                rms[1] * 1e3,
                rms[2] * 1e3,
                rms[3],
                median_us(f, &owned)
            );
        }
    }
}

fn bench(c: &mut Criterion) {
    opencv::core::set_num_threads(1).expect("one OpenCV thread");
    let cases = cases();
    table(&cases);
    let one = cases.iter().find(|c| c.range_m == 20.0).expect("a 20 m case");
    for (name, f) in METHODS {
        c.bench_function(&format!("pose_20m/{name}"), |b| b.iter(|| black_box(f(black_box(one)))));
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
