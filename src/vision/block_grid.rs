//! Whether a frame shows the 8x8 block grid of a DCT codec (JPEG, MJPEG),
//! for footage whose source does not say how it was coded (frames taken
//! out of a JPEG stream and saved as PNG, say).
//!
//! A DCT codec quantises each 8x8 block of luminance on its own, so the
//! luminance steps between neighbouring pixels are larger, on average,
//! across a block boundary than inside a block (Wang, Bovik and Evans,
//! "Blind measurement of blocking artifacts in images", ICIP 2000, measure
//! the same periodicity). Here the mean absolute step |ΔY|, each step
//! counted up to 12 DN, is gathered by its position modulo 8, across
//! columns and across rows; the grid shows as one phase standing out of the
//! other seven, the same phase in each quadrant of the frame. The phase is
//! not assumed to be 7 → 0, so a cropped JPEG still shows. A Bayer mosaic's
//! demosaicing leaves a 2-periodic pattern (four phases alike), a rendered
//! or filmed picture none at 8, so neither passes; how far each condition
//! of the corpus stands from the threshold is in `docs/vision.md`
//! ("Choosing the averaging by itself").
//!
//! The statistic reads every 7th row and every 7th column, a seventh of
//! the pixels twice; [`BlockGridWatch`] measures a stream now and then, not
//! every frame.

use super::leds::BgrView;

/// How much the block-boundary phase's mean step must exceed the median of
/// the other seven phases, on both axes, for a frame to count as block-coded
/// (`docs/vision.md`, "Choosing the averaging by itself").
pub const BLOCK_GRID_MIN_RATIO: f64 = 1.25;

/// The sampling stride of rows (for steps across columns) and of columns
/// (for steps across rows), px: prime to 8, so the rows and columns read
/// fall on every position within a block alike.
const STRIDE: usize = 7;

/// Steps are counted up to this, in 256ths of a DN (12 DN): the codec's
/// block edges are steps of a few DN in smooth areas, and a picture's own
/// edges (sky against the receiver, an LED) would otherwise outweigh them in
/// whichever phase they happen to fall.
const STEP_CLIP: u32 = 12 * 256;

/// Fewer steps than this per phase and axis give no verdict.
const MIN_STEPS_PER_PHASE: u64 = 256;

/// What [`measure`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockGrid {
    /// The strongest phase's mean |ΔY| over the median of the other seven,
    /// steps across columns (vertical block edges).
    pub ratio_x: f64,
    /// The same for steps across rows (horizontal block edges).
    pub ratio_y: f64,
    /// Whether each quadrant of the frame peaks at the same phase as the
    /// whole, on both axes: a codec's grid covers the whole picture, the
    /// structure of a scene falls where it may.
    pub quadrants_agree: bool,
}

impl BlockGrid {
    /// Whether both axes show the grid, all over the frame.
    #[must_use]
    pub fn is_block_coded(&self) -> bool {
        self.quadrants_agree && self.ratio_x.min(self.ratio_y) >= BLOCK_GRID_MIN_RATIO
    }
}

/// Luminance ×256 of the pixel at byte offset `i` of a BGR buffer (ITU-R
/// BT.601 weights, 29/150/77 in 256ths: JPEG's Y).
#[inline]
fn luma256(d: &[u8], i: usize) -> i32 {
    29 * i32::from(d[i]) + 150 * i32::from(d[i + 1]) + 77 * i32::from(d[i + 2])
}

/// Mean steps by phase, or `None` with fewer than `MIN_STEPS_PER_PHASE` in
/// a phase.
fn phase_means(sum: &[u64; 8], n: &[u64; 8]) -> Option<[f64; 8]> {
    if n.iter().any(|&k| k < MIN_STEPS_PER_PHASE) {
        return None;
    }
    Some(std::array::from_fn(|p| sum[p] as f64 / n[p] as f64))
}

/// The strongest phase and its mean over the median of the other seven; a
/// ratio of 1 when the steps are all zero (a flat picture shows no grid).
fn peak_ratio(mean: &[f64; 8]) -> (usize, f64) {
    let (peak, top) = (0..8).fold((0, mean[0]), |(p, t), q| if mean[q] > t { (q, mean[q]) } else { (p, t) });
    let mut rest: Vec<f64> = (0..8).filter(|&p| p != peak).map(|p| mean[p]).collect();
    rest.sort_by(f64::total_cmp);
    let median = rest[rest.len() / 2];
    (
        peak,
        if median > 0.0 {
            top / median
        } else if top > 0.0 {
            f64::INFINITY
        } else {
            1.0
        },
    )
}

/// Steps of one axis gathered by quadrant of the frame and phase.
#[derive(Default)]
struct Steps {
    sum: [[u64; 8]; 4],
    n: [[u64; 8]; 4],
}

impl Steps {
    #[inline]
    fn add(&mut self, quadrant: usize, phase: usize, step: i32) {
        self.sum[quadrant][phase] += u64::from(step.unsigned_abs().min(STEP_CLIP));
        self.n[quadrant][phase] += 1;
    }

    /// The whole frame's peak phase and ratio, and whether every quadrant
    /// with steps in it peaks at the same phase.
    fn verdict(&self) -> Option<(f64, bool)> {
        let (mut sum, mut n) = ([0u64; 8], [0u64; 8]);
        for q in 0..4 {
            for p in 0..8 {
                sum[p] += self.sum[q][p];
                n[p] += self.n[q][p];
            }
        }
        let (peak, ratio) = peak_ratio(&phase_means(&sum, &n)?);
        let agree = (0..4).all(|q| {
            self.sum[q].iter().all(|&s| s == 0)
                || phase_means(&self.sum[q], &self.n[q]).is_none_or(|m| peak_ratio(&m).0 == peak)
        });
        Some((ratio, agree))
    }
}

/// The block-grid statistic of a BGR frame; `None` for a frame too small to
/// tell (fewer than `MIN_STEPS_PER_PHASE` steps per phase).
#[must_use]
pub fn measure(view: &BgrView<'_>) -> Option<BlockGrid> {
    let (w, h, d) = (view.width, view.height, view.data);
    if w < 16 || h < 16 || d.len() < 3 * w * h {
        return None;
    }
    let (half_w, half_h) = (w / 2, h / 2);
    let mut across_columns = Steps::default();
    for y in (0..h).step_by(STRIDE) {
        let row = &d[3 * y * w..3 * (y + 1) * w];
        let q0 = 2 * usize::from(y >= half_h);
        let mut prev = luma256(row, 0);
        for x in 1..w {
            let cur = luma256(row, 3 * x);
            // The step between x-1 and x, filed under the phase of x-1.
            across_columns.add(q0 + usize::from(x >= half_w), (x - 1) % 8, cur - prev);
            prev = cur;
        }
    }
    // Steps across rows, every STRIDE-th column, each row's luminance kept
    // for the next.
    let columns: Vec<usize> = (0..w).step_by(STRIDE).collect();
    let mut above: Vec<i32> = columns.iter().map(|&x| luma256(d, 3 * x)).collect();
    let mut across_rows = Steps::default();
    for y in 1..h {
        let row = &d[3 * y * w..3 * (y + 1) * w];
        let (q0, phase) = (2 * usize::from(y >= half_h), (y - 1) % 8);
        for (k, &x) in columns.iter().enumerate() {
            let here = luma256(row, 3 * x);
            across_rows.add(q0 + usize::from(x >= half_w), phase, here - above[k]);
            above[k] = here;
        }
    }
    let (ratio_x, agree_x) = across_columns.verdict()?;
    let (ratio_y, agree_y) = across_rows.verdict()?;
    Some(BlockGrid { ratio_x, ratio_y, quadrants_agree: agree_x && agree_y })
}

/// How often a stream's frames are looked at again, frames: a stream keeps
/// its coding, and the statistic costs a few tenths of a millisecond on a
/// 700x540 frame (`cargo bench --bench vision -- block_grid`).
pub const RECHECK_EVERY_FRAMES: u32 = 32;

/// The block-grid verdict of one stream: measured on its first frame, on
/// every [`RECHECK_EVERY_FRAMES`]th after, and when the frame size changes.
#[derive(Debug, Clone, Default)]
pub struct BlockGridWatch {
    /// Frames until the next measurement (0: measure this one).
    countdown: u32,
    size: (usize, usize),
    coded: bool,
}

impl BlockGridWatch {
    /// Whether this stream's frames show the grid, measuring `view` when due.
    pub fn observe(&mut self, view: &BgrView<'_>) -> bool {
        if self.countdown == 0 || self.size != (view.width, view.height) {
            self.coded = measure(view).is_some_and(|g| g.is_block_coded());
            self.size = (view.width, view.height);
            self.countdown = RECHECK_EVERY_FRAMES;
        }
        self.countdown -= 1;
        self.coded
    }
}

#[cfg(test)]
mod tests {
    use opencv::core::{self, Mat, Vector};
    use opencv::imgcodecs;
    use opencv::prelude::*;

    use super::*;

    /// A smooth gradient with seeded noise: a sky a sensor filmed.
    fn noisy_gradient(w: usize, h: usize, seed: u64) -> Vec<u8> {
        let mut state = seed | 1;
        let mut next = || {
            // xorshift64: a few DN of noise, deterministic.
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 9) as i32 - 4
        };
        let mut data = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    let base = 60 + (120 * x / w) as i32 + (40 * y / h) as i32 + 20 * c as i32;
                    data[3 * (y * w + x) + c] = (base + next()).clamp(0, 255) as u8;
                }
            }
        }
        data
    }

    fn jpeg_round_trip(data: &[u8], w: usize, h: usize, quality: i32) -> Vec<u8> {
        let flat = Mat::new_rows_cols_with_data(h as i32, 3 * w as i32, data).unwrap();
        let img = flat.reshape(3, h as i32).unwrap();
        let mut buf = Vector::<u8>::new();
        let params = Vector::<i32>::from_iter([imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
        imgcodecs::imencode(".jpg", &img, &mut buf, &params).unwrap();
        let out = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!(out.typ(), core::CV_8UC3);
        out.data_bytes().unwrap().to_vec()
    }

    #[test]
    fn a_jpeg_shows_its_grid_and_the_same_picture_uncoded_does_not() {
        let (w, h) = (320, 240);
        let raw = noisy_gradient(w, h, 7);
        let plain = measure(&BgrView { data: &raw, width: w, height: h }).unwrap();
        assert!(!plain.is_block_coded(), "{plain:?}");
        assert!(plain.ratio_x < 1.1 && plain.ratio_y < 1.1, "{plain:?}");
        for q in [95, 85, 50] {
            let coded = jpeg_round_trip(&raw, w, h, q);
            let g = measure(&BgrView { data: &coded, width: w, height: h }).unwrap();
            assert!(g.is_block_coded(), "JPEG {q}: {g:?}");
        }
    }

    #[test]
    fn a_cropped_jpeg_still_shows_its_grid() {
        let (w, h) = (320, 240);
        let coded = jpeg_round_trip(&noisy_gradient(w, h, 3), w, h, 75);
        // Crop 3 columns and 5 rows off the top left: the grid's phase moves.
        let (cw, ch) = (w - 3, h - 5);
        let mut crop = Vec::with_capacity(3 * cw * ch);
        for y in 5..h {
            crop.extend_from_slice(&coded[3 * (y * w + 3)..3 * (y * w + w)]);
        }
        let g = measure(&BgrView { data: &crop, width: cw, height: ch }).unwrap();
        assert!(g.is_block_coded(), "{g:?}");
    }

    #[test]
    fn flat_tiny_and_two_periodic_frames_do_not_pass() {
        let flat = vec![128u8; 3 * 128 * 128];
        let g = measure(&BgrView { data: &flat, width: 128, height: 128 }).unwrap();
        assert!(!g.is_block_coded(), "{g:?}");
        assert!(measure(&BgrView { data: &flat[..3 * 8 * 8], width: 8, height: 8 }).is_none());
        // A demosaicing-like pattern: every other column and row brighter.
        let (w, h) = (256, 256);
        let mut checker = noisy_gradient(w, h, 11);
        for y in 0..h {
            for x in 0..w {
                if x % 2 == 0 || y % 2 == 0 {
                    let i = 3 * (y * w + x);
                    checker[i + 2] = checker[i + 2].saturating_add(12);
                }
            }
        }
        let g = measure(&BgrView { data: &checker, width: w, height: h }).unwrap();
        assert!(!g.is_block_coded(), "{g:?}");
    }
}
