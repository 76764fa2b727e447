//! Accuracy of the whole pipeline on approach footage rendered by the
//! synthetic camera: 31 m down to 9 m, 700x540, 41° hfov, sensor
//! noise, lens distortion, the seven shipped LEDs (~1.9 m spread); once
//! clean and once with a red beacon and a sun glint in view.
//!
//! Bounds asserted: lateral (x, y) RMS error ≤ 1 cm, range (z) RMS ≤ 3 cm,
//! no frame after lock with a position error above 0.15 m.

use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::camera::FrameSource;
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::pose::from_rodrigues;
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// A moderately distorted lens (barrel), as a calibration would report it.
fn model() -> CameraModel {
    let mut m = CameraModel::from_hfov(700, 540, 41.0);
    m.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    m
}

struct Run {
    errors: Vec<(f64, Vector3<f64>)>,
    locked_at: Option<usize>,
    statuses: Vec<TrackStatus>,
    /// Each frame's `confirming` (frames a first lock has been found in).
    confirming: Vec<u32>,
}

/// The frames a first lock must be found in before it is reported.
fn confirm_frames() -> usize {
    VisionConfig::default().lock_confirm_frames as usize
}

/// The first lock is reported on frame `confirm_frames() - 1`, each frame
/// before it a `lost` one that says how far the confirmation has come.
fn assert_confirmed_lock_from_the_first_frame(name: &str, r: &Run) {
    let n = confirm_frames();
    assert_eq!(
        r.locked_at,
        Some(n - 1),
        "{name}: first lock not reported on frame {} ({:?})",
        n - 1,
        r.statuses
    );
    let before: Vec<(TrackStatus, u32)> =
        r.statuses[..n - 1].iter().copied().zip(r.confirming.clone()).collect();
    let want: Vec<(TrackStatus, u32)> = (1..n as u32).map(|k| (TrackStatus::Lost, k)).collect();
    assert_eq!(before, want, "{name}: the frames before the lock confirm it, one by one");
}

fn run(scene: Scene, poses: Vec<Isometry3<f64>>, seed: u64, initial: Option<Isometry3<f64>>) -> Run {
    run_with(&model(), scene, poses, seed, initial)
}

fn run_with(
    model: &CameraModel,
    scene: Scene,
    poses: Vec<Isometry3<f64>>,
    seed: u64,
    initial: Option<Isometry3<f64>>,
) -> Run {
    let model = model.clone();
    let mut cam = SyntheticCamera::new(&model, scene, poses, Duration::from_millis(33), seed).unwrap();
    let mut pipe = Pipeline::new(&VisionConfig::default(), &model, MarkerLayout::default(), initial).unwrap();
    // AAR_DUMP_DIR=dir writes the debug PNGs of every frame, to look at.
    let dump = std::env::var_os("AAR_DUMP_DIR");
    let mut out = Run { errors: Vec::new(), locked_at: None, statuses: Vec::new(), confirming: Vec::new() };
    while let Some(frame) = cam.next_frame().unwrap() {
        let truth = cam.truth(frame.seq).unwrap();
        pipe.set_keep_debug(dump.is_some());
        let m = pipe.process(&frame).unwrap();
        if let Some(d) = &dump {
            aar_hil::vision::debug::write_debug(std::path::Path::new(d), &frame, pipe.debug_view()).unwrap();
        }
        out.statuses.push(m.status);
        out.confirming.push(m.confirming);
        if m.status == TrackStatus::Tracking && out.locked_at.is_none() {
            out.locked_at = Some(frame.seq as usize);
        }
        if out.locked_at.is_some() {
            let est = m.cam_from_rcv.expect("after lock every frame has a pose (tracking or held)");
            let e = est.translation.vector - truth.translation.vector;
            out.errors.push((truth.translation.vector.z, e));
        }
    }
    out
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

fn check(name: &str, r: &Run, frames: usize) {
    let lat = rms(r.errors.iter().flat_map(|(_, e)| [e.x, e.y]));
    let rng = rms(r.errors.iter().map(|(_, e)| e.z));
    let worst = r.errors.iter().map(|(_, e)| e.norm()).fold(0.0, f64::max);
    let tracking = r.statuses.iter().filter(|s| **s == TrackStatus::Tracking).count();
    eprintln!(
        "{name}: locked at frame {:?}, {tracking}/{frames} tracking, lateral RMS {:.4} m, range RMS {:.4} m, worst {:.4} m",
        r.locked_at, lat, rng, worst
    );
    assert_confirmed_lock_from_the_first_frame(name, r);
    assert!(lat <= 0.01, "{name}: lateral RMS {lat} m > 1 cm");
    assert!(rng <= 0.03, "{name}: range RMS {rng} m > 3 cm");
    assert!(worst <= 0.15, "{name}: a frame after lock is off by {worst} m");
}

const FRAMES: usize = 40;

#[test]
fn clean_approach_meets_the_bounds() {
    let r = run(Scene::default(), approach_poses(FRAMES, 31.0, 9.0), 11, None);
    check("clean", &r, FRAMES);
}

#[test]
fn approach_with_red_beacon_and_sun_glint_meets_the_bounds() {
    let r = run(Scene::with_distractors(), approach_poses(FRAMES, 31.0, 9.0), 12, None);
    check("distractors", &r, FRAMES);
}

/// The same 40-frame approach (0.56 m of range a frame) on a 1920x1080
/// camera of the same field of view, the size of the rig's FlightGear
/// screen: near the tanker an LED moves up to about 26 px from one frame
/// to the next (the closing and the sideways weave), twice the 12 px
/// tracking gate, so the track must predict
/// where the receiver is going, not look for it where it was. Measured
/// (seed 13): with the last pose as the prediction 25 of 40 frames were
/// tracked, range RMS 2.6 m, worst 7.4 m; with the constant-velocity
/// prediction 38 of 40 (every frame after the confirmed lock), worst 6 mm.
#[test]
fn a_fast_approach_on_a_full_hd_camera_keeps_its_track() {
    let mut model = CameraModel::from_hfov(1920, 1080, 41.0);
    model.dist = [-0.12, 0.08, 0.0005, -0.0003, 0.0];
    let r = run_with(&model, Scene::with_distractors(), approach_poses(FRAMES, 31.0, 9.0), 13, None);
    check("full HD, distractors", &r, FRAMES);
    let tracked = r.statuses.iter().filter(|s| **s == TrackStatus::Tracking).count();
    assert_eq!(tracked, FRAMES + 1 - confirm_frames(), "full HD: {:?}", r.statuses);
}

#[test]
fn first_lock_from_a_guess_20_degrees_and_25_percent_off() {
    // The first frames of a 30 fps approach (1.5 m/s closing: 440 frames).
    let poses = approach_poses(440, 31.0, 9.0);
    let truth = poses[0];
    for (k, (axis, scale)) in
        [(Vector3::x(), 1.25), (Vector3::y(), 0.75), (Vector3::z(), 1.25), (-Vector3::z(), 0.75)]
            .into_iter()
            .enumerate()
    {
        let rot = UnitQuaternion::from_scaled_axis(axis * 20f64.to_radians()) * truth.rotation;
        let t = truth.translation.vector * scale;
        let guess = from_rodrigues(t.into(), rot.scaled_axis().into());
        let n = confirm_frames();
        let r = run(Scene::with_distractors(), poses[..n + 3].to_vec(), 20 + k as u64, Some(guess));
        assert_confirmed_lock_from_the_first_frame(&format!("guess {k}"), &r);
        assert!(
            r.statuses[n - 1..].iter().all(|s| *s == TrackStatus::Tracking),
            "guess {k}: {:?}",
            r.statuses
        );
        let e0 = r.errors[0].1.norm();
        assert!(e0 < 0.15, "guess {k}: first lock off by {e0} m");
    }
}
