//! Acquisition counters, shared between the acquisition thread and readers.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::camera::StreamCounters;

/// Live counters (monotonic over the life of the source, across reconnects).
#[derive(Debug, Default)]
pub struct Counters {
    pub completed: AtomicU64,
    pub failed: AtomicU64,
    pub failed_timeout: AtomicU64,
    pub failed_missing_packets: AtomicU64,
    pub failed_other: AtomicU64,
    pub underruns: AtomicU64,
    pub missing_packets: AtomicU64,
    pub resent_packets: AtomicU64,
    pub missing_frame_ids: AtomicU64,
    pub losses: AtomicU64,
    pub connects: AtomicU64,
}

impl Counters {
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    #[must_use]
    pub fn snapshot(&self, dropped_downstream: u64) -> StreamCounters {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        StreamCounters {
            completed: g(&self.completed),
            failed: g(&self.failed),
            failed_timeout: g(&self.failed_timeout),
            failed_missing_packets: g(&self.failed_missing_packets),
            failed_other: g(&self.failed_other),
            underruns: g(&self.underruns),
            missing_packets: g(&self.missing_packets),
            resent_packets: g(&self.resent_packets),
            missing_frame_ids: g(&self.missing_frame_ids),
            dropped_downstream,
            losses: g(&self.losses),
            connects: g(&self.connects),
        }
    }
}

/// Turns the camera's block ids into a 64-bit sequence and counts gaps.
///
/// GigE Vision 1.x block ids are 16 bits, 1..=65535 (0 is not used), and
/// wrap; GEV 2 extended ids are 64 bits. A jump backwards that is not a wrap
/// (the camera restarted) starts a new sequence without counting a gap.
#[derive(Debug, Default)]
pub struct FrameIds {
    last: Option<u64>,
    /// Added to 16-bit ids after each wrap.
    base: u64,
}

const GEV1_IDS: u64 = 65_535;

impl FrameIds {
    /// Feeds one id; returns (sequence number, ids missing before it).
    pub fn next(&mut self, id: u64) -> (u64, u64) {
        let Some(last) = self.last else {
            self.last = Some(id);
            return (self.base + id, 0);
        };
        let (seq, missing) = if id > last {
            (self.base + id, id - last - 1)
        } else if last <= GEV1_IDS && last > GEV1_IDS - 4096 && id < 4096 {
            // 16-bit wrap: ids run ..65534, 65535, 1, 2..
            self.base += GEV1_IDS;
            (self.base + id, GEV1_IDS - last + id.saturating_sub(1))
        } else {
            // Restarted camera (or a repeated id): a new sequence after the old one.
            self.base += last + 1;
            (self.base + id, 0)
        };
        self.last = Some(id);
        (seq, missing)
    }

    /// The sequence number of the last id fed.
    #[must_use]
    pub fn current(&self) -> u64 {
        self.base + self.last.unwrap_or(0)
    }

    /// Forget the last id (a new connection: the camera may restart its count).
    pub fn reset(&mut self) {
        if let Some(last) = self.last.take() {
            self.base += last + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_wrap_at_16_bits_and_gaps_are_counted() {
        let mut ids = FrameIds::default();
        assert_eq!(ids.next(65_533), (65_533, 0));
        assert_eq!(ids.next(65_535), (65_535, 1));
        assert_eq!(ids.next(1), (65_536, 0));
        assert_eq!(ids.next(4), (65_539, 2));
        // A restart: the sequence keeps increasing, no gap counted.
        let (seq, missing) = ids.next(1);
        assert!(seq > 65_539 && missing == 0);
        ids.reset();
        assert!(ids.next(1).0 > seq);
    }
}
