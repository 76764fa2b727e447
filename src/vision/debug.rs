//! Debug images for people: the saliency map, the LED mask and an overlay of
//! detected (circles) and reprojected (red crosses) LEDs, as PNGs. A
//! circle's colour says how its centroid was placed: green from the red
//! dominance (or, in HSI mode, the red channel), blue from the luminance or
//! averaged with it, orange from the red dominance but trusted less (its σ
//! raised: a parted profile, or a JPEG frame's colour with no luminance),
//! magenta by the luminance spot of a blob of the second tier (a JPEG
//! frame's faint red at a bright spot, `faint_leds`), whose thresholds
//! the overlay's lines give too.
//! The overlay's first line names the colour test and, for the chroma
//! detector, the numbers that chose the mask's pixels: the region's median
//! red dominance and its spread, the top-hat's square, the pixel threshold
//! and the contrast a blob needed (`docs/vision.md`); the searched region
//! is outlined in cyan. The mask, the numbers and the circles are of one
//! search: the one whose blobs the frame kept. With the boom's position
//! told (`vision::occluder`), its silhouette is outlined in white.

use std::path::Path;

use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::config::DetectorMode;
use super::leds::CentroidSource;
use super::occluder::Silhouette;
use super::pipeline::DebugView;
use super::{CvContext, VisionError};
use crate::camera::Frame;

/// What the overlay's circle colours mean, on the overlay itself.
const CIRCLES_LEGEND: &str = "circles: green chroma, blue luminance/averaged, orange chroma trusted less, magenta faint red at a bright spot";

/// The overlay's circle colour (BGR) for how a blob's centroid was placed.
fn source_colour(source: CentroidSource) -> Scalar {
    match source {
        CentroidSource::Chroma | CentroidSource::Red => Scalar::new(0.0, 255.0, 0.0, 0.0),
        CentroidSource::Luminance | CentroidSource::Averaged => Scalar::new(255.0, 128.0, 0.0, 0.0),
        CentroidSource::ChromaDistrusted => Scalar::new(0.0, 165.0, 255.0, 0.0),
        CentroidSource::FaintLuminance => Scalar::new(255.0, 0.0, 255.0, 0.0),
    }
}

/// What the white outline is, on the overlay itself.
const SILHOUETTE_LEGEND: &str = "white: the boom as the tanker knows it (cut blobs trusted less)";

/// The outline of an occluder's silhouette: each side of its axis, at the
/// radius there, in white.
fn draw_silhouette(img: &mut Mat, s: &Silhouette) -> Result<(), VisionError> {
    let white = Scalar::all(255.0);
    for run in &s.runs {
        for pair in run.windows(2) {
            let ((a, ra), (b, rb)) = (pair[0], pair[1]);
            let Some(along) = (b - a).try_normalize(1e-9) else { continue };
            let normal = nalgebra::Vector2::new(-along.y, along.x);
            for side in [-1.0, 1.0] {
                let (p, q) = (a + normal * (side * ra), b + normal * (side * rb));
                let at = |v: nalgebra::Point2<f64>| Point::new(v.x.round() as i32, v.y.round() as i32);
                imgproc::line(img, at(p), at(q), white, 1, imgproc::LINE_AA, 0).stage("debug: overlay")?;
            }
        }
    }
    Ok(())
}

fn write(path: &Path, img: &Mat) -> Result<(), VisionError> {
    let ok =
        imgcodecs::imwrite(path.to_string_lossy().as_ref(), img, &Vector::new()).stage("debug: imwrite")?;
    if ok { Ok(()) } else { Err(VisionError::DebugImage { path: path.display().to_string() }) }
}

/// Writes `<dir>/<seq>_saliency.png`, `_mask.png` and `_overlay.png`.
pub fn write_debug(dir: &Path, frame: &Frame, view: &DebugView) -> Result<(), VisionError> {
    let (w, h) = (frame.width as i32, frame.height as i32);
    let stem = format!("{:06}", frame.seq);
    if let Some(s) = &view.saliency {
        let max = s.max().max(1e-12);
        let bytes: Vec<u8> = s.data.iter().map(|v| (v / max * 255.0).round() as u8).collect();
        let small =
            Mat::new_rows_cols_with_data(s.height as i32, s.width as i32, &bytes).stage("debug: saliency")?;
        let mut big = Mat::default();
        imgproc::resize(&small, &mut big, core::Size::new(w, h), 0.0, 0.0, imgproc::INTER_NEAREST)
            .stage("debug: saliency")?;
        write(&dir.join(format!("{stem}_saliency.png")), &big)?;
    }
    let mut mask =
        Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0)).stage("debug: mask")?;
    if !view.mask.empty() && view.mask.cols() == view.region.width && view.mask.rows() == view.region.height {
        let mut dst = Mat::roi_mut(&mut mask, view.region).stage("debug: mask")?;
        view.mask.copy_to(&mut dst).stage("debug: mask")?;
    }
    write(&dir.join(format!("{stem}_mask.png")), &mask)?;
    let flat = Mat::new_rows_cols_with_data(h, 3 * w, &frame.data[..]).stage("debug: overlay")?;
    let mut overlay = flat.reshape(3, h).stage("debug: overlay")?.try_clone().stage("debug: overlay")?;
    let yellow = Scalar::new(0.0, 255.0, 255.0, 0.0);
    if let Some(r) = view.roi {
        imgproc::rectangle(&mut overlay, r, yellow, 1, imgproc::LINE_8, 0).stage("debug: overlay")?;
    }
    let cyan = Scalar::new(255.0, 255.0, 0.0, 0.0);
    imgproc::rectangle(&mut overlay, view.region, cyan, 1, imgproc::LINE_8, 0).stage("debug: overlay")?;
    for s in &view.silhouettes {
        draw_silhouette(&mut overlay, s)?;
    }
    let c = &view.chroma;
    let text = match view.detector {
        DetectorMode::Chroma => format!(
            "chroma: d=R-max(G,B) median {:.0} sigma {:.1} -> top-hat {} px, pixel d>={:.0}, rise>={:.0} DN; {} blobs",
            c.median_dn,
            c.sigma_dn,
            c.tophat_px,
            c.threshold_dn,
            c.contrast_dn,
            view.blobs.len()
        ),
        DetectorMode::Hsi => format!("hsi (paper's thresholds); {} blobs", view.blobs.len()),
    };
    let mut lines = vec![text];
    if view.averaged {
        lines.push("JPEG-coded frame: centroids average chroma and luminance".to_string());
    }
    if let (DetectorMode::Chroma, Some(f)) = (view.detector, c.faint) {
        lines.push(format!(
            "second tier: d top-hat>={:.0}, rise>={:.0} DN where the luminance has a bright spot (not in the mask)",
            f.tophat_dn, f.contrast_dn
        ));
    }
    if view.detector == DetectorMode::Chroma {
        lines.push(CIRCLES_LEGEND.to_string());
    }
    if !view.silhouettes.is_empty() {
        lines.push(SILHOUETTE_LEGEND.to_string());
    }
    for (row, line) in lines.iter().enumerate() {
        for (colour, thickness) in [(Scalar::all(0.0), 3), (Scalar::all(255.0), 1)] {
            imgproc::put_text(
                &mut overlay,
                line,
                Point::new(6, 16 + 16 * row as i32),
                imgproc::FONT_HERSHEY_PLAIN,
                1.0,
                colour,
                thickness,
                imgproc::LINE_AA,
                false,
            )
            .stage("debug: overlay")?;
        }
    }
    for b in &view.blobs {
        let c = Point::new(b.centroid_px.x.round() as i32, b.centroid_px.y.round() as i32);
        imgproc::circle(&mut overlay, c, 6, source_colour(b.source), 1, imgproc::LINE_AA, 0)
            .stage("debug: overlay")?;
    }
    for p in &view.reprojected {
        let c = Point::new(p.x.round() as i32, p.y.round() as i32);
        imgproc::draw_marker(
            &mut overlay,
            c,
            Scalar::new(0.0, 0.0, 255.0, 0.0),
            imgproc::MARKER_CROSS,
            10,
            1,
            imgproc::LINE_8,
        )
        .stage("debug: overlay")?;
    }
    write(&dir.join(format!("{stem}_overlay.png")), &overlay)
}

#[cfg(test)]
mod tests {
    use nalgebra::Point2;
    use opencv::core::Rect;

    use super::*;
    use crate::camera::PixelFormat;
    use crate::vision::leds::Blob;

    fn blob_at(x: f64, y: f64, source: CentroidSource) -> Blob {
        Blob {
            centroid_px: Point2::new(x, y),
            binary_centroid_px: Point2::new(x, y),
            sigma_px: 0.05,
            area_px: 9,
            bbox: Rect::new(x as i32 - 1, y as i32 - 1, 3, 3),
            signal: 100.0,
            source,
        }
    }

    /// A silhouette the pipeline was told of is outlined in white, each
    /// side of its axis at its radius.
    #[test]
    fn the_overlay_outlines_the_boom_the_pipeline_was_told_of() {
        // Below the overlay's lines of text.
        let (w, h) = (200u32, 200u32);
        let frame = Frame::new(0, w, h, PixelFormat::Bgr8, vec![40u8; (w * h * 3) as usize], 0).unwrap();
        let axis = vec![(Point2::new(20.0, 150.0), 10.0), (Point2::new(180.0, 150.0), 10.0)];
        let view = DebugView {
            region: Rect::new(0, 0, w as i32, h as i32),
            silhouettes: vec![Silhouette { runs: vec![axis] }],
            ..DebugView::default()
        };
        let dir = tempfile::tempdir().unwrap();
        write_debug(dir.path(), &frame, &view).unwrap();
        let path = dir.path().join(format!("{:06}_overlay.png", frame.seq));
        let img = imgcodecs::imread(path.to_string_lossy().as_ref(), imgcodecs::IMREAD_COLOR).unwrap();
        let at = |y: i32| img.at_2d::<core::Vec3b>(y, 100).unwrap().0;
        for y in [140, 160] {
            assert!(at(y).iter().all(|&c| c > 200), "row {y}: {:?}", at(y));
        }
        assert_eq!(at(150), [40, 40, 40], "inside the outline the frame is untouched");
    }

    /// The overlay draws each blob's circle in the colour of how its
    /// centroid was placed, and names the colours on the frame.
    #[test]
    fn the_overlay_colours_each_circle_by_how_its_centroid_was_placed() {
        let (w, h) = (260u32, 80u32);
        let frame = Frame::new(0, w, h, PixelFormat::Bgr8, vec![40u8; (w * h * 3) as usize], 0).unwrap();
        let sources = [
            CentroidSource::Chroma,
            CentroidSource::Averaged,
            CentroidSource::ChromaDistrusted,
            CentroidSource::FaintLuminance,
        ];
        let view = DebugView {
            region: Rect::new(0, 0, w as i32, h as i32),
            blobs: sources
                .iter()
                .enumerate()
                .map(|(k, &s)| blob_at(40.0 + 60.0 * k as f64, 60.0, s))
                .collect(),
            detector: DetectorMode::Chroma,
            ..DebugView::default()
        };
        let dir = tempfile::tempdir().unwrap();
        write_debug(dir.path(), &frame, &view).unwrap();
        let path = dir.path().join(format!("{:06}_overlay.png", frame.seq));
        let img = imgcodecs::imread(path.to_string_lossy().as_ref(), imgcodecs::IMREAD_COLOR).unwrap();
        for (k, &s) in sources.iter().enumerate() {
            // The circle's rightmost point, 6 px right of the centre.
            let px = *img.at_2d::<core::Vec3b>(60, 40 + 60 * k as i32 + 6).unwrap();
            let want = source_colour(s);
            let got = [f64::from(px[0]), f64::from(px[1]), f64::from(px[2])];
            assert!(
                (0..3).all(|i| (got[i] - want[i]).abs() < 60.0),
                "{s:?}: circle pixel {got:?}, expected about {want:?}"
            );
        }
    }
}
