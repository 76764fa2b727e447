//! LED segmentation: a colour test per pixel, morphology, connected
//! components, blob filters and sub-pixel centroids. Two colour tests, chosen
//! by `[vision] detector` (the design and its numbers: `docs/vision.md`):
//!
//! *Chroma* (the default). The measure is the red dominance
//! d = R − max(G, B), in DN: white paint, grey metal, sky and a white sun
//! glint have d ≈ 0 or below, an LED has d ≫ 0 whether it is imaged as a
//! saturated disc, a desaturated Gaussian glow or a white core in a red
//! halo. Broad red-dominant areas (a warm-balanced fuselage, reddish fields)
//! are removed by a white top-hat of d, whose square is sized from the
//! predicted LED spacing ([`LedDetector::set_led_spacing_px`]). The pixel
//! threshold on the top-hat adapts to the region searched:
//! `dominance_sigmas` robust standard deviations of its fine-scale noise
//! (from the median neighbour difference), never below
//! `min_red_dominance_dn`, so gain, Bayer or JPEG noise raise it and a clean
//! frame leaves it at the floor. Each blob must then
//! stand out from its own surroundings (a local top-hat): its peak d minus
//! the median d on the border of its window at least `min_contrast_dn` and
//! `dominance_sigmas` standard deviations. Two LEDs joined by their halos are
//! split at the saddle between their peaks. Centroids weight d above a cut
//! at a tenth of the blob's height over that border, over the blob's pixels
//! and the unlabelled ones nearest to it: symmetric about the LED's centre
//! for any symmetric profile, and white paint (d ≈ 0) next to an LED gets
//! no weight, so they stay unbiased on glows, on paint and through a Bayer
//! demosaic. On block-coded frames a second tier
//! ([`LedDetector::detect_faint`], [`super::faint_leds`]) finds LEDs whose
//! red the codec left under these floors, by their luminance.
//!
//! *HSI* (the paper's, for comparison). The paper's HSI (eq. 1-4):
//! H₁ = acos(½[(R−G)+(R−B)] /
//! √((R−G)² + (R−B)(G−B))), H = H₁ if B ≤ G else 360° − H₁, S = (max−min)/max,
//! I = max/255. Red sits at H = 0, where the hue wraps around: a red with a
//! blue tint (B > G) has H/360 close to 1, and a one-sided `H ≤ 0.1` test
//! rejects it. The test here is on the circular distance to red,
//! min(H, 360° − H) ≤ 360°·`hue_tolerance`, which equals H₁ ≤ 360°·tolerance
//! whatever the sign of B − G. [`is_red`] evaluates that without `acos`, as
//! cos H₁ ≥ cos(limit) in integer-exact arithmetic; a test checks it against
//! the literal formulas ([`hsi`]).
//!
//! Over-exposure (HSI). A bright LED's core saturates to white (S ≈ 0), which would
//! leave a red ring. Pixels with I ≥ `core_min_intensity` join the mask, and a
//! component is kept only if red pixels make up part of it, so a white sun
//! glint (no red ring) is not an LED.
//!
//! Centroids (HSI). Connected-component centroids are binary means; they err by
//! ~0.1 px on small blobs. The centroid here weights each pixel of a window
//! around the blob by its red channel above the local background (the
//! median of the window's border), which takes the blob's glow into account
//! (≈0.025 px on rendered saturated spots) but is pulled towards white paint
//! next to the LED, whose red channel is as high as the LED's.
//!
//! [`is_red`]: RedTest::is_red

use nalgebra::Point2;
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::config::{DetectorMode, LuminanceCentroid};
use super::faint_leds::{self, FaintFloors, FaintPlanes, FaintScratch};
use super::region_planes::{RegionPlanes, RegionStats};
use super::spot_fit::fit_gaussian_spot;
use super::{CvContext, VisionConfig, VisionError};

/// HSI of one pixel by the paper's formulas (eq. 1-4): hue in degrees
/// [0, 360) (`None` for grey, where eq. 1 is 0/0), saturation and intensity in [0, 1].
#[must_use]
pub fn hsi(r: u8, g: u8, b: u8) -> (Option<f64>, f64, f64) {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let den = ((r - g) * (r - g) + (r - b) * (g - b)).sqrt();
    let h = (den > 0.0).then(|| {
        let h1 = (0.5 * ((r - g) + (r - b)) / den).clamp(-1.0, 1.0).acos().to_degrees();
        if b <= g { h1 } else { 360.0 - h1 }
    });
    let s = if max > 0.0 { (max - min) / max } else { 0.0 };
    (h, s, max / 255.0)
}

/// Precomputed thresholds of the colour test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RedTest {
    /// cos of the hue limit, and whether the limit is below 90°.
    cos_limit: f64,
    min_saturation: f64,
    /// The saturation test in 1/1024 fixed point, for the fast rejection.
    s_min_q10: u32,
    /// A hue within 60° of red has R as its largest channel.
    red_is_max: bool,
    core_min: u8,
}

impl RedTest {
    #[must_use]
    pub fn new(hue_tolerance: f64, min_saturation: f64, core_min_intensity: f64) -> Self {
        let limit = (hue_tolerance * 360.0).to_radians();
        Self {
            cos_limit: limit.cos(),
            min_saturation,
            s_min_q10: (min_saturation * 1024.0).floor().clamp(0.0, 1024.0) as u32,
            red_is_max: hue_tolerance <= 1.0 / 6.0,
            core_min: (core_min_intensity * 255.0).ceil().clamp(0.0, 255.0) as u8,
        }
    }

    /// The paper's red test: circular hue distance to red within the
    /// tolerance and S ≥ the minimum saturation.
    #[must_use]
    #[inline]
    pub fn is_red(&self, r: u8, g: u8, b: u8) -> bool {
        // Fast rejection of clearly unsaturated pixels (most of a frame):
        // (max − min)·1024 < ⌊1024·S_min⌋·max implies S < S_min.
        let (mx, mn) = (u32::from(r.max(g).max(b)), u32::from(r.min(g).min(b)));
        if (mx - mn) * 1024 < self.s_min_q10 * mx {
            return false;
        }
        let (ri, gi, bi) = (i32::from(r), i32::from(g), i32::from(b));
        let max = ri.max(gi).max(bi);
        let min = ri.min(gi).min(bi);
        if max == 0 || f64::from(max - min) < self.min_saturation * f64::from(max) {
            return false;
        }
        // cos H₁ = num / den with num = ½(2R − G − B); compare 2·num with 2·den.
        let num2 = f64::from(2 * ri - gi - bi);
        let den2_sq = 4.0 * f64::from((ri - gi) * (ri - gi) + (ri - bi) * (gi - bi));
        if den2_sq <= 0.0 {
            return false;
        }
        let c = self.cos_limit;
        if c >= 0.0 {
            num2 >= 0.0 && num2 * num2 >= c * c * den2_sq
        } else {
            num2 >= 0.0 || num2 * num2 <= c * c * den2_sq
        }
    }

    /// An over-exposed pixel (I = max/255 at or above the core threshold).
    #[must_use]
    #[inline]
    pub fn is_core(&self, r: u8, g: u8, b: u8) -> bool {
        r.max(g).max(b) >= self.core_min
    }
}

/// A BGR8 image borrowed from a frame.
#[derive(Debug, Clone, Copy)]
pub struct BgrView<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
}

impl BgrView<'_> {
    #[inline]
    pub(super) fn px(&self, x: usize, y: usize) -> (u8, u8, u8) {
        let i = 3 * (y * self.width + x);
        (self.data[i + 2], self.data[i + 1], self.data[i])
    }
}

/// One detected LED candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// Intensity-weighted centroid, full-frame pixels (still distorted).
    pub centroid_px: Point2<f64>,
    /// The plain (binary) connected-component centroid, for comparison.
    pub binary_centroid_px: Point2<f64>,
    /// Estimated 1-σ noise of the centroid per axis, pixels.
    pub sigma_px: f64,
    pub area_px: u32,
    /// Bounding box, full-frame pixels.
    pub bbox: Rect,
    /// Sum of the centroid weights (red DN above background).
    pub signal: f64,
    /// How the centroid was placed (the debug overlay shows it).
    pub source: CentroidSource,
}

/// How a blob's centroid was placed (`docs/vision.md`, "Where the LED is:
/// luminance" and "Fitting the luminance spot").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CentroidSource {
    /// Chroma: red dominance weighted; its profile symmetric.
    Chroma,
    /// Red dominance weighted but trusted less (σ raised): its profile
    /// parted between the two cuts, or its colour was block-coded, with no
    /// luminance to place it instead.
    ChromaDistrusted,
    /// The luminance centroid in place of a parted chroma one.
    Luminance,
    /// Chroma and luminance (on JPEG frames a fitted spot) averaged.
    Averaged,
    /// HSI: the red channel weighted.
    Red,
    /// The second tier on a block-coded frame: a red dominance too faint
    /// for the first, taken because the luminance has a bright spot there,
    /// and placed by that spot ([`super::faint_leds`]).
    FaintLuminance,
}

/// Added in quadrature to the centroid noise estimate: the weighted
/// centroid's own bias on rendered spots (≈0.02 px), which
/// pixel noise does not capture, so no LED gets an outsized weight.
const SIGMA_FLOOR_PX: f64 = 0.02;

/// The chroma top-hat's square over the predicted gap between the two
/// closest LEDs: narrower than the gap, so it cannot fit inside an LED
/// imaged no wider than that gap.
pub const SQUARE_OVER_GAP: f64 = 0.8;

/// The square the pipeline searches a tracked window again with when the
/// first search left too few blobs: an over-exposed LED's red halo can be
/// wider than the gap, and the default square then fits inside it and
/// takes it for background.
/// On mixture 2.1 at 17-19 m (gaps 12-13.6 px, an 11 px square) the default
/// found one LED of seven and 1.6 of the gap five or six; 2.0 tracked that
/// approach no better. Not the default: 1.3 of the gap on every frame made
/// blurred, cluttered mixtures worse (`docs/vision.md`, "Halos wider than
/// the gap").
pub const WIDE_SQUARE_OVER_GAP: f64 = 1.6;

/// The smallest distance between two of `points`, px: the spacing
/// [`LedDetector::set_led_spacing_px`] takes, from the LEDs' predicted
/// image points. `None` with fewer than two points.
#[must_use]
pub fn smallest_gap_px(points: &[Point2<f64>]) -> Option<f64> {
    let mut d = f64::INFINITY;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            d = d.min((a - b).norm());
        }
    }
    d.is_finite().then_some(d)
}

/// The top-hat's side for `spacing_px` times `over_gap`: 9-61 px, odd;
/// 21 px with no spacing.
fn square_px(spacing_px: Option<f64>, over_gap: f64) -> u32 {
    let k = spacing_px.map_or(21.0, |s| (over_gap * s).clamp(9.0, 61.0));
    (k.round() as u32) | 1
}

/// What the chroma detector's thresholds were in the last call, for the
/// debug images and the docs: which pixels were taken, and why.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChromaStats {
    /// Median red dominance R − max(G, B) over the region, DN. Found only
    /// by [`LedDetector::chroma_stats`] (the debug view); the record each
    /// call keeps holds 0 here.
    pub median_dn: f64,
    /// Its fine-scale robust standard deviation (from the median magnitude
    /// of neighbour differences), DN.
    pub sigma_dn: f64,
    /// The pixel threshold on d's top-hat (d less its opening, so the
    /// region's level is already taken out): max(floor, k σ), DN; the
    /// floor (and the contrast's) scaled down on a dim region
    /// (`docs/vision.md`, "The threshold adapts to the frame").
    pub threshold_dn: f64,
    /// The contrast a blob's peak needed over its surroundings, DN.
    pub contrast_dn: f64,
    /// The side of the top-hat's square, px.
    pub tophat_px: u32,
    /// The predicted smallest spacing of the LEDs in the image the square
    /// (and the split of joined LEDs) came from, px; `None`: none given.
    pub spacing_px: Option<f64>,
    /// Block-coded frames only: the floors of the second tier, whose
    /// fainter blobs must also be spots of luminance ([`faint_leds`]).
    pub faint: Option<FaintFloors>,
}

/// The segmentation stage with its buffers, allocated once.
pub struct LedDetector {
    mode: DetectorMode,
    luminance: LuminanceCentroid,
    /// Whether the frame being measured was decoded from a block codec.
    block_coded: bool,
    test: RedTest,
    min_dominance: f64,
    dominance_sigmas: f64,
    min_contrast: f64,
    min_area: u32,
    max_area: u32,
    min_fill: f64,
    max_aspect: f64,
    max_blobs: usize,
    mask: Mat,
    red: Vec<bool>,
    /// The labels of the last call, with merged LEDs split (ROI-sized).
    label_buf: Vec<i32>,
    /// The predicted smallest LED spacing, px (no splitting without it).
    spacing_px: Option<f64>,
    /// Scratch: the flood fill's stack of pixel indices.
    stack: Vec<usize>,
    /// Scratch: local maxima of one component.
    peaks: Vec<(i32, i32, i16)>,
    /// Chroma: red dominance of each region pixel, DN.
    dominance: Vec<i16>,
    closed: Mat,
    kernel: Mat,
    border: Vec<i32>,
    last: ChromaStats,
    /// Chroma: the top-hat of d (signed 16 bit) and the top-hat's square side.
    tophat: Mat,
    tophat_px: u32,
    /// The second tier's buffers (block-coded frames).
    faint_scratch: FaintScratch,
    /// The region of the last call, clipped to the frame.
    last_roi: Rect,
    /// Measures the chroma planes, reusing a region of the same frame.
    planes: RegionPlanes,
}

/// Red dominance R − max(G, B) of one pixel, DN (`docs/vision.md`).
#[must_use]
#[inline]
pub fn red_dominance(r: u8, g: u8, b: u8) -> i16 {
    i16::from(r) - i16::from(g.max(b))
}

/// The chroma floors (`min_red_dominance_dn`, `min_contrast_dn`) hold as
/// set on a region whose brightest channel reaches this, DN; on a dimmer
/// region (an under-exposed camera) they shrink in proportion, down to
/// [`MIN_FLOOR_SCALE`] of themselves. A fixed floor in DN would ask a
/// camera at a quarter of its exposure for LEDs four times as red, relative
/// to its range, as one well exposed.
const FULL_LEVEL_DN: f64 = 200.0;
/// The least fraction of themselves the floors shrink to.
const MIN_FLOOR_SCALE: f64 = 0.25;

/// On block-coded frames, the second tier's floors as a fraction of the
/// first's (`min_red_dominance_dn`, `min_contrast_dn`); its blobs must also
/// be clean spots of luminance ([`faint_leds`]).
const FAINT_FLOOR_FRACTION: f64 = 0.3;

/// The chroma centroid's cut, as a fraction of the blob's height (peak minus
/// surroundings): weights are d above it. Low, so an LED undersampled by a
/// Bayer mosaic keeps its first moment (`docs/vision.md`).
const CENTROID_CUT_FRACTION: f64 = 0.1;

impl LedDetector {
    pub fn new(cfg: &VisionConfig) -> Result<Self, VisionError> {
        let kernel = imgproc::get_structuring_element(
            imgproc::MORPH_RECT,
            core::Size::new(3, 3),
            core::Point::new(-1, -1),
        )
        .stage("leds: kernel")?;
        Ok(Self {
            mode: cfg.detector,
            luminance: cfg.luminance_centroid,
            block_coded: false,
            test: RedTest::new(cfg.hue_tolerance, cfg.min_saturation, cfg.core_min_intensity),
            min_dominance: cfg.min_red_dominance_dn,
            dominance_sigmas: cfg.dominance_sigmas,
            min_contrast: cfg.min_contrast_dn,
            min_area: cfg.min_blob_area_px,
            max_area: cfg.max_blob_area_px,
            min_fill: cfg.min_fill_ratio,
            max_aspect: cfg.max_aspect_ratio,
            max_blobs: cfg.max_blobs,
            mask: Mat::default(),
            red: Vec::new(),
            label_buf: Vec::new(),
            peaks: Vec::new(),
            stack: Vec::new(),
            spacing_px: None,
            dominance: Vec::new(),
            closed: Mat::default(),
            kernel,
            border: Vec::new(),
            last: ChromaStats::default(),
            tophat: Mat::default(),
            tophat_px: 21,
            faint_scratch: FaintScratch::default(),
            last_roi: Rect::default(),
            planes: RegionPlanes::default(),
        })
    }

    /// The binary LED mask of the last call (ROI-sized), for debug output.
    #[must_use]
    pub fn closed_mask(&self) -> &Mat {
        &self.closed
    }

    /// The colour test in use.
    #[must_use]
    pub fn mode(&self) -> DetectorMode {
        self.mode
    }

    /// The chroma thresholds of the last call (zeros in HSI mode). The
    /// median of d is found here, from the region's d kept from the call:
    /// only the debug images show it, and a frame need not pay for it.
    #[must_use]
    pub fn chroma_stats(&self) -> ChromaStats {
        if self.mode != DetectorMode::Chroma || self.dominance.is_empty() {
            return self.last;
        }
        let mut d = self.dominance.clone();
        let rank = d.len() / 2;
        let median_dn = f64::from(*d.select_nth_unstable(rank).1);
        ChromaStats { median_dn, ..self.last }
    }

    /// Step 1, HSI: the paper's colour test per pixel (eq. 1-4) plus over-exposed cores.
    fn hsi_mask(&mut self, img: &BgrView<'_>, roi: Rect) -> Result<(), VisionError> {
        let (w, h) = (roi.width as usize, roi.height as usize);
        let (x0, y0) = (roi.x as usize, roi.y as usize);
        let m = self.mask.data_bytes_mut().stage("leds: mask data")?;
        for y in 0..h {
            let row = &img.data[3 * ((y0 + y) * img.width + x0)..3 * ((y0 + y) * img.width + x0 + w)];
            for x in 0..w {
                let (b, g, r) = (row[3 * x], row[3 * x + 1], row[3 * x + 2]);
                // Most pixels are neither red (R not the largest) nor over-exposed.
                if self.test.red_is_max && (r < g || r < b) && r.max(g).max(b) < self.test.core_min {
                    continue;
                }
                if self.test.is_red(r, g, b) {
                    m[y * w + x] = 255;
                    self.red[y * w + x] = true;
                } else if self.test.is_core(r, g, b) {
                    m[y * w + x] = 255;
                }
            }
        }
        Ok(())
    }

    /// Step 1, chroma: red dominance per pixel, its median and robust spread
    /// over the region, and the mask of pixels above the adaptive threshold.
    /// `red` marks over-exposed white pixels here (they may fill an LED's
    /// core but never start a blob).
    fn chroma_mask(&mut self, img: &BgrView<'_>, roi: Rect) -> Result<(), VisionError> {
        let (w, h) = (roi.width as usize, roi.height as usize);
        // d, the over-exposed pixels, the region's level and the histogram
        // of |d(x+1, y) − d(x, y)|; a region of this frame measured before
        // is not measured again (`vision::region_planes`). With the median
        // of d left to the debug images and the mask's empty words skipped,
        // this made the detector of a whole frame a quarter faster (README,
        // "Per-frame cost").
        let RegionStats { level, steps: diff } =
            self.planes.measure(img, roi, &mut self.dominance, &mut self.red);
        // The fine-scale spread: for pixel noise of σ, a neighbour difference
        // is N(0, 2σ²) and its median magnitude 0.6745·√2·σ. Broad structure
        // (fields, sky against fuselage) does not inflate it; texture and
        // noise (Bayer, JPEG, gain) do.
        let n_diff = (w.saturating_sub(1) * h) as u32;
        let med_diff = hist_quantile(&diff, n_diff / 2) as f64;
        let sigma = (med_diff / (0.6745 * std::f64::consts::SQRT_2)).max(1.0);
        // The white top-hat of d: d minus its opening by a square larger
        // than an LED, so broad red-dominant areas (a warm-balanced
        // fuselage, reddish fields) drop to ~0 and only small bright-red
        // structures remain.
        // Not on block-coded frames: there the floors hold back the colour
        // that JPEG's chroma blocks smear around dim LEDs (lowering them
        // measured worse, docs/vision.md "Fitting the luminance spot").
        let floor_scale = if self.block_coded {
            1.0
        } else {
            (f64::from(level) / FULL_LEVEL_DN).clamp(MIN_FLOOR_SCALE, 1.0)
        };
        let threshold = (self.dominance_sigmas * sigma).max(self.min_dominance * floor_scale);
        let faint = self.block_coded.then(|| {
            let floor = |v: f64| (self.dominance_sigmas * sigma).max(FAINT_FLOOR_FRACTION * v);
            FaintFloors { tophat_dn: floor(self.min_dominance), contrast_dn: floor(self.min_contrast) }
        });
        self.last = ChromaStats {
            median_dn: 0.0,
            sigma_dn: sigma,
            threshold_dn: threshold,
            contrast_dn: (self.dominance_sigmas * sigma).max(self.min_contrast * floor_scale),
            tophat_px: self.tophat_px,
            spacing_px: self.spacing_px,
            faint,
        };
        let k = self.tophat_px as i32;
        let kernel = imgproc::get_structuring_element(
            imgproc::MORPH_RECT,
            core::Size::new(k, k),
            core::Point::new(-1, -1),
        )
        .stage("leds: top-hat kernel")?;
        // On the signed d: an LED is redder than what surrounds it even
        // where white balance or a blue sky push every d below zero.
        let d16 = Mat::new_rows_cols_with_data(roi.height, roi.width, &self.dominance[..])
            .stage("leds: dominance")?;
        imgproc::morphology_ex(
            &d16,
            &mut self.tophat,
            imgproc::MORPH_TOPHAT,
            &kernel,
            core::Point::new(-1, -1),
            1,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )
        .stage("leds: top-hat")?;
        let t = threshold.ceil().min(510.0) as i16;
        let th = self.tophat.data_typed::<i16>().stage("leds: top-hat")?;
        let m = self.mask.data_bytes_mut().stage("leds: mask data")?;
        for (mi, v) in m.iter_mut().zip(th) {
            *mi = if *v >= t { 255 } else { 0 };
        }
        Ok(())
    }

    /// Says whether the next frames were decoded from a DCT block codec
    /// (JPEG, MJPEG): with `[vision] luminance_centroid = "auto"` their
    /// chroma and luminance centroids are averaged.
    pub fn set_block_coded(&mut self, block_coded: bool) {
        self.block_coded = block_coded;
    }

    /// Whether the chroma and luminance centroids are averaged on the
    /// current frame.
    #[must_use]
    pub fn averages_luminance(&self) -> bool {
        self.mode == DetectorMode::Chroma && self.luminance.averages(self.block_coded)
    }

    /// The second tier of a block-coded frame ([`faint_leds`]), on the
    /// region of the last [`LedDetector::detect`], whose blobs (the first
    /// tier's) are `first_tier`: the faint LEDs it finds, largest signal
    /// first. [`LedDetector::merge_tiers`] joins the two. Empty on a frame
    /// that is not block-coded, in HSI mode, or before any call. Separate
    /// from `detect` because it is for LEDs the first tier could not see:
    /// the pipeline asks for it only when the first tier's blobs gave no
    /// pose from every LED (on the benchmark's JPEG 85 frames, searched
    /// always, it cost 0.06-0.19 ms a tracked frame and 0.4 ms a first
    /// lock, release: `docs/vision.md`, "Faint LEDs in JPEG's colour").
    pub fn detect_faint(&mut self, img: &BgrView<'_>, first_tier: &[Blob]) -> Result<Vec<Blob>, VisionError> {
        // Set by the chroma test only, on block-coded frames.
        let Some(floors) = self.last.faint else {
            return Ok(Vec::new());
        };
        let roi = self.last_roi;
        let (w, h) = (roi.width.max(0) as usize, roi.height.max(0) as usize);
        if img.width < (roi.x + roi.width) as usize || img.height < (roi.y + roi.height) as usize {
            return Ok(Vec::new());
        }
        if self.dominance.len() != w * h || self.red.len() != w * h {
            return Ok(Vec::new());
        }
        let planes = FaintPlanes {
            img,
            roi,
            dominance: &self.dominance,
            tophat: self.tophat.data_typed::<i16>().stage("leds: top-hat")?,
            first_tier,
            core: &self.red,
        };
        let fit_spot = self.averages_luminance();
        Ok(faint_leds::find(&planes, floors, fit_spot, &mut self.faint_scratch))
    }

    /// The blobs of both tiers as one list, largest signal first, at most
    /// `max_blobs`: as [`LedDetector::detect`] keeps its own.
    #[must_use]
    pub fn merge_tiers(&self, first_tier: &[Blob], faint: Vec<Blob>) -> Vec<Blob> {
        self.strongest(first_tier.iter().cloned().chain(faint).collect())
    }

    /// `blobs` largest signal first, at most `max_blobs` of them.
    fn strongest(&self, mut blobs: Vec<Blob>) -> Vec<Blob> {
        blobs.sort_by(|a, b| b.signal.total_cmp(&a.signal));
        blobs.truncate(self.max_blobs);
        blobs
    }

    /// Sets the chroma top-hat's square from the expected spacing of the
    /// LEDs in the image (px): an LED is seldom wider than the gap to its
    /// neighbour, so a square of [`SQUARE_OVER_GAP`] of it removes the
    /// background and keeps the LED (an over-exposed one may need
    /// [`LedDetector::widen_square`]). Clamped to 9-61 px, odd; `None`: 21 px.
    pub fn set_led_spacing_px(&mut self, spacing: Option<f64>) {
        self.spacing_px = spacing.filter(|s| s.is_finite() && *s > 0.0);
        self.tophat_px = square_px(spacing.filter(|s| s.is_finite()), SQUARE_OVER_GAP);
    }

    /// Widens the top-hat's square to [`WIDE_SQUARE_OVER_GAP`] of the
    /// spacing last set, until the next [`LedDetector::set_led_spacing_px`]:
    /// for over-exposed LEDs whose red halo is wider than the gap the
    /// default square assumes, which that square's opening keeps as
    /// background (`docs/vision.md`, "Halos wider than the gap").
    pub fn widen_square(&mut self) {
        self.tophat_px = square_px(self.spacing_px, WIDE_SQUARE_OVER_GAP);
    }

    /// Starts a new frame. Within a frame, the chroma test's per-pixel
    /// planes of a region are not measured again when a later call's region
    /// holds it (`vision::region_planes`): the caller that searches one
    /// frame in several regions says here when the frame changes. A caller
    /// that never does gets every region measured anew.
    pub fn new_frame(&mut self) {
        self.planes.new_frame();
    }

    /// Finds the LED blobs inside `roi` (clipped to the image), largest
    /// signal first, at most `max_blobs`.
    pub fn detect(&mut self, img: &BgrView<'_>, roi: Rect) -> Result<Vec<Blob>, VisionError> {
        let roi = clip(roi, img.width, img.height);
        // A region outside the frame leaves nothing of an earlier call for
        // the second tier to read.
        self.last = ChromaStats::default();
        if roi.width <= 0 || roi.height <= 0 {
            return Ok(Vec::new());
        }
        let (w, h) = (roi.width as usize, roi.height as usize);
        // The planes are reused from call to call; the chroma test writes
        // every pixel of them, the HSI test only the set ones.
        if self.mask.rows() != roi.height || self.mask.cols() != roi.width {
            self.mask =
                Mat::new_rows_cols_with_default(roi.height, roi.width, core::CV_8UC1, Scalar::all(0.0))
                    .stage("leds: mask")?;
        }
        match self.mode {
            DetectorMode::Hsi => {
                self.mask.data_bytes_mut().stage("leds: mask data")?.fill(0);
                self.red.clear();
                self.red.resize(w * h, false);
                self.hsi_mask(img, roi)?;
            }
            DetectorMode::Chroma => self.chroma_mask(img, roi)?,
        }
        // 2. Morphology: a 3x3 closing joins a ring around a core and fills pinholes.
        imgproc::morphology_ex(
            &self.mask,
            &mut self.closed,
            imgproc::MORPH_CLOSE,
            &self.kernel,
            core::Point::new(-1, -1),
            1,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .stage("leds: close")?;
        // 3. Connected components (8-connected), labelled here: the mask is
        // sparse, and a flood fill from its few set pixels costs far less
        // than a general labelling of the whole region.
        let mut labels = std::mem::take(&mut self.label_buf);
        let found = label_components(
            self.closed.data_bytes().stage("leds: closed mask")?,
            w,
            h,
            &mut labels,
            &mut self.stack,
        );
        let mut components = Vec::with_capacity(found.len());
        let mut next_label = found.len() as i32 + 1;
        for &whole in &found {
            let area = whole.area;
            if area < self.min_area || area > self.max_area {
                continue;
            }
            if let (DetectorMode::Chroma, Some(spacing), true) =
                (self.mode, self.spacing_px, area >= 2 * self.min_area)
            {
                let th = self.tophat.data_typed::<i16>().stage("leds: top-hat")?;
                let min_sep = SPLIT_MIN_SPACING_FRACTION * spacing;
                let planes = SplitPlanes { tophat: th, core: &self.red, width: w };
                let split =
                    split_component(&mut labels, &planes, &whole, min_sep, &mut next_label, &mut self.peaks);
                if split.len() > 1 {
                    components.extend(split);
                    continue;
                }
            }
            components.push(whole);
        }
        let mut candidates = Vec::new();
        let mut blobs = Vec::new();
        for c in &components {
            let (bx, by, bw, bh) = (c.bbox.x, c.bbox.y, c.bbox.width, c.bbox.height);
            let (label, area) = (c.label, c.area as i32);
            if c.area < self.min_area {
                continue;
            }
            // 4. Blob filters: shape, and enough genuinely red pixels.
            let aspect = f64::from(bw.max(bh)) / f64::from(bw.min(bh).max(1));
            // Chroma: an over-exposed core inside a red ring is not in the
            // mask; it counts towards the fill.
            let mut filled = area;
            let mut red_count = 0u32;
            for y in by..by + bh {
                for x in bx..bx + bw {
                    let i = y as usize * w + x as usize;
                    match self.mode {
                        DetectorMode::Hsi => red_count += u32::from(labels[i] == label && self.red[i]),
                        DetectorMode::Chroma => filled += i32::from(labels[i] == 0 && self.red[i]),
                    }
                }
            }
            let fill = f64::from(filled.min(bw * bh)) / f64::from(bw * bh);
            if fill < self.min_fill || aspect > self.max_aspect {
                continue;
            }
            if self.mode == DetectorMode::Hsi
                && (red_count < 2 || f64::from(red_count) < 0.1 * f64::from(area))
            {
                continue;
            }
            let bbox = Rect::new(bx + roi.x, by + roi.y, bw, bh);
            let binary = Point2::new(c.centroid.x + f64::from(roi.x), c.centroid.y + f64::from(roi.y));
            candidates.push((bbox, binary, c.area, label));
        }
        let centres: Vec<Point2<f64>> = candidates.iter().map(|c| c.1).collect();
        for &(bbox, binary, area, label) in &candidates {
            let blob = match self.mode {
                DetectorMode::Hsi => weighted_centroid(&mut self.border, img, bbox, binary, area),
                DetectorMode::Chroma => {
                    let ctx = ChromaWindow {
                        img,
                        core: &self.red,
                        dominance: &self.dominance,
                        labels: &labels,
                        roi,
                        label,
                        contrast_dn: self.last.contrast_dn,
                        noise_dn: self.last.sigma_dn,
                        centres: &centres,
                        averaged: self.averages_luminance(),
                    };
                    dominance_centroid(&mut self.border, &ctx, bbox, binary, area)
                }
            };
            if let Some(b) = blob {
                blobs.push(b);
            }
        }
        clear_labels(&mut labels, w, &found);
        self.label_buf = labels;
        self.last_roi = roi;
        Ok(self.strongest(blobs))
    }
}

/// The smallest bin at which the histogram's cumulative count exceeds `rank`.
fn hist_quantile(hist: &[u32], rank: u32) -> usize {
    let mut acc = 0u32;
    for (i, c) in hist.iter().enumerate() {
        acc += c;
        if acc > rank {
            return i;
        }
    }
    hist.len().saturating_sub(1)
}

/// A connected component of the mask (or a part of one, after a split),
/// in region pixels.
#[derive(Debug, Clone, Copy)]
struct Component {
    label: i32,
    bbox: Rect,
    area: u32,
    centroid: Point2<f64>,
}

/// A saddle between two peaks of the top-hat is a real gap between two LEDs
/// if it falls below this fraction of the lower peak (`docs/vision.md`).
const SPLIT_SADDLE_FRACTION: f64 = 0.7;

/// Two peaks closer than this fraction of the predicted smallest LED
/// spacing are one LED (a ring around an over-exposed core has its peaks
/// within the lens's diameter, under half the spacing of the layout's
/// closest pair; the fraction leaves room for a prior 25 % off in range).
const SPLIT_MIN_SPACING_FRACTION: f64 = 0.65;

/// 8-connected components of the set pixels of `mask` (`w`×`h`): `labels`
/// becomes the label of each pixel (0: background, components from 1 in
/// raster order of their first pixel), and each component's bounding box,
/// area and binary centroid are returned. `labels` must hold zeros on its
/// first `w`×`h` entries (it is grown if shorter): a region's labels are
/// cleared after use by [`clear_labels`], inside the components' boxes,
/// rather than the whole plane before each call.
fn label_components(
    mask: &[u8],
    w: usize,
    h: usize,
    labels: &mut Vec<i32>,
    stack: &mut Vec<usize>,
) -> Vec<Component> {
    if labels.len() < w * h {
        labels.resize(w * h, 0);
    }
    let mut out = Vec::new();
    // The mask is mostly empty: a run of its bytes is skipped at once while
    // all are clear (their OR, a loop that vectorises).
    const RUN: usize = 64;
    let set = |run: &[u8]| run.iter().fold(0u8, |a, &b| a | b) != 0;
    let starts = mask.chunks(RUN).enumerate().filter(|(_, run)| set(run));
    for start in starts.flat_map(|(c, run)| RUN * c..RUN * c + run.len()) {
        if mask[start] == 0 || labels[start] != 0 {
            continue;
        }
        let label = out.len() as i32 + 1;
        labels[start] = label;
        stack.clear();
        stack.push(start);
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        let (mut area, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            area += 1;
            sx += x as f64;
            sy += y as f64;
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if mask[j] != 0 && labels[j] == 0 {
                        labels[j] = label;
                        stack.push(j);
                    }
                }
            }
        }
        out.push(Component {
            label,
            bbox: Rect::new(x0 as i32, y0 as i32, (x1 - x0 + 1) as i32, (y1 - y0 + 1) as i32),
            area,
            centroid: Point2::new(sx / f64::from(area), sy / f64::from(area)),
        });
    }
    out
}

/// Sets back to zero the labels [`label_components`] gave `components` (and
/// any split of them, which stays inside its component's box) in a plane
/// `w` wide.
fn clear_labels(labels: &mut [i32], w: usize, components: &[Component]) {
    for c in components {
        let (x0, x1) = (c.bbox.x as usize, (c.bbox.x + c.bbox.width) as usize);
        for y in c.bbox.y..c.bbox.y + c.bbox.height {
            let row = y as usize * w;
            labels[row + x0..row + x1].fill(0);
        }
    }
}

/// What [`split_component`] reads, region-sized: the top-hat of d, the
/// over-exposed pixels and the region's width.
#[derive(Clone, Copy)]
struct SplitPlanes<'a> {
    tophat: &'a [i16],
    core: &'a [bool],
    width: usize,
}

/// Splits a component that holds two or more LEDs joined by their halos (at
/// long range the constellation's closest pair is a few pixels apart). The
/// peaks are the local maxima of the top-hat `th` in the component; a lower
/// peak is a separate LED if, on the straight line to every higher peak
/// kept, the top-hat dips below [`SPLIT_SADDLE_FRACTION`] of it, and it lies
/// at least `min_separation_px` from each of them. An
/// over-exposed (white) pixel on that line is part of one LED's core and is
/// no dip, so a ring around a white core stays one LED. The component's
/// pixels go to the nearest kept peak; each part gets its own label (the
/// first keeps the component's). Returns the parts (empty or one: no split).
fn split_component(
    labels: &mut [i32],
    planes: &SplitPlanes<'_>,
    c: &Component,
    min_separation_px: f64,
    next_label: &mut i32,
    peaks: &mut Vec<(i32, i32, i16)>,
) -> Vec<Component> {
    let SplitPlanes { tophat: th, core, width: w } = *planes;
    let (bx, by, bw, bh) = (c.bbox.x, c.bbox.y, c.bbox.width, c.bbox.height);
    let at = |x: i32, y: i32| y as usize * w + x as usize;
    peaks.clear();
    for y in by..by + bh {
        for x in bx..bx + bw {
            let i = at(x, y);
            if labels[i] != c.label || core[i] {
                continue;
            }
            let v = th[i];
            let mut is_max = true;
            'n: for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0) || nx < bx || ny < by || nx >= bx + bw || ny >= by + bh {
                        continue;
                    }
                    let j = at(nx, ny);
                    // Ties go to the first pixel in raster order.
                    let later = (dy, dx) > (0, 0);
                    if labels[j] == c.label && (th[j] > v || (th[j] == v && !later)) {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                peaks.push((x, y, v));
            }
        }
    }
    if peaks.len() < 2 {
        return Vec::new();
    }
    peaks.sort_by_key(|p| std::cmp::Reverse(p.2));
    let mut kept: Vec<(i32, i32, i16)> = vec![peaks[0]];
    for &(x, y, v) in peaks.iter().skip(1) {
        let gap_to_all = kept.iter().all(|&(kx, ky, _)| {
            if f64::from((kx - x).pow(2) + (ky - y).pow(2)) < min_separation_px * min_separation_px {
                return false;
            }
            let n = (kx - x).abs().max((ky - y).abs());
            let mut dip = f64::INFINITY;
            for s in 1..n {
                let t = f64::from(s) / f64::from(n);
                let px = (f64::from(x) + t * f64::from(kx - x)).round() as i32;
                let py = (f64::from(y) + t * f64::from(ky - y)).round() as i32;
                let i = at(px, py);
                if !core[i] {
                    dip = dip.min(if labels[i] == c.label { f64::from(th[i]) } else { 0.0 });
                }
            }
            dip < SPLIT_SADDLE_FRACTION * f64::from(v)
        });
        if gap_to_all {
            kept.push((x, y, v));
        }
    }
    if kept.len() < 2 {
        return Vec::new();
    }
    let mut parts: Vec<(i32, Rect, u32, f64, f64)> = kept
        .iter()
        .enumerate()
        .map(|(k, _)| {
            let label = if k == 0 { c.label } else { *next_label + k as i32 - 1 };
            (label, Rect::new(i32::MAX, i32::MAX, i32::MIN, i32::MIN), 0u32, 0.0, 0.0)
        })
        .collect();
    *next_label += kept.len() as i32 - 1;
    for y in by..by + bh {
        for x in bx..bx + bw {
            let i = at(x, y);
            if labels[i] != c.label {
                continue;
            }
            let k = kept
                .iter()
                .enumerate()
                .min_by_key(|(_, p)| (p.0 - x).pow(2) + (p.1 - y).pow(2))
                .map_or(0, |(k, _)| k);
            let p = &mut parts[k];
            labels[i] = p.0;
            // bbox as (x0, y0, x1, y1) while accumulating.
            p.1 = Rect::new(p.1.x.min(x), p.1.y.min(y), p.1.width.max(x), p.1.height.max(y));
            p.2 += 1;
            p.3 += f64::from(x);
            p.4 += f64::from(y);
        }
    }
    parts
        .into_iter()
        .filter(|p| p.2 > 0)
        .map(|(label, r, area, sx, sy)| Component {
            label,
            bbox: Rect::new(r.x, r.y, r.width - r.x + 1, r.height - r.y + 1),
            area,
            centroid: Point2::new(sx / f64::from(area), sy / f64::from(area)),
        })
        .collect()
}

/// What the chroma centroid reads: the region's red dominance and labels.
struct ChromaWindow<'a> {
    /// The frame, for the luminance of the pixels around a blob.
    img: &'a BgrView<'a>,
    /// Over-exposed white pixels of the region.
    core: &'a [bool],
    dominance: &'a [i16],
    labels: &'a [i32],
    roi: Rect,
    label: i32,
    contrast_dn: f64,
    /// The region's fine-scale noise σ of d ([`ChromaStats::sigma_dn`]), DN.
    noise_dn: f64,
    /// The binary centroids of every candidate blob, full-frame pixels: an
    /// unlabelled pixel belongs to the nearest.
    centres: &'a [Point2<f64>],
    /// Average the chroma and luminance centroids of every blob.
    averaged: bool,
}

impl ChromaWindow<'_> {
    /// d and label at full-frame pixel (x, y), which lies inside the region.
    #[inline]
    fn at(&self, x: i32, y: i32) -> (f64, i32) {
        let i = (y - self.roi.y) as usize * self.roi.width as usize + (x - self.roi.x) as usize;
        (f64::from(self.dominance[i]), self.labels[i])
    }

    /// d at a full-frame point between pixel centres, bilinear; 0 where the
    /// four pixels around it are not all inside the region.
    fn bilinear(&self, q: Point2<f64>) -> f64 {
        let (fx, fy) = (q.x.floor(), q.y.floor());
        let (ix, iy) = (fx as i32, fy as i32);
        let inside = ix >= self.roi.x
            && iy >= self.roi.y
            && ix + 1 < self.roi.x + self.roi.width
            && iy + 1 < self.roi.y + self.roi.height;
        if !inside {
            return 0.0;
        }
        let (ax, ay) = (q.x - fx, q.y - fy);
        (1.0 - ax) * (1.0 - ay) * self.at(ix, iy).0
            + ax * (1.0 - ay) * self.at(ix + 1, iy).0
            + (1.0 - ax) * ay * self.at(ix, iy + 1).0
            + ax * ay * self.at(ix + 1, iy + 1).0
    }

    /// Whether full-frame pixel (x, y) of the region is over-exposed white.
    #[inline]
    fn core_at(&self, x: i32, y: i32) -> bool {
        self.core[(y - self.roi.y) as usize * self.roi.width as usize + (x - self.roi.x) as usize]
    }

    /// Whether pixel (x, y) is the blob's whose binary centre is `own`:
    /// labelled as it, or unlabelled and nearer to it than to any other
    /// candidate.
    #[inline]
    fn owns(&self, x: i32, y: i32, own: Point2<f64>) -> bool {
        let l = self.at(x, y).1;
        l == self.label || (l == 0 && self.nearest_is(x, y, own))
    }

    /// Whether an unlabelled pixel is nearer to `own` than to any other
    /// candidate, so a neighbour's halo gives this blob no weight.
    #[inline]
    fn nearest_is(&self, x: i32, y: i32, own: Point2<f64>) -> bool {
        let p = Point2::new(f64::from(x), f64::from(y));
        let d_own = (p - own).norm_squared();
        self.centres.iter().all(|c| (p - c).norm_squared() >= d_own - 1e-9)
    }
}

/// Step 5, chroma: the local top-hat test and the red-dominance weighted
/// centroid. The window is the blob's bounding box grown by half its size
/// (at least 2 px), inside the region; its border's median d is the local
/// background. The blob must rise above it by the contrast threshold; the
/// weights are d above a cut at a tenth of that rise (at least 3 σ of the
/// border), over this blob's pixels and the unlabelled pixels nearest to it.
/// Where the centroid above a second cut at half the rise lies more than
/// `CHROMA_PARTED_PX` from it, the chroma profile is taken as distorted and
/// the luminance centroid ([`luma_centroid`]) is used where it can be
/// measured; otherwise the chroma centroid is kept with its σ raised to that
/// parting (`docs/vision.md`, "Where the LED is: luminance").
fn dominance_centroid(
    border: &mut Vec<i32>,
    ctx: &ChromaWindow<'_>,
    bbox: Rect,
    binary: Point2<f64>,
    area: u32,
) -> Option<Blob> {
    let m = (bbox.width.max(bbox.height) / 2).max(2);
    let win = Rect::new(bbox.x - m, bbox.y - m, bbox.width + 2 * m, bbox.height + 2 * m);
    let (x0, y0) = (win.x.max(ctx.roi.x), win.y.max(ctx.roi.y));
    let x1 = (win.x + win.width).min(ctx.roi.x + ctx.roi.width);
    let y1 = (win.y + win.height).min(ctx.roi.y + ctx.roi.height);
    if x1 - x0 < 1 || y1 - y0 < 1 {
        return None;
    }
    border.clear();
    for x in x0..x1 {
        border.push(ctx.at(x, y0).0 as i32);
        border.push(ctx.at(x, y1 - 1).0 as i32);
    }
    for y in y0 + 1..y1 - 1 {
        border.push(ctx.at(x0, y).0 as i32);
        border.push(ctx.at(x1 - 1, y).0 as i32);
    }
    border.sort_unstable();
    let bg = f64::from(*border.get(border.len() / 2)?);
    let mut dev: Vec<i32> = border.iter().map(|v| (f64::from(*v) - bg).abs() as i32).collect();
    dev.sort_unstable();
    let sigma_bg = (1.4826 * f64::from(*dev.get(dev.len() / 2)?)).max(0.5);
    let mut peak = f64::NEG_INFINITY;
    for y in bbox.y..bbox.y + bbox.height {
        for x in bbox.x..bbox.x + bbox.width {
            let (d, l) = ctx.at(x, y);
            if l == ctx.label {
                peak = peak.max(d);
            }
        }
    }
    let rise = peak - bg;
    if rise.is_nan() || rise < ctx.contrast_dn {
        return None;
    }
    let weighed_above = |cut: f64| {
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for y in y0..y1 {
            for x in x0..x1 {
                let d = ctx.at(x, y).0;
                if d > cut && ctx.owns(x, y, binary) {
                    let wgt = d - cut;
                    sw += wgt;
                    sx += wgt * f64::from(x);
                    sy += wgt * f64::from(y);
                }
            }
        }
        (sw, sx, sy)
    };
    let mut cut = bg + (CENTROID_CUT_FRACTION * rise).max(3.0 * sigma_bg);
    let (mut sw, mut sx, mut sy) = weighed_above(cut);
    if sw <= 0.0 {
        // The ring lies across two backgrounds (the fuselage's edge against
        // terrain, the paint): its spread is the step between them, not
        // noise, and 3 σ of it can lie above the LED's peak. Cut above the
        // brighter background instead: the ring's upper quartile plus 3 σ
        // of the region's fine-scale noise.
        let q_hi = f64::from(border[3 * border.len() / 4]);
        cut = (bg + CENTROID_CUT_FRACTION * rise).max(q_hi + 3.0 * ctx.noise_dn);
        (sw, sx, sy) = weighed_above(cut);
    }
    if sw <= 0.0 {
        return None;
    }
    let mut c = Point2::new(sx / sw, sy / sw);
    let neighbours = crowding_neighbours(ctx, bbox, binary, win);
    if !neighbours.is_empty() {
        for _ in 0..DEBLEND_ITERATIONS {
            match deblended_centroid(ctx, (x0, y0, x1, y1), binary, (bg, cut), c, &neighbours) {
                Some(d) => c = d,
                None => break,
            }
        }
    }
    // σ_c² = σ_bg² Σ (x − x_c)² / (Σ w)², averaged over both axes.
    let mut spread = 0.0;
    for y in y0..y1 {
        for x in x0..x1 {
            let d = ctx.at(x, y).0;
            if d > cut && ctx.owns(x, y, binary) {
                spread += ((f64::from(x) - c.x).powi(2) + (f64::from(y) - c.y).powi(2)) / 2.0;
            }
        }
    }
    let sigma_px = (sigma_bg * spread.sqrt() / sw).hypot(SIGMA_FLOOR_PX);
    let chroma = Blob {
        centroid_px: c,
        binary_centroid_px: binary,
        sigma_px,
        area_px: area,
        bbox,
        signal: sw,
        source: CentroidSource::Chroma,
    };
    let owned = |x: i32, y: i32| ctx.owns(x, y, binary);
    // The same pixels weighted above half the blob's height: for a clean
    // symmetric profile (disc, glow, blurred or demosaiced) both centroids
    // are the LED's centre; where the colour was coded at less resolution
    // and quantised (JPEG) they part.
    let cut_hi = bg + (CHROMA_HIGH_CUT_FRACTION * rise).max(3.0 * sigma_bg);
    let (sw_hi, sx_hi, sy_hi) = weighed_above(cut_hi);
    let parted_px = if sw_hi > 0.0 { (Point2::new(sx_hi / sw_hi, sy_hi / sw_hi) - c).norm() } else { 0.0 };
    let averaged = ctx.averaged;
    if parted_px <= CHROMA_PARTED_PX && !averaged {
        return Some(chroma);
    }
    // An over-exposed core is brighter and its red halo may be darker than
    // the surroundings: no single-signed luminance profile.
    let clipped = (y0..y1).any(|y| (x0..x1).any(|x| ctx.core_at(x, y)));
    let luma =
        if clipped { None } else { luma_centroid(border, ctx.img, ctx.roi, bbox, c, &owned, averaged) };
    Some(match luma {
        Some(l) if averaged => {
            // Inverse-variance average; a disagreement the luminance's own
            // error does not explain is taken as the chroma's.
            let sigma_l = l.sigma_px.max(LUMA_SIGMA_FLOOR_PX);
            let excess = ((c - l.centroid_px).norm() - 2.0 * sigma_l).max(0.0);
            let (w_c, w_l) = (sigma_px.hypot(excess).powi(-2), sigma_l.powi(-2));
            let centroid = Point2::from((c.coords * w_c + l.centroid_px.coords * w_l) / (w_c + w_l));
            Blob {
                centroid_px: centroid,
                sigma_px: (w_c + w_l).sqrt().recip(),
                source: CentroidSource::Averaged,
                ..chroma
            }
        }
        Some(l) => Blob {
            centroid_px: l.centroid_px,
            sigma_px: l.sigma_px,
            source: CentroidSource::Luminance,
            ..chroma
        },
        None => Blob {
            sigma_px: sigma_px.max(parted_px).max(if averaged { BLOCK_CHROMA_SIGMA_PX } else { 0.0 }),
            source: CentroidSource::ChromaDistrusted,
            ..chroma
        },
    })
}

/// Passes of [`deblended_centroid`], each mirroring about the last
/// centroid: the first moves most of the way, the second settles it.
const DEBLEND_ITERATIONS: usize = 2;

/// A neighbour's halo is taken into account only on the pixels within this
/// fraction of the distance between the two centres from the neighbour:
/// nearer the blob's own centre the neighbour's mirror image would fall on
/// whatever lies beyond the neighbour (a third LED of the ring).
const NEIGHBOUR_REACH: f64 = 0.75;

/// The binary centres of the other candidates whose halos may reach into a
/// blob's centroid window `win`: nearer than the window's size, and
/// farther than the blob's own half-width (a fragment of the blob's own
/// halo is no neighbour).
fn crowding_neighbours(
    ctx: &ChromaWindow<'_>,
    bbox: Rect,
    binary: Point2<f64>,
    win: Rect,
) -> Vec<Point2<f64>> {
    let reach_px = f64::from(win.width.max(win.height)) + 2.0;
    let own_px = 0.5 * f64::from(bbox.width.max(bbox.height)) + 1.5;
    ctx.centres
        .iter()
        .filter(|n| (**n - binary).norm() > own_px && (**n - binary).norm() < reach_px)
        .copied()
        .collect()
}

/// The chroma centroid of a blob with its neighbours' halos taken out
/// (`docs/vision.md`, "Crowded LEDs"). Two halos that are each below the
/// centroid's cut where they meet add up to above it, so the pixels
/// between two close LEDs weigh on both and pull them together (measured:
/// 0.10 px at 31-24 m on Bayer + JPEG frames, where 3 cm of range needs
/// about 0.07 px). A spot is symmetric about its centre, so the part of a
/// pixel's rise above `bg` that exceeds the rise at its mirror image through
/// `centre` is not the blob's own; of that excess, the neighbour claims what
/// its own symmetric template (the least of the rise at the pixel and at
/// the pixel's mirror through the neighbour) holds. The claim never exceeds
/// the excess, so an isolated or unblended blob keeps every pixel, and a
/// sum that clipped (an over-exposed halo) loses only what was added. The
/// weights are the blob's share above `cut`, as for any blob.
fn deblended_centroid(
    ctx: &ChromaWindow<'_>,
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    binary: Point2<f64>,
    (bg, cut): (f64, f64),
    centre: Point2<f64>,
    neighbours: &[Point2<f64>],
) -> Option<Point2<f64>> {
    let rise_at = |q: Point2<f64>| (ctx.bilinear(q) - bg).max(0.0);
    let mirror = |p: Point2<f64>, about: Point2<f64>| Point2::from(2.0 * about.coords - p.coords);
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in y0..y1 {
        for x in x0..x1 {
            let d = ctx.at(x, y).0;
            if d <= cut || !ctx.owns(x, y, binary) {
                continue;
            }
            let rise = d - bg;
            let p = Point2::new(f64::from(x), f64::from(y));
            let excess = (rise - rise_at(mirror(p, centre))).max(0.0);
            let theirs: f64 = neighbours
                .iter()
                .filter(|n| (p - **n).norm() < NEIGHBOUR_REACH * (centre - **n).norm())
                .map(|n| rise.min(rise_at(mirror(p, *n))))
                .sum();
            let wgt = rise - theirs.min(excess) - (cut - bg);
            if wgt > 0.0 {
                sw += wgt;
                sx += wgt * p.x;
                sy += wgt * p.y;
            }
        }
    }
    (sw > 0.0).then(|| Point2::new(sx / sw, sy / sw))
}

/// The least σ of a chroma centroid where the luminance could not be
/// measured on a frame whose centroids are averaged (a block-coded one,
/// under `luminance_centroid = "auto"`), px. JPEG keeps the chroma on a grid of
/// 2 px (4:2:0) and quantises it, so where the red dominance of a 2-4 px LED
/// peaks within its chroma sample is lost: uniform over 2 px, i.e.
/// 2/√12 ≈ 0.58 px. Measured on the corpus's glow at JPEG 85 beyond 24 m
/// such centroids were off by 0.70 px RMS against 0.08 px for the luminance
/// ones (`docs/vision.md`, "Fitting the luminance spot"); weighted as the
/// latter they pulled the pose.
const BLOCK_CHROMA_SIGMA_PX: f64 = 0.58;

/// The least σ a luminance centroid is given when it is averaged with the
/// chroma one, px: on the corpus glow with no codec the luminance centroid
/// alone is off by 0.050 px RMS against the chroma's 0.026 px
/// (`report::led_centroids`, `docs/vision.md`), more than its noise says.
const LUMA_SIGMA_FLOOR_PX: f64 = 0.05;

/// The second cut of the chroma profile, as a fraction of the blob's height.
const CHROMA_HIGH_CUT_FRACTION: f64 = 0.5;

/// How far the centroids above the two cuts may part before the chroma
/// profile counts as distorted and the luminance centroid is used, px.
const CHROMA_PARTED_PX: f64 = 0.25;

/// Luminance of a pixel (ITU-R BT.601 weights, as JPEG's Y), DN.
#[inline]
fn luma(r: u8, g: u8, b: u8) -> f64 {
    0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b)
}

/// The smallest rise of an LED's luminance over (or fall below) a uniform
/// surrounding for its luminance centroid to be used, DN.
const LUMA_MIN_CONTRAST_DN: f64 = 12.0;

/// How far the luminance spot's fit may move from the luminance centroid,
/// px: the two differ by noise of a few hundredths of a pixel; a fit that
/// wanders farther has found something else (a neighbour, an edge).
const LUMA_FIT_MAX_SHIFT_PX: f64 = 0.5;

/// What [`luma_centroid`] measured.
pub(super) struct LumaCentroid {
    pub(super) centroid_px: Point2<f64>,
    pub(super) sigma_px: f64,
    /// The spot is brighter than its surroundings (not darker).
    pub(super) brighter: bool,
}

/// Step 5b, chroma: the LED's position from its luminance, for a blob whose
/// chroma profile is distorted, where the luminance can be trusted
/// (`docs/vision.md`, "Where the LED is: luminance"). Cameras and
/// codecs keep luminance at full resolution but colour at less (a Bayer
/// mosaic samples red on one photosite in four; JPEG and video codecs
/// subsample chroma 2×2 and quantise it per 16×16 pixels), so the red
/// dominance says *which* blob is an LED while the luminance says best
/// *where* it is. The LED changes the luminance of what it covers by
/// Y_LED − Y_background, of either sign (brighter than grey metal, darker
/// than a blue sky or white paint); that is a clean profile only where the
/// surroundings are uniform. So the luminance is read in a disc around the
/// chroma centroid `chroma_c` of radius r (half the blob's bounding box,
/// plus a pixel), against the ring just outside it (2 px wide): the ring
/// must be of one level (its 10-90 % spread within a quarter of the LED's
/// contrast, which rules out a paint edge or a second structure), the
/// contrast at least `LUMA_MIN_CONTRAST_DN` and 8 σ of the ring, the
/// weights |ΔY| above a cut at a tenth of the contrast (at least 3 σ), over
/// pixels `owned` by this blob; the disc then follows the centroid twice.
/// With `fit_spot` (frames whose centroids are averaged: block-coded ones,
/// under `luminance_centroid = "auto"`) the disc's pixels
/// are then fitted as a Gaussian spot (`spot_fit`), which scatters less
/// under JPEG; not on a demosaiced frame, whose interpolated luminance the
/// fit followed worse than the centroid (`docs/vision.md`, "Fitting the
/// luminance spot"). `None`: keep the chroma centroid.
pub(super) fn luma_centroid(
    border: &mut Vec<i32>,
    img: &BgrView<'_>,
    roi: Rect,
    bbox: Rect,
    chroma_c: Point2<f64>,
    owned: &dyn Fn(i32, i32) -> bool,
    fit_spot: bool,
) -> Option<LumaCentroid> {
    let r = 0.5 * f64::from(bbox.width.max(bbox.height)) + 1.0;
    let ring = r + 2.0;
    // The disc may follow the centroid by up to r: the window holds that too.
    let x0 = (chroma_c.x - ring - r).floor() as i32;
    let y0 = (chroma_c.y - ring - r).floor() as i32;
    let x1 = (chroma_c.x + ring + r).ceil() as i32 + 1;
    let y1 = (chroma_c.y + ring + r).ceil() as i32 + 1;
    if x0 < roi.x || y0 < roi.y || x1 > roi.x + roi.width || y1 > roi.y + roi.height {
        return None;
    }
    let lum = |x: i32, y: i32| {
        let (r, g, b) = img.px(x as usize, y as usize);
        luma(r, g, b)
    };
    let dist = |x: i32, y: i32, c: Point2<f64>| (f64::from(x) - c.x).hypot(f64::from(y) - c.y);
    // The ring's luminance ×4, as integers for its order statistics.
    border.clear();
    for y in y0..y1 {
        for x in x0..x1 {
            let d = dist(x, y, chroma_c);
            if d > r && d <= ring && owned(x, y) {
                border.push((4.0 * lum(x, y)).round() as i32);
            }
        }
    }
    if border.len() < 8 {
        return None;
    }
    border.sort_unstable();
    let n = border.len();
    let q = |f: f64| f64::from(border[((n - 1) as f64 * f).round() as usize]) / 4.0;
    let bg4 = border[n / 2];
    let (bg, spread_10_90) = (f64::from(bg4) / 4.0, q(0.9) - q(0.1));
    let mut dev: Vec<i32> = border.iter().map(|v| (v - bg4).abs()).collect();
    dev.sort_unstable();
    let sigma_bg = (1.4826 * f64::from(dev[dev.len() / 2]) / 4.0).max(0.5);
    // The sign and size of the LED's luminance contrast, from the disc.
    let (mut sum, mut hi, mut lo) = (0.0, f64::NEG_INFINITY, f64::INFINITY);
    for y in y0..y1 {
        for x in x0..x1 {
            if dist(x, y, chroma_c) <= r && owned(x, y) {
                let dy = lum(x, y) - bg;
                sum += dy;
                hi = hi.max(dy);
                lo = lo.min(dy);
            }
        }
    }
    let (sign, contrast, against) = if sum >= 0.0 { (1.0, hi, -lo) } else { (-1.0, -lo, hi) };
    let cut = (CENTROID_CUT_FRACTION * contrast).max(3.0 * sigma_bg);
    // A profile of both signs (a white core brighter, its red halo darker
    // than the surroundings) has no one luminance centroid.
    if !contrast.is_finite()
        || contrast < LUMA_MIN_CONTRAST_DN.max(8.0 * sigma_bg)
        || spread_10_90 > 0.25 * contrast
        || against > cut.max(0.25 * contrast)
    {
        return None;
    }
    let mut c = chroma_c;
    let mut sigma_px = f64::INFINITY;
    for _ in 0..3 {
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        let mut taken: Vec<(i32, i32)> = Vec::new();
        for y in y0..y1 {
            for x in x0..x1 {
                if dist(x, y, c) > r || !owned(x, y) {
                    continue;
                }
                let wgt = sign * (lum(x, y) - bg) - cut;
                if wgt > 0.0 {
                    sw += wgt;
                    sx += wgt * f64::from(x);
                    sy += wgt * f64::from(y);
                    taken.push((x, y));
                }
            }
        }
        if sw <= 0.0 {
            return None;
        }
        let next = Point2::new(sx / sw, sy / sw);
        // σ_c² = σ_bg² Σ (x − x_c)² / (Σ w)², averaged over both axes.
        let r2 = |x: i32, y: i32| (f64::from(x) - next.x).powi(2) + (f64::from(y) - next.y).powi(2);
        let spread: f64 = taken.iter().map(|&(x, y)| r2(x, y) / 2.0).sum();
        sigma_px = (sigma_bg * spread.sqrt() / sw).hypot(SIGMA_FLOOR_PX);
        let moved = (next - c).norm();
        c = next;
        if moved < 0.01 {
            break;
        }
    }
    if fit_spot {
        // The centroid's pixels, refitted as a spot (`spot_fit`): its centre
        // where the fit settles near the centroid, with the fit's own σ.
        let mut samples = Vec::new();
        for y in y0..y1 {
            for x in x0..x1 {
                if dist(x, y, c) <= r && owned(x, y) {
                    samples.push((f64::from(x), f64::from(y), sign * (lum(x, y) - bg)));
                }
            }
        }
        if let Some(fit) = fit_gaussian_spot(&samples, c, contrast, sigma_bg, LUMA_FIT_MAX_SHIFT_PX) {
            c = fit.centre_px;
            sigma_px = fit.centre_sigma_px.hypot(SIGMA_FLOOR_PX);
        }
    }
    ((c - chroma_c).norm() <= r).then_some(LumaCentroid { centroid_px: c, sigma_px, brighter: sign > 0.0 })
}

/// Step 5, the intensity-weighted centroid in a window of the blob's bounding
/// box grown by half its size (at least 2 px): weights are the red channel
/// above the border median, counted only above 3 σ of the border noise.
fn weighted_centroid(
    border: &mut Vec<i32>,
    img: &BgrView<'_>,
    bbox: Rect,
    binary: Point2<f64>,
    area: u32,
) -> Option<Blob> {
    let m = (bbox.width.max(bbox.height) / 2).max(2);
    let win = clip(
        Rect::new(bbox.x - m, bbox.y - m, bbox.width + 2 * m, bbox.height + 2 * m),
        img.width,
        img.height,
    );
    let (x0, y0, x1, y1) =
        (win.x as usize, win.y as usize, (win.x + win.width) as usize, (win.y + win.height) as usize);
    border.clear();
    for x in x0..x1 {
        border.push(i32::from(img.px(x, y0).0));
        border.push(i32::from(img.px(x, y1 - 1).0));
    }
    for y in y0 + 1..y1 - 1 {
        border.push(i32::from(img.px(x0, y).0));
        border.push(i32::from(img.px(x1 - 1, y).0));
    }
    border.sort_unstable();
    let bg = f64::from(*border.get(border.len() / 2)?);
    let mut dev: Vec<i32> = border.iter().map(|v| (f64::from(*v) - bg).abs() as i32).collect();
    dev.sort_unstable();
    let sigma_bg = (1.4826 * f64::from(*dev.get(dev.len() / 2)?)).max(0.5);
    let threshold = 3.0 * sigma_bg;
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    let mut used = 0usize;
    for y in y0..y1 {
        for x in x0..x1 {
            let wgt = f64::from(img.px(x, y).0) - bg;
            if wgt > threshold {
                sw += wgt;
                sx += wgt * x as f64;
                sy += wgt * y as f64;
                used += 1;
            }
        }
    }
    if sw <= 0.0 || used == 0 {
        return None;
    }
    let c = Point2::new(sx / sw, sy / sw);
    // σ_c² = σ_bg² Σ (x − x_c)² / (Σ w)², averaged over both axes.
    let mut spread = 0.0;
    for y in y0..y1 {
        for x in x0..x1 {
            if f64::from(img.px(x, y).0) - bg > threshold {
                spread += ((x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2)) / 2.0;
            }
        }
    }
    let sigma_px = (sigma_bg * spread.sqrt() / sw).hypot(SIGMA_FLOOR_PX);
    Some(Blob {
        centroid_px: c,
        binary_centroid_px: binary,
        sigma_px,
        area_px: area,
        bbox,
        signal: sw,
        source: CentroidSource::Red,
    })
}

/// Clips a rectangle to the image.
#[must_use]
pub fn clip(r: Rect, width: usize, height: usize) -> Rect {
    let (w, h) = (width as i32, height as i32);
    let x0 = r.x.clamp(0, w);
    let y0 = r.y.clamp(0, h);
    let x1 = (r.x + r.width).clamp(0, w);
    let y1 = (r.y + r.height).clamp(0, h);
    Rect::new(x0, y0, (x1 - x0).max(0), (y1 - y0).max(0))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    fn circular_red(h: Option<f64>, s: f64, tol: f64, smin: f64) -> bool {
        h.is_some_and(|h| h.min(360.0 - h) <= tol * 360.0) && s >= smin
    }

    #[test]
    fn hsi_matches_the_paper_and_wraps_around_red() {
        let (h, s, i) = hsi(255, 0, 0);
        assert_eq!((h, s, i), (Some(0.0), 1.0, 1.0));
        // A blue-tinted red lands near 360° (docs/vision-measurements.md).
        let (h, s, _) = hsi(255, 0, 30);
        assert!((h.unwrap() / 360.0 - 0.983).abs() < 0.001 && s == 1.0, "{h:?}");
        let t = RedTest::new(0.1, 0.9, 0.95);
        assert!(t.is_red(255, 0, 30), "wraparound red must pass");
        assert!(t.is_red(200, 20, 60));
        assert!(!t.is_red(255, 40, 40), "S = 0.84 fails");
        assert!(!t.is_red(255, 255, 255) && t.is_core(255, 255, 255));
        assert_eq!(hsi(80, 80, 80).0, None);
    }

    #[test]
    fn fast_test_equals_the_formulas_on_a_colour_sweep() {
        for &(tol, smin) in &[(0.1, 0.9), (0.05, 0.5), (0.3, 0.2)] {
            let t = RedTest::new(tol, smin, 0.95);
            for r in (0..=255).step_by(5) {
                for g in (0..=255).step_by(5) {
                    for b in (0..=255).step_by(5) {
                        let (h, s, _) = hsi(r as u8, g as u8, b as u8);
                        let exact = circular_red(h, s, tol, smin);
                        // Exactly on the boundary, rounding may go either way.
                        let near = h.is_some_and(|h| (h.min(360.0 - h) - tol * 360.0).abs() < 1e-6)
                            || (s - smin).abs() < 1e-9;
                        if !near {
                            assert_eq!(t.is_red(r as u8, g as u8, b as u8), exact, "{r},{g},{b} tol {tol}");
                        }
                    }
                }
            }
        }
    }

    /// Grey background 100 DN; each spot an opaque disk (x, y, radius px,
    /// (r, g, b)) with a 0.5 px blurred edge, plus a white core of `bloom` DN.
    fn render(w: usize, h: usize, spots: &[(f64, f64, f64, [f64; 3], f64)]) -> Vec<u8> {
        let mut img = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let mut c = [100.0, 100.0, 100.0];
                for &(sx, sy, radius, col, bloom) in spots {
                    let r2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                    let a = 1.0 / (1.0 + (1.702 * (r2.sqrt() - radius) / 0.5).exp());
                    let white = bloom / (1.0 + (1.702 * (r2.sqrt() - 0.5 * radius) / 0.5).exp());
                    for k in 0..3 {
                        c[k] = c[k] * (1.0 - a) + col[k] * a + white;
                    }
                }
                let i = 3 * (y * w + x);
                img[i] = c[2].round().clamp(0.0, 255.0) as u8;
                img[i + 1] = c[1].round().clamp(0.0, 255.0) as u8;
                img[i + 2] = c[0].round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }

    #[test]
    fn weighted_centroids_are_sub_pixel_with_blue_tint_and_overexposure() {
        let (w, h) = (120, 80);
        let spots = [
            (20.3, 20.7, 2.0, [255.0, 0.0, 30.0], 0.0), // blue-tinted red (H ≈ 0.98)
            (60.62, 40.18, 5.0, [255.0, 10.0, 20.0], 600.0), // over-exposed: white core, red ring
            (95.45, 60.9, 1.6, [255.0, 10.0, 10.0], 0.0),
        ];
        let img = render(w, h, &spots);
        let mut d = LedDetector::new(&VisionConfig::default()).unwrap();
        let view = BgrView { data: &img, width: w, height: h };
        let blobs = d.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        assert_eq!(blobs.len(), 3, "{blobs:?}");
        for &(sx, sy, ..) in &spots {
            let b = blobs.iter().min_by(|a, b| {
                let da = (a.centroid_px - Point2::new(sx, sy)).norm();
                let db = (b.centroid_px - Point2::new(sx, sy)).norm();
                da.total_cmp(&db)
            });
            let err = (b.unwrap().centroid_px - Point2::new(sx, sy)).norm();
            assert!(err < 0.08, "spot ({sx},{sy}): weighted centroid off by {err} px");
        }
    }

    /// The frame of the test above as a camera at a sixth of its exposure
    /// takes it: every value times 0.15 (the LEDs' red 38 DN, the grey 15),
    /// no noise. The LEDs' red dominance is under the 40 DN contrast floor
    /// that holds on a well-exposed frame, so the floors must shrink with
    /// the frame's range; a dim white glint still is no LED.
    #[test]
    fn an_under_exposed_frame_keeps_its_leds() {
        let (w, h) = (120, 80);
        let spots = [
            (20.3, 20.7, 2.0, [255.0, 0.0, 30.0], 0.0),
            (60.62, 40.18, 5.0, [255.0, 10.0, 20.0], 0.0),
            (95.45, 60.9, 1.6, [255.0, 10.0, 10.0], 0.0),
        ];
        let dim =
            |img: Vec<u8>| -> Vec<u8> { img.iter().map(|&v| (f64::from(v) * 0.15).round() as u8).collect() };
        let img = dim(render(w, h, &spots));
        let mut d = LedDetector::new(&VisionConfig::default()).unwrap();
        let view = BgrView { data: &img, width: w, height: h };
        let blobs = d.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        assert_eq!(blobs.len(), 3, "{blobs:?} ({:?})", d.chroma_stats());
        for &(sx, sy, ..) in &spots {
            let err =
                blobs.iter().map(|b| (b.centroid_px - Point2::new(sx, sy)).norm()).fold(f64::MAX, f64::min);
            assert!(err < 0.15, "spot ({sx},{sy}): centroid off by {err} px");
        }
        let glint = dim(render(80, 60, &[(40.0, 30.0, 6.0, [255.0, 250.0, 235.0], 400.0)]));
        let view = BgrView { data: &glint, width: 80, height: 60 };
        assert!(d.detect(&view, Rect::new(0, 0, 80, 60)).unwrap().is_empty());
    }

    #[test]
    fn white_glint_and_grey_are_not_leds() {
        let (w, h) = (80, 60);
        let img = render(w, h, &[(40.0, 30.0, 6.0, [255.0, 250.0, 235.0], 400.0)]);
        let mut d = LedDetector::new(&VisionConfig::default()).unwrap();
        let view = BgrView { data: &img, width: w, height: h };
        assert!(d.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap().is_empty());
    }

    /// Grey fuselage (110 DN) with white paint (230 DN) on x < `paint_x`, and
    /// Gaussian glows (x, y, σ px) of centre colour `rgb` blended over it.
    fn glows_on_paint(w: usize, h: usize, paint_x: f64, rgb: [f64; 3], spots: &[(f64, f64, f64)]) -> Vec<u8> {
        let coloured: Vec<_> = spots.iter().map(|&(x, y, sigma)| (x, y, sigma, rgb)).collect();
        coloured_glows_on_paint(w, h, paint_x, &coloured)
    }

    /// [`glows_on_paint`] with a centre colour per glow (x, y, σ px, RGB).
    pub(in crate::vision) fn coloured_glows_on_paint(
        w: usize,
        h: usize,
        paint_x: f64,
        spots: &[(f64, f64, f64, [f64; 3])],
    ) -> Vec<u8> {
        let mut img = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                // The paint's edge is anti-aliased over one pixel.
                let a_paint = (paint_x - x as f64 + 0.5).clamp(0.0, 1.0);
                let mut c = [110.0 + 120.0 * a_paint; 3];
                for &(sx, sy, sigma, rgb) in spots {
                    let r2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                    let a = (-r2 / (2.0 * sigma * sigma)).exp();
                    for k in 0..3 {
                        c[k] = c[k] * (1.0 - a) + rgb[k] * a;
                    }
                }
                let i = 3 * (y * w + x);
                img[i] = c[2].round() as u8;
                img[i + 1] = c[1].round() as u8;
                img[i + 2] = c[0].round() as u8;
            }
        }
        img
    }

    /// Each blob says how its centroid was placed: from the red dominance
    /// on a clean frame, never from it alone unchecked on a JPEG frame
    /// (averaged with the luminance, or trusted less), from the red channel
    /// in HSI mode.
    #[test]
    fn blobs_say_how_their_centroids_were_placed() {
        let (w, h) = (160, 60);
        let spots = [(30.3, 30.7, 1.5), (80.6, 28.2, 2.0), (125.4, 31.1, 1.8)];
        let img = glows_on_paint(w, h, -10.0, [255.0, 100.0, 110.0], &spots);
        let whole = Rect::new(0, 0, w as i32, h as i32);
        let mut chroma = LedDetector::new(&VisionConfig::default()).unwrap();
        let clean = chroma.detect(&BgrView { data: &img, width: w, height: h }, whole).unwrap();
        assert_eq!(clean.len(), spots.len(), "{clean:?}");
        assert!(clean.iter().all(|b| b.source == CentroidSource::Chroma), "{clean:?}");

        let mat = Mat::new_rows_cols_with_data(h as i32, 3 * w as i32, &img[..]).unwrap();
        let mat = mat.reshape(3, h as i32).unwrap();
        let mut jpeg = core::Vector::<u8>::new();
        let params = core::Vector::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, 85]);
        assert!(opencv::imgcodecs::imencode(".jpg", &mat, &mut jpeg, &params).unwrap());
        let decoded = opencv::imgcodecs::imdecode(&jpeg, opencv::imgcodecs::IMREAD_COLOR).unwrap();
        let bytes = decoded.data_bytes().unwrap().to_vec();
        chroma.set_block_coded(true);
        let coded = chroma.detect(&BgrView { data: &bytes, width: w, height: h }, whole).unwrap();
        assert_eq!(coded.len(), spots.len(), "{coded:?}");
        assert!(coded.iter().any(|b| b.source == CentroidSource::Averaged), "{coded:?}");
        assert!(
            coded
                .iter()
                .all(|b| matches!(b.source, CentroidSource::Averaged | CentroidSource::ChromaDistrusted)),
            "{coded:?}"
        );

        let saturated = glows_on_paint(w, h, -10.0, [255.0, 10.0, 20.0], &spots);
        let hsi_cfg = VisionConfig { detector: DetectorMode::Hsi, ..VisionConfig::default() };
        let mut hsi = LedDetector::new(&hsi_cfg).unwrap();
        let red = hsi.detect(&BgrView { data: &saturated, width: w, height: h }, whole).unwrap();
        assert!(!red.is_empty() && red.iter().all(|b| b.source == CentroidSource::Red), "{red:?}");
    }

    /// Two glows whose halos meet between them, as the constellation's
    /// closest pair does at 31 m: each centroid stays where its glow is
    /// instead of being pulled towards the other (the halos' sum between
    /// them is above the centroid's cut where neither halo alone is).
    /// Measured here with the deblending: mean pull +0.009 px, worst 0.047 px
    /// over the 32 centroids.
    #[test]
    fn close_pairs_of_leds_do_not_pull_each_other() {
        let (w, h) = (60, 40);
        let whole = Rect::new(0, 0, w as i32, h as i32);
        let mut detector = LedDetector::new(&VisionConfig::default()).unwrap();
        let (mut pull, mut worst, mut n) = (0.0, 0.0f64, 0);
        for gap_px in [6.5, 7.0, 8.0, 9.0] {
            detector.set_led_spacing_px(Some(gap_px));
            for phase in [0.0, 0.25, 0.5, 0.75] {
                let a = (25.0 + phase, 20.3 + 0.5 * phase);
                let b = (a.0 + gap_px, a.1 - 0.2);
                let img =
                    glows_on_paint(w, h, -10.0, [255.0, 100.0, 110.0], &[(a.0, a.1, 1.6), (b.0, b.1, 1.6)]);
                let blobs = detector.detect(&BgrView { data: &img, width: w, height: h }, whole).unwrap();
                assert_eq!(blobs.len(), 2, "gap {gap_px} px: {blobs:?}");
                for (own, other) in [(a, b), (b, a)] {
                    let c = blobs
                        .iter()
                        .map(|bl| bl.centroid_px)
                        .min_by(|p, q| {
                            let d = |r: &Point2<f64>| (r - Point2::new(own.0, own.1)).norm();
                            d(p).total_cmp(&d(q))
                        })
                        .unwrap();
                    // The error along the line towards the other LED.
                    let axis = (Point2::new(other.0, other.1) - Point2::new(own.0, own.1)).normalize();
                    let e = (c - Point2::new(own.0, own.1)).dot(&axis);
                    pull += e;
                    worst = worst.max(e.abs());
                    n += 1;
                }
            }
        }
        let mean_pull = pull / f64::from(n);
        // Without the deblending: mean pull +0.024 px, worst 0.077 px.
        assert!(mean_pull.abs() < 0.015 && worst < 0.06, "mean pull {mean_pull:+.4} px, worst {worst:.4} px");
    }

    /// An LED on the fuselage's edge, its centroid window half over the
    /// fuselage (d ≈ −40) and half over reddish terrain (d = +28, below the
    /// pixel threshold), with sensor noise: the window's border spreads over
    /// the step between the two, three of that spread lay above the LED's
    /// peak, and the LED was dropped (no blob at all). It is found, from the
    /// part of it above the terrain, and trusted less than an LED on one
    /// background: measured 0.66-0.86 px off towards the terrain with σ
    /// 0.51-0.97 px, where an LED on one background gets σ ≈ 0.03 px.
    #[test]
    fn an_led_whose_surroundings_are_two_backgrounds_is_found() {
        let (w, h) = (80, 40);
        let edge_x = 40.0;
        let whole = Rect::new(0, 0, w as i32, h as i32);
        let mut detector = LedDetector::new(&VisionConfig::default()).unwrap();
        let mut state = 0x2545_f491_u64;
        let mut noise = move || {
            // Sum of four uniforms: roughly Gaussian, σ ≈ 3 DN.
            let mut acc = 0.0;
            for _ in 0..4 {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                acc += (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
            acc * 3.0 * 3.0_f64.sqrt()
        };
        for (k, &(lx, ly)) in [(39.6, 20.4), (40.0, 19.6), (40.5, 20.0)].iter().enumerate() {
            let mut img = vec![0u8; 3 * w * h];
            for y in 0..h {
                for x in 0..w {
                    // Fuselage (R 150, G 150, B 190) left of the edge, terrain
                    // (R 160, G 132, B 120) right of it, blended over a pixel.
                    let a_t = (x as f64 + 0.5 - edge_x).clamp(0.0, 1.0);
                    let mut c = [150.0 + 10.0 * a_t, 150.0 - 18.0 * a_t, 190.0 - 70.0 * a_t];
                    let r2 = (x as f64 - lx).powi(2) + (y as f64 - ly).powi(2);
                    let a = (-r2 / (2.0 * 1.6f64.powi(2))).exp();
                    for (ch, led) in c.iter_mut().zip([255.0, 150.0, 175.0]) {
                        *ch = (*ch * (1.0 - a) + led * a + noise()).clamp(0.0, 255.0);
                    }
                    let i = 3 * (y * w + x);
                    img[i] = c[2].round() as u8;
                    img[i + 1] = c[1].round() as u8;
                    img[i + 2] = c[0].round() as u8;
                }
            }
            let blobs = detector.detect(&BgrView { data: &img, width: w, height: h }, whole).unwrap();
            let e = nearest_error(&blobs, (lx, ly));
            assert!(e < 1.0, "LED {k} at ({lx}, {ly}): nearest blob {e:.3} px off: {blobs:?}");
        }
    }

    fn nearest_error(blobs: &[Blob], p: (f64, f64)) -> f64 {
        blobs.iter().map(|b| (b.centroid_px - Point2::new(p.0, p.1)).norm()).fold(f64::INFINITY, f64::min)
    }

    /// Desaturated glows (S ≈ 0.6, which the paper's S ≥ 0.9 rejects) at
    /// sub-pixel positions, some straddling the edge of white paint: the
    /// chroma centroids stay within 0.05 px; the HSI mode's red-weighted
    /// centroid, given glows saturated enough for it, is pulled towards the
    /// paint.
    #[test]
    fn chroma_centroids_are_unbiased_on_glows_and_on_white_paint() {
        let (w, h) = (160, 60);
        let spots = [
            (20.3, 20.7, 1.2),
            (45.62, 30.18, 2.5),
            (79.8, 20.4, 1.5),
            (80.35, 42.6, 2.5),
            (120.5, 30.5, 3.5),
        ];
        // Paint up to x = 80: the 3rd and 4th glows sit on its edge.
        let img = glows_on_paint(w, h, 80.0, [255.0, 100.0, 110.0], &spots);
        let view = BgrView { data: &img, width: w, height: h };
        let whole = Rect::new(0, 0, w as i32, h as i32);
        let mut chroma = LedDetector::new(&VisionConfig::default()).unwrap();
        let blobs = chroma.detect(&view, whole).unwrap();
        assert_eq!(blobs.len(), spots.len(), "{blobs:?}");
        for &(sx, sy, _) in &spots {
            let e = nearest_error(&blobs, (sx, sy));
            assert!(e < 0.05, "chroma: glow at ({sx},{sy}) off by {e} px");
        }
        let hsi_cfg = VisionConfig { detector: DetectorMode::Hsi, ..VisionConfig::default() };
        let mut hsi = LedDetector::new(&hsi_cfg).unwrap();
        assert!(hsi.detect(&view, whole).unwrap().is_empty(), "S 0.6 glows are below the paper's S 0.9");
        // Saturated glows for the HSI test: it finds them, but the one on the
        // paint's edge is biased towards the paint.
        let img = glows_on_paint(w, h, 80.0, [255.0, 10.0, 20.0], &spots);
        let view = BgrView { data: &img, width: w, height: h };
        let hsi_blobs = hsi.detect(&view, whole).unwrap();
        let chroma_blobs = chroma.detect(&view, whole).unwrap();
        let on_edge = (80.35, 42.6);
        let (e_hsi, e_chroma) = (nearest_error(&hsi_blobs, on_edge), nearest_error(&chroma_blobs, on_edge));
        assert!(e_chroma < 0.05, "chroma on the paint's edge: {e_chroma} px");
        assert!(e_hsi > 0.2, "HSI on the paint's edge: {e_hsi} px (expected the paint's pull)");
    }

    /// Two glows whose halos join into one component (5.5 px apart, σ 1.6
    /// px: the mask's threshold lies below their saddle) come out as two
    /// LEDs with their own centroids once the LED spacing is known; a blob
    /// with a white core in a red ring stays one LED.
    #[test]
    fn chroma_splits_two_joined_leds_but_not_a_ring_around_a_white_core() {
        let (w, h) = (80, 60);
        let spots = [(30.3, 30.2, 1.6), (35.8, 30.6, 1.6)];
        let img = glows_on_paint(w, h, -10.0, [255.0, 60.0, 60.0], &spots);
        let view = BgrView { data: &img, width: w, height: h };
        let whole = Rect::new(0, 0, w as i32, h as i32);
        let mut d = LedDetector::new(&VisionConfig::default()).unwrap();
        assert_eq!(d.detect(&view, whole).unwrap().len(), 1, "without a spacing the halos are one blob");
        d.set_led_spacing_px(Some(6.0));
        let blobs = d.detect(&view, whole).unwrap();
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        for &(sx, sy, _) in &spots {
            let e = nearest_error(&blobs, (sx, sy));
            assert!(e < 0.25, "joined glow at ({sx},{sy}) off by {e} px");
        }
        // Blooming: a 5 px red ring around a white core, spacing 12 px.
        let img = render(w, h, &[(40.4, 30.3, 5.0, [255.0, 10.0, 20.0], 600.0)]);
        let view = BgrView { data: &img, width: w, height: h };
        d.set_led_spacing_px(Some(12.0));
        let blobs = d.detect(&view, whole).unwrap();
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        assert!(nearest_error(&blobs, (40.4, 30.3)) < 0.1, "{blobs:?}");
    }

    /// A reddish textured background whose red dominance is above the
    /// threshold everywhere does not flood the mask (the top-hat removes it),
    /// and the LED on it is still found, to a tenth of a pixel.
    #[test]
    fn chroma_threshold_adapts_to_a_reddish_textured_background() {
        let (w, h) = (120, 90);
        let mut img = vec![0u8; w * h * 3];
        let mut state = 12345u32;
        for i in 0..w * h {
            // Brown soil: R 135, G 100, B 70, ±15 DN of texture per channel.
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let t = f64::from(state >> 24) / 255.0 * 30.0 - 15.0;
            img[3 * i] = (70.0 + t) as u8;
            img[3 * i + 1] = (100.0 + t) as u8;
            img[3 * i + 2] = (135.0 + 0.5 * t) as u8;
        }
        let led = (60.4, 45.3);
        for y in 0..h {
            for x in 0..w {
                let r2 = (x as f64 - led.0).powi(2) + (y as f64 - led.1).powi(2);
                let a = (-r2 / (2.0 * 1.8f64.powi(2))).exp();
                let i = 3 * (y * w + x);
                for (k, v) in [110.0, 100.0, 255.0].iter().enumerate() {
                    img[i + k] = (f64::from(img[i + k]) * (1.0 - a) + v * a).round() as u8;
                }
            }
        }
        let mut d = LedDetector::new(&VisionConfig::default()).unwrap();
        let view = BgrView { data: &img, width: w, height: h };
        let blobs = d.detect(&view, Rect::new(0, 0, w as i32, h as i32)).unwrap();
        let stats = d.chroma_stats();
        // The soil itself is above the pixel threshold: a plain d test would
        // take the whole frame; the top-hat leaves only the LED.
        assert!(stats.median_dn > stats.threshold_dn, "{stats:?}");
        let taken = opencv::core::count_non_zero(d.closed_mask()).unwrap();
        assert!(taken < 60, "{taken} pixels taken with {stats:?}");
        assert_eq!(blobs.len(), 1, "{blobs:?} with {stats:?}");
        assert!(nearest_error(&blobs, led) < 0.1, "{blobs:?}");
    }
}
