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

/// A first lock in the saliency region that matches fewer than all the LEDs
/// does not end the search (seen on FlightGear's
/// pictures: the region held the tanker's own red structure, and five of
/// its blobs matched the LED pattern at twice the range). Here the region
/// holds five of the seven LEDs copied 7.5 m to the side of the receiver,
/// beside a bright patch that wins the saliency; the receiver and its seven
/// LEDs lie outside the region. The first lock must be on all seven, where
/// the receiver is.
#[test]
fn a_partial_lock_in_the_saliency_region_does_not_hide_the_receiver_elsewhere() {
    let m = model();
    let mut truth = approach_poses(440, 31.0, 9.0)[100];
    truth.translation.vector.x -= 2.5;
    let mut copy = truth;
    copy.translation.vector.x += 7.5;
    let cam = SyntheticCamera::new(&m, Scene::default(), vec![truth, copy], Duration::from_millis(33), 5)
        .expect("camera");
    let real = cam.render(0, &truth).expect("render");
    let beside = cam.render(1, &copy).expect("render");
    let (w, h) = (real.width as usize, real.height as usize);
    let layout = MarkerLayout::default();
    let at = |pose: &Isometry3<f64>, i: usize| m.project(&(pose * layout.leds_m[i])).expect("in view");
    let mut px = real.data.to_vec();
    // The box (x0, y0)..(x1, y1) of `from` (white for `None`), in place.
    let mut paste = |(x0, y0, x1, y1): (i64, i64, i64, i64), from: Option<&[u8]>| {
        for y in y0.max(0)..y1.min(h as i64) {
            for x in x0.max(0)..x1.min(w as i64) {
                let k = 3 * (y as usize * w + x as usize);
                match from {
                    Some(src) => px[k..k + 3].copy_from_slice(&src[k..k + 3]),
                    None => px[k..k + 3].fill(255),
                }
            }
        }
    };
    // Five of the copy's seven LEDs: a red structure that matches five
    // LEDs as well as a receiver with two of them hidden would.
    for i in 0..5 {
        let q = at(&copy, i);
        let (x, y) = (q.x.round() as i64, q.y.round() as i64);
        paste((x - 5, y - 5, x + 6, y + 6), Some(&beside.data));
    }
    // The bright patch just above the copy.
    let (xs, ys): (Vec<f64>, Vec<f64>) = (0..7).map(|i| (at(&copy, i).x, at(&copy, i).y)).unzip();
    let mid = (xs.iter().sum::<f64>() / 7.0) as i64;
    let top = ys.iter().copied().fold(f64::MAX, f64::min) as i64;
    paste((mid - 15, top - 45, mid + 15, top - 15), None);
    let frame = aar_hil::camera::Frame { data: px.into(), ..real.clone() };

    let rot = UnitQuaternion::from_scaled_axis(Vector3::y() * 10f64.to_radians()) * truth.rotation;
    let guess = from_rodrigues((truth.translation.vector * 1.15).into(), rot.scaled_axis().into());
    let mut p = Pipeline::new(&VisionConfig::default(), &m, layout.clone(), Some(guess)).expect("pipeline");
    let first = p.process(&frame).expect("process");
    assert!(first.full_frame, "the whole frame was not searched: {first:?}");
    let roi = first.roi.expect("a saliency region");
    let inside = |i: usize| {
        let q = at(&truth, i);
        roi.contains(opencv::core::Point::new(q.x as i32, q.y as i32))
    };
    assert!((0..7).all(|i| !inside(i)), "the test needs the receiver outside the region {roi:?}");
    assert!(
        (0..5).all(|i| roi.contains(opencv::core::Point::new(at(&copy, i).x as i32, at(&copy, i).y as i32)))
    );
    let mut m_last = first;
    for _ in 1..confirm_frames() {
        m_last = p.process(&frame).expect("process");
    }
    assert_eq!(m_last.status, TrackStatus::Tracking, "{m_last:?}");
    assert_eq!(m_last.markers, 7, "the lock matched {} LEDs", m_last.markers);
    let e = (m_last.cam_from_rcv.expect("pose").translation.vector - truth.translation.vector).norm();
    assert!(e < 0.15, "first lock {e:.2} m from the receiver");
}
