//! A representative subset of the vision corpus (`report::scorecard`; the
//! whole table: `cargo bench --bench vision_scorecard`, quoted in the
//! README): approaches 31 m → 9 m rendered under imaging conditions the
//! paper's scene never had, each flown from a rough first guess 20° and 25 %
//! of range off. The default (chroma) detector must meet the corpus bounds on
//! each: from the first lock on ≥ 95 % tracking, lateral RMS ≤ 1.5 cm, range
//! RMS ≤ 3 cm, worst ≤ 15 cm, first lock within 10 frames. The paper's HSI
//! test, on the same desaturated glows, must not lock at all. Two cameras
//! other than the corpus's 700x540 one (the rig's Manta at full resolution,
//! a Full HD camera with a wide, strongly distorting lens) meet the same
//! bounds, and so do frames through JPEG at quality 85 (seven seeds tried,
//! range RMS 19.9-28.6 mm) and the S 0.5 glow through JPEG 75 with the
//! distractors (ten seeds, 20.3-29.3 mm; JPEG 50 does not yet: README).
//!
//! Random mixtures of the conditions (`report::mixtures`) mostly do not meet
//! the bounds yet (9 of 24 in the scorecard): the mixtures that do are held
//! to them, and every mixture of a stream the scorecard does not print must
//! give a pose or `lost`, never an error or a pose that is not finite.

use std::time::Duration;

use aar_hil::report::mixtures;
use aar_hil::report::scorecard::{self, BoomTold, Condition, Score};
use aar_hil::synthetic::camera::{SyntheticCamera, approach_poses};
use aar_hil::vision::config::DetectorMode;
use aar_hil::vision::leds::{BgrView, Blob, CentroidSource, LedDetector, smallest_gap_px};
use aar_hil::vision::{MarkerLayout, Pipeline, TrackStatus, VisionConfig};
use nalgebra::Point2;
use opencv::core::Rect;
use opencv::prelude::*;

/// Frames per approach: 60 samples the same 31 m → 9 m path more coarsely
/// than the scorecard's 120, to keep the test short.
const FRAMES: usize = 60;

fn condition(name: &str) -> Condition {
    scorecard::conditions()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no condition {name}"))
}

fn chroma(name: &str, seed: u64) -> Score {
    let s = scorecard::score(&condition(name), &VisionConfig::default(), FRAMES, &[seed]).unwrap();
    eprintln!("{}", s.row(name, "chroma"));
    s
}

fn assert_bounds(name: &str, s: &Score) {
    assert!(s.first_lock.is_some_and(|f| f < 10), "{name}: first lock {:?}", s.first_lock);
    assert!(s.tracking_rate() >= 0.95, "{name}: tracking {}/{}", s.tracking, s.after_lock);
    assert!(s.lateral_rms_m <= 0.015, "{name}: lateral RMS {} m", s.lateral_rms_m);
    assert!(s.range_rms_m <= 0.03, "{name}: range RMS {} m", s.range_rms_m);
    assert!(s.worst_m <= 0.15, "{name}: worst {} m", s.worst_m);
}

#[test]
fn desaturated_glows_with_one_led_on_the_white_paint() {
    let name = "glow S0.6 on paint";
    assert_bounds(name, &chroma(name, 1));
    let hsi = VisionConfig { detector: DetectorMode::Hsi, ..VisionConfig::default() };
    let s = scorecard::score(&condition(name), &hsi, FRAMES, &[1]).unwrap();
    eprintln!("{}", s.row(name, "hsi"));
    assert_eq!(s.first_lock, None, "the paper's S >= 0.9 cannot see S 0.6 glows");
}

#[test]
fn blooming_leds_with_a_red_beacon_and_a_sun_glint() {
    let name = "white core + red halo";
    assert_bounds(name, &chroma(name, 2));
}

#[test]
fn textured_terrain_behind_with_distractors() {
    let name = "terrain + distractors";
    assert_bounds(name, &chroma(name, 3));
}

/// A lens with lateral colour (red to blue 0.15 % of the distance from the
/// axis, Imatest's "serious"): uncorrected, the LED pattern, found by its
/// red, looks larger than the calibration's model says and the range
/// reads short; with `[vision] lateral_colour` as the calibration measures
/// it, the planes are put back and the bias is gone. The far part of the
/// approach (31 m → 24 m), where ε·Z is largest.
#[test]
fn a_lens_with_lateral_colour_reads_short_unless_corrected() {
    let lateral = condition("lateral colour 0.15 % (serious)");
    let plain = Condition {
        scene: aar_hil::synthetic::camera::Scene {
            appearance: aar_hil::synthetic::appearance::Appearance {
                lateral_colour: 0.0,
                ..lateral.scene.appearance.clone()
            },
            ..lateral.scene.clone()
        },
        ..lateral.clone()
    };
    let n = 24;
    let poses = approach_poses(n, 31.0, 24.0);
    let mean_range_error_m = |c: &Condition, cfg: &VisionConfig| {
        let cam =
            SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), 1)
                .unwrap();
        let mut pipe = Pipeline::new(
            cfg,
            &c.camera,
            MarkerLayout::default(),
            Some(scorecard::rough_prior(&poses[0], 1)),
        )
        .unwrap();
        let errors: Vec<f64> = poses
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let m = pipe.process(&cam.render(i as u64, p).unwrap()).unwrap();
                m.cam_from_rcv.map(|q| q.translation.vector.z - p.translation.vector.z)
            })
            .collect();
        assert!(errors.len() >= n - 4, "{}: {} poses of {n}", c.name, errors.len());
        errors.iter().sum::<f64>() / errors.len() as f64
    };
    let cfg = VisionConfig::default();
    let none = mean_range_error_m(&plain, &cfg);
    let uncorrected = mean_range_error_m(&lateral, &cfg);
    let corrected = mean_range_error_m(&lateral, &lateral.calibrated(&cfg));
    eprintln!(
        "mean range error 31-24 m: no lateral colour {:+.1} mm, uncorrected {:+.1} mm, corrected {:+.1} mm",
        1e3 * none,
        1e3 * uncorrected,
        1e3 * corrected
    );
    // ε·Z at 27.5 m is 21 mm; the red dominance's centroid follows about
    // three quarters of red's magnification on these glows.
    assert!(uncorrected < none - 0.010, "uncorrected {uncorrected} m against {none} m");
    assert!((corrected - none).abs() < 0.005, "corrected {corrected} m against {none} m");
    let name = "lateral colour 0.15 % (serious)";
    assert_bounds(name, &chroma(name, 2));
}

/// An auto-exposure loop that hunts a stop either way over 40 frames: the
/// LEDs' brightness and apparent size change from frame to frame.
#[test]
fn an_auto_exposure_that_hunts() {
    let name = "auto-exposure hunting ±1 EV";
    assert_bounds(name, &chroma(name, 3));
}

/// A Bayer sensor with hot photosites (0.1 % of them, a fixed pattern, a
/// quarter on red sites): each demosaiced into a small red-dominant spot
/// as bright as an LED, in the windows searched too.
#[test]
fn hot_pixels_on_a_bayer_sensor() {
    let name = "bayer + 378 hot pixels";
    assert_bounds(name, &chroma(name, 1));
}

/// Five times as many hot sites (0.5 %), which the pipeline alone does not
/// cope with (149.4 mm range RMS), replaced before the demosaic from a map
/// of 30 of the sensor's dark frames.
#[test]
fn hot_pixels_replaced_from_a_dark_frame_map() {
    let name = "bayer + 1890 hot pixels, dark-frame map";
    assert_bounds(name, &chroma(name, 2));
}

#[test]
fn boom_hiding_leds_near_contact() {
    let name = "boom over receptacle";
    assert_bounds(name, &chroma(name, 4));
}

/// Near contact, told where the boom is (as the tanker's kinematics say),
/// the pipeline trusts the LEDs the nozzle cuts less and reads the range
/// far better than from the pictures alone, told it exactly or 5 cm off
/// (measured, seed 1: 317.9 mm not told, 34.7 mm told, 35.5 mm 5 cm off).
#[test]
fn a_boom_the_tanker_knows_of_cuts_fewer_centroids_into_the_pose() {
    let c = condition("all at once");
    let (n, seed) = (40, 1);
    let poses = approach_poses(n, 16.0, 9.0);
    let cam =
        SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), seed)
            .unwrap();
    let frames: Vec<_> = poses.iter().enumerate().map(|(i, p)| cam.render(i as u64, p).unwrap()).collect();
    let cfg = c.calibrated(&VisionConfig::default());
    let run = |told: BoomTold| {
        let mut pipe = Pipeline::new(
            &cfg,
            &c.camera,
            MarkerLayout::default(),
            Some(scorecard::rough_prior(&poses[0], seed)),
        )
        .unwrap();
        let (mut sq, mut tracked, mut occluded_frames) = (0.0, 0usize, 0usize);
        for (frame, p) in frames.iter().zip(&poses) {
            let boom: Vec<_> = told.occluder(cam.boom(p), seed).into_iter().collect();
            pipe.set_occluders(&boom);
            let m = pipe.process(frame).unwrap();
            occluded_frames += usize::from(m.occluded > 0);
            if let (TrackStatus::Tracking, Some(q)) = (m.status, m.cam_from_rcv) {
                let e = q.translation.vector.z - p.translation.vector.z;
                sq += e * e;
                tracked += 1;
            }
        }
        assert!(tracked >= n - 6, "{told:?}: {tracked} of {n} frames tracked");
        ((sq / tracked as f64).sqrt(), occluded_frames)
    };
    let (not_told, none) = run(BoomTold::Nothing);
    let (told, occluded) = run(BoomTold::Kinematics { error_m: 0.0 });
    let (off, _) = run(BoomTold::Kinematics { error_m: 0.05 });
    eprintln!(
        "range RMS 16-9 m: not told {:.1} mm, told {:.1} mm ({occluded} frames with blobs on the boom), \
         told 5 cm off {:.1} mm",
        1e3 * not_told,
        1e3 * told,
        1e3 * off
    );
    assert_eq!(none, 0, "nothing told, nothing occluded");
    assert!(occluded >= n / 4, "{occluded} frames with blobs on the boom");
    assert!(told < 0.5 * not_told, "told {told} m against {not_told} m");
    assert!(off < 0.5 * not_told, "5 cm off {off} m against {not_told} m");
}

#[test]
fn a_camera_filming_a_monitor_through_a_bayer_sensor() {
    let name = "monitor: crosstalk + bayer + blur";
    assert_bounds(name, &chroma(name, 5));
}

#[test]
fn a_bayer_sensor_undersampling_the_far_leds() {
    let name = "bayer + demosaic";
    assert_bounds(name, &chroma(name, 6));
}

#[test]
fn a_cool_white_balance_that_makes_the_blue_sky_bluer_than_the_far_leds_are_red() {
    let name = "cool white balance";
    assert_bounds(name, &chroma(name, 7));
}

#[test]
fn a_full_hd_camera_with_a_wide_strongly_distorting_lens() {
    let name = "1920x1080, 60° strong barrel: glow + distractors";
    assert_bounds(name, &chroma(name, 8));
}

#[test]
fn the_rigs_manta_at_its_full_resolution_through_its_bayer_filter() {
    let name = "Manta 1292x964, 41°: bayer + glow";
    assert_bounds(name, &chroma(name, 9));
}

#[test]
fn jpeg_compressed_frames_at_quality_85() {
    let name = "jpeg 85";
    assert_bounds(name, &chroma(name, 10));
}

/// The S 0.5 glow through JPEG 75 with the beacon and the glint in view:
/// at 31 m the codec leaves the far LEDs' red dominance under the first
/// tier's floors (before the second tier the first lock waited for 24 m,
/// frame 42 of 120), and the second tier finds them by their luminance.
/// Ten seeds at 60 frames all met the bounds (range RMS 20.3-29.3 mm).
#[test]
fn faint_leds_under_jpeg_75_lock_from_the_far_end() {
    let name = "glow S0.5 + jpeg 75 + distractors";
    assert_bounds(name, &chroma(name, 11));
}

#[test]
fn random_mixtures_that_met_the_bounds_keep_meeting_them() {
    // Four of the mixtures of streams 1 and 2 that met every bound in
    // the scorecard (three seeds, 120 frames); here one seed each at 60.
    for (stream, index, seed) in [(1, 2, 11), (1, 9, 12), (2, 2, 13), (2, 5, 14)] {
        let c = mixtures::mixture(stream, index);
        let s = scorecard::score(&c, &VisionConfig::default(), FRAMES, &[seed]).unwrap();
        eprintln!("{}", s.row(&c.name, "chroma"));
        assert_bounds(&c.name, &s);
    }
}

#[test]
fn leds_beside_the_fuselage_edge_against_terrain_still_lock_early() {
    // Mixture 1.10: over-exposed white cores, defocus 1.4 px, JPEG 89,
    // terrain. Its LEDs at the fuselage's edge have a centroid window whose
    // border is half fuselage, half reddish terrain; before the detector's
    // second cut for such a border they were dropped and these two seeds
    // first locked at frames 4 and 85 (now 2 and 4). Its accuracy still
    // misses the bounds (the terrain weighs on those LEDs): only the lock
    // and the track are held here.
    let c = mixtures::mixture(1, 10);
    for seed in [1, 2] {
        let s = scorecard::score(&c, &VisionConfig::default(), 120, &[seed]).unwrap();
        eprintln!("{}", s.row(&c.name, "chroma"));
        assert!(s.first_lock.is_some_and(|f| f < 10), "seed {seed}: first lock {:?}", s.first_lock);
        assert!(s.tracking_rate() >= 0.95, "seed {seed}: tracking {}/{}", s.tracking, s.after_lock);
    }
}

#[test]
fn over_exposed_faint_leds_under_jpeg_lock_from_the_far_end() {
    // Mixture 2.1: an S 0.5 glow over-exposed 1.58 times on an overcast
    // sky, Bayer, JPEG 86. The warm white balance gives the grey fuselage
    // a red dominance near the LEDs' own, so the first tier finds almost
    // none; the second finds them by their luminance, which at 31 m is a
    // spot too wide for its smallest disc. Before the wider discs it never
    // locked on these frames (111 of 114 tracked now, from frame 2); nearer than 24 m it still loses them
    // (`docs/vision.md`, "Wider faint spots"), so only its far end is held.
    let c = mixtures::mixture(2, 1);
    let s = scorecard::score_between(&c, &VisionConfig::default(), 40, &[1, 2, 3], (31.0, 24.0)).unwrap();
    eprintln!("{}", s.row(&c.name, "chroma"));
    assert!(s.first_lock.is_some_and(|f| f < 10), "first lock {:?}", s.first_lock);
    assert!(s.tracking_rate() >= 0.9, "tracking {}/{}", s.tracking, s.after_lock);
    // Measured 0.24 m: a lock on the wrong LEDs would be metres off.
    assert!(s.worst_m < 0.4, "worst {:.3} m", s.worst_m);
}

#[test]
fn over_exposed_leds_stay_tracked_when_their_halos_outgrow_the_gap() {
    // Mixture 2.1 again, nearer: from about 17.5 m its over-exposed LEDs'
    // red halos are wider than the top-hat's square (0.8 of the gap between
    // the two closest LEDs), which took them for background: both tiers
    // found none to three LEDs a frame and the track was lost. The frames
    // with too few blobs are searched again with a wider square
    // (`docs/vision.md`, "Halos wider than the gap").
    let c = mixtures::mixture(2, 1);
    let s = scorecard::score_between(&c, &VisionConfig::default(), 40, &[1, 2, 3], (20.0, 10.0)).unwrap();
    eprintln!("{}", s.row(&c.name, "chroma"));
    assert!(s.first_lock.is_some_and(|f| f < 10), "first lock {:?}", s.first_lock);
    assert!(s.tracking_rate() >= 0.95, "tracking {}/{}", s.tracking, s.after_lock);
    // Measured 53.6 mm and 264 mm; without the second search 108.1 mm,
    // 522 mm and 103 of 114 frames tracked.
    assert!(s.range_rms_m < 0.08, "range RMS {:.4} m", s.range_rms_m);
    assert!(s.worst_m < 0.4, "worst {:.3} m", s.worst_m);
}

#[test]
fn the_debug_images_show_the_search_whose_blobs_were_kept() {
    // Mixture 2.1 from 20 m to 10 m, where the tracked window is often left
    // with too few blobs and searched again with the wider square, which
    // is kept only when it gives a better pose. The debug view's mask and
    // thresholds must be those of the search whose blobs it shows: the
    // detector alone, given the view's region, spacing and square, finds
    // that mask and those blobs again. (Measured: 47 frames shown with the
    // gap's square, 13 with the wider; before the view kept the search it
    // showed, frame 8 showed the wider search's mask with the first
    // search's blobs.)
    let c = mixtures::mixture(2, 1);
    let poses = approach_poses(60, 20.0, 10.0);
    let cam = SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), 3)
        .unwrap();
    let cfg = VisionConfig::default();
    let mut p = Pipeline::new(&cfg, &c.camera, MarkerLayout::default(), Some(poses[0])).unwrap();
    p.set_keep_debug(true);
    let mut detector = LedDetector::new(&cfg).unwrap();
    let (mut wide, mut gap) = (0, 0);
    for (i, pose) in poses.iter().enumerate() {
        let frame = cam.render(i as u64, pose).unwrap();
        p.process(&frame).unwrap();
        let dv = p.debug_view();
        let view = BgrView { data: &frame.data, width: frame.width as usize, height: frame.height as usize };
        detector.set_block_coded(dv.averaged);
        detector.set_led_spacing_px(dv.chroma.spacing_px);
        detector.detect(&view, dv.region).unwrap();
        if detector.chroma_stats().tophat_px == dv.chroma.tophat_px {
            gap += 1;
        } else {
            detector.widen_square();
            wide += 1;
        }
        let again = detector.detect(&view, dv.region).unwrap();
        assert_eq!(detector.chroma_stats().tophat_px, dv.chroma.tophat_px, "frame {i}: the view's square");
        assert!(
            detector.closed_mask().data_bytes().unwrap() == dv.mask.data_bytes().unwrap(),
            "frame {i}: the view's mask is not its square's"
        );
        let shown: Vec<Point2<f64>> = dv
            .blobs
            .iter()
            .filter(|b| b.source != CentroidSource::FaintLuminance)
            .map(|b| b.centroid_px)
            .collect();
        let found: Vec<Point2<f64>> = again.iter().map(|b| b.centroid_px).collect();
        assert!(
            shown.iter().all(|q| found.iter().any(|f| (f - q).norm() < 1e-9)),
            "frame {i}: the view's blobs are not its mask's"
        );
    }
    eprintln!("{gap} frames shown with the gap's square, {wide} with the wider");
    assert!(gap > 0 && wide > 0, "both squares must be kept on some frames: {gap}, {wide}");
}

#[test]
fn a_wider_square_finds_over_exposed_leds_the_gap_square_misses() {
    // The detector alone on mixture 2.1's frames at 19, 18 and 17 m, given
    // the true gap between the two closest LEDs (12-13.6 px, a square of
    // 11 px): how many of the seven each square finds within 1.5 px.
    // Measured: one with the gap's square, five or six with the wider.
    // (At 16 m the gap's square is 13 px and finds all seven; nearer, the
    // boom covers some and both squares find the same.)
    let c = mixtures::mixture(2, 1);
    let poses = approach_poses(120, 31.0, 9.0);
    let cam = SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), 1)
        .unwrap();
    let layout = MarkerLayout::default();
    let mut detector = LedDetector::new(&VisionConfig::default()).unwrap();
    for range_m in [19.0, 18.0, 17.0] {
        let i = poses.iter().position(|p| p.translation.vector.z <= range_m).unwrap();
        let frame = cam.render(i as u64, &poses[i]).unwrap();
        let view = BgrView { data: &frame.data, width: frame.width as usize, height: frame.height as usize };
        let truth: Vec<Point2<f64>> =
            layout.leds_m.iter().filter_map(|q| c.camera.project(&(poses[i] * q))).collect();
        let gap_px = smallest_gap_px(&truth).unwrap();
        let (x0, y0) =
            truth.iter().fold((f64::INFINITY, f64::INFINITY), |(x, y), p| (x.min(p.x), y.min(p.y)));
        let (x1, y1) = truth.iter().fold((0.0f64, 0.0f64), |(x, y), p| (x.max(p.x), y.max(p.y)));
        let region = Rect::new(x0 as i32 - 30, y0 as i32 - 30, (x1 - x0) as i32 + 60, (y1 - y0) as i32 + 60);
        let found = |blobs: &[Blob]| {
            truth.iter().filter(|t| blobs.iter().any(|b| (b.centroid_px - **t).norm() < 1.5)).count()
        };
        detector.set_led_spacing_px(Some(gap_px));
        let by_gap = found(&detector.detect(&view, region).unwrap());
        detector.widen_square();
        let by_wide = found(&detector.detect(&view, region).unwrap());
        eprintln!(
            "{range_m} m, gap {gap_px:.1} px: {by_gap} of 7 with the gap's square, {by_wide} with the wider"
        );
        assert!(by_gap <= 2, "{range_m} m: the gap's square found {by_gap}");
        assert!(by_wide >= 5, "{range_m} m: the wider square found {by_wide}");
    }
}

#[test]
fn every_random_mixture_gives_a_pose_or_lost_never_an_error() {
    for c in mixtures::mixtures(3, 12) {
        let s = scorecard::score(&c, &VisionConfig::default(), 30, &[1])
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        eprintln!("{}", s.row(&c.name, "chroma"));
        assert_eq!(s.frames, 30, "{}", c.name);
        assert!(
            s.lateral_rms_m.is_finite() && s.range_rms_m.is_finite() && s.worst_m.is_finite(),
            "{}: {s:?}",
            c.name
        );
    }
}

#[test]
fn a_first_lock_kept_from_the_saliency_region_is_reported_as_that_search() {
    // The boom over the receptacle near contact hides two LEDs, and the
    // beacon and the glint are in view: the saliency region's search
    // matches five of the seven, so the whole frame is searched too, and
    // the region's lock, not outranked, is kept. The telemetry and the
    // debug images must then describe the region's search, not the whole
    // frame's that ran last. (Measured: seeds 1 and 2 keep the region's
    // lock on their first frame; before, the measurement said `full_frame`
    // and counted, and the view drew, the whole frame's blobs.)
    use aar_hil::synthetic::appearance::Appearance;
    use aar_hil::synthetic::camera::Scene;
    let model = scorecard::camera_model();
    let scene = Scene {
        appearance: Appearance { boom_occlusion: true, ..Appearance::default() },
        ..Scene::with_distractors()
    };
    let poses = approach_poses(2, 13.5, 13.3);
    for seed in [1, 2] {
        let cam = SyntheticCamera::new(&model, scene.clone(), poses.clone(), Duration::from_millis(33), seed)
            .unwrap();
        let prior = scorecard::rough_prior(&poses[0], seed);
        let mut p =
            Pipeline::new(&VisionConfig::default(), &model, MarkerLayout::default(), Some(prior)).unwrap();
        p.set_keep_debug(true);
        let m = p.process(&cam.render(0, &poses[0]).unwrap()).unwrap();
        let dv = p.debug_view();
        let roi = m.roi.expect("a saliency region");
        assert!(roi != Rect::new(0, 0, 700, 540), "seed {seed}: the region is the whole frame");
        assert_eq!(m.acquire_matched, 5, "seed {seed}: not a partial lock");
        assert!(!m.full_frame, "seed {seed}: reported as the whole frame's search");
        assert_eq!(dv.region, roi, "seed {seed}: the view shows another search");
        assert_eq!(m.blobs, dv.blobs.len());
        for b in &dv.blobs {
            let c = b.centroid_px;
            assert!(
                roi.contains(opencv::core::Point::new(c.x as i32, c.y as i32)),
                "seed {seed}: a blob at {c} outside the region {roi:?}"
            );
        }
    }
}
