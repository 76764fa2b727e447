//! The vision scorecard: every condition of the corpus
//! (`aar_hil::report::scorecard::conditions`), each a 31 m → 9 m approach
//! flown from a rough first guess (20° and 25 % of range off), measured by
//! both detectors, printed as a markdown table.
//!
//! Run: `cargo bench --bench vision_scorecard` (about three minutes in release).
//! `AAR_SCORECARD_FRAMES` (default 120 per approach) and
//! `AAR_SCORECARD_SEEDS` (default 3: seeds 1-3, three different first
//! guesses) change the size; `AAR_SCORECARD_ONLY=text` keeps the conditions
//! whose name contains the text; `AAR_SCORECARD_MODE=chroma` (or `hsi`)
//! runs one detector only; `AAR_SCORECARD_THIRDS=1` adds each condition's
//! thirds of the approach (31-24, 24-16, 16-9 m, from fresh guesses);
//! `AAR_SCORECARD_LUMINANCE=where_parted` (or `averaged`) scores with that
//! `[vision] luminance_centroid` instead of the default `auto`, which
//! averages on the JPEG-coded conditions only.
//!
//! A table after it measures a lens's lateral colour on glow LEDs at the
//! grades of Imatest's scale and twice the last, with the pipeline told of
//! it (`[vision] lateral_colour`) and not. Another measures what FlightGear's way of drawing its LEDs costs
//! (`scorecard::aliasing_conditions`): the same flat disc with its edge
//! blended and without antialiasing, over the whole approach and its
//! thirds, with the default detector. A third gives the LED detector's
//! centroid errors alone (`report::led_centroids`) on the corpus's glow
//! under JPEG of falling quality, by third of the approach. A fourth scores
//! random mixtures of the conditions (`report::mixtures`;
//! `AAR_SCORECARD_MIXTURES`, default 12, 0 for none;
//! `AAR_SCORECARD_MIXTURE_STREAM`, default 1, draws another set;
//! `AAR_SCORECARD_AXIS_COSTS=1` flies each mixture that misses again with
//! one of its conditions taken out at a time, `report::axis_costs`). A fifth
//! films FlightGear's full-screen view with the emulated rig camera on
//! panels of each pixel layout, at several defocus values and exposures
//! (`report::filmed_panel`), with the LEDs' mean shift on the screen, and
//! through a rig camera lens with lateral colour, corrected and not.

use std::time::Instant;

use aar_hil::emulator::scene::StandOff;
use aar_hil::report::axis_costs::{self, Axis};
use aar_hil::report::scorecard::{self, BoomTold, TABLE_HEADER};
use aar_hil::report::{filmed_panel, led_centroids, mixtures};
use aar_hil::synthetic::appearance::{Appearance, LedProfile};
use aar_hil::synthetic::camera::Scene;
use aar_hil::vision::VisionConfig;
use aar_hil::vision::config::{DetectorMode, LuminanceCentroid};

/// The thirds of the approach, m.
const THIRDS: [(f64, f64, &str); 3] =
    [(31.0, 24.0, ", 31 to 24 m"), (24.0, 16.0, ", 24 to 16 m"), (16.0, 9.0, ", 16 to 9 m")];

/// Prints the rows of `c`'s thirds, each an approach of `frames / 3` frames
/// from fresh guesses.
fn print_thirds(c: &scorecard::Condition, cfg: &VisionConfig, mode: &str, frames: usize, seeds: &[u64]) {
    for (from_m, to_m, label) in THIRDS {
        let s = scorecard::score_between(c, cfg, frames / 3, seeds, (from_m, to_m)).expect("scorecard run");
        println!("{}", s.row(&format!("{}{label}", c.name), mode));
    }
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else to parse.
    opencv::core::set_num_threads(1).expect("one OpenCV thread");
    let frames = env_usize("AAR_SCORECARD_FRAMES", 120);
    let seeds: Vec<u64> = (1..=env_usize("AAR_SCORECARD_SEEDS", 3) as u64).collect();
    let only = std::env::var("AAR_SCORECARD_ONLY").ok();
    let mode_only = std::env::var("AAR_SCORECARD_MODE").ok();
    let thirds = std::env::var("AAR_SCORECARD_THIRDS").is_ok_and(|v| v == "1");
    let luminance_centroid = match std::env::var("AAR_SCORECARD_LUMINANCE").as_deref() {
        Ok("averaged") => LuminanceCentroid::Averaged,
        Ok("where_parted") => LuminanceCentroid::WhereParted,
        Ok("auto") | Err(_) => LuminanceCentroid::Auto,
        Ok(other) => panic!("AAR_SCORECARD_LUMINANCE={other}: expected auto, where_parted or averaged"),
    };
    let t0 = Instant::now();
    println!(
        "\nvision scorecard: {frames} frames per approach 31 m -> 9 m, seeds {seeds:?}, rough first guess"
    );
    println!("{TABLE_HEADER}");
    let (mut met, mut total) = ([0usize; 2], 0usize);
    for c in scorecard::conditions() {
        if only.as_ref().is_some_and(|o| !c.name.contains(o.as_str())) {
            continue;
        }
        total += 1;
        for (k, mode) in [DetectorMode::Chroma, DetectorMode::Hsi].into_iter().enumerate() {
            if mode_only.as_ref().is_some_and(|m| m != mode.as_str()) {
                continue;
            }
            let cfg = VisionConfig { detector: mode, luminance_centroid, ..VisionConfig::default() };
            let s = scorecard::score(&c, &cfg, frames, &seeds).expect("scorecard run");
            met[k] += usize::from(s.meets_bounds());
            println!("{}", s.row(&c.name, mode.as_str()));
            if thirds {
                print_thirds(&c, &cfg, mode.as_str(), frames, &seeds);
            }
        }
    }
    println!(
        "conditions meeting every bound: chroma {}/{total}, hsi {}/{total} ({:.0} s)",
        met[0],
        met[1],
        t0.elapsed().as_secs_f64()
    );

    print_lateral_colour(frames, &seeds, only.as_deref());
    print_boom_told(frames, &seeds, only.as_deref());

    let t1 = Instant::now();
    println!("\nFlightGear's LEDs with and without antialiasing (chroma; thirds from fresh guesses)");
    println!("{TABLE_HEADER}");
    let cfg = VisionConfig { luminance_centroid, ..VisionConfig::default() };
    for c in scorecard::aliasing_conditions() {
        if only.as_ref().is_some_and(|o| !c.name.contains(o.as_str())) {
            continue;
        }
        let s = scorecard::score(&c, &cfg, frames, &seeds).expect("scorecard run");
        println!("{}", s.row(&c.name, "chroma"));
        print_thirds(&c, &cfg, "chroma", frames, &seeds);
    }
    println!("({:.0} s)", t1.elapsed().as_secs_f64());

    let t2 = Instant::now();
    println!("\nThe LED centroids alone under JPEG (chroma; {frames} frames per third, seed 1)");
    println!("{}", led_centroids::TABLE_HEADER);
    for c in led_centroids::jpeg_conditions() {
        if only.as_ref().is_some_and(|o| !c.name.contains(o.as_str())) {
            continue;
        }
        for (from_m, to_m, label) in THIRDS {
            let e = led_centroids::centroid_errors(&c, &cfg, frames, (from_m, to_m)).expect("centroid run");
            println!("{}", e.row(&format!("{}{label}", c.name)));
        }
    }
    println!("({:.0} s)", t2.elapsed().as_secs_f64());

    print_filmed_panels(&cfg, frames, &seeds, only.as_deref());

    let count = env_usize("AAR_SCORECARD_MIXTURES", 12) as u64;
    if count == 0 {
        return;
    }
    let stream = env_usize("AAR_SCORECARD_MIXTURE_STREAM", 1) as u64;
    let t3 = Instant::now();
    println!("\nRandom mixtures of the conditions (chroma; mixture stream {stream}, seeds {seeds:?})");
    println!("{TABLE_HEADER}");
    let mut met = 0;
    let mut missed = Vec::new();
    for c in mixtures::mixtures(stream, count) {
        if only.as_ref().is_some_and(|o| !c.name.contains(o.as_str())) {
            continue;
        }
        let s = scorecard::score(&c, &cfg, frames, &seeds).expect("scorecard run");
        met += usize::from(s.meets_bounds());
        println!("{}", s.row(&c.name, "chroma"));
        if thirds {
            print_thirds(&c, &cfg, "chroma", frames, &seeds);
        }
        if !s.meets_bounds() {
            missed.push((c, s));
        }
    }
    println!("mixtures meeting every bound: {met}/{count} ({:.0} s)", t3.elapsed().as_secs_f64());
    if std::env::var("AAR_SCORECARD_AXIS_COSTS").is_ok_and(|v| v == "1") {
        print_axis_costs(&missed, &cfg, frames, &seeds);
    }
}

/// The mixtures that missed the bounds, each flown again with one of its
/// conditions taken out (`report::axis_costs`): per cell the range RMS in
/// mm, `ok` when every bound is then met, `–` where the mixture does not
/// have that condition.
fn print_axis_costs(
    missed: &[(scorecard::Condition, scorecard::Score)],
    cfg: &VisionConfig,
    frames: usize,
    seeds: &[u64],
) {
    let t = Instant::now();
    let cell = |s: &scorecard::Score| {
        let ok = if s.meets_bounds() { " ok" } else { "" };
        format!("{:.1}{ok}", s.range_rms_m * 1000.0)
    };
    println!(
        "\nWhat each condition costs in the mixtures that miss (chroma; range RMS, mm, with that condition taken out)"
    );
    let names: Vec<&str> = Axis::ALL.iter().map(|a| a.name()).collect();
    println!("| mixture | as drawn | {} |", names.join(" | "));
    println!("|---|---|{}", "---|".repeat(names.len()));
    for (c, s) in missed {
        let label = c.name.split(':').next().unwrap_or(&c.name);
        let mut cells = vec![cell(s)];
        for axis in Axis::ALL {
            cells.push(match axis_costs::without(c, axis) {
                Some(w) => cell(&scorecard::score(&w, cfg, frames, seeds).expect("scorecard run")),
                None => "–".to_string(),
            });
        }
        println!("| {label} | {} |", cells.join(" | "));
    }
    println!("({:.0} s)", t.elapsed().as_secs_f64());
}

/// Prints a table's title and header unless `AAR_SCORECARD_ONLY` (`only`)
/// is not part of its `key`; the time it starts at.
fn open_table(title: &str, key: &str, only: Option<&str>) -> Option<Instant> {
    if only.is_some_and(|o| !key.contains(o)) {
        return None;
    }
    println!("\n{title}");
    println!("{TABLE_HEADER}");
    Some(Instant::now())
}

/// Lateral colour at Imatest's grade boundaries, glow LEDs: the pipeline
/// told of it (`[vision] lateral_colour`, as `aar-hil calibrate` measures
/// it) and not.
fn print_lateral_colour(frames: usize, seeds: &[u64], only: Option<&str>) {
    let Some(t) = open_table("Lateral colour, glow LEDs (chroma): corrected and not", "lateral colour", only)
    else {
        return;
    };
    // Red to blue 2ε: where Imatest's minor, moderate and serious begin,
    // and twice that.
    for (grade, e) in [("minor", 0.0002), ("moderate", 0.0004), ("serious", 0.00075), ("serious", 0.0015)] {
        let appearance = Appearance {
            led_profile: LedProfile::Glow { rgb: scorecard::GLOW_RGB },
            lateral_colour: e,
            ..Appearance::default()
        };
        let c = scorecard::Condition {
            name: format!("red to blue {:.2} % ({grade})", 200.0 * e),
            scene: Scene { appearance, ..Scene::default() },
            camera: scorecard::camera_model(),
        };
        let cfg = VisionConfig::default();
        for (label, cfg) in [("corrected", c.calibrated(&cfg)), ("not corrected", cfg)] {
            let s = scorecard::score_with(&c, &cfg, frames, seeds, (31.0, 9.0)).expect("scorecard run");
            println!("{}", s.row(&format!("{}, {label}", c.name), "chroma"));
        }
    }
    println!("({:.0} s)", t.elapsed().as_secs_f64());
}

/// The conditions and mixtures whose boom reaches over the receptacle,
/// the pipeline told of the boom by the tanker's kinematics (exactly, and
/// 5 and 10 cm off) and not.
fn print_boom_told(frames: usize, seeds: &[u64], only: Option<&str>) {
    let title = "The boom over the receptacle, the pipeline told where it is (chroma)";
    let Some(t) = open_table(title, "boom told", only) else { return };
    let over = |c: &scorecard::Condition| c.scene.appearance.boom_occlusion;
    let conditions = scorecard::conditions().into_iter().filter(over);
    let mixed = [1, 2].into_iter().flat_map(|stream| mixtures::mixtures(stream, 12)).filter(over);
    let cfg = VisionConfig::default();
    for c in conditions.chain(mixed) {
        for (label, told) in [
            ("not told", BoomTold::Nothing),
            ("told", BoomTold::Kinematics { error_m: 0.0 }),
            ("told 5 cm off", BoomTold::Kinematics { error_m: 0.05 }),
            ("told 10 cm off", BoomTold::Kinematics { error_m: 0.10 }),
        ] {
            let s = scorecard::score_told(&c, &c.calibrated(&cfg), frames, seeds, (31.0, 9.0), told)
                .expect("scorecard run");
            println!("{}", s.row(&format!("{}, {label}", c.name), "chroma"));
        }
    }
    println!("({:.0} s)", t.elapsed().as_secs_f64());
}

/// The table of `report::filmed_panel`: each panel's score from the seeds'
/// rough guesses, and its bias (one pass, seed 1).
fn print_filmed_panels(cfg: &VisionConfig, frames: usize, seeds: &[u64], only: Option<&str>) {
    let panels: Vec<_> =
        filmed_panel::panels().into_iter().filter(|p| only.is_none_or(|o| p.name.contains(o))).collect();
    let lateral = only.is_none_or(|o| "lateral colour".contains(o));
    if panels.is_empty() && !lateral {
        return;
    }
    let t = Instant::now();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/emulator/screen-camera.toml");
    let rig = filmed_panel::RigCamera::load(&path).expect("emulator settings and lens");
    let pictures = filmed_panel::screen_pictures(frames).expect("screen pictures");
    let priors: Vec<_> = seeds.iter().map(|&s| scorecard::rough_prior(&pictures[0].1, s)).collect();
    println!(
        "\nFlightGear full screen (1920x1080) filmed by the rig camera square-on at 1.0 m: the panel's \
         pixels, the lens's focus and the exposure (chroma)"
    );
    println!("{TABLE_HEADER}");
    let mut biases = Vec::new();
    for p in &panels {
        let (filmed, chain) = rig.film(&pictures, p, StandOff::square_on(1.0)).expect("filming");
        let s = scorecard::score_frames_through(cfg, &chain, &priors, &filmed).expect("scorecard run");
        println!("{}", s.row(&p.name, "chroma"));
        biases.push((p.name.clone(), filmed_panel::bias(cfg, &chain, &filmed).expect("bias run")));
    }
    // The rig camera's lens with lateral colour, the pipeline told of it
    // (`[vision] lateral_colour`) and not.
    if lateral {
        println!(
            "\nThe same, RGB stripes, a rig camera lens with lateral colour: corrected and not (chroma)"
        );
        println!("{TABLE_HEADER}");
        for e in [0.00075, 0.0015] {
            let p = filmed_panel::Panel {
                name: format!("red to blue {:.2} %", 200.0 * e),
                lateral_colour: e,
                ..filmed_panel::panels()[1].clone()
            };
            let (filmed, chain) = rig.film(&pictures, &p, StandOff::square_on(1.0)).expect("filming");
            let told = scorecard::told_lateral_colour(cfg, e);
            for (label, c) in [("corrected", &told), ("not corrected", cfg)] {
                let s = scorecard::score_frames_through(c, &chain, &priors, &filmed).expect("scorecard run");
                println!("{}", s.row(&format!("{}, {label}", p.name), "chroma"));
            }
        }
    }
    println!(
        "\n| panel | LEDs seen off where drawn (mean x, y) | position error (mean x, y) |\n|---|---|---|"
    );
    for (name, b) in biases {
        println!(
            "| {name} | {:+.3}, {:+.3} px | {:+.1}, {:+.1} mm |",
            b.image_px.0,
            b.image_px.1,
            b.position_m.0 * 1e3,
            b.position_m.1 * 1e3
        );
    }
    println!("({:.0} s)", t.elapsed().as_secs_f64());
}
