//! Itti-Koch-Niebur saliency (Itti, Koch & Niebur, TPAMI 20(11), 1998), as
//! Duan & Zhang 2015 (VI-C, Fig. 7) use it to find the region of interest
//! before the colour segmentation.
//!
//! Scales. Itti's dyadic Gaussian pyramid has levels σ = 0..8 (1:1 to 1:256),
//! and the centre-surround pairs only ever use centres c ∈ {2, 3, 4} and
//! surrounds s = c + δ, δ ∈ {3, 4}, so levels 0 and 1 never enter a feature
//! map. The frame is therefore reduced to level 2 by two 5x5 Gaussian
//! `pyrDown`s (OpenCV, on the 8-bit frame) and the channels are computed
//! there; levels 3-8 follow by the same reduction ([`pyr_down`]). Computing
//! the colour normalisation after the first two reductions instead of before
//! them is the one departure from the paper, and it only changes how sharply
//! one-pixel colour detail enters level 2.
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
//!   (OpenCV's `sepFilter2D`, checked against plain Rust passes in a test).
//!
//! Feature maps (42): I(c,s) = |I(c) ⊖ I(s)|, RG(c,s) = |RG(c) ⊖ (−RG(s))|,
//! BY(c,s) = |BY(c) ⊖ (−BY(s))| (Itti's double-opponent form, eq. 2-3 of the
//! 1998 paper, with ⊖ the interpolation of s to c's size and a pointwise
//! difference), O(c,s,θ) = |O(c,θ) ⊖ O(s,θ)|. Each is reduced to level 4
//! (by the area mean, fused with the difference for speed) and normalised
//! there by N(.) ([`normalize`]), so N's
//! neighbourhood is the same size for every map. Conspicuity maps:
//! Ī = Σ N(I(c,s)), C̄ = Σ [N(RG(c,s)) + N(BY(c,s))], Ō = Σ_θ N(Σ N(O(c,s,θ))),
//! and the saliency map S = (N(Ī) + N(C̄) + N(Ō))/3 at level 4.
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
        self.data.iter().copied().fold(0.0, f32::max)
    }
}

/// Index reflection as OpenCV's BORDER_REFLECT_101 (gfedcb|abcdefgh|gfedcba).
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    while i < 0 || i >= n {
        if i < 0 {
            i = -i;
        }
        if i >= n {
            i = 2 * (n - 1) - i;
        }
    }
    i as usize
}

/// One Gaussian pyramid step: the 5-tap binomial [1 4 6 4 1]/16 in both
/// directions, then every second pixel; size ⌈w/2⌉ x ⌈h/2⌉ (as OpenCV's pyrDown).
#[must_use]
pub fn pyr_down(src: &Plane) -> Plane {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (src.width, src.height);
    let (ow, oh) = (w.div_ceil(2), h.div_ceil(2));
    // Horizontal pass on the kept columns, over a row padded by reflection.
    let mut tmp = vec![0.0f32; ow * h];
    let mut pad = vec![0.0f32; w + 4];
    for y in 0..h {
        let row = &src.data[y * w..(y + 1) * w];
        pad[2..w + 2].copy_from_slice(row);
        for i in [0, 1, w + 2, w + 3] {
            pad[i] = row[reflect(i as isize - 2, w)];
        }
        for (ox, d) in tmp[y * ow..(y + 1) * ow].iter_mut().enumerate() {
            let s = &pad[2 * ox..2 * ox + 5];
            *d = K[0] * s[0] + K[1] * s[1] + K[2] * s[2] + K[3] * s[3] + K[4] * s[4];
        }
    }
    let mut out = Plane::zeros(ow, oh);
    for oy in 0..oh {
        let y = 2 * oy as isize;
        let rows: [usize; 5] = std::array::from_fn(|k| reflect(y + k as isize - 2, h));
        let dst = &mut out.data[oy * ow..(oy + 1) * ow];
        for (k, kv) in K.iter().enumerate() {
            let r = &tmp[rows[k] * ow..(rows[k] + 1) * ow];
            for (d, s) in dst.iter_mut().zip(r) {
                *d += kv * s;
            }
        }
    }
    out
}

/// Bilinear interpolation of `src` to `width` x `height` (pixel centres
/// aligned as in OpenCV's resize).
#[must_use]
pub fn upsample(src: &Plane, width: usize, height: usize) -> Plane {
    let sx = src.width as f32 / width as f32;
    let sy = src.height as f32 / height as f32;
    let xs: Vec<(usize, usize, f32)> = (0..width)
        .map(|x| {
            let fx = ((x as f32 + 0.5) * sx - 0.5).clamp(0.0, (src.width - 1) as f32);
            let x0 = fx.floor() as usize;
            (x0, (x0 + 1).min(src.width - 1), fx - x0 as f32)
        })
        .collect();
    let mut out = Plane::zeros(width, height);
    for y in 0..height {
        let fy = ((y as f32 + 0.5) * sy - 0.5).clamp(0.0, (src.height - 1) as f32);
        let y0 = fy.floor() as usize;
        let y1 = (y0 + 1).min(src.height - 1);
        let wy = fy - y0 as f32;
        let r0 = &src.data[y0 * src.width..(y0 + 1) * src.width];
        let r1 = &src.data[y1 * src.width..(y1 + 1) * src.width];
        let dst = &mut out.data[y * width..(y + 1) * width];
        for (d, &(x0, x1, wx)) in dst.iter_mut().zip(&xs) {
            let top = r0[x0] + wx * (r0[x1] - r0[x0]);
            let bottom = r1[x0] + wx * (r1[x1] - r1[x0]);
            *d = top + wy * (bottom - top);
        }
    }
    out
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
    let max = map.max();
    if max <= 1e-12 {
        map.data.iter_mut().for_each(|v| *v = 0.0);
        return;
    }
    let inv = 1.0 / max;
    map.data.iter_mut().for_each(|v| *v *= inv);
    let (w, h) = (map.width, map.height);
    // The map inside a border of −∞, so every cell has 8 neighbours.
    let pw = w + 2;
    let mut padded = vec![f32::NEG_INFINITY; pw * (h + 2)];
    for y in 0..h {
        padded[(y + 1) * pw + 1..(y + 1) * pw + 1 + w].copy_from_slice(&map.data[y * w..(y + 1) * w]);
    }
    let mut sum = 0.0f64;
    let mut count = 0usize;
    let mut global_seen = false;
    for y in 1..=h {
        let (up, row, down) = (
            &padded[(y - 1) * pw..y * pw],
            &padded[y * pw..(y + 1) * pw],
            &padded[(y + 1) * pw..(y + 2) * pw],
        );
        for x in 1..=w {
            let v = row[x];
            // Strictly above the neighbours before it in raster order, at least
            // the neighbours after it.
            if v <= LOCAL_MAX_FLOOR
                || v <= row[x - 1]
                || v < row[x + 1]
                || v <= up[x - 1]
                || v <= up[x]
                || v <= up[x + 1]
                || v < down[x - 1]
                || v < down[x]
                || v < down[x + 1]
            {
                continue;
            }
            if v >= 1.0 && !global_seen {
                global_seen = true;
            } else {
                sum += f64::from(v);
                count += 1;
            }
        }
    }
    let m_bar = if count > 0 { (sum / count as f64) as f32 } else { 0.0 };
    let gain = (1.0 - m_bar) * (1.0 - m_bar);
    map.data.iter_mut().for_each(|v| *v *= gain);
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
}

#[cfg(test)]
fn filter_h(src: &Plane, taps: &[f32; 7]) -> Plane {
    let (w, h) = (src.width, src.height);
    let mut out = Plane::zeros(w, h);
    let mut pad = vec![0.0f32; w + 6];
    for y in 0..h {
        let row = &src.data[y * w..(y + 1) * w];
        pad[3..w + 3].copy_from_slice(row);
        for i in [0, 1, 2, w + 3, w + 4, w + 5] {
            pad[i] = row[reflect(i as isize - 3, w)];
        }
        let dst = &mut out.data[y * w..(y + 1) * w];
        for (k, t) in taps.iter().enumerate() {
            for (d, s) in dst.iter_mut().zip(&pad[k..k + w]) {
                *d += t * s;
            }
        }
    }
    out
}

#[cfg(test)]
fn filter_v(src: &Plane, taps: &[f32; 7]) -> Plane {
    let (w, h) = (src.width, src.height);
    let mut out = Plane::zeros(w, h);
    for y in 0..h {
        let dst = &mut out.data[y * w..(y + 1) * w];
        for (k, t) in taps.iter().enumerate() {
            let r = reflect(y as isize + k as isize - 3, h);
            let row = &src.data[r * w..(r + 1) * w];
            for (d, s) in dst.iter_mut().zip(row) {
                *d += t * s;
            }
        }
    }
    out
}

/// The four orientation responses of one intensity level, with OpenCV's
/// `sepFilter2D` (SIMD; correlation with BORDER_REFLECT_101, as
/// [`filter_h`]/[`filter_v`]; the sine factor's sign flip cancels between
/// its two passes).
fn gabor4(i: &Plane, g: &GaborTaps) -> Result<[Plane; 4], VisionError> {
    let (w, h) = (i.width, i.height);
    let src = Mat::new_rows_cols_with_data(h as i32, w as i32, &i.data).stage("saliency: gabor")?;
    let sep = |kx: &[f32; 7], ky: &[f32; 7]| -> Result<Plane, VisionError> {
        let (mx, my) =
            (Mat::from_slice(kx).stage("saliency: gabor")?, Mat::from_slice(ky).stage("saliency: gabor")?);
        let mut dst = Mat::default();
        imgproc::sep_filter_2d(
            &src,
            &mut dst,
            core::CV_32F,
            &mx,
            &my,
            core::Point::new(-1, -1),
            0.0,
            core::BORDER_DEFAULT,
        )
        .stage("saliency: gabor")?;
        Ok(Plane { width: w, height: h, data: dst.data_typed::<f32>().stage("saliency: gabor")?.to_vec() })
    };
    let o0 = sep(&g.env_cos, &g.env)?;
    let o90 = sep(&g.env, &g.env_cos)?;
    let cc = sep(&g.diag_cos, &g.diag_cos)?;
    let ss = sep(&g.diag_sin, &g.diag_sin)?;
    let o45 = Plane { width: w, height: h, data: cc.data.iter().zip(&ss.data).map(|(a, b)| a - b).collect() };
    let o135 =
        Plane { width: w, height: h, data: cc.data.iter().zip(&ss.data).map(|(a, b)| a + b).collect() };
    Ok([o0, o45, o90, o135])
}

/// The same responses with the plain Rust passes; the reference
/// [`gabor4`] is tested against.
#[cfg(test)]
fn gabor4_reference(i: &Plane, g: &GaborTaps) -> [Plane; 4] {
    let o0 = filter_v(&filter_h(i, &g.env_cos), &g.env);
    let o90 = filter_v(&filter_h(i, &g.env), &g.env_cos);
    let cc = filter_v(&filter_h(i, &g.diag_cos), &g.diag_cos);
    let ss = filter_v(&filter_h(i, &g.diag_sin), &g.diag_sin);
    let o45 = Plane {
        width: cc.width,
        height: cc.height,
        data: cc.data.iter().zip(&ss.data).map(|(a, b)| a - b).collect(),
    };
    let o135 = Plane {
        width: cc.width,
        height: cc.height,
        data: cc.data.iter().zip(&ss.data).map(|(a, b)| a + b).collect(),
    };
    [o0, o45, o90, o135]
}

/// Centre levels and surround offsets (Itti 1998: c ∈ {2,3,4}, δ ∈ {3,4}).
const CENTRES: [usize; 3] = [2, 3, 4];
const DELTAS: [usize; 2] = [3, 4];

/// |centre ⊖ (sign · surround)|, reduced to level 4 and normalised by N(.).
///
/// Fused for speed: the surround is interpolated bilinearly to the centre's
/// size (rows first, then a vertical blend per centre row), the absolute
/// difference taken, and the result reduced to level 4 by the area mean over
/// 2x2 (c = 3) or 4x4 (c = 2) cells, in one pass.
fn feature_map(pyr: &[Plane], c: usize, s: usize, sign: f32, out_w: usize, out_h: usize) -> Plane {
    let centre = &pyr[c - 2];
    let src = &pyr[s - 2];
    let (cw, ch) = (centre.width, centre.height);
    // The surround's rows, interpolated horizontally to the centre's width.
    let sx = src.width as f32 / cw as f32;
    let mut hrows = vec![0.0f32; src.height * cw];
    for x in 0..cw {
        let fx = ((x as f32 + 0.5) * sx - 0.5).clamp(0.0, (src.width - 1) as f32);
        let x0 = fx.floor() as usize;
        let x1 = (x0 + 1).min(src.width - 1);
        let wx = fx - x0 as f32;
        for y in 0..src.height {
            let r = &src.data[y * src.width..];
            hrows[y * cw + x] = sign * (r[x0] + wx * (r[x1] - r[x0]));
        }
    }
    let f = 1usize << (4 - c);
    let mut out = Plane::zeros(out_w, out_h);
    let mut count = vec![0u16; out_w * out_h];
    let sy = src.height as f32 / ch as f32;
    let mut diff = vec![0.0f32; cw];
    for y in 0..ch {
        let fy = ((y as f32 + 0.5) * sy - 0.5).clamp(0.0, (src.height - 1) as f32);
        let y0 = fy.floor() as usize;
        let y1 = (y0 + 1).min(src.height - 1);
        let wy = fy - y0 as f32;
        let (r0, r1) = (&hrows[y0 * cw..(y0 + 1) * cw], &hrows[y1 * cw..(y1 + 1) * cw]);
        let crow = &centre.data[y * cw..(y + 1) * cw];
        let (r0, r1, crow, diff) = (&r0[..cw], &r1[..cw], &crow[..cw], &mut diff[..cw]);
        for x in 0..cw {
            diff[x] = (crow[x] - (r0[x] + wy * (r1[x] - r0[x]))).abs();
        }
        let oy = (y / f).min(out_h - 1);
        let orow = &mut out.data[oy * out_w..(oy + 1) * out_w];
        let crow = &mut count[oy * out_w..(oy + 1) * out_w];
        for ((o, n), chunk) in orow.iter_mut().zip(crow.iter_mut()).zip(diff.chunks(f)) {
            *o += chunk.iter().sum::<f32>();
            *n += chunk.len() as u16;
        }
    }
    for (v, n) in out.data.iter_mut().zip(&count) {
        if *n > 0 {
            *v /= f32::from(*n);
        }
    }
    normalize(&mut out);
    out
}

fn add_into(acc: &mut Plane, m: &Plane) {
    if acc.data.is_empty() {
        *acc = m.clone();
    } else {
        acc.data.iter_mut().zip(&m.data).for_each(|(a, b)| *a += b);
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
    half: Mat,
    quarter: Mat,
}

impl Saliency {
    #[must_use]
    pub fn new(roi_threshold: f64, roi_margin_px: u32) -> Self {
        Self {
            roi_threshold: roi_threshold as f32,
            roi_margin_px: roi_margin_px as i32,
            gabor: GaborTaps::new(1.2, 4.0),
            half: Mat::default(),
            quarter: Mat::default(),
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
        imgproc::pyr_down(bgr, &mut self.half, Size::default(), core::BORDER_DEFAULT)
            .stage("saliency: pyrDown")?;
        imgproc::pyr_down(&self.half, &mut self.quarter, Size::default(), core::BORDER_DEFAULT)
            .stage("saliency: pyrDown")?;
        let (w, h) = (self.quarter.cols() as usize, self.quarter.rows() as usize);
        let px = self.quarter.data_bytes().stage("saliency: level 2")?;
        // Level-2 channels.
        let px = &px[..3 * w * h];
        let mut i2 = Plane::zeros(w, h);
        for (v, p) in i2.data.iter_mut().zip(px.chunks_exact(3)) {
            *v = (f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2])) * (1.0 / (3.0 * 255.0));
        }
        let i_min = i2.max() / 10.0;
        let mut rg2 = Plane::zeros(w, h);
        let mut by2 = Plane::zeros(w, h);
        for (((p, &i), rg), by) in px.chunks_exact(3).zip(&i2.data).zip(&mut rg2.data).zip(&mut by2.data) {
            if i <= i_min || i <= 0.0 {
                continue;
            }
            // r, g, b in [0, 1], divided by I.
            let inv = 1.0 / (255.0 * i);
            let (b, g, r) = (f32::from(p[0]) * inv, f32::from(p[1]) * inv, f32::from(p[2]) * inv);
            let rr = (r - (g + b) * 0.5).max(0.0);
            let gg = (g - (r + b) * 0.5).max(0.0);
            let bb = (b - (r + g) * 0.5).max(0.0);
            let yy = ((r + g) * 0.5 - (r - g).abs() * 0.5 - b).max(0.0);
            *rg = rr - gg;
            *by = bb - yy;
        }
        // Pyramids, levels 2..=8 (index 0 = level 2).
        let pyramid = |base: Plane| -> Vec<Plane> {
            let mut p = vec![base];
            for _ in 3..=8 {
                let next = pyr_down(p.last().expect("pyramid starts non-empty"));
                p.push(next);
            }
            p
        };
        let pi = pyramid(i2);
        let prg = pyramid(rg2);
        let pby = pyramid(by2);
        // Orientation pyramids, one per angle: O(σ, θ) = Gabor_θ(I(σ)).
        let mut po: [Vec<Plane>; 4] = Default::default();
        for level in &pi {
            for (t, o) in gabor4(level, &self.gabor)?.into_iter().enumerate() {
                po[t].push(o);
            }
        }
        let (l4w, l4h) = (pi[2].width, pi[2].height);
        let mut i_bar = Plane::default();
        let mut c_bar = Plane::default();
        let mut o_theta: [Plane; 4] = Default::default();
        for c in CENTRES {
            for d in DELTAS {
                let s = c + d;
                add_into(&mut i_bar, &feature_map(&pi, c, s, 1.0, l4w, l4h));
                add_into(&mut c_bar, &feature_map(&prg, c, s, -1.0, l4w, l4h));
                add_into(&mut c_bar, &feature_map(&pby, c, s, -1.0, l4w, l4h));
                for (o, levels) in o_theta.iter_mut().zip(&po) {
                    add_into(o, &feature_map(levels, c, s, 1.0, l4w, l4h));
                }
            }
        }
        let mut o_bar = Plane::default();
        for mut o in o_theta {
            normalize(&mut o);
            add_into(&mut o_bar, &o);
        }
        normalize(&mut i_bar);
        normalize(&mut c_bar);
        normalize(&mut o_bar);
        let mut map = i_bar;
        map.data.iter_mut().zip(&c_bar.data).zip(&o_bar.data).for_each(|((s, c), o)| *s = (*s + c + o) / 3.0);
        let (roi, winner) = self.region(&map, fw, fh);
        Ok(SaliencyResult { map, roi, winner })
    }

    /// Winner-take-all and the thresholded region around the winner.
    fn region(&self, map: &Plane, frame_w: i32, frame_h: i32) -> (Option<Rect>, Option<(usize, usize)>) {
        let (w, h) = (map.width, map.height);
        let Some((k, &max)) = map.data.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            return (None, None);
        };
        let mean = map.data.iter().sum::<f32>() / map.data.len() as f32;
        if max <= 1e-6 || max < 2.0 * mean {
            return (None, None);
        }
        let winner = (k % w, k / w);
        let limit = self.roi_threshold * max;
        let mut seen = vec![false; w * h];
        let mut stack = vec![winner];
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
        let m = self.roi_margin_px;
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
    fn pyr_down_matches_opencv() {
        let (w, h) = (37usize, 23usize);
        let data: Vec<f32> = (0..w * h).map(|k| ((k * 7919) % 255) as f32).collect();
        let p = Plane { width: w, height: h, data: data.clone() };
        let ours = pyr_down(&p);
        let src = Mat::new_rows_cols_with_data(h as i32, w as i32, &data).unwrap();
        let mut dst = Mat::default();
        imgproc::pyr_down(&src, &mut dst, Size::default(), core::BORDER_DEFAULT).unwrap();
        let theirs = dst.data_typed::<f32>().unwrap();
        assert_eq!((dst.cols() as usize, dst.rows() as usize), (ours.width, ours.height));
        for (a, b) in ours.data.iter().zip(theirs) {
            assert!((a - b).abs() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn opencv_gabor_equals_the_rust_passes() {
        let (w, h) = (41usize, 29usize);
        let p = Plane {
            width: w,
            height: h,
            data: (0..w * h).map(|k| ((k * 7919) % 97) as f32 / 97.0).collect(),
        };
        let g = GaborTaps::new(1.2, 4.0);
        let fast = gabor4(&p, &g).unwrap();
        let slow = gabor4_reference(&p, &g);
        for (a, b) in fast.iter().zip(&slow) {
            for (x, y) in a.data.iter().zip(&b.data) {
                assert!((x - y).abs() < 1e-4, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn red_dot_on_grey_wins() {
        let (w, h) = (320usize, 240usize);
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
