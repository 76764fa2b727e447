//! Bad frames never panic and never give a NaN pose: black, saturated, a
//! different size, another pixel format, frames without LEDs. Loss and
//! re-acquisition: after more than `hold_max_frames` frames without LEDs the
//! track is lost, and it locks again when the LEDs come back.

use std::time::Duration;

use aar_hil::calibration::CameraModel;
use aar_hil::camera::{Frame, PixelFormat};
use aar_hil::synthetic::camera::{Scene, SyntheticCamera, approach_poses};
use aar_hil::vision::pose::is_finite;
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig, VisionError};

fn model() -> CameraModel {
    CameraModel::from_hfov(700, 540, 41.0)
}

fn check_finite(m: &aar_hil::vision::Measurement) {
    if let Some(p) = &m.cam_from_rcv {
        assert!(is_finite(p), "non-finite pose in frame {}", m.seq);
    }
    assert!(m.rms_px.is_finite());
}

#[test]
fn bad_frames_before_lock_are_lost_or_clear_errors() {
    let mut p = Pipeline::new(&VisionConfig::default(), &model(), MarkerLayout::default(), None).unwrap();
    for (seq, value) in [(0u64, 0u8), (1, 255), (2, 128)] {
        let f = Frame::new(seq, 700, 540, PixelFormat::Bgr8, vec![value; 700 * 540 * 3], 0).unwrap();
        let m = p.process(&f).unwrap();
        assert_eq!(m.status, TrackStatus::Lost, "uniform {value}");
        assert!(m.cam_from_rcv.is_none());
    }
    let small = Frame::new(3, 320, 240, PixelFormat::Bgr8, vec![0u8; 320 * 240 * 3], 0).unwrap();
    let e = p.process(&small).unwrap_err();
    assert!(matches!(e, VisionError::FrameSize { seq: 3, width: 320, .. }), "{e}");
    assert!(e.to_string().contains("320x240") && e.to_string().contains("700x540"), "{e}");
    let mono = Frame::new(4, 700, 540, PixelFormat::Mono8, vec![0u8; 700 * 540], 0).unwrap();
    assert!(matches!(p.process(&mono), Err(VisionError::Format { seq: 4, .. })));
}

/// Two cameras over the same poses and noise seed: the receiver's LEDs lit,
/// and all of them off (the receiver's lights fail).
fn lit_and_dark(poses: &[nalgebra::Isometry3<f64>], seed: u64) -> (SyntheticCamera, SyntheticCamera) {
    let camera = |scene| {
        SyntheticCamera::new(&model(), scene, poses.to_vec(), Duration::from_millis(33), seed).unwrap()
    };
    (camera(Scene::default()), camera(Scene { leds_m: Vec::new(), ..Scene::default() }))
}

#[test]
fn held_then_lost_then_reacquired() {
    let cfg = VisionConfig::default();
    let poses = approach_poses(200, 25.0, 15.0);
    let (good, none) = lit_and_dark(&poses, 9);
    let mut p = Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).unwrap();
    let hold = u64::from(cfg.hold_max_frames);
    // A lock is reported once found in `confirm` frames in a row.
    let confirm = u64::from(cfg.lock_confirm_frames);
    // Good frames, then `hold + 3` with the LEDs off (the receiver's lights
    // fail; one black and one saturated frame among them), then good again.
    let lead = confirm + 2;
    let (gap, back) = (lead..lead + hold + 3, lead + hold + 3);
    let mut statuses = Vec::new();
    for seq in 0..back + confirm + 2 {
        let frame = if gap.contains(&seq) {
            match seq - lead {
                2 => Frame::new(seq, 700, 540, PixelFormat::Bgr8, vec![0u8; 700 * 540 * 3], 0).unwrap(),
                3 => Frame::new(seq, 700, 540, PixelFormat::Bgr8, vec![255u8; 700 * 540 * 3], 0).unwrap(),
                _ => none.render(seq, &poses[seq as usize]).unwrap(),
            }
        } else {
            good.render(seq, &poses[seq as usize]).unwrap()
        };
        let m = p.process(&frame).unwrap();
        check_finite(&m);
        statuses.push(m.status);
        if m.status == TrackStatus::Tracking {
            let e =
                (m.cam_from_rcv.unwrap().translation.vector - poses[seq as usize].translation.vector).norm();
            assert!(e < 0.15, "frame {seq}: error {e} m");
        }
    }
    let (t, lost) = (TrackStatus::Tracking, TrackStatus::Lost);
    let (lead, hold, back, c) = (lead as usize, hold as usize, back as usize, confirm as usize);
    // Locked once confirmed, then tracking.
    assert!(statuses[..c - 1].iter().all(|s| *s == lost), "{statuses:?}");
    assert!(statuses[c - 1..lead].iter().all(|s| *s == t), "{statuses:?}");
    // Held for hold_max_frames frames, then lost.
    assert!(statuses[lead..lead + hold].iter().all(|s| *s == TrackStatus::Held), "{statuses:?}");
    assert_eq!(statuses[lead + hold], lost, "{statuses:?}");
    // Re-acquired, and confirmed, on the first frames with LEDs again.
    assert!(statuses[back..back + c - 1].iter().all(|s| *s == lost), "{statuses:?}");
    assert!(statuses[back + c - 1..].iter().all(|s| *s == t), "{statuses:?}");
}

/// A first lock is reported only once it has been found in
/// `lock_confirm_frames` frames in a row: LEDs seen in one or two frames
/// between frames without them (what a chance fit on noise or distractors
/// looks like to the tracker) give no pose, and each frame says how far the
/// confirmation came or that the candidate was not found again.
#[test]
fn a_first_lock_not_found_again_is_never_reported() {
    let cfg = VisionConfig::default();
    assert_eq!(cfg.lock_confirm_frames, 3, "the sequence below is written for three frames");
    let poses = approach_poses(40, 25.0, 20.0);
    let (good, none) = lit_and_dark(&poses, 4);
    let mut p = Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).unwrap();
    // LEDs in frames marked true.
    let lit = [true, false, true, true, false, true, true, true, true];
    let mut seen = Vec::new();
    for (seq, on) in lit.iter().enumerate() {
        let cam = if *on { &good } else { &none };
        let m = p.process(&cam.render(seq as u64, &poses[seq]).unwrap()).unwrap();
        check_finite(&m);
        seen.push((m.status, m.confirming, m.cam_from_rcv.is_some()));
        if !on && seq > 0 {
            let why = m.hold_reason.clone().unwrap_or_default();
            assert!(why.contains("not found again"), "frame {seq}: {why:?}");
        }
    }
    let (l, t) = (TrackStatus::Lost, TrackStatus::Tracking);
    assert_eq!(
        seen,
        [
            (l, 1, false),
            (l, 0, false),
            (l, 1, false),
            (l, 2, false),
            (l, 0, false),
            (l, 1, false),
            (l, 2, false),
            (t, 0, true),
            (t, 0, true)
        ]
    );
}

/// Frames with nothing to find, for both colour tests: one colour (red,
/// green, white paint grey), sensor noise only (every channel uniform in
/// 0..255), a red-dominant gradient. Each is `lost` with no pose, never a
/// panic or a NaN.
#[test]
fn one_colour_and_noise_only_frames_are_lost_in_both_modes() {
    use aar_hil::vision::config::DetectorMode;
    let (w, h) = (700usize, 540usize);
    let mut frames: Vec<Vec<u8>> = Vec::new();
    for bgr in [[0u8, 0, 255], [0, 255, 0], [230, 230, 230], [30, 12, 255]] {
        frames.push((0..w * h).flat_map(|_| bgr).collect());
    }
    let mut state = 7u64;
    frames.push(
        (0..w * h * 3)
            .map(|_| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (state >> 56) as u8
            })
            .collect(),
    );
    frames.push((0..w * h).flat_map(|i| [0u8, 0, ((i % w) * 255 / w) as u8]).collect());
    for mode in [DetectorMode::Chroma, DetectorMode::Hsi] {
        let cfg = VisionConfig { detector: mode, ..VisionConfig::default() };
        let mut p = Pipeline::new(&cfg, &model(), MarkerLayout::default(), None).unwrap();
        for (seq, data) in frames.iter().enumerate() {
            let f = Frame::new(seq as u64, 700, 540, PixelFormat::Bgr8, data.clone(), 0).unwrap();
            let m = p.process(&f).unwrap();
            check_finite(&m);
            assert_eq!(m.status, TrackStatus::Lost, "{mode:?} frame {seq}");
            assert!(m.cam_from_rcv.is_none());
            assert!(m.acquire_rms_px.is_none_or(f64::is_finite));
        }
    }
}
