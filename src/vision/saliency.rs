//! Itti-Koch-Niebur saliency (Itti, Koch & Niebur, TPAMI 20(11), 1998), as
//! Duan & Zhang 2015 (VI-C, Fig. 7) use it to find the region of interest
//! before the colour segmentation.
//!
//! Scales. Itti's dyadic Gaussian pyramid has levels σ = 0..8 (1:1 to 1:256),
//! and the centre-surround pairs only ever use centres c ∈ {2, 3, 4} and
//! surrounds s = c + δ, δ ∈ {3, 4}, so levels 0 and 1 never enter a feature
//! map, and Itti computes the saliency map itself at level 4 (1:16). The
//! 8-bit frame is therefore reduced to level 1 by the mean of each 2x2 block
//! and to level 2 by a 5x5 Gaussian `pyrDown` (both OpenCV), and the
//! channels are computed there; levels 3-8 follow by `pyrDown` on the float
//! maps. Two departures from the paper, both only in how sharply one-pixel
//! detail enters level 2: the colour normalisation comes after the first two
//! reductions instead of before them, and the first reduction is a box, not
//! the Gaussian. The box costs half as much on a 700x540 frame, and with it
//! every row of the vision scorecard came out the same (`docs/vision.md`,
//! "The saliency's first reduction").
//!
//! Channels at each level, from r, g, b in [0, 1]:
//! - intensity I = (r + g + b)/3;
//! - hue normalised by I where I > max(I)/10 (else 0), then the broad colours
//!   R = r − (g+b)/2, G = g − (r+b)/2, B = b − (r+g)/2, Y = (r+g)/2 − |r−g|/2 − b,
//!   negatives clamped to 0, and the opponent pairs RG = R − G, BY = B − Y;
//! - orientation O(θ), θ ∈ {0°, 45°, 90°, 135°}: the even (cosine) Gabor
//!   filter of I, envelope σ = 1.2 px, wavelength 4 px, on 7x7 taps. The
//!   isotropic envelope makes each of these separable (0°, 90° directly; 45°
//!   and 135° as cos·cos ∓ sin·sin), so they cost 8 one-dimensional passes
//!   (OpenCV's `sepFilter2D`).
//!
//! Feature maps (42): I(c,s) = |I(c) ⊖ I(s)|, RG(c,s) = |RG(c) ⊖ (−RG(s))|,
//! BY(c,s) = |BY(c) ⊖ (−BY(s))| (Itti's double-opponent form, eq. 2-3 of the
//! 1998 paper, with ⊖ the bilinear interpolation of s to c's size and a
//! pointwise difference), O(c,s,θ) = |O(c,θ) ⊖ O(s,θ)|. Each is reduced to
//! level 4 by the area mean and normalised there by N(.) ([`normalize`]), so
//! N's neighbourhood is the same size for every map. Conspicuity maps:
//! Ī = Σ N(I(c,s)), C̄ = Σ [N(RG(c,s)) + N(BY(c,s))], Ō = Σ_θ N(Σ N(O(c,s,θ))),
//! and the saliency map S = (N(Ī) + N(C̄) + N(Ō))/3 at level 4.
//!
//! Speed (the budget is 1.5 ms per 700x540 frame on one core; the `saliency`
//! case of `cargo bench --bench vision` measures it). The steps
//! are fused so that every level-2 map is read a small number of times: the
//! interpolation, difference and area mean of a feature map are one pass
//! over the centre's rows ([`centre_surround`]); N(.) only measures its gain
//! (1 − m̄)²/max ([`normalization_gain`]), which is applied while the map is
//! added into its conspicuity map. All image buffers are allocated on the
//! first frame (and again only if the frame size changes), none per frame.
//! `tests` check the result against the plain step-by-step computation.
//! `cargo bench --bench vision` prints the median on the machine at hand;
//! the fused form took about 60 % of the step-by-step one's time, and of what
//! remains the two 8-bit reductions to level 2 and the Gabor filters are the
//! largest parts.
//!
//! Region of interest. Winner-take-all without the neuron dynamics (which
//! only matter for scan paths): the winner is the maximum of S; the region is
//! the 8-connected set of cells of S at or above `roi_threshold` of the
//! maximum that contains the winner (the paper's threshold segmentation of the
//! saliency map), as a box in frame pixels grown by `roi_margin_px`. A flat
//! map (no cell above 1e-6, or the winner not above the map's mean by a
//! factor of 2) has no region, and the caller uses the whole frame.

use opencv::core::{self, Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::{CvContext, VisionError};

#[cfg(test)]
mod reference;

/// A single-channel float image, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    #[must_use]
    pub fn zeros(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0.0; width * height] }
    }

    #[inline]
    #[must_use]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Largest value (0 for an empty plane).
    #[must_use]
    pub fn max(&self) -> f32 {
        lane_max(&self.data)
    }

    /// Resizes in place to `width` x `height`, all zeros, keeping the allocation.
    fn reset(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.resize(width * height, 0.0);
    }
}

/// The larger of a and b, as one `maxps` (the maps hold no NaN: they are
/// sums and differences of finite pixel values).
#[inline]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// max(0, values), in eight independent lanes so that it vectorises.
fn lane_max(v: &[f32]) -> f32 {
    let (chunks, rest) = v.as_chunks::<8>();
    let mut m = [0.0f32; 8];
    for c in chunks {
        for k in 0..8 {
            m[k] = fmax(m[k], c[k]);
        }
    }
    rest.iter().chain(&m).copied().fold(0.0, fmax)
}

/// Σ values in f64, in eight lanes (vectorises; the order differs from a
/// plain left-to-right sum only by rounding).
fn lane_sum(v: &[f32]) -> f64 {
    let (chunks, rest) = v.as_chunks::<8>();
    let mut s = [0.0f64; 8];
    for c in chunks {
        for k in 0..8 {
            s[k] += f64::from(c[k]);
        }
    }
    rest.iter().map(|&x| f64::from(x)).sum::<f64>() + s.iter().sum::<f64>()
}

/// acc += gain · map.
fn add_scaled(acc: &mut [f32], gain: f32, map: &[f32]) {
    for (a, m) in acc.iter_mut().zip(map) {
        *a += gain * m;
    }
}

/// The fraction of the global maximum a local maximum must exceed to count
/// in N(.)'s mean: smaller bumps are noise, not competing peaks.
pub const LOCAL_MAX_FLOOR: f32 = 0.05;

/// Itti's normalisation operator N(.), in place:
/// 1. scale the map to the fixed range [0, 1] (divide by its maximum; a map
///    whose maximum is not above 1e-12 becomes 0);
/// 2. find the local maxima: a cell is one if its value is greater than or
///    equal to each of its 8 neighbours, strictly greater than the neighbours
///    before it in raster order (left, up-left, up, up-right; so a plateau
///    counts once), and above [`LOCAL_MAX_FLOOR`]; cells outside the map do
///    not count as neighbours;
/// 3. m̄ = the mean of the local maxima other than the global maximum (one
///    instance of it), 0 if there are none;
/// 4. multiply the map by (1 − m̄)².
///
/// One strong peak is kept at full height; many similar peaks give m̄ ≈ 1
/// and suppress the map.
pub fn normalize(map: &mut Plane) {
    let gain = normalization_gain(map, &mut NormScratch::default());
    map.data.iter_mut().for_each(|v| *v *= gain);
}

/// Reusable buffers of [`normalization_gain`].
#[derive(Default)]
struct NormScratch {
    /// The map inside a border of −∞, so every cell has 8 neighbours.
    padded: Vec<f32>,
    /// Each cell's value if it is a local maximum, else 0.
    peaks: Vec<f32>,
}

/// The factor (1 − m̄)²/max by which [`normalize`] multiplies `map`: steps
/// 1-3 of N(.) on the unscaled map (the local maxima do not change under
/// scaling; the floor becomes [`LOCAL_MAX_FLOOR`]·max, and the first cell in
/// raster order that holds the maximum is always a local maximum, so
/// leaving out one instance of it is subtracting max once).
fn normalization_gain(map: &Plane, s: &mut NormScratch) -> f32 {
    let max = map.max();
    if max <= 1e-12 {
        return 0.0;
    }
    let (w, h) = (map.width, map.height);
    let pw = w + 2;
    s.padded.clear();
    s.padded.resize(pw * (h + 2), f32::NEG_INFINITY);
    for (dst, src) in s.padded.chunks_exact_mut(pw).skip(1).zip(map.data.chunks_exact(w)) {
        dst[1..=w].copy_from_slice(src);
    }
    s.peaks.clear();
    s.peaks.resize(w * h, 0.0);
    let floor = LOCAL_MAX_FLOOR * max;
    for (y, out) in s.peaks.chunks_exact_mut(w).enumerate() {
        let (up, row, down) =
            (&s.padded[y * pw..][..pw], &s.padded[(y + 1) * pw..][..pw], &s.padded[(y + 2) * pw..][..pw]);
        let (u0, u1, u2) = (&up[..w], &up[1..=w], &up[2..w + 2]);
        let (l, v, r) = (&row[..w], &row[1..=w], &row[2..w + 2]);
        let (d0, d1, d2) = (&down[..w], &down[1..=w], &down[2..w + 2]);
        for x in 0..w {
            // Strictly above the neighbours before it in raster order, at least
            // the neighbours after it.
            let before = fmax(fmax(l[x], u0[x]), fmax(u1[x], u2[x]));
            let after = fmax(fmax(r[x], d0[x]), fmax(d1[x], d2[x]));
            let c = v[x];
            out[x] = if c > floor && c > before && c >= after { c } else { 0.0 };
        }
    }
    let count = s.peaks.iter().map(|&p| u32::from(p > 0.0)).sum::<u32>();
    let m_bar = if count > 1 {
        ((lane_sum(&s.peaks) - f64::from(max)) / ((count - 1) as f64 * f64::from(max))) as f32
    } else {
        0.0
    };
    (1.0 - m_bar) * (1.0 - m_bar) / max
}

/// Even Gabor kernels as 1-D factors: envelope e(x), e(x)cos(kx) for 0° and
/// 90°, and e(x)cos(ax), e(x)sin(ax), a = k/√2, for the diagonals.
struct GaborTaps {
    env: [f32; 7],
    env_cos: [f32; 7],
    diag_cos: [f32; 7],
    diag_sin: [f32; 7],
}

impl GaborTaps {
    fn new(sigma: f32, lambda: f32) -> Self {
        let k = 2.0 * std::f32::consts::PI / lambda;
        let a = k / std::f32::consts::SQRT_2;
        let f = |g: &dyn Fn(f32) -> f32| -> [f32; 7] {
            std::array::from_fn(|i| {
                let x = i as f32 - 3.0;
                (-x * x / (2.0 * sigma * sigma)).exp() * g(x)
            })
        };
        let mut env_cos = f(&|x| (k * x).cos());
        // Zero DC response: a flat area gives no orientation energy.
        let mean = env_cos.iter().sum::<f32>() / 7.0;
        let env = f(&|_| 1.0);
        let esum: f32 = env.iter().sum();
        for (c, e) in env_cos.iter_mut().zip(&env) {
            *c -= mean * 7.0 * e / esum;
        }
        Self { env, env_cos, diag_cos: f(&|x| (a * x).cos()), diag_sin: f(&|x| (a * x).sin()) }
    }

    /// The (row, column) kernel pairs of O(0°), O(90°), cos·cos and sin·sin.
    fn pairs(&self) -> [(&[f32; 7], &[f32; 7]); 4] {
        [
            (&self.env_cos, &self.env),
            (&self.env, &self.env_cos),
            (&self.diag_cos, &self.diag_cos),
            (&self.diag_sin, &self.diag_sin),
        ]
    }
}

/// Centre levels and surround offsets (Itti 1998: c ∈ {2,3,4}, δ ∈ {3,4}).
const CENTRES: [usize; 3] = [2, 3, 4];
const DELTAS: [usize; 2] = [3, 4];
/// Pyramid levels kept: 2..=8, index = level − 2.
const LEVELS: usize = 7;
/// Channel maps per level: I, RG, BY, O(0°), O(45°), O(90°), O(135°).
const CHANNELS: usize = 7;
/// The sign each channel's surround enters its centre-surround difference
/// with: the double-opponent RG and BY compare the centre with the surround's
/// opposite (Itti 1998, eq. 2-3).
const SURROUND_SIGN: [f32; CHANNELS] = [1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0];

/// Reusable buffers of [`centre_surround`].
#[derive(Default)]
struct CsScratch {
    /// Per centre column: the surround's two columns and the weight of the second.
    x_taps: Vec<(usize, usize, f32)>,
    /// The surround's rows, interpolated to the centre's width and signed.
    rows: Vec<f32>,
    /// Σ |centre − surround| over the current group of centre rows.
    acc: Vec<f32>,
}

/// The level-4 map of |centre ⊖ (sign · surround)| into `out`: the surround
/// interpolated bilinearly to the centre's size (pixel centres aligned as in
/// OpenCV's `resize`), the absolute difference, and the area mean over
/// f x f centre cells (f = 4 for c = 2, 2 for c = 3, 1 for c = 4), fused into
/// one pass over the centre's rows: the surround's few rows are first
/// interpolated horizontally, then each centre row blends two of them,
/// differences and adds into a row accumulator that is reduced by f every f
/// rows.
#[allow(clippy::too_many_arguments)]
fn centre_surround(
    centre: &[f32],
    (cw, ch): (usize, usize),
    surround: &[f32],
    (sw, sh): (usize, usize),
    sign: f32,
    f: usize,
    s: &mut CsScratch,
    out: &mut Plane,
) {
    let sx = sw as f32 / cw as f32;
    s.x_taps.clear();
    s.x_taps.extend((0..cw).map(|x| {
        let fx = ((x as f32 + 0.5) * sx - 0.5).clamp(0.0, (sw - 1) as f32);
        let x0 = fx as usize;
        (x0, (x0 + 1).min(sw - 1), fx - x0 as f32)
    }));
    s.rows.clear();
    s.rows.resize(sh * cw, 0.0);
    for (dst, src) in s.rows.chunks_exact_mut(cw).zip(surround.chunks_exact(sw)) {
        for (d, &(x0, x1, wx)) in dst.iter_mut().zip(&s.x_taps) {
            *d = sign * (src[x0] + wx * (src[x1] - src[x0]));
        }
    }
    let (ow, oh) = (cw.div_ceil(f), ch.div_ceil(f));
    out.reset(ow, oh);
    s.acc.clear();
    s.acc.resize(cw, 0.0);
    let sy = sh as f32 / ch as f32;
    for (y, crow) in centre.chunks_exact(cw).enumerate() {
        let fy = ((y as f32 + 0.5) * sy - 0.5).clamp(0.0, (sh - 1) as f32);
        let y0 = fy as usize;
        let y1 = (y0 + 1).min(sh - 1);
        let wy = fy - y0 as f32;
        let (r0, r1) = (&s.rows[y0 * cw..][..cw], &s.rows[y1 * cw..][..cw]);
        for (((a, &c), &p), &q) in s.acc.iter_mut().zip(crow).zip(r0).zip(r1) {
            *a += (c - (p + wy * (q - p))).abs();
        }
        if (y + 1) % f == 0 || y + 1 == ch {
            // The mean over the group's rows and f columns (fewer at the
            // right and bottom edges of an odd-sized level).
            let n_rows = y % f + 1;
            let inv_full = 1.0 / (f * n_rows) as f32;
            let orow = &mut out.data[(y / f) * ow..][..ow];
            if f == 1 {
                for (o, a) in orow.iter_mut().zip(&s.acc) {
                    *o = a * inv_full;
                }
            } else {
                for (o, cells) in orow.iter_mut().zip(s.acc.chunks(f)) {
                    let sum = cells.iter().sum::<f32>();
                    *o = if cells.len() == f { sum * inv_full } else { sum / (cells.len() * n_rows) as f32 };
                }
            }
            s.acc.fill(0.0);
        }
    }
}

/// OpenCV's `pyrDown` from one float map into the next level's buffer.
fn cv_pyr_down(src: &[f32], (w, h): (usize, usize), dst: &mut [f32], (dw, dh): (usize, usize)) -> CvResult {
    const STAGE: &str = "saliency: pyramid";
    let s = Mat::new_rows_cols_with_data(h as i32, w as i32, src).stage(STAGE)?;
    let mut d = Mat::new_rows_cols_with_data_mut(dh as i32, dw as i32, dst).stage(STAGE)?;
    let before = d.data();
    imgproc::pyr_down(&s, &mut d, Size::new(dw as i32, dh as i32), core::BORDER_DEFAULT).stage(STAGE)?;
    kept_buffer(before, &d, STAGE)
}

/// OpenCV writes into a caller's buffer only if the output header already
/// has the right size and type; otherwise it allocates silently, and the
/// result would be lost. This turns that into an error.
fn kept_buffer(before: *const u8, d: &impl MatTraitConst, stage: &'static str) -> CvResult {
    if std::ptr::eq(before, d.data()) {
        Ok(())
    } else {
        Err(VisionError::OpenCv {
            stage,
            source: opencv::Error::new(core::StsInternal, "output was reallocated".to_string()),
        })
    }
}

type CvResult = Result<(), VisionError>;

/// Everything [`Saliency::compute`] works in, sized for one frame size.
struct Buffers {
    frame: (i32, i32),
    half: Mat,
    quarter: Mat,
    /// Level sizes, index = level − 2.
    dims: [(usize, usize); LEVELS],
    /// maps[channel][level − 2], see [`CHANNELS`].
    maps: Vec<Vec<Vec<f32>>>,
    /// The Gabor kernels as OpenCV Mats, in [`GaborTaps::pairs`] order.
    kernels: Vec<(Mat, Mat)>,
    cs: CsScratch,
    norm: NormScratch,
    /// The current feature map, level 4.
    feature: Plane,
    /// Ī, C̄, Ō and the per-angle sums Σ N(O(c,s,θ)), level 4.
    i_bar: Plane,
    c_bar: Plane,
    o_bar: Plane,
    o_theta: [Plane; 4],
    seen: Vec<bool>,
    stack: Vec<(usize, usize)>,
}

impl Buffers {
    fn new(frame: (i32, i32), gabor: &GaborTaps) -> Result<Self, VisionError> {
        let mut dims = [((frame.0 as usize).div_ceil(4), (frame.1 as usize).div_ceil(4)); LEVELS];
        for l in 1..LEVELS {
            dims[l] = (dims[l - 1].0.div_ceil(2), dims[l - 1].1.div_ceil(2));
        }
        let maps = (0..CHANNELS).map(|_| dims.iter().map(|&(w, h)| vec![0.0; w * h]).collect()).collect();
        let kernel = |k: &[f32; 7]| -> Result<Mat, VisionError> {
            Mat::from_slice(k).and_then(|m| m.try_clone()).stage("saliency: gabor")
        };
        let kernels =
            gabor.pairs().iter().map(|(kx, ky)| Ok((kernel(kx)?, kernel(ky)?))).collect::<Result<_, _>>()?;
        let (w4, h4) = dims[2];
        Ok(Self {
            frame,
            half: Mat::default(),
            quarter: Mat::default(),
            dims,
            maps,
            kernels,
            cs: CsScratch::default(),
            norm: NormScratch::default(),
            feature: Plane::zeros(w4, h4),
            i_bar: Plane::zeros(w4, h4),
            c_bar: Plane::zeros(w4, h4),
            o_bar: Plane::zeros(w4, h4),
            o_theta: std::array::from_fn(|_| Plane::zeros(w4, h4)),
            seen: vec![false; w4 * h4],
            stack: Vec::with_capacity(w4 * h4),
        })
    }
}

/// The saliency map and its region of interest.
#[derive(Debug, Clone, Default)]
pub struct SaliencyResult {
    /// S at level 4 (1:16), values ≥ 0.
    pub map: Plane,
    /// The salient region in frame pixels, `None` for a flat map.
    pub roi: Option<Rect>,
    /// The winner's cell, level-4 coordinates.
    pub winner: Option<(usize, usize)>,
}

/// The saliency stage, with its buffers.
pub struct Saliency {
    roi_threshold: f32,
    roi_margin_px: i32,
    gabor: GaborTaps,
    buf: Option<Buffers>,
}

impl Saliency {
    #[must_use]
    pub fn new(roi_threshold: f64, roi_margin_px: u32) -> Self {
        Self {
            roi_threshold: roi_threshold as f32,
            roi_margin_px: roi_margin_px as i32,
            gabor: GaborTaps::new(1.2, 4.0),
            buf: None,
        }
    }

    /// Computes S for a BGR8 frame (`bgr` a `CV_8UC3` Mat) and picks the ROI.
    pub fn compute(
        &mut self,
        bgr: &(impl MatTraitConst + core::ToInputArray),
    ) -> Result<SaliencyResult, VisionError> {
        let (fw, fh) = (bgr.cols(), bgr.rows());
        if fw < 64 || fh < 64 {
            return Ok(SaliencyResult::default());
        }
        if self.buf.as_ref().is_none_or(|b| b.frame != (fw, fh)) {
            self.buf = Some(Buffers::new((fw, fh), &self.gabor)?);
        }
        let Some(b) = self.buf.as_mut() else { return Ok(SaliencyResult::default()) };
        let map = b.saliency_map(bgr)?;
        let (roi, winner) = self.region(&map, fw, fh);
        Ok(SaliencyResult { map, roi, winner })
    }
}

/// Level 1 from the 8-bit frame: the mean of each 2x2 block (OpenCV's
/// `resize` with `INTER_AREA` at exactly half, rounded to nearest), to the
/// size `pyrDown` gives, `((w + 1) / 2, (h + 1) / 2)`. Level 1 enters no
/// feature map; it only carries the frame to level 2, where the next step is
/// the Gaussian `pyrDown`. The box is not the Gaussian: it passes a little
/// more of the finest detail into level 2 (see the module doc), and costs
/// about half as much on a 700x540 frame (`docs/vision.md`, "The saliency's
/// first reduction").
fn halve_by_mean(bgr: &(impl MatTraitConst + core::ToInputArray), half: &mut Mat) -> CvResult {
    let size = Size::new((bgr.cols() + 1) / 2, (bgr.rows() + 1) / 2);
    imgproc::resize(bgr, half, size, 0.0, 0.0, imgproc::INTER_AREA).stage("saliency: level 1")
}

impl Buffers {
    fn saliency_map(
        &mut self,
        bgr: &(impl MatTraitConst + core::ToInputArray),
    ) -> Result<Plane, VisionError> {
        halve_by_mean(bgr, &mut self.half)?;
        imgproc::pyr_down(&self.half, &mut self.quarter, Size::default(), core::BORDER_DEFAULT)
            .stage("saliency: pyrDown")?;
        self.level2_channels()?;
        self.pyramids()?;
        self.orientations()?;
        Ok(self.combine())
    }

    /// I, RG and BY at level 2 from the 8-bit BGR level 2. With s = b + g + r
    /// in 0..765, I = s/765 and r/(255 I) = 3r/s, so the normalised opponent
    /// values are the raw ones times 3/s.
    fn level2_channels(&mut self) -> CvResult {
        let (w, h) = self.dims[0];
        let px = self.quarter.data_bytes().stage("saliency: level 2")?;
        let (px, _) = px.as_chunks::<3>();
        let px = &px[..w * h];
        let [i2, rg2, by2, ..] = &mut self.maps[..] else { return Ok(()) };
        let (i2, rg2, by2) = (&mut i2[0], &mut rg2[0], &mut by2[0]);
        for (i, p) in i2.iter_mut().zip(px) {
            *i = (f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2])) * (1.0 / 765.0);
        }
        let i_min = lane_max(i2) / 10.0;
        for (((rg, by), &i), p) in rg2.iter_mut().zip(by2.iter_mut()).zip(i2.iter()).zip(px) {
            let (b, g, r) = (f32::from(p[0]), f32::from(p[1]), f32::from(p[2]));
            let inv = if i > i_min { 3.0 / (b + g + r) } else { 0.0 };
            let rr = (r - (g + b) * 0.5).max(0.0);
            let gg = (g - (r + b) * 0.5).max(0.0);
            let bb = (b - (r + g) * 0.5).max(0.0);
            let yy = ((r + g) * 0.5 - (r - g).abs() * 0.5 - b).max(0.0);
            *rg = (rr - gg) * inv;
            *by = (bb - yy) * inv;
        }
        Ok(())
    }

    /// Levels 3-8 of I, RG and BY.
    fn pyramids(&mut self) -> CvResult {
        for levels in &mut self.maps[..3] {
            for l in 1..LEVELS {
                let (done, rest) = levels.split_at_mut(l);
                cv_pyr_down(&done[l - 1], self.dims[l - 1], &mut rest[0], self.dims[l])?;
            }
        }
        Ok(())
    }

    /// O(σ, θ) = Gabor_θ(I(σ)) at every level: four `sepFilter2D`s (0°, 90°,
    /// cos·cos into the 45° buffer, sin·sin into the 135° one), then
    /// 45° = cc − ss and 135° = cc + ss in place. (OpenCV correlates with
    /// BORDER_REFLECT_101; the sine factor's sign flip cancels between its two
    /// passes.)
    fn orientations(&mut self) -> CvResult {
        const STAGE: &str = "saliency: gabor";
        let (intensity, rest) = self.maps.split_at_mut(3);
        let [o0, o45, o90, o135] = rest else { return Ok(()) };
        for l in 0..LEVELS {
            let (w, h) = (self.dims[l].0 as i32, self.dims[l].1 as i32);
            let src = Mat::new_rows_cols_with_data(h, w, &intensity[0][l]).stage(STAGE)?;
            let outs: [&mut Vec<f32>; 4] = [&mut o0[l], &mut o90[l], &mut o45[l], &mut o135[l]];
            for (dst, (kx, ky)) in outs.into_iter().zip(&self.kernels) {
                let mut d = Mat::new_rows_cols_with_data_mut(h, w, dst).stage(STAGE)?;
                let before = d.data();
                imgproc::sep_filter_2d(
                    &src,
                    &mut d,
                    core::CV_32F,
                    kx,
                    ky,
                    core::Point::new(-1, -1),
                    0.0,
                    core::BORDER_DEFAULT,
                )
                .stage(STAGE)?;
                kept_buffer(before, &d, STAGE)?;
            }
            for (cc, ss) in o45[l].iter_mut().zip(o135[l].iter_mut()) {
                (*cc, *ss) = (*cc - *ss, *cc + *ss);
            }
        }
        Ok(())
    }

    /// The 42 feature maps, N(.) and the sums into S.
    fn combine(&mut self) -> Plane {
        let Self { dims, maps, cs, norm, feature, i_bar, c_bar, o_bar, o_theta, .. } = self;
        for p in [&mut *i_bar, &mut *c_bar, &mut *o_bar].into_iter().chain(o_theta.iter_mut()) {
            p.data.fill(0.0);
        }
        for c in CENTRES {
            for d in DELTAS {
                let s = c + d;
                for (ch, levels) in maps.iter().enumerate() {
                    let (c_map, s_map) = (&levels[c - 2], &levels[s - 2]);
                    let f = 1 << (4 - c);
                    centre_surround(
                        c_map,
                        dims[c - 2],
                        s_map,
                        dims[s - 2],
                        SURROUND_SIGN[ch],
                        f,
                        cs,
                        feature,
                    );
                    let gain = normalization_gain(feature, norm);
                    let acc = match ch {
                        0 => &mut *i_bar,
                        1 | 2 => &mut *c_bar,
                        _ => &mut o_theta[ch - 3],
                    };
                    add_scaled(&mut acc.data, gain, &feature.data);
                }
            }
        }
        for o in o_theta.iter() {
            add_scaled(&mut o_bar.data, normalization_gain(o, norm), &o.data);
        }
        let gains = [&*i_bar, &*c_bar, &*o_bar].map(|p| normalization_gain(p, norm) / 3.0);
        let mut map = Plane::zeros(i_bar.width, i_bar.height);
        for (((s, i), c), o) in map.data.iter_mut().zip(&i_bar.data).zip(&c_bar.data).zip(&o_bar.data) {
            *s = gains[0] * i + gains[1] * c + gains[2] * o;
        }
        map
    }
}

impl Saliency {
    /// Winner-take-all and the thresholded region around the winner.
    fn region(&mut self, map: &Plane, frame_w: i32, frame_h: i32) -> (Option<Rect>, Option<(usize, usize)>) {
        let (w, h) = (map.width, map.height);
        let (limit_frac, m) = (self.roi_threshold, self.roi_margin_px);
        let Some(b) = self.buf.as_mut() else { return (None, None) };
        let (seen, stack) = (&mut b.seen, &mut b.stack);
        let Some((k, &max)) = map.data.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            return (None, None);
        };
        let mean = map.data.iter().sum::<f32>() / map.data.len() as f32;
        if max <= 1e-6 || max < 2.0 * mean {
            return (None, None);
        }
        let winner = (k % w, k / w);
        let limit = limit_frac * max;
        seen.clear();
        seen.resize(w * h, false);
        stack.clear();
        stack.push(winner);
        seen[k] = true;
        let (mut x0, mut y0, mut x1, mut y1) = (winner.0, winner.1, winner.0, winner.1);
        while let Some((x, y)) = stack.pop() {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    let (nx, ny) = (x as isize + dx, y as isize + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if !seen[n] && map.data[n] >= limit {
                        seen[n] = true;
                        stack.push((nx as usize, ny as usize));
                    }
                }
            }
        }
        // A level-4 cell covers 16x16 frame pixels.
        let scale_x = f64::from(frame_w) / w as f64;
        let scale_y = f64::from(frame_h) / h as f64;
        let rx0 = (x0 as f64 * scale_x) as i32 - m;
        let ry0 = (y0 as f64 * scale_y) as i32 - m;
        let rx1 = ((x1 + 1) as f64 * scale_x).ceil() as i32 + m;
        let ry1 = ((y1 + 1) as f64 * scale_y).ceil() as i32 + m;
        let roi =
            super::leds::clip(Rect::new(rx0, ry0, rx1 - rx0, ry1 - ry0), frame_w as usize, frame_h as usize);
        (Some(roi), Some(winner))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_keeps_a_single_peak_and_suppresses_many() {
        let mut one = Plane::zeros(20, 20);
        one.data[10 * 20 + 7] = 3.0;
        one.data[10 * 20 + 8] = 1.0; // a shoulder, not a separate maximum
        normalize(&mut one);
        assert_eq!(one.at(7, 10), 1.0);
        let mut many = Plane::zeros(20, 20);
        for y in (2..20).step_by(4) {
            for x in (2..20).step_by(4) {
                many.data[y * 20 + x] = 2.0;
            }
        }
        normalize(&mut many);
        assert!(many.max() < 1e-6, "equal peaks must cancel: {}", many.max());
        // Two peaks, 1 and 0.5: m̄ = 0.5, gain 0.25.
        let mut two = Plane::zeros(10, 10);
        two.data[2 * 10 + 2] = 4.0;
        two.data[7 * 10 + 7] = 2.0;
        normalize(&mut two);
        assert!((two.at(2, 2) - 0.25).abs() < 1e-6 && (two.at(7, 7) - 0.125).abs() < 1e-6);
        let mut flat = Plane::zeros(5, 5);
        normalize(&mut flat);
        assert_eq!(flat.max(), 0.0);
    }

    #[test]
    fn pyr_down_matches_the_plain_pass() {
        let (w, h) = (37usize, 23usize);
        let data: Vec<f32> = (0..w * h).map(|k| ((k * 7919) % 255) as f32).collect();
        let slow = reference::pyr_down(&Plane { width: w, height: h, data: data.clone() });
        let mut fast = vec![0.0; slow.data.len()];
        cv_pyr_down(&data, (w, h), &mut fast, (slow.width, slow.height)).unwrap();
        for (a, b) in fast.iter().zip(&slow.data) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn opencv_gabor_equals_the_plain_passes() {
        let mut b = Buffers::new((700, 540), &GaborTaps::new(1.2, 4.0)).unwrap();
        for (l, level) in b.maps[0].iter_mut().enumerate() {
            for (k, v) in level.iter_mut().enumerate() {
                *v = ((k * 7919 + l) % 97) as f32 / 97.0;
            }
        }
        b.orientations().unwrap();
        let g = GaborTaps::new(1.2, 4.0);
        for l in 0..LEVELS {
            let (w, h) = b.dims[l];
            let slow = reference::gabor4(&Plane { width: w, height: h, data: b.maps[0][l].clone() }, &g);
            for (t, o) in slow.iter().enumerate() {
                for (x, y) in b.maps[3 + t][l].iter().zip(&o.data) {
                    assert!((x - y).abs() < 1e-4, "level {}, angle {t}: {x} vs {y}", l + 2);
                }
            }
        }
    }

    /// The fused, buffered computation gives the map of the plain one.
    #[test]
    fn fast_map_equals_the_plain_computation() {
        let (w, h) = (700usize, 540usize);
        let mut rng = 12345u64;
        let mut noise = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 56) as u8
        };
        // Sky-like gradient with noise, a red and a white blob, a dark bar.
        let mut img = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let i = 3 * (y * w + x);
                let base = [180 - (y / 6) as u8, 150 - (y / 8) as u8, 120 - (y / 10) as u8];
                for k in 0..3 {
                    img[i + k] = base[k].saturating_add(noise() / 16);
                }
                if (x as i32 - 420).pow(2) + (y as i32 - 200).pow(2) < 36 {
                    img[i..i + 3].copy_from_slice(&[30, 30, 250]);
                }
                if (x as i32 - 250).pow(2) + (y as i32 - 330).pow(2) < 16 {
                    img[i..i + 3].copy_from_slice(&[255, 255, 255]);
                }
                if (300..320).contains(&y) && (100..400).contains(&x) {
                    img[i..i + 3].copy_from_slice(&[40, 40, 40]);
                }
            }
        }
        let m = Mat::new_rows_cols_with_data(h as i32, (w * 3) as i32, &img).unwrap();
        let m = m.reshape(3, h as i32).unwrap().try_clone().unwrap();
        let slow = reference::saliency_map(&m);
        let mut s = Saliency::new(0.3, 8);
        for _ in 0..2 {
            // The second frame runs on the buffers the first one left.
            let fast = s.compute(&m).unwrap().map;
            assert_eq!((fast.width, fast.height), (slow.width, slow.height));
            let scale = slow.max();
            assert!(scale > 1e-3, "the test frame must be salient");
            for (a, b) in fast.data.iter().zip(&slow.data) {
                assert!((a - b).abs() <= 1e-5 * scale, "{a} vs {b} (max {scale})");
            }
        }
    }

    #[test]
    fn red_dot_on_grey_wins() {
        red_dot_on_grey_wins_at(320, 240);
    }

    /// A frame of odd width and height: level 1 is then not a plain halving
    /// (`halve_by_mean` still gives `pyrDown`'s size), and the dot must win
    /// all the same.
    #[test]
    fn red_dot_on_grey_wins_on_an_odd_sized_frame() {
        red_dot_on_grey_wins_at(321, 241);
    }

    fn red_dot_on_grey_wins_at(w: usize, h: usize) {
        let mut img = vec![128u8; w * h * 3];
        let (dx, dy) = (215usize, 70usize);
        for y in dy - 3..=dy + 3 {
            for x in dx - 3..=dx + 3 {
                let i = 3 * (y * w + x);
                img[i..i + 3].copy_from_slice(&[20, 20, 250]);
            }
        }
        let m = Mat::new_rows_cols_with_data(h as i32, (w * 3) as i32, &img).unwrap();
        let m = m.reshape(3, h as i32).unwrap();
        let r = Saliency::new(0.3, 8).compute(&m).unwrap();
        let (wx, wy) = r.winner.unwrap();
        let (cx, cy) = (wx as f64 * 16.0 + 8.0, wy as f64 * 16.0 + 8.0);
        assert!((cx - dx as f64).abs() <= 16.0 && (cy - dy as f64).abs() <= 16.0, "winner at {cx},{cy}");
        let roi = r.roi.unwrap();
        assert!(roi.contains(core::Point::new(dx as i32, dy as i32)), "{roi:?}");
        // A flat frame has no region.
        let flat = vec![90u8; w * h * 3];
        let m = Mat::new_rows_cols_with_data(h as i32, (w * 3) as i32, &flat).unwrap();
        let m = m.reshape(3, h as i32).unwrap();
        assert!(Saliency::new(0.3, 8).compute(&m).unwrap().roi.is_none());
    }
}
