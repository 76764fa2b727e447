//! Debug images for people: the saliency map, the LED mask and an overlay of
//! detected (green circles) and reprojected (red crosses) LEDs, as PNGs.
//! The overlay's first line names the colour test and, for the chroma
//! detector, the numbers that chose the mask's pixels: the region's median
//! red dominance and its spread, the pixel threshold and the contrast a blob
//! needed (`docs/vision.md`); the searched region is outlined in cyan.

use std::path::Path;

use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::config::DetectorMode;
use super::pipeline::DebugView;
use super::{CvContext, VisionError};
use crate::camera::Frame;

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
    let c = &view.chroma;
    let text = match view.detector {
        DetectorMode::Chroma => format!(
            "chroma: d=R-max(G,B) median {:.0} sigma {:.1} -> pixel d>={:.0}, blob rise>={:.0} DN; {} blobs",
            c.median_dn,
            c.sigma_dn,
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
        imgproc::circle(&mut overlay, c, 6, Scalar::new(0.0, 255.0, 0.0, 0.0), 1, imgproc::LINE_AA, 0)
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
