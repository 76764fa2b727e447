//! Point matching (Duan & Zhang 2015, III-B, eq. 11-12): assign detected
//! blobs to the configured LEDs by the Munkres (Hungarian) algorithm on the
//! matrix of Euclidean distances between the LEDs' predicted image positions
//! (the projection of the predicted pose) and the blobs.
//!
//! More blobs than LEDs (a red navigation light, a glint) and fewer (an
//! occluded LED) are normal. Both are handled by *gating*: the m×n distance
//! matrix is padded to a square (m+n)×(n+m) assignment in which leaving an
//! LED unmatched costs `gate_px` and leaving a blob unmatched costs nothing.
//! The optimum therefore pairs an LED with a blob only if their distance is
//! below the gate, and it minimises the total distance plus `gate_px` per
//! unmatched LED; a distractor beyond the gate is never matched.

use nalgebra::Point2;

/// Distances are clamped here instead of using infinity, which would break
/// the potentials' arithmetic.
const FORBIDDEN: f64 = 1e6;

/// Minimum-cost perfect assignment on a square `n×n` row-major cost matrix
/// (Kuhn-Munkres with row/column potentials and shortest augmenting paths,
/// O(n³)). Returns, for each row, its column. Costs must be finite.
#[must_use]
pub fn munkres_square(cost: &[f64], n: usize) -> Vec<usize> {
    debug_assert_eq!(cost.len(), n * n);
    // 1-based arrays; index 0 is the virtual start column of each augmentation.
    let mut u = vec![0.0; n + 1]; // row potentials
    let mut v = vec![0.0; n + 1]; // column potentials
    let mut row_of_col = vec![0usize; n + 1]; // 0 = free
    let mut way = vec![0usize; n + 1];
    for row in 1..=n {
        row_of_col[0] = row;
        let mut col0 = 0;
        let mut min_to = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[col0] = true;
            let r0 = row_of_col[col0];
            let mut delta = f64::INFINITY;
            let mut col1 = 0;
            for col in 1..=n {
                if !used[col] {
                    let reduced = cost[(r0 - 1) * n + (col - 1)] - u[r0] - v[col];
                    if reduced < min_to[col] {
                        min_to[col] = reduced;
                        way[col] = col0;
                    }
                    if min_to[col] < delta {
                        delta = min_to[col];
                        col1 = col;
                    }
                }
            }
            for col in 0..=n {
                if used[col] {
                    u[row_of_col[col]] += delta;
                    v[col] -= delta;
                } else {
                    min_to[col] -= delta;
                }
            }
            col0 = col1;
            if row_of_col[col0] == 0 {
                break;
            }
        }
        // Flip the augmenting path.
        loop {
            let col1 = way[col0];
            row_of_col[col0] = row_of_col[col1];
            col0 = col1;
            if col0 == 0 {
                break;
            }
        }
    }
    let mut col_of_row = vec![0; n];
    for col in 1..=n {
        if row_of_col[col] > 0 {
            col_of_row[row_of_col[col] - 1] = col - 1;
        }
    }
    col_of_row
}

/// Matches LEDs to blobs: `predicted[i]` is LED i's predicted pixel (`None`
/// if it projects behind the camera), `blobs[j]` a detection. Returns, per
/// LED, the index of its blob, or `None` if no blob lies within `gate_px`
/// of it in the optimal gated assignment (eq. 12).
#[must_use]
pub fn match_gated(
    predicted: &[Option<Point2<f64>>],
    blobs: &[Point2<f64>],
    gate_px: f64,
) -> Vec<Option<usize>> {
    let (m, n) = (predicted.len(), blobs.len());
    if m == 0 || n == 0 {
        return vec![None; m];
    }
    let gate = gate_px.clamp(1e-6, FORBIDDEN / 2.0);
    let size = m + n;
    // Row-major; rows: m LEDs then n dummies; columns: n blobs then m dummies.
    let mut cost = vec![0.0; size * size];
    for (i, p) in predicted.iter().enumerate() {
        for (j, b) in blobs.iter().enumerate() {
            // Err (eq. 11): d(p̂_i, p_j), forbidden beyond the gate.
            let d = p.map_or(FORBIDDEN, |p| (p - b).norm());
            cost[i * size + j] = if d <= gate { d } else { FORBIDDEN };
        }
        for k in 0..m {
            cost[i * size + n + k] = gate;
        }
    }
    let assignment = munkres_square(&cost, size);
    (0..m)
        .map(|i| {
            let j = assignment[i];
            (j < n && cost[i * size + j] <= gate).then_some(j)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(cost: &[f64], n: usize) -> f64 {
        fn rec(cost: &[f64], n: usize, row: usize, used: &mut Vec<bool>) -> f64 {
            if row == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..n {
                if !used[c] {
                    used[c] = true;
                    best = best.min(cost[row * n + c] + rec(cost, n, row + 1, used));
                    used[c] = false;
                }
            }
            best
        }
        rec(cost, n, 0, &mut vec![false; n])
    }

    #[test]
    fn munkres_finds_the_optimum_of_small_random_matrices() {
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as f64 / (1u64 << 31) as f64
        };
        for n in 1..=6 {
            for _ in 0..20 {
                let cost: Vec<f64> = (0..n * n).map(|_| (next() * 100.0).floor()).collect();
                let a = munkres_square(&cost, n);
                let mut seen = vec![false; n];
                for &c in &a {
                    assert!(!seen[c], "column used twice");
                    seen[c] = true;
                }
                let total: f64 = a.iter().enumerate().map(|(r, &c)| cost[r * n + c]).sum();
                assert_eq!(total, brute_force(&cost, n), "{cost:?}");
            }
        }
    }

    #[test]
    fn shuffled_noisy_detections_recover_the_identity() {
        let leds: Vec<Point2<f64>> = (0..7)
            .map(|i| {
                let a = i as f64 * 0.9;
                Point2::new(350.0 + 60.0 * a.cos(), 270.0 + 40.0 * a.sin())
            })
            .collect();
        let order = [3, 0, 6, 1, 5, 2, 4];
        let blobs: Vec<_> = order.iter().map(|&i| leds[i] + nalgebra::Vector2::new(0.8, -0.5)).collect();
        let pred: Vec<_> = leds.iter().copied().map(Some).collect();
        let m = match_gated(&pred, &blobs, 10.0);
        for (led, blob) in m.iter().enumerate() {
            assert_eq!(order[blob.unwrap()], led);
        }
    }

    #[test]
    fn distractor_beyond_the_gate_and_a_missing_led_stay_unmatched() {
        let pred = vec![Some(Point2::new(100.0, 100.0)), Some(Point2::new(200.0, 100.0)), None];
        // Blob 0 near LED 1, blob 1 a distractor 30 px from LED 0.
        let blobs = vec![Point2::new(201.0, 101.0), Point2::new(130.0, 100.0)];
        let m = match_gated(&pred, &blobs, 12.0);
        assert_eq!(m, vec![None, Some(0), None]);
        assert_eq!(match_gated(&pred, &[], 12.0), vec![None; 3]);
    }
}
