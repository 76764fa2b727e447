//! The second tier of the chroma detector, on block-coded frames (JPEG,
//! MJPEG): LEDs whose red dominance the codec has left too faint for the
//! first tier's floors, found by their luminance and confirmed by their
//! colour (`docs/vision.md`, "Faint LEDs in JPEG's colour").
//!
//! JPEG keeps the luminance at full resolution and codes the colour on a
//! 2x2 grid (4:2:0), quantised per block. A small far LED stays a sharp
//! bright spot in the luminance (on the corpus's S 0.5 glow at 31 m and
//! quality 75, about 45 DN over the sky's 110) while its red dominance is
//! smeared over 6-12 px and peaks at 13-33 DN, under the first tier's 30
//! and 40 DN floors. Lowering those floors on such frames takes the colour
//! the codec smears around red structures for LEDs (measured worse); here
//! a faint red dominance is taken only where the luminance has a clean
//! spot, so the luminance says where an LED is and the colour only that
//! it is red.

use nalgebra::Point2;
use opencv::core::Rect;

use super::leds::{BgrView, Blob, CentroidSource, LumaCentroid, luma_centroid};

/// How far from a luminance peak its red dominance is looked for, px: the
/// chroma sample of 4:2:0 is 2 px, and the codec's quantisation moves a
/// small LED's colour by up to that.
const CHROMA_REACH_PX: i32 = 2;

/// The luminance spot's ring: eight pixels at this distance from the peak
/// (on the axes and the diagonals, rounded), whose median is its
/// surroundings for the quick test, px.
const RING_PX: i32 = 3;

/// The smallest rise of the peak's luminance over the median of its ring
/// for the quick test, DN; [`luma_centroid`] then asks for its own tests.
const MIN_RISE_DN: i32 = 12;

/// The half-widths of the squares about the peak that [`luma_centroid`]
/// is offered in turn, px: discs of 2.5, 3.5 and 4.5 px against rings 2 px
/// wider. A far LED of σ 1 px fits the first; a nearer or more blurred one
/// (σ 2 px) still lights the first's ring, which then is not of one level,
/// and is measured on a wider disc. The smallest that passes is taken, so
/// a small spot's centroid reads no more of its surroundings than before.
const SPOT_HALF_WIDTHS_PX: [i32; 3] = [1, 2, 3];

/// What the second tier reads, all region-sized but the frame.
pub struct FaintPlanes<'a> {
    pub img: &'a BgrView<'a>,
    /// The region searched, full-frame pixels.
    pub roi: Rect,
    /// Red dominance d = R − max(G, B) of each region pixel, DN.
    pub dominance: &'a [i16],
    /// d's white top-hat, DN.
    pub tophat: &'a [i16],
    /// The first tier's blobs: a peak near one's centroid is that blob's.
    pub first_tier: &'a [Blob],
    /// Over-exposed white pixels.
    pub core: &'a [bool],
}

/// The second tier's two floors, DN: the top-hat of d near the peak, and
/// the rise of d's peak over the median of its window's border.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaintFloors {
    pub tophat_dn: f64,
    pub contrast_dn: f64,
}

/// The LEDs of the second tier in `planes.roi`: every pixel farther than
/// [`RING_PX`] from the centroid of every blob of the first tier, with no
/// over-exposed pixel within [`CHROMA_REACH_PX`], that is a strict local
/// maximum of the luminance (ties to the first in raster order), rises at
/// least [`MIN_RISE_DN`] over the median of its ring, whose top-hat of d
/// within [`CHROMA_REACH_PX`] reaches `floors.tophat_dn` and whose d rises
/// by `floors.contrast_dn` over its surroundings; then placed by the
/// luminance spot ([`luma_centroid`] on the smallest disc of
/// [`SPOT_HALF_WIDTHS_PX`] whose tests it passes, fitted as a Gaussian spot
/// when `fit_spot`), kept only if that spot is brighter than its ring and
/// its centroid farther than [`RING_PX`] from a first-tier blob's and a
/// stronger one's of this tier; largest signal first.
pub fn find(
    planes: &FaintPlanes<'_>,
    floors: FaintFloors,
    fit_spot: bool,
    scratch: &mut FaintScratch,
) -> Vec<Blob> {
    let FaintPlanes { img, roi, dominance, tophat, first_tier, core } = *planes;
    let (w, h) = (roi.width as usize, roi.height as usize);
    let margin = RING_PX.max(CHROMA_REACH_PX + 2) as usize;
    if w <= 2 * margin || h <= 2 * margin {
        return Vec::new();
    }
    // The luminance in whole DN ((77 R + 150 G + 29 B) / 256, BT.601 to a
    // DN) of the pixel whose blue byte is `j` in the frame, for the quick
    // tests; the spot itself is read by `luma_centroid` at full precision.
    let lum = |j: usize| {
        let (b, g, r) = (u32::from(img.data[j]), u32::from(img.data[j + 1]), u32::from(img.data[j + 2]));
        ((77 * r + 150 * g + 29 * b + 128) >> 8) as i16
    };
    // Offsets between pixels, in the frame's bytes.
    let (wi, ri) = (3 * img.width as isize, 3 * RING_PX as isize);
    let diag = (f64::from(RING_PX) / std::f64::consts::SQRT_2).round() as isize;
    let ring: [isize; 8] = [
        ri,
        -ri,
        RING_PX as isize * wi,
        -(RING_PX as isize) * wi,
        diag * (wi + 3),
        diag * (wi - 3),
        -diag * (wi - 3),
        -diag * (wi + 3),
    ];
    // Neighbours before a pixel in raster order must be below it, those
    // after at most equal: a plateau's maximum is its first pixel.
    let before: [isize; 4] = [-wi - 3, -wi, -wi + 3, -3];
    let after: [isize; 4] = [3, wi - 3, wi, wi + 3];
    let near = CHROMA_REACH_PX;
    let t_tophat = floors.tophat_dn.ceil().min(510.0) as i16;
    let at = |x: i32, y: i32| (y as usize) * w + x as usize;
    let reach = || (-near..=near).flat_map(move |dy| (-near..=near).map(move |dx| (dx, dy)));
    // Only pixels within `near` of one whose top-hat of d reaches the
    // floor can be an LED of this tier: those are marked first, from the
    // top-hat's rows (mostly below the floor, skipped 16 at a time). A
    // peak within `RING_PX` of a first-tier blob's centroid is that blob's:
    // those pixels are marked beforehand and never tested. (Not the blob's
    // whole box: JPEG smears a far LED's colour over 6-12 px, and the next
    // LED, 7-9 px away at 31 m, can lie inside it.)
    let marked = &mut scratch.marked;
    marked.clear();
    marked.resize(w * h, Mark::Free);
    let r2 = f64::from(RING_PX * RING_PX);
    for b in first_tier {
        let c = Point2::new(b.centroid_px.x - f64::from(roi.x), b.centroid_px.y - f64::from(roi.y));
        let (lo_x, lo_y) =
            ((c.x - f64::from(RING_PX)).ceil().max(0.0), (c.y - f64::from(RING_PX)).ceil().max(0.0));
        let (hi_x, hi_y) = ((c.x + f64::from(RING_PX)).floor(), (c.y + f64::from(RING_PX)).floor());
        for y in (lo_y as usize)..=(hi_y.max(-1.0) as usize).min(h.saturating_sub(1)) {
            for x in (lo_x as usize)..=(hi_x.max(-1.0) as usize).min(w.saturating_sub(1)) {
                if (x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2) <= r2 {
                    marked[y * w + x] = Mark::Taken;
                }
            }
        }
    }
    let candidates = &mut scratch.candidates;
    candidates.clear();
    let reach_u = near as usize;
    for y in 0..h {
        let row = &tophat[y * w..(y + 1) * w];
        for (c, chunk) in row.chunks(16).enumerate() {
            if chunk.iter().all(|&v| v < t_tophat) {
                continue;
            }
            for (k, _) in chunk.iter().enumerate().filter(|(_, v)| **v >= t_tophat) {
                let x = 16 * c + k;
                let ys = y.saturating_sub(reach_u).max(margin)..(y + reach_u + 1).min(h - margin);
                let x0 = x.saturating_sub(reach_u).max(margin);
                let x1 = (x + reach_u + 1).min(w - margin).max(x0);
                for ny in ys {
                    let base = ny * w;
                    for (k, m) in marked[base + x0..base + x1].iter_mut().enumerate() {
                        if *m == Mark::Free {
                            *m = Mark::Candidate;
                            candidates.push(base + x0 + k);
                        }
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for &i in candidates.iter() {
        let (x, y) = (i % w, i / w);
        let j = 3 * ((roi.y as usize + y) * img.width + roi.x as usize + x);
        let v = lum(j);
        let is_max = before.iter().all(|&o| lum(j.wrapping_add_signed(o)) < v)
            && after.iter().all(|&o| lum(j.wrapping_add_signed(o)) <= v);
        if !is_max {
            continue;
        }
        let low = v - MIN_RISE_DN as i16;
        if ring.iter().filter(|&&o| lum(j.wrapping_add_signed(o)) <= low).count() < 4 {
            continue;
        }
        let (xi, yi) = (x as i32, y as i32);
        if reach().any(|(dx, dy)| core[at(xi + dx, yi + dy)]) {
            continue;
        }
        let Some(rise) = dominance_rise(dominance, (w as i32, h as i32), (xi, yi), &mut scratch.border)
        else {
            continue;
        };
        if f64::from(rise.peak - rise.bg) < floors.contrast_dn {
            continue;
        }
        let peak_px = Point2::new(f64::from(roi.x + xi), f64::from(roi.y + yi));
        let owned = |_: i32, _: i32| true;
        let Some(LumaCentroid { centroid_px, sigma_px, .. }) = SPOT_HALF_WIDTHS_PX.iter().find_map(|&k| {
            let spot = Rect::new(roi.x + xi - k, roi.y + yi - k, 2 * k + 1, 2 * k + 1);
            luma_centroid(&mut scratch.border, img, roi, spot, peak_px, &owned, fit_spot)
                .filter(|l| l.brighter)
        }) else {
            continue;
        };
        let area = reach().filter(|&(dx, dy)| tophat[at(xi + dx, yi + dy)] >= t_tophat).count() as u32;
        let signal: f64 =
            reach().map(|(dx, dy)| f64::from((dominance[at(xi + dx, yi + dy)] - rise.bg).max(0))).sum();
        out.push(Blob {
            centroid_px,
            binary_centroid_px: peak_px,
            sigma_px,
            area_px: area,
            bbox: Rect::new(roi.x + xi - near, roi.y + yi - near, 2 * near + 1, 2 * near + 1),
            signal,
            source: CentroidSource::FaintLuminance,
        });
    }
    // An over-exposed LED's flat top may hold two strict maxima, whose
    // spots settle on one centroid: one LED, one blob (the larger signal).
    // A spot followed from a peak beyond a first-tier blob's ring may settle
    // on that blob's LED too: that LED is the first tier's.
    out.sort_by(|a, b| b.signal.total_cmp(&a.signal));
    let mut kept: Vec<Blob> = Vec::with_capacity(out.len());
    for b in out {
        let apart = |k: &Blob| (k.centroid_px - b.centroid_px).norm() > f64::from(RING_PX);
        if first_tier.iter().chain(&kept).all(apart) {
            kept.push(b);
        }
    }
    kept
}

/// What the second tier's scan has said of a region pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mark {
    Free,
    /// Within `CHROMA_REACH_PX` of the top-hat's floor: to be tested.
    Candidate,
    /// Within `RING_PX` of a first-tier blob's centroid.
    Taken,
}

/// The second tier's buffers, kept between frames.
#[derive(Debug, Default)]
pub struct FaintScratch {
    /// Region pixels near the top-hat's floor, as a plane and as a list.
    marked: Vec<Mark>,
    candidates: Vec<usize>,
    /// Order statistics of a window's border or ring.
    border: Vec<i32>,
}

/// A candidate's red dominance: its peak and its surroundings, DN.
struct Rise {
    peak: i16,
    bg: i16,
}

/// d's peak within [`CHROMA_REACH_PX`] of region pixel `(x, y)` and the
/// median of d on the border of the window [`CHROMA_REACH_PX`] + 2 around
/// it; `None` where that window leaves the region.
fn dominance_rise(d: &[i16], (w, h): (i32, i32), (x, y): (i32, i32), border: &mut Vec<i32>) -> Option<Rise> {
    let at = |x: i32, y: i32| (y * w + x) as usize;
    let near = CHROMA_REACH_PX;
    let peak = (-near..=near).flat_map(|dy| (-near..=near).map(move |dx| d[at(x + dx, y + dy)])).max()?;
    let b = near + 2;
    if x < b || y < b || x + b >= w || y + b >= h {
        return None;
    }
    border.clear();
    for k in -b..=b {
        border.extend(
            [at(x + k, y - b), at(x + k, y + b), at(x - b, y + k), at(x + b, y + k)].map(|i| i32::from(d[i])),
        );
    }
    border.sort_unstable();
    let bg = *border.get(border.len() / 2)? as i16;
    Some(Rise { peak, bg })
}

#[cfg(test)]
mod tests {
    use nalgebra::Point2;
    use opencv::core::{self, Mat, Rect};
    use opencv::imgcodecs;
    use opencv::prelude::*;

    use crate::vision::VisionConfig;
    use crate::vision::leds::tests::coloured_glows_on_paint;
    use crate::vision::leds::{BgrView, Blob, CentroidSource, LedDetector};

    /// A grey sky (110 DN) with Gaussian spots (x, y, σ px, centre colour
    /// RGB) blended over it, through a JPEG of `quality` (OpenCV's encoder,
    /// 4:2:0), as BGR bytes.
    fn jpeg_of_spots(w: usize, h: usize, spots: &[(f64, f64, f64, [f64; 3])], quality: i32) -> Vec<u8> {
        let img = coloured_glows_on_paint(w, h, -10.0, spots);
        let mat = Mat::new_rows_cols_with_data(h as i32, 3 * w as i32, &img[..]).unwrap();
        let mat = mat.reshape(3, h as i32).unwrap();
        let mut buf = core::Vector::<u8>::new();
        let params = core::Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
        assert!(imgcodecs::imencode(".jpg", &mat, &mut buf, &params).unwrap());
        imgcodecs::imdecode(&buf, imgcodecs::IMREAD_COLOR).unwrap().data_bytes().unwrap().to_vec()
    }

    /// Both tiers of a default chroma detector on the whole of a frame
    /// taken for block-coded whose LEDs lie `spacing_px` apart: the first
    /// tier's blobs and the second's.
    fn both_tiers(bytes: &[u8], (w, h): (usize, usize), spacing_px: f64) -> (Vec<Blob>, Vec<Blob>) {
        let mut detector = LedDetector::new(&VisionConfig::default()).unwrap();
        detector.set_led_spacing_px(Some(spacing_px));
        detector.set_block_coded(true);
        let view = BgrView { data: bytes, width: w, height: h };
        let first = detector.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        let faint = detector.detect_faint(&view, &first).unwrap();
        (first, faint)
    }

    /// Small far LEDs as the corpus draws them at 31 m (a glow of σ 1 px,
    /// centre R 255 with G and B at 128: saturation 0.5) through JPEG 75:
    /// the codec leaves some of them too faint in red dominance for the
    /// first tier, and the second finds them by their luminance, each
    /// within 0.25 px. A white glint of the same size (a luminance spot with
    /// no red) and a red spot no brighter than the sky (red dominance with
    /// no luminance spot) are not LEDs.
    #[test]
    fn faint_leds_under_jpeg_are_found_by_their_luminance() {
        let (w, h) = (112, 48);
        let led = [255.0, 128.0, 128.0];
        let leds = [(12.3, 24.6), (30.7, 23.2), (48.45, 24.9), (66.1, 24.35)];
        let mut spots: Vec<_> = leds.iter().map(|&(x, y)| (x, y, 1.0, led)).collect();
        // Luminance 0.299·180 + 0.587·82 + 0.114·82 ≈ 111 DN: as the sky.
        let dull_red = (84.2, 24.1);
        let glint = (100.6, 24.4);
        spots.push((dull_red.0, dull_red.1, 1.0, [180.0, 82.0, 82.0]));
        spots.push((glint.0, glint.1, 1.0, [255.0, 255.0, 255.0]));
        let bytes = jpeg_of_spots(w, h, &spots, 75);
        let mut detector = LedDetector::new(&VisionConfig::default()).unwrap();
        detector.set_led_spacing_px(Some(18.0));
        detector.set_block_coded(true);
        let view = BgrView { data: &bytes, width: w, height: h };
        let first = detector.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        assert!(first.len() < leds.len(), "the first tier found every LED: {first:?}");
        let faint = detector.detect_faint(&view, &first).unwrap();
        assert!(faint.iter().all(|b| b.source == CentroidSource::FaintLuminance), "{faint:?}");
        let blobs: Vec<_> = first.iter().chain(&faint).collect();
        for &(x, y) in &leds {
            let err =
                blobs.iter().map(|b| (b.centroid_px - Point2::new(x, y)).norm()).fold(f64::MAX, f64::min);
            assert!(err < 0.25, "LED ({x}, {y}): nearest blob {err:.2} px off: {blobs:?}");
        }
        for (what, (x, y)) in [("dull red spot", dull_red), ("white glint", glint)] {
            let near = blobs.iter().any(|b| (b.centroid_px - Point2::new(x, y)).norm() < 3.0);
            assert!(!near, "the {what} was taken for an LED: {blobs:?}");
        }
        assert_eq!(blobs.len(), leds.len(), "{blobs:?}");

        // Not block-coded: no second tier.
        detector.set_block_coded(false);
        let first = detector.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        assert!(detector.detect_faint(&view, &first).unwrap().is_empty());

        // A region outside the frame leaves nothing of the call before.
        detector.set_block_coded(true);
        detector.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        let outside = detector.detect(&view, Rect::new(2 * w as i32, 0, 10, 10)).unwrap();
        assert!(detector.detect_faint(&view, &outside).unwrap().is_empty());
    }

    /// Nearer or more blurred faint LEDs are wider spots: glows of σ 2 px
    /// (centre R 230, G and B 170: saturation 0.26) through JPEG 85 are
    /// too faint in red dominance for the first tier, and their luminance
    /// still covers a ring 2.5-4.5 px from the peak; the second tier finds
    /// them on a wider disc, within 0.1 px. A white glint and a dull red
    /// spot as wide are still not LEDs.
    #[test]
    fn wide_faint_leds_are_found_on_a_wider_disc() {
        let (w, h) = (144, 48);
        let led = [230.0, 170.0, 170.0];
        let leds = [(12.3, 24.6), (34.7, 23.2), (56.45, 24.9), (78.1, 24.35)];
        let mut spots: Vec<_> = leds.iter().map(|&(x, y)| (x, y, 2.0, led)).collect();
        let dull_red = (100.2, 24.1);
        let glint = (122.6, 24.4);
        spots.push((dull_red.0, dull_red.1, 2.0, [180.0, 82.0, 82.0]));
        spots.push((glint.0, glint.1, 2.0, [200.0, 200.0, 200.0]));
        let (first, faint) = both_tiers(&jpeg_of_spots(w, h, &spots, 85), (w, h), 22.0);
        let on = |b: &Blob, (x, y): (f64, f64)| (b.centroid_px - Point2::new(x, y)).norm() < 3.0;
        assert!(
            !first.iter().any(|b| leds.iter().any(|&p| on(b, p))),
            "the first tier found LEDs: {first:?}"
        );
        for (what, p) in [("dull red spot", dull_red), ("white glint", glint)] {
            assert!(!faint.iter().any(|b| on(b, p)), "the {what} was taken for a faint LED: {faint:?}");
        }
        for &(x, y) in &leds {
            let err = faint
                .iter()
                .map(|b| (b.centroid_px - Point2::new(x, y)).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(err < 0.1, "LED ({x}, {y}): nearest blob {err:.2} px off: {faint:?}");
        }
        assert_eq!(faint.len(), leds.len(), "{faint:?}");
    }

    /// An over-exposed LED is a flat-topped spot, whose top may hold two
    /// strict maxima of the luminance (here 2 px apart, each 4 DN over the
    /// plateau); both settle on the spot's centre, and it is one LED: one
    /// blob.
    #[test]
    fn a_flat_topped_spot_with_two_maxima_is_one_led() {
        let (w, h) = (48, 32);
        let (cx, cy) = (24.0, 16.0);
        let mut img = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let r = (x as f64 - cx).hypot(y as f64 - cy);
                // A disc of 3.2 px, its edge blended over a pixel.
                let a = (3.7 - r).clamp(0.0, 1.0);
                let bump = if y == 16 && (x == 23 || x == 25) { 4.0 } else { 0.0 };
                let rgb = [185.0 + 50.0 * a + bump, 185.0 + 15.0 * a + bump, 185.0 + 15.0 * a + bump];
                for (k, v) in rgb.iter().rev().enumerate() {
                    img[3 * (y * w + x) + k] = v.round() as u8;
                }
            }
        }
        let (first, faint) = both_tiers(&img, (w, h), 20.0);
        assert!(first.is_empty(), "the first tier found it: {first:?}");
        assert_eq!(faint.len(), 1, "{faint:?}");
        let err = (faint[0].centroid_px - Point2::new(cx, cy)).norm();
        assert!(err < 0.2, "{err:.2} px off: {faint:?}");
    }
}
