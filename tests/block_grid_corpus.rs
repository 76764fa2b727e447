//! The block-grid test (`vision::block_grid`) on every condition of the
//! vision corpus, with the frames' own coding flag ignored: the frames that
//! went through JPEG must show the 8x8 grid, every other one (demosaiced,
//! blurred, white-balanced, the monitor model, the other cameras, the
//! aliased discs) must not. This is what lets `[vision] luminance_centroid
//! = "auto"` choose the averaging for footage whose source does not say it
//! was JPEG. Each condition is looked at far, half way and near, three
//! noise seeds each; the ratios print with `--nocapture`.

use std::time::Duration;

use aar_hil::camera::FrameCoding;
use aar_hil::report::scorecard::{self, Condition};
use aar_hil::synthetic::camera::{SyntheticCamera, approach_poses};
use aar_hil::vision::block_grid::{self, BLOCK_GRID_MIN_RATIO};
use aar_hil::vision::leds::BgrView;

/// The smallest (for JPEG) or largest (for the rest) of the two axes'
/// ratios over the looks at `condition`, and whether it was JPEG-coded;
/// the frames judged wrongly go to `misjudged`.
fn extreme_ratio(condition: &Condition, misjudged: &mut Vec<String>) -> (f64, bool) {
    let jpeg = condition.scene.appearance.jpeg_quality.is_some();
    let poses = approach_poses(3, 31.0, 9.0);
    let (w, h) = (condition.camera.width as usize, condition.camera.height as usize);
    let mut extreme = if jpeg { f64::INFINITY } else { 0.0f64 };
    for seed in 1..=3 {
        let cam = SyntheticCamera::new(
            &condition.camera,
            condition.scene.clone(),
            poses.clone(),
            Duration::from_millis(33),
            seed,
        )
        .unwrap();
        for (i, pose) in poses.iter().enumerate() {
            let frame = cam.render(i as u64, pose).unwrap();
            assert_eq!(
                frame.coding == FrameCoding::Jpeg,
                jpeg,
                "{}: the camera flags its coding",
                condition.name
            );
            let g = block_grid::measure(&BgrView { data: &frame.data, width: w, height: h }).unwrap();
            if g.is_block_coded() != jpeg {
                misjudged.push(format!("{} frame {i}, seed {seed}: {g:?}", condition.name));
            }
            let r = g.ratio_x.min(g.ratio_y);
            extreme = if jpeg { extreme.min(r) } else { extreme.max(g.ratio_x.max(g.ratio_y)) };
        }
    }
    (extreme, jpeg)
}

#[test]
fn jpeg_conditions_show_the_grid_and_no_other_does() {
    let mut all = scorecard::conditions();
    all.extend(scorecard::aliasing_conditions());
    all.extend(aar_hil::report::led_centroids::jpeg_conditions());
    let mut misjudged = Vec::new();
    eprintln!("| condition | JPEG | least (JPEG) / largest (other) ratio |");
    for c in &all {
        let (r, jpeg) = extreme_ratio(c, &mut misjudged);
        eprintln!("| {} | {} | {r:.2} |", c.name, if jpeg { "yes" } else { "no" });
    }
    assert!(misjudged.is_empty(), "threshold {BLOCK_GRID_MIN_RATIO}: {misjudged:#?}");
}

/// The whole pipeline on JPEG 85 frames whose source does not say they are
/// JPEG: with the default `auto` it finds the grid and measures exactly as
/// with `averaged` set, and not as with `where_parted`.
#[test]
fn the_default_finds_unflagged_jpeg_by_its_grid() {
    use aar_hil::vision::config::LuminanceCentroid;
    use aar_hil::vision::{MarkerLayout, Pipeline, VisionConfig};

    let c = scorecard::conditions().into_iter().find(|c| c.name == "jpeg 85").unwrap();
    let poses = approach_poses(12, 24.0, 22.0);
    let cam = SyntheticCamera::new(&c.camera, c.scene.clone(), poses.clone(), Duration::from_millis(33), 1)
        .unwrap();
    let frames: Vec<_> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| cam.render(i as u64, p).unwrap().coded(FrameCoding::Uncoded))
        .collect();
    let run = |luminance_centroid| {
        let cfg = VisionConfig { luminance_centroid, ..VisionConfig::default() };
        let mut pipe = Pipeline::new(&cfg, &c.camera, MarkerLayout::default(), Some(poses[0])).unwrap();
        frames.iter().map(|f| pipe.process(f).unwrap().cam_from_rcv).collect::<Vec<_>>()
    };
    let auto = run(LuminanceCentroid::Auto);
    assert!(auto.iter().filter(|p| p.is_some()).count() >= 8, "{auto:?}");
    assert_eq!(auto, run(LuminanceCentroid::Averaged));
    assert_ne!(auto, run(LuminanceCentroid::WhereParted));
}
