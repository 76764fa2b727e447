//! The rig's monitor has subpixels. On an LCD each pixel is three vertical
//! stripes behind red, green and blue filters, so a red LED that FlightGear
//! draws lights mostly the red third of each of its pixels, a third of a
//! pixel off the pixels' centre, while the screen homography maps pixel
//! centres (where a grey pattern's pixel is). The camera filming the
//! monitor sees that shift, and the pose measured in FlightGear's camera
//! carries it: every LED moves the same way, so the receiver seems to sit
//! to the side.
//!
//! FlightGear's full-screen view is filmed by the emulated Manta G-125C
//! (`aar_hil::report::filmed_panel`) on a panel with evenly lit pixels and
//! with RGB and BGR stripes, at the emulator's shipped defocus. Each must
//! meet the corpus bounds, and the LEDs must be seen shifted along the
//! stripes' order: by less than the red stripe's third of a pixel, since
//! where the LED hides the sky's green and blue stripes its red dominance
//! rises too, on the other side (measured 0.237 px on the blue sky).
//!
//! The screen homography `calibrate-screen` measures from its grey pattern
//! on a striped panel sees the pattern's corners where the demosaiced
//! grey puts them, the three stripes weighed by the luma weights: a little
//! toward the red stripe on an RGB panel (measured 0.04-0.07 px), so a
//! calibrated homography takes up a little of the LEDs' shift.

mod common;

use std::path::PathBuf;
use std::time::Instant;

use aar_hil::calibration::chessboard::BoardSize;
use aar_hil::calibration::screen::ScreenBoard;
use aar_hil::emulator::render::PixelLayout;
use aar_hil::emulator::scene::StandOff;
use aar_hil::emulator::screen::{Display, ScreenCamera};
use aar_hil::emulator::settings::Settings;
use aar_hil::report::filmed_panel::{self, RigCamera};
use aar_hil::report::scorecard::{TABLE_HEADER, rough_prior, score_frames_through};
use aar_hil::vision::VisionConfig;
use nalgebra::Vector3;

fn settings_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/emulator/screen-camera.toml")
}

fn rig_camera() -> RigCamera {
    RigCamera::load(&settings_path()).unwrap()
}

/// `calibrate-screen` on the pattern shown full screen, filmed on a panel of
/// each layout square-on and from the emulator's oblique placement (the
/// true lens as the calibration, so only the homography is measured): where
/// the calibrated homography puts three screen points, in screen pixels of
/// the true one, less the points. Measured: evenly lit pixels within 0.02
/// px; RGB stripes x −0.04 to −0.07 px, BGR +0.05 to +0.08.
#[test]
fn a_screen_calibrated_on_a_striped_panel_leans_toward_its_red_stripe() {
    let rig = rig_camera();
    let settings = Settings::load(&settings_path()).unwrap();
    let (sw, sh) = filmed_panel::SCREEN_PX;
    let pattern = ScreenBoard::centred(sw, sh, BoardSize { cols: 9, rows: 6 }).unwrap();
    let mut failures = Vec::new();
    // The range each layout's x offsets must fall in, screen px.
    for (layout, dx_range) in [
        (PixelLayout::Uniform, -0.03..=0.03),
        (PixelLayout::RgbStripes, -0.10..=-0.02),
        (PixelLayout::BgrStripes, 0.02..=0.10),
    ] {
        for standoff in [StandOff::square_on(1.0), settings.standoff()] {
            let display = Display { layout, ..rig.display };
            let cam =
                ScreenCamera::new(rig.lens.clone(), rig.sensor, filmed_panel::monitor(), standoff, display)
                    .unwrap();
            let dir = tempfile::tempdir().unwrap();
            let measured = common::calibrate_filmed_screen(&cam, &pattern, &rig.lens, dir.path());
            let true_from_measured =
                cam.true_homography().camera_from_screen.try_inverse().unwrap() * measured.camera_from_screen;
            let offsets: Vec<(f64, f64)> = [(960.0, 540.0), (600.0, 300.0), (1300.0, 800.0)]
                .iter()
                .map(|&(x, y)| {
                    let q = true_from_measured * Vector3::new(x, y, 1.0);
                    (q.x / q.z - x, q.y / q.z - y)
                })
                .collect();
            eprintln!(
                "{layout:?}, {:.1}° off the normal: offsets {offsets:+.3?} px",
                standoff.off_normal_deg()
            );
            if offsets.iter().any(|o| !dx_range.contains(&o.0) || o.1.abs() > 0.03) {
                failures.push(format!("{layout:?}, {:.1}°: {offsets:?}", standoff.off_normal_deg()));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn a_striped_panel_moves_the_leds_along_its_stripes_and_the_bounds_still_hold() {
    let rig = rig_camera();
    let cfg = VisionConfig::default();
    let t = Instant::now();
    let pictures = filmed_panel::screen_pictures(120).unwrap();
    eprintln!("{} pictures drawn in {:.1} s", pictures.len(), t.elapsed().as_secs_f64());
    let priors: Vec<_> = (1..=3).map(|seed| rough_prior(&pictures[0].1, seed)).collect();
    let mut table = vec![TABLE_HEADER.to_string()];
    let mut failures = Vec::new();
    // The sign of the shift each layout must give, along the screen's x.
    for (layout, sign) in
        [(PixelLayout::Uniform, 0.0), (PixelLayout::RgbStripes, -1.0), (PixelLayout::BgrStripes, 1.0)]
    {
        let panel = rig.shipped_panel(&format!("{layout:?}"), layout);
        let t = Instant::now();
        let (frames, chain) = rig.film(&pictures, &panel, StandOff::square_on(1.0)).unwrap();
        let filming_s = t.elapsed().as_secs_f64();
        let s = score_frames_through(&cfg, &chain, &priors, &frames).unwrap();
        table.push(s.row(&format!("filmed square-on at 1.0 m, {layout:?}"), "chroma"));
        let b = filmed_panel::bias(&cfg, &chain, &frames).unwrap();
        eprintln!(
            "{layout:?}: filmed in {filming_s:.1} s; LEDs seen {:+.3}, {:+.3} screen px from where they were \
             drawn, position x {:+.1} mm, y {:+.1} mm (means over {} tracked frames)",
            b.image_px.0,
            b.image_px.1,
            b.position_m.0 * 1e3,
            b.position_m.1 * 1e3,
            b.tracked
        );
        if !s.meets_bounds() {
            failures.push(format!("{layout:?}: {s:?}"));
        }
        let along = b.image_px.0 * sign;
        let shifted_as_the_stripes = if sign == 0.0 {
            b.image_px.0.abs() < 0.02
        } else {
            (0.15..=1.0 / 3.0 + 0.02).contains(&along) && b.position_m.0 * sign > 0.0
        };
        if !shifted_as_the_stripes || b.image_px.1.abs() > 0.02 {
            failures.push(format!("{layout:?}: {b:?}"));
        }
    }
    eprintln!("{}", table.join("\n"));
    assert!(failures.is_empty(), "{failures:#?}");
}

/// `[monitor] pixel_layout` as an operator writes it: the shipped file says
/// `uniform`; `rgb_stripes` and `bgr_stripes` are read as such, and a
/// value it does not know is refused with the key named.
#[test]
fn the_pixel_layout_is_read_from_the_emulators_settings() {
    let shipped = std::fs::read_to_string(settings_path()).unwrap();
    assert!(shipped.contains("pixel_layout = \"uniform\""), "the shipped layout");
    let dir = tempfile::tempdir().unwrap();
    for (value, expected) in [
        ("rgb_stripes", Some(PixelLayout::RgbStripes)),
        ("bgr_stripes", Some(PixelLayout::BgrStripes)),
        ("rgb", None),
    ] {
        let path = dir.path().join(format!("{value}.toml"));
        std::fs::write(
            &path,
            shipped.replace("pixel_layout = \"uniform\"", &format!("pixel_layout = \"{value}\"")),
        )
        .unwrap();
        match (Settings::load(&path), expected) {
            (Ok(s), Some(layout)) => assert_eq!(s.display().layout, layout),
            (Err(e), None) => assert!(e.to_string().contains("pixel_layout"), "{e}"),
            (got, _) => panic!("pixel_layout = {value:?}: {:?}", got.map(|s| s.display())),
        }
    }
}
