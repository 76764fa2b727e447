//! A greedy active contour (Williams & Shah, "A fast algorithm for active
//! contours and curvature estimation", CVGIP: Image Understanding 55(1),
//! 1992), written here: OpenCV 4 has no snake.
//!
//! The contour is a closed ring of points on the pixel lattice. Each
//! iteration visits every point once and moves it to the position in its
//! (2s+1)² neighbourhood (s = `step_px`) with the least energy
//!
//! E = α·E_cont + β_i·E_curv + γ·E_image
//!
//! - E_cont = |d̄ − |c − v_{i−1}||: the gap to the previous point against
//!   the mean gap d̄, so the points stay evenly spaced (it does not shrink
//!   the contour, unlike Kass' |v'|²);
//! - E_curv = |v_{i−1} − 2c + v_{i+1}|²: the discrete second derivative;
//! - E_image = −|∇I| at c, the edge strength of the smoothed image;
//! - E_pressure (weight κ, an addition to Williams & Shah, after the
//!   pressure of Ivins & Porrill's statistical snake): the change of the
//!   point's distance from the contour's centre, signed by whether the
//!   point lies on pixels darker (shrink) or brighter (grow) than a
//!   threshold (Otsu's, of the region), so the contour moves through flat
//!   surroundings onto the paint's edge from either side instead of
//!   stopping where the edge's pull has faded.
//!
//! Each term is normalised over the neighbourhood being searched: E_cont and
//! E_curv divided by their largest value there, E_image as (min − |∇I|) /
//! (max − min) with max − min at least [`MIN_EDGE_SPREAD`], so a flat
//! neighbourhood gives no pull and noise is not amplified. After each pass
//! the curvature at every point is estimated as |u_i/|u_i| − u_{i+1}/|u_{i+1}||²
//! (u_i = v_i − v_{i−1}), and β_i is set to 0 at points where it is a local
//! maximum above [`CORNER_CURVATURE`] on an edge stronger than
//! [`CORNER_EDGE_FRACTION`] of the strongest: corners are allowed. The loop
//! stops after `iterations`, or earlier when fewer than
//! [`STILL_FRACTION`] of the points moved. The weights and why they are
//! what they are: `docs/shape-detectors.md`.

use nalgebra::Point2;

/// The edge strength |∇I| of a grey image, after Gaussian smoothing.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeMap {
    pub width: usize,
    pub height: usize,
    /// |∇I| per pixel, row-major, DN per pixel.
    pub magnitude: Vec<f32>,
    /// The smoothed intensity, DN (what the pressure term tests).
    pub intensity: Vec<f32>,
}

impl EdgeMap {
    /// Smooths `gray` (row-major, `width` x `height`) with a Gaussian of
    /// `sigma_px` and takes central differences.
    #[must_use]
    pub fn from_gray(gray: &[f32], width: usize, height: usize, sigma_px: f64) -> Self {
        let smooth = gaussian(gray, width, height, sigma_px);
        let mut magnitude = vec![0f32; width * height];
        for y in 1..height.saturating_sub(1) {
            for x in 1..width.saturating_sub(1) {
                let i = y * width + x;
                let gx = 0.5 * (smooth[i + 1] - smooth[i - 1]);
                let gy = 0.5 * (smooth[i + width] - smooth[i - width]);
                magnitude[i] = (gx * gx + gy * gy).sqrt();
            }
        }
        Self { width, height, magnitude, intensity: smooth }
    }

    /// Otsu's threshold of the smoothed intensity: the grey level that best
    /// splits it into two classes (the paint, and what is around it).
    #[must_use]
    pub fn otsu_threshold(&self) -> f32 {
        let mut hist = [0f64; 256];
        for v in &self.intensity {
            hist[v.round().clamp(0.0, 255.0) as usize] += 1.0;
        }
        let total: f64 = hist.iter().sum();
        let sum_all: f64 = hist.iter().enumerate().map(|(i, h)| i as f64 * h).sum();
        let (mut w0, mut sum0, mut best) = (0.0, 0.0, (0.0, 0usize));
        for (t, h) in hist.iter().enumerate() {
            w0 += h;
            sum0 += t as f64 * h;
            let w1 = total - w0;
            if w0 == 0.0 || w1 == 0.0 {
                continue;
            }
            let (m0, m1) = (sum0 / w0, (sum_all - sum0) / w1);
            let between = w0 * w1 * (m0 - m1).powi(2);
            if between > best.0 {
                best = (between, t);
            }
        }
        best.1 as f32 + 0.5
    }

    fn intensity_at(&self, x: i32, y: i32) -> f32 {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return 0.0;
        }
        self.intensity[y as usize * self.width + x as usize]
    }

    fn at(&self, x: i32, y: i32) -> f32 {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return 0.0;
        }
        self.magnitude[y as usize * self.width + x as usize]
    }

    fn max(&self) -> f32 {
        self.magnitude.iter().copied().fold(0.0, f32::max)
    }
}

/// A separable Gaussian blur (edges replicated).
fn gaussian(src: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 || w == 0 || h == 0 {
        return src.to_vec();
    }
    let r = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f32> = (-r..=r).map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (j, k) in kernel.iter().enumerate() {
                let xx = (x as i64 + j as i64 - r).clamp(0, w as i64 - 1) as usize;
                acc += k * src[y * w + xx];
            }
            tmp[y * w + x] = acc;
        }
    }
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (j, k) in kernel.iter().enumerate() {
                let yy = (y as i64 + j as i64 - r).clamp(0, h as i64 - 1) as usize;
                acc += k * tmp[yy * w + x];
            }
            out[y * w + x] = acc;
        }
    }
    out
}

/// The snake's parameters (`[vision.shape] snake_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnakeSettings {
    pub iterations: usize,
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
    /// Pressure κ: a point on pixels darker than the threshold moves towards
    /// the contour's centre, one on brighter pixels away from it (0: off,
    /// Williams & Shah's snake as published).
    pub kappa: f64,
    pub step_px: usize,
}

impl Default for SnakeSettings {
    /// Williams & Shah's weights (α = β = 1, γ = 1.2) and the paper's 35 iterations.
    fn default() -> Self {
        Self { iterations: 35, alpha: 1.0, beta: 1.0, gamma: 1.2, kappa: 0.6, step_px: 1 }
    }
}

/// The image term's normaliser never falls below this many DN/px: in a flat
/// neighbourhood the noise does not turn into a pull.
pub const MIN_EDGE_SPREAD: f32 = 5.0;
/// Curvature (of unit tangents, 0..4) above which a point may be a corner.
pub const CORNER_CURVATURE: f64 = 0.25;
/// A corner must sit on an edge at least this fraction of the strongest.
pub const CORNER_EDGE_FRACTION: f32 = 0.3;
/// Fewer points than this fraction moving in a pass: converged.
pub const STILL_FRACTION: f64 = 0.03;

/// Where the snake ended.
#[derive(Debug, Clone, PartialEq)]
pub struct SnakeResult {
    pub points: Vec<Point2<f64>>,
    /// Passes run.
    pub iterations: usize,
    /// Whether it stopped because the points stopped moving.
    pub converged: bool,
    /// Points that [`CORNER_CURVATURE`] let bend (β_i = 0) at the end.
    pub corners: usize,
    /// The mean edge strength |∇I| under the final contour, DN/px: low when
    /// it found no edge to settle on.
    pub mean_edge: f64,
}

/// Runs the greedy snake from `initial` (a closed contour, pixels of
/// `edges`); the pressure term splits bright from dark at `threshold` DN.
#[must_use]
pub fn greedy(edges: &EdgeMap, initial: &[Point2<f64>], s: &SnakeSettings, threshold: f32) -> SnakeResult {
    let n = initial.len();
    let mut v: Vec<(i32, i32)> = initial.iter().map(|p| (p.x.round() as i32, p.y.round() as i32)).collect();
    if n < 3 {
        return SnakeResult {
            points: initial.to_vec(),
            iterations: 0,
            converged: false,
            corners: 0,
            mean_edge: 0.0,
        };
    }
    let mut beta = vec![s.beta; n];
    let edge_max = edges.max();
    let step = s.step_px as i32;
    let side = (2 * step + 1) as usize;
    let mut e_cont = vec![0f64; side * side];
    let mut e_curv = vec![0f64; side * side];
    let mut e_img = vec![0f32; side * side];
    let mut iterations = 0;
    let mut converged = false;
    while iterations < s.iterations {
        iterations += 1;
        let d_mean = (0..n).map(|i| dist(v[i], v[(i + n - 1) % n])).sum::<f64>() / n as f64;
        let centre = v.iter().fold((0.0, 0.0), |a, p| (a.0 + f64::from(p.0), a.1 + f64::from(p.1)));
        let centre = (centre.0 / n as f64, centre.1 / n as f64);
        let from_centre = |c: (i32, i32)| (f64::from(c.0) - centre.0).hypot(f64::from(c.1) - centre.1);
        let mut moved = 0usize;
        for i in 0..n {
            let prev = v[(i + n - 1) % n];
            let next = v[(i + 1) % n];
            let (cx, cy) = v[i];
            // Outside the paint: shrink (+1); on it: grow (−1).
            let sign = if edges.intensity_at(cx, cy) < threshold { 1.0 } else { -1.0 };
            let r_here = from_centre((cx, cy));
            for dy in -step..=step {
                for dx in -step..=step {
                    let k = ((dy + step) as usize) * side + (dx + step) as usize;
                    let c = (cx + dx, cy + dy);
                    e_cont[k] = (d_mean - dist(c, prev)).abs();
                    let (ax, ay) = (prev.0 - 2 * c.0 + next.0, prev.1 - 2 * c.1 + next.1);
                    e_curv[k] = f64::from(ax * ax + ay * ay);
                    e_img[k] = edges.at(c.0, c.1);
                }
            }
            let cont_max = e_cont.iter().copied().fold(0.0, f64::max).max(1e-12);
            let curv_max = e_curv.iter().copied().fold(0.0, f64::max).max(1e-12);
            let (img_min, img_max) =
                e_img.iter().fold((f32::INFINITY, 0f32), |(lo, hi), &m| (lo.min(m), hi.max(m)));
            let spread = (img_max - img_min).max(MIN_EDGE_SPREAD);
            let mut best = (f64::INFINITY, (cx, cy));
            for dy in -step..=step {
                for dx in -step..=step {
                    let k = ((dy + step) as usize) * side + (dx + step) as usize;
                    let c = (cx + dx, cy + dy);
                    let pressure = sign * (from_centre(c) - r_here) / f64::from(step);
                    let energy = s.alpha * e_cont[k] / cont_max
                        + beta[i] * e_curv[k] / curv_max
                        + s.gamma * f64::from((img_min - e_img[k]) / spread)
                        + s.kappa * pressure;
                    // Ties keep the point where it is (visited first below).
                    let here = dx == 0 && dy == 0;
                    if energy < best.0 - 1e-12 || (here && energy <= best.0 + 1e-12) {
                        best = (energy, (cx + dx, cy + dy));
                    }
                }
            }
            if best.1 != v[i] {
                v[i] = best.1;
                moved += 1;
            }
        }
        // Corner relaxation: β_i = 0 at sharp bends on strong edges.
        let curvature: Vec<f64> =
            (0..n).map(|i| tangent_turn(v[(i + n - 1) % n], v[i], v[(i + 1) % n])).collect();
        for i in 0..n {
            let (cp, cn) = (curvature[(i + n - 1) % n], curvature[(i + 1) % n]);
            let c = curvature[i];
            let strong = edges.at(v[i].0, v[i].1) > CORNER_EDGE_FRACTION * edge_max;
            if c > cp && c > cn && c > CORNER_CURVATURE && strong {
                beta[i] = 0.0;
            }
        }
        if (moved as f64) < STILL_FRACTION * n as f64 {
            converged = true;
            break;
        }
    }
    SnakeResult {
        points: v.iter().map(|&(x, y)| Point2::new(f64::from(x), f64::from(y))).collect(),
        iterations,
        converged,
        corners: beta.iter().filter(|b| **b == 0.0).count(),
        mean_edge: v.iter().map(|&(x, y)| f64::from(edges.at(x, y))).sum::<f64>() / n as f64,
    }
}

fn dist(a: (i32, i32), b: (i32, i32)) -> f64 {
    f64::from(a.0 - b.0).hypot(f64::from(a.1 - b.1))
}

/// |u_i/|u_i| − u_{i+1}/|u_{i+1}||²: 0 on a straight run, 2 at a right angle.
fn tangent_turn(prev: (i32, i32), here: (i32, i32), next: (i32, i32)) -> f64 {
    let u = (f64::from(here.0 - prev.0), f64::from(here.1 - prev.1));
    let w = (f64::from(next.0 - here.0), f64::from(next.1 - here.1));
    let (nu, nw) = (u.0.hypot(u.1), w.0.hypot(w.1));
    if nu < 1e-9 || nw < 1e-9 {
        return 0.0;
    }
    (u.0 / nu - w.0 / nw).powi(2) + (u.1 / nu - w.1 / nw).powi(2)
}

/// `n` points evenly spaced along the closed polygon `corners`.
#[must_use]
pub fn sample_polygon(corners: &[Point2<f64>], n: usize) -> Vec<Point2<f64>> {
    let m = corners.len();
    if m < 2 || n == 0 {
        return corners.to_vec();
    }
    let lengths: Vec<f64> = (0..m).map(|i| (corners[(i + 1) % m] - corners[i]).norm()).collect();
    let total: f64 = lengths.iter().sum();
    (0..n)
        .map(|k| {
            let mut s = total * k as f64 / n as f64;
            let mut i = 0;
            while i + 1 < m && s > lengths[i] {
                s -= lengths[i];
                i += 1;
            }
            let t = if lengths[i] > 0.0 { s / lengths[i] } else { 0.0 };
            corners[i] + (corners[(i + 1) % m] - corners[i]) * t
        })
        .collect()
}

/// `points` scaled by `factor` about their centroid.
#[must_use]
pub fn grow(points: &[Point2<f64>], factor: f64) -> Vec<Point2<f64>> {
    if points.is_empty() {
        return Vec::new();
    }
    let c = points.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / points.len() as f64;
    points.iter().map(|p| Point2::from(c + (p.coords - c) * factor)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bright axis-aligned rectangle on a darker ground.
    fn rectangle(w: usize, h: usize, x0: usize, y0: usize, x1: usize, y1: usize) -> Vec<f32> {
        let mut g = vec![110f32; w * h];
        for y in y0..y1 {
            for x in x0..x1 {
                g[y * w + x] = 225.0;
            }
        }
        g
    }

    #[test]
    fn closes_onto_a_rectangle_from_outside() {
        let g = rectangle(120, 100, 30, 25, 94, 75);
        let edges = EdgeMap::from_gray(&g, 120, 100, 1.5);
        let truth = [
            Point2::new(29.5, 24.5),
            Point2::new(93.5, 24.5),
            Point2::new(93.5, 74.5),
            Point2::new(29.5, 74.5),
        ];
        let init = grow(&sample_polygon(&truth, 48), 1.1);
        let r = greedy(&edges, &init, &SnakeSettings::default(), edges.otsu_threshold());
        // Every point ends within 1.5 px of the rectangle's outline.
        for p in &r.points {
            let dx = (p.x - 29.5).abs().min((p.x - 93.5).abs());
            let dy = (p.y - 24.5).abs().min((p.y - 74.5).abs());
            let on_side =
                (dx <= 1.5 && (24.0..=75.0).contains(&p.y)) || (dy <= 1.5 && (29.0..=94.0).contains(&p.x));
            assert!(on_side, "{p:?} is off the outline after {} passes", r.iterations);
        }
    }

    #[test]
    fn without_edges_it_shrinks_so_the_edges_are_what_stop_it() {
        let edges = EdgeMap::from_gray(&vec![100f32; 60 * 60], 60, 60, 1.0);
        let square = [
            Point2::new(10.0, 10.0),
            Point2::new(50.0, 10.0),
            Point2::new(50.0, 50.0),
            Point2::new(10.0, 50.0),
        ];
        let init = sample_polygon(&square, 40);
        // Williams & Shah's terms alone (no pressure): the curvature term rounds the corners off.
        let r = greedy(&edges, &init, &SnakeSettings { kappa: 0.0, ..SnakeSettings::default() }, 128.0);
        let radius = |pts: &[Point2<f64>]| {
            pts.iter().map(|p| (p - Point2::new(30.0, 30.0)).norm()).sum::<f64>() / pts.len() as f64
        };
        assert!(radius(&r.points) < radius(&init) - 1.0, "{} -> {}", radius(&init), radius(&r.points));
    }
}
