//! Where a small bright spot is, by fitting it: a circular Gaussian
//! a · exp(−((x − x₀)² + (y − y₀)²) / (2 s²)) least-squares fitted to
//! background-subtracted samples (Levenberg–Marquardt on a, x₀, y₀, s).
//!
//! A weighted centroid weighs every pixel above its cut alike in how it
//! moves the centre, so noise and coding errors in a spot's dim flanks move
//! it as much as those in its core. The fit weighs each pixel by how much
//! the centre changes what it should hold, which is least in the flanks and
//! at the peak; for white noise that is the estimator of least variance. On
//! the corpus's glow under JPEG 85 the luminance centre moved from 0.076 to
//! 0.067 px RMS beyond 24 m, and from 0.052 to 0.047 px at JPEG 95
//! (`docs/vision.md`, "Fitting the luminance spot"). The model need not be
//! the LED's true profile: for a profile symmetric about its centre the
//! best-fitting Gaussian is centred on it too, up to what sampling on the
//! pixel grid breaks of the symmetry (a blurred disc: up to 0.036 px,
//! against 0.047 px for its plain centroid; unit test).

use nalgebra::{Matrix4, Point2, Vector4};

/// A fitted spot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotFit {
    /// The spot's centre, in the samples' pixel coordinates.
    pub centre_px: Point2<f64>,
    /// Its Gaussian width s, px.
    pub width_px: f64,
    /// Its height a, in the samples' units.
    pub amplitude: f64,
    /// 1-σ error of the centre per axis for samples of noise `noise_sigma`
    /// (the mean of the covariance's two position variances, square root).
    pub centre_sigma_px: f64,
}

/// Iterations at most; the fit usually settles in four or five.
const MAX_ITERATIONS: usize = 20;

/// The fit has settled when the centre moves less than this in a step, px.
const SETTLED_PX: f64 = 1e-4;

/// Widths outside this range are no spot of a few pixels, px.
pub const WIDTH_RANGE_PX: (f64, f64) = (0.25, 8.0);

/// A fitted height below this many noise σ is no spot.
pub const MIN_HEIGHT_SIGMAS: f64 = 3.0;

/// Fits the spot to `samples` (x, y, value above the background), starting
/// at `start` (a centroid) with height `amplitude`; the starting width is
/// the samples' second moment about `start`. `noise_sigma` is the samples'
/// noise, for [`SpotFit::centre_sigma_px`]. `None` when there are fewer
/// samples than twice the parameters, the fit does not settle, or it ends
/// with a width, height or centre no spot of these samples has (outside
/// [`WIDTH_RANGE_PX`], under [`MIN_HEIGHT_SIGMAS`] × `noise_sigma`, or
/// more than `max_shift_px` from `start`).
#[must_use]
pub fn fit_gaussian_spot(
    samples: &[(f64, f64, f64)],
    start: Point2<f64>,
    amplitude: f64,
    noise_sigma: f64,
    max_shift_px: f64,
) -> Option<SpotFit> {
    if samples.len() < 8 || amplitude.is_nan() || amplitude <= 0.0 {
        return None;
    }
    let (mut sw, mut s2) = (0.0, 0.0);
    for &(x, y, v) in samples {
        if v > 0.0 {
            sw += v;
            s2 += v * ((x - start.x).powi(2) + (y - start.y).powi(2)) / 2.0;
        }
    }
    let width0 = if sw > 0.0 { (s2 / sw).sqrt() } else { 1.0 };
    // p = (a, x₀, y₀, s)
    let mut p = Vector4::new(amplitude, start.x, start.y, width0.clamp(WIDTH_RANGE_PX.0, WIDTH_RANGE_PX.1));
    let cost =
        |p: &Vector4<f64>| -> f64 { samples.iter().map(|&(x, y, v)| (v - model(p, x, y).0).powi(2)).sum() };
    let mut lambda = 1e-3;
    let mut c = cost(&p);
    let mut settled = false;
    for _ in 0..MAX_ITERATIONS {
        let (mut jtj, mut jtr) = (Matrix4::<f64>::zeros(), Vector4::<f64>::zeros());
        for &(x, y, v) in samples {
            let (m, j) = model(&p, x, y);
            jtj += j * j.transpose();
            jtr += j * (v - m);
        }
        let mut damped = jtj;
        for k in 0..4 {
            damped[(k, k)] *= 1.0 + lambda;
        }
        let step = damped.try_inverse()? * jtr;
        let next = p + step;
        let c_next = if next[0] > 0.0 && next[3] > 0.0 { cost(&next) } else { f64::INFINITY };
        if c_next <= c {
            p = next;
            c = c_next;
            lambda = (lambda * 0.1).max(1e-7);
            if step[1].hypot(step[2]) < SETTLED_PX {
                settled = true;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                // No step lowers the cost: at the minimum to within the
                // arithmetic, or nowhere near one.
                settled = step[1].hypot(step[2]) < 1e-2;
                break;
            }
        }
    }
    let centre_px = Point2::new(p[1], p[2]);
    let plausible = p[0] > MIN_HEIGHT_SIGMAS * noise_sigma
        && (WIDTH_RANGE_PX.0..=WIDTH_RANGE_PX.1).contains(&p[3])
        && (centre_px - start).norm() <= max_shift_px;
    if !settled || !plausible || !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut jtj = Matrix4::<f64>::zeros();
    for &(x, y, _) in samples {
        let j = model(&p, x, y).1;
        jtj += j * j.transpose();
    }
    let cov = jtj.try_inverse()?;
    let centre_sigma_px = noise_sigma * (0.5 * (cov[(1, 1)] + cov[(2, 2)])).max(0.0).sqrt();
    Some(SpotFit { centre_px, width_px: p[3], amplitude: p[0], centre_sigma_px })
}

/// The model's value at (x, y) and its gradient in (a, x₀, y₀, s).
fn model(p: &Vector4<f64>, x: f64, y: f64) -> (f64, Vector4<f64>) {
    let (a, s) = (p[0], p[3]);
    let (dx, dy) = (x - p[1], y - p[2]);
    let s2 = s * s;
    let r2 = dx * dx + dy * dy;
    let e = (-r2 / (2.0 * s2)).exp();
    let m = a * e;
    (m, Vector4::new(e, m * dx / s2, m * dy / s2, m * r2 / (s2 * s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of `profile` on the pixels within `radius` of `around`.
    fn sample(profile: impl Fn(f64, f64) -> f64, around: (f64, f64), radius: f64) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::new();
        for y in (around.1 - radius).floor() as i32..=(around.1 + radius).ceil() as i32 {
            for x in (around.0 - radius).floor() as i32..=(around.0 + radius).ceil() as i32 {
                let (fx, fy) = (f64::from(x), f64::from(y));
                if (fx - around.0).hypot(fy - around.1) <= radius {
                    out.push((fx, fy, profile(fx, fy)));
                }
            }
        }
        out
    }

    /// A deterministic pseudo-random value in [−0.5, 0.5) for a pixel.
    fn hash_noise(x: f64, y: f64, seed: u64) -> f64 {
        let mut h = (x as i64 as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (y as i64 as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
            ^ seed.wrapping_mul(0x1656_67b1_9e37_79f9);
        h ^= h >> 29;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 32;
        (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn a_gaussian_spot_is_found_where_it_is_from_a_centroid_half_a_pixel_off() {
        let (x0, y0, s, a) = (20.37, 11.81, 1.3, 40.0);
        let spot = |x: f64, y: f64| a * (-((x - x0).powi(2) + (y - y0).powi(2)) / (2.0 * s * s)).exp();
        let samples = sample(spot, (20.0, 12.0), 4.0);
        let fit = fit_gaussian_spot(&samples, Point2::new(19.9, 12.3), 30.0, 1.0, 2.0).unwrap();
        assert!((fit.centre_px - Point2::new(x0, y0)).norm() < 1e-3, "{fit:?}");
        assert!((fit.width_px - s).abs() < 1e-3 && (fit.amplitude - a).abs() < 1e-2, "{fit:?}");
        assert!(fit.centre_sigma_px > 0.0 && fit.centre_sigma_px < 0.1, "{fit:?}");
    }

    #[test]
    fn on_noisy_spots_the_fit_scatters_less_than_the_centroid() {
        let (s, a) = (1.1, 36.0);
        let (mut fit_sq, mut centroid_sq, n) = (0.0, 0.0, 200u32);
        for k in 0..n {
            let (x0, y0) = (30.0 + 0.37 * f64::from(k % 7), 20.0 + 0.23 * f64::from(k % 11));
            let spot = |x: f64, y: f64| {
                a * (-((x - x0).powi(2) + (y - y0).powi(2)) / (2.0 * s * s)).exp()
                    + 8.0 * hash_noise(x, y, u64::from(k))
            };
            let samples = sample(spot, (x0.round(), y0.round()), 3.5);
            // The centroid above a cut at a tenth of the height.
            let cut = 0.1 * a;
            let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for &(x, y, v) in &samples {
                if v > cut {
                    sw += v - cut;
                    sx += (v - cut) * x;
                    sy += (v - cut) * y;
                }
            }
            let centroid = Point2::new(sx / sw, sy / sw);
            let fit = fit_gaussian_spot(&samples, centroid, a, 8.0 / 12f64.sqrt(), 2.0).unwrap();
            fit_sq += (fit.centre_px - Point2::new(x0, y0)).norm_squared();
            centroid_sq += (centroid - Point2::new(x0, y0)).norm_squared();
        }
        let (fit_rms, centroid_rms) = ((fit_sq / f64::from(n)).sqrt(), (centroid_sq / f64::from(n)).sqrt());
        eprintln!("noisy glow: fit {fit_rms:.4} px RMS, centroid {centroid_rms:.4} px RMS");
        assert!(fit_rms < 0.9 * centroid_rms, "fit {fit_rms:.4} px, centroid {centroid_rms:.4} px");
    }

    #[test]
    fn a_blurred_disc_is_centred_as_well_as_its_centroid_centres_it() {
        // A disc of radius 1.8 px, its edge a linear ramp 1 px wide, sampled
        // at pixel centres: on the pixel grid neither estimator is exact.
        let (mut fit_worst, mut centroid_worst) = (0.0f64, 0.0f64);
        for k in 0..25 {
            let (x0, y0) = (10.0 + 0.2 * f64::from(k % 5), 9.0 + 0.2 * f64::from(k / 5));
            let disc = |x: f64, y: f64| 50.0 * (1.8 + 0.5 - (x - x0).hypot(y - y0)).clamp(0.0, 1.0);
            let samples = sample(disc, (x0, y0), 4.0);
            let (sw, sx, sy) = samples
                .iter()
                .fold((0.0, 0.0, 0.0), |(w, sx, sy), &(x, y, v)| (w + v, sx + v * x, sy + v * y));
            let centroid = Point2::new(sx / sw, sy / sw);
            let fit = fit_gaussian_spot(&samples, centroid, 50.0, 1.0, 2.0).unwrap();
            fit_worst = fit_worst.max((fit.centre_px - Point2::new(x0, y0)).norm());
            centroid_worst = centroid_worst.max((centroid - Point2::new(x0, y0)).norm());
        }
        eprintln!("blurred disc: fit worst {fit_worst:.4} px, centroid worst {centroid_worst:.4} px");
        assert!(
            fit_worst < 0.05 && fit_worst <= centroid_worst,
            "fit {fit_worst}, centroid {centroid_worst}"
        );
    }

    #[test]
    fn flat_or_too_few_samples_give_no_fit() {
        let flat = sample(|_, _| 0.0, (5.0, 5.0), 3.0);
        assert_eq!(fit_gaussian_spot(&flat, Point2::new(5.0, 5.0), 10.0, 1.0, 2.0), None);
        let few = sample(|x, _| x, (5.0, 5.0), 1.0);
        assert!(few.len() < 8);
        assert_eq!(fit_gaussian_spot(&few, Point2::new(5.0, 5.0), 10.0, 1.0, 2.0), None);
        assert_eq!(fit_gaussian_spot(&flat, Point2::new(5.0, 5.0), f64::NAN, 1.0, 2.0), None);
    }
}
