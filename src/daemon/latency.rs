//! Frame-to-command latency, kept as a fixed histogram so that a daemon
//! running for days still reports exact-to-the-bin percentiles in constant
//! memory.

/// Frame-to-command latencies in fixed 10 µs bins up to 100 ms (and one
/// overflow bin), so a run of any length keeps constant memory and still
/// gives p50/p99 to 10 µs.
pub(super) struct LatencyHistogram {
    bins: Vec<u32>,
    overflow: u64,
    max_ms: f64,
    count: u64,
}

impl LatencyHistogram {
    const BIN_MS: f64 = 0.01;
    const BINS: usize = 10_000;

    pub(super) fn record(&mut self, ms: f64) {
        self.count += 1;
        self.max_ms = self.max_ms.max(ms);
        let i = (ms.max(0.0) / Self::BIN_MS) as usize;
        match self.bins.get_mut(i) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// The upper edge of the bin holding quantile `q`; NaN before any sample.
    pub(super) fn quantile_ms(&self, q: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = ((self.count - 1) as f64 * q).round() as u64 + 1;
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return (i + 1) as f64 * Self::BIN_MS;
            }
        }
        self.max_ms
    }
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self { bins: vec![0; Self::BINS], overflow: 0, max_ms: 0.0, count: 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles_to_the_bin() {
        let mut h = LatencyHistogram::default();
        assert!(h.quantile_ms(0.5).is_nan());
        for i in 1..=100 {
            h.record(f64::from(i) * 0.1); // 0.1 .. 10.0 ms
        }
        // The sample at index round((n-1)q) of the sorted values, to one bin
        // (the upper edge): 5.1 ms and 9.9 ms.
        let (p50, p99) = (h.quantile_ms(0.5), h.quantile_ms(0.99));
        assert!((5.1..=5.1 + 0.01 + 1e-9).contains(&p50), "{p50}");
        assert!((9.9..=9.9 + 0.01 + 1e-9).contains(&p99), "{p99}");
        h.record(500.0);
        assert_eq!(h.overflow, 1);
        assert_eq!(h.quantile_ms(1.0), 500.0);
    }
}
