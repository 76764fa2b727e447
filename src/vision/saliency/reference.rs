//! The straightforward saliency the fast [`Saliency::compute`] is tested
//! against: one plain pass per step, allocating as it goes (the stage as
//! first written, with N(.) comparing against the maximum by division so the
//! global maximum is always recognised as 1).

use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::{CENTRES, DELTAS, GaborTaps, LOCAL_MAX_FLOOR, Plane};

/// Index reflection as OpenCV's BORDER_REFLECT_101 (gfedcb|abcdefgh|gfedcba).
pub(super) fn reflect(i: isize, n: usize) -> usize {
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

/// Level 1 of an 8-bit BGR frame of even size: each 2x2 block's mean,
/// rounded half up, per channel.
pub(super) fn half_by_2x2_mean(bgr: &Mat, half: &mut Mat) {
    let (w, h) = (bgr.cols() as usize, bgr.rows() as usize);
    assert!(w % 2 == 0 && h % 2 == 0, "the plain pass takes even sizes");
    let src = bgr.data_bytes().unwrap();
    let (hw, hh) = (w / 2, h / 2);
    let mut out = vec![0u8; hw * hh * 3];
    for y in 0..hh {
        for x in 0..hw {
            for c in 0..3 {
                let at = |yy: usize, xx: usize| u32::from(src[3 * (yy * w + xx) + c]);
                let sum =
                    at(2 * y, 2 * x) + at(2 * y, 2 * x + 1) + at(2 * y + 1, 2 * x) + at(2 * y + 1, 2 * x + 1);
                out[3 * (y * hw + x) + c] = ((sum + 2) / 4) as u8;
            }
        }
    }
    let m = Mat::new_rows_cols_with_data(hh as i32, (hw * 3) as i32, &out).unwrap();
    *half = m.reshape(3, hh as i32).unwrap().try_clone().unwrap();
}

/// One Gaussian pyramid step: [1 4 6 4 1]/16 both ways, every second pixel.
pub(super) fn pyr_down(src: &Plane) -> Plane {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (src.width, src.height);
    let (ow, oh) = (w.div_ceil(2), h.div_ceil(2));
    let mut tmp = vec![0.0f32; ow * h];
    for y in 0..h {
        for ox in 0..ow {
            tmp[y * ow + ox] =
                (0..5).map(|k| K[k] * src.data[y * w + reflect(2 * ox as isize + k as isize - 2, w)]).sum();
        }
    }
    let mut out = Plane::zeros(ow, oh);
    for oy in 0..oh {
        for x in 0..ow {
            out.data[oy * ow + x] =
                (0..5).map(|k| K[k] * tmp[reflect(2 * oy as isize + k as isize - 2, h) * ow + x]).sum();
        }
    }
    out
}

/// Correlation with a 7-tap row kernel, BORDER_REFLECT_101.
pub(super) fn filter_h(src: &Plane, taps: &[f32; 7]) -> Plane {
    let (w, h) = (src.width, src.height);
    let mut out = Plane::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            out.data[y * w + x] =
                (0..7).map(|k| taps[k] * src.data[y * w + reflect(x as isize + k as isize - 3, w)]).sum();
        }
    }
    out
}

/// Correlation with a 7-tap column kernel, BORDER_REFLECT_101.
pub(super) fn filter_v(src: &Plane, taps: &[f32; 7]) -> Plane {
    let (w, h) = (src.width, src.height);
    let mut out = Plane::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            out.data[y * w + x] =
                (0..7).map(|k| taps[k] * src.data[reflect(y as isize + k as isize - 3, h) * w + x]).sum();
        }
    }
    out
}

/// O(0°), O(45°), O(90°), O(135°) of one level with the plain passes.
pub(super) fn gabor4(i: &Plane, g: &GaborTaps) -> [Plane; 4] {
    let o0 = filter_v(&filter_h(i, &g.env_cos), &g.env);
    let o90 = filter_v(&filter_h(i, &g.env), &g.env_cos);
    let cc = filter_v(&filter_h(i, &g.diag_cos), &g.diag_cos);
    let ss = filter_v(&filter_h(i, &g.diag_sin), &g.diag_sin);
    let comb = |sign: f32| Plane {
        width: cc.width,
        height: cc.height,
        data: cc.data.iter().zip(&ss.data).map(|(a, b)| a + sign * b).collect(),
    };
    [o0, comb(-1.0), o90, comb(1.0)]
}

/// Bilinear interpolation to `width` x `height` (OpenCV's pixel-centre alignment).
fn upsample(src: &Plane, width: usize, height: usize) -> Plane {
    let sx = src.width as f32 / width as f32;
    let sy = src.height as f32 / height as f32;
    let mut out = Plane::zeros(width, height);
    for y in 0..height {
        let fy = ((y as f32 + 0.5) * sy - 0.5).clamp(0.0, (src.height - 1) as f32);
        let (y0, wy) = (fy.floor() as usize, fy - fy.floor());
        let y1 = (y0 + 1).min(src.height - 1);
        for x in 0..width {
            let fx = ((x as f32 + 0.5) * sx - 0.5).clamp(0.0, (src.width - 1) as f32);
            let (x0, wx) = (fx.floor() as usize, fx - fx.floor());
            let x1 = (x0 + 1).min(src.width - 1);
            let top = src.at(x0, y0) + wx * (src.at(x1, y0) - src.at(x0, y0));
            let bottom = src.at(x0, y1) + wx * (src.at(x1, y1) - src.at(x0, y1));
            out.data[y * width + x] = top + wy * (bottom - top);
        }
    }
    out
}

/// N(.) as its definition reads (see [`super::normalize`]).
pub(super) fn normalize(map: &mut Plane) {
    let max = map.max();
    if max <= 1e-12 {
        map.data.iter_mut().for_each(|v| *v = 0.0);
        return;
    }
    map.data.iter_mut().for_each(|v| *v /= max);
    let (w, h) = (map.width, map.height);
    let at = |x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            f32::NEG_INFINITY
        } else {
            map.data[y as usize * w + x as usize]
        }
    };
    let (mut sum, mut count, mut global_seen) = (0.0f64, 0usize, false);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let v = at(x, y);
            let before = [at(x - 1, y), at(x - 1, y - 1), at(x, y - 1), at(x + 1, y - 1)];
            let after = [at(x + 1, y), at(x - 1, y + 1), at(x, y + 1), at(x + 1, y + 1)];
            if v <= LOCAL_MAX_FLOOR || before.iter().any(|&n| v <= n) || after.iter().any(|&n| v < n) {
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

/// N(|centre ⊖ (sign · surround)|) at level 4 (area mean of the centre-level map).
fn feature_map(pyr: &[Plane], c: usize, s: usize, sign: f32) -> Plane {
    let centre = &pyr[c - 2];
    let mut up = upsample(&pyr[s - 2], centre.width, centre.height);
    up.data.iter_mut().zip(&centre.data).for_each(|(u, c)| *u = (c - sign * *u).abs());
    let f = 1usize << (4 - c);
    let (ow, oh) = (pyr[2].width, pyr[2].height);
    let mut out = Plane::zeros(ow, oh);
    for oy in 0..oh {
        for ox in 0..ow {
            let (mut sum, mut n) = (0.0f32, 0usize);
            for y in oy * f..((oy + 1) * f).min(up.height) {
                for x in ox * f..((ox + 1) * f).min(up.width) {
                    sum += up.at(x, y);
                    n += 1;
                }
            }
            out.data[oy * ow + ox] = sum / n as f32;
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

/// S at level 4 for a BGR8 frame of at least 64x64.
pub(super) fn saliency_map(bgr: &Mat) -> Plane {
    let (mut half, mut quarter) = (Mat::default(), Mat::default());
    half_by_2x2_mean(bgr, &mut half);
    imgproc::pyr_down(&half, &mut quarter, Size::default(), core::BORDER_DEFAULT).unwrap();
    let (w, h) = (quarter.cols() as usize, quarter.rows() as usize);
    let px = quarter.data_bytes().unwrap();
    let mut i2 = Plane::zeros(w, h);
    for (v, p) in i2.data.iter_mut().zip(px.chunks_exact(3)) {
        *v = (f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2])) / (3.0 * 255.0);
    }
    let i_min = i2.max() / 10.0;
    let (mut rg2, mut by2) = (Plane::zeros(w, h), Plane::zeros(w, h));
    for (k, p) in px.chunks_exact(3).enumerate() {
        let i = i2.data[k];
        if i <= i_min || i <= 0.0 {
            continue;
        }
        let n = |v: u8| f32::from(v) / (255.0 * i);
        let (b, g, r) = (n(p[0]), n(p[1]), n(p[2]));
        let rr = (r - (g + b) / 2.0).max(0.0);
        let gg = (g - (r + b) / 2.0).max(0.0);
        let bb = (b - (r + g) / 2.0).max(0.0);
        let yy = ((r + g) / 2.0 - (r - g).abs() / 2.0 - b).max(0.0);
        rg2.data[k] = rr - gg;
        by2.data[k] = bb - yy;
    }
    let pyramid = |base: Plane| -> Vec<Plane> {
        let mut p = vec![base];
        for _ in 3..=8 {
            let next = pyr_down(p.last().unwrap());
            p.push(next);
        }
        p
    };
    let (pi, prg, pby) = (pyramid(i2), pyramid(rg2), pyramid(by2));
    let g = GaborTaps::new(1.2, 4.0);
    let mut po: [Vec<Plane>; 4] = Default::default();
    for level in &pi {
        for (t, o) in gabor4(level, &g).into_iter().enumerate() {
            po[t].push(o);
        }
    }
    let (mut i_bar, mut c_bar, mut o_theta) = (Plane::default(), Plane::default(), <[Plane; 4]>::default());
    for c in CENTRES {
        for d in DELTAS {
            let s = c + d;
            add_into(&mut i_bar, &feature_map(&pi, c, s, 1.0));
            add_into(&mut c_bar, &feature_map(&prg, c, s, -1.0));
            add_into(&mut c_bar, &feature_map(&pby, c, s, -1.0));
            for (o, levels) in o_theta.iter_mut().zip(&po) {
                add_into(o, &feature_map(levels, c, s, 1.0));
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
    map
}
