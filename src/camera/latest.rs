//! The hand-over from a producer thread to the consumer: the latest frame only.
//!
//! A stale frame is worthless to a pose estimator, so there is no queue that
//! could grow: a new frame replaces one the consumer has not taken yet, and
//! the replacement is counted as a frame dropped downstream.

use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::Frame;

/// What the consumer finds when it waits.
#[derive(Debug)]
pub enum Handover {
    Frame(Frame),
    /// The producer reported a loss (once per loss); the string says why.
    Lost(String),
    /// Nothing new within the wait; `Some(reason)` while the source is lost.
    Timeout(Option<String>),
}

#[derive(Default)]
struct Slot {
    latest: Option<Frame>,
    /// Incremented per loss; the consumer reports each value once.
    losses: u64,
    /// `Some` while the producer has no camera, with the reason.
    lost: Option<String>,
    dropped: u64,
    closed: bool,
}

/// One slot and a condition variable.
#[derive(Default)]
pub struct Latest {
    slot: Mutex<Slot>,
    cond: Condvar,
}

impl Latest {
    fn lock(&self) -> MutexGuard<'_, Slot> {
        // A panicking producer leaves a consistent slot (plain stores), so poisoning is not fatal.
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Producer: publish a frame, replacing (and counting) an untaken one.
    pub fn publish(&self, frame: Frame) {
        let mut s = self.lock();
        if s.latest.replace(frame).is_some() {
            s.dropped += 1;
        }
        s.lost = None;
        self.cond.notify_all();
    }

    /// Producer: the source is lost (or still cannot connect), for `reason`.
    pub fn report_lost(&self, reason: String) {
        let mut s = self.lock();
        s.losses += 1;
        s.lost = Some(reason);
        self.cond.notify_all();
    }

    /// Producer: no more frames will come.
    pub fn close(&self) {
        self.lock().closed = true;
        self.cond.notify_all();
    }

    /// Frames replaced before the consumer took them.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Consumer: wait up to `timeout` for a frame or a loss not yet reported
    /// (`seen_losses` is the consumer's count). `None` when closed.
    pub fn wait(&self, seen_losses: &mut u64, timeout: Duration) -> Option<Handover> {
        let deadline = Instant::now() + timeout;
        let mut s = self.lock();
        loop {
            if let Some(frame) = s.latest.take() {
                return Some(Handover::Frame(frame));
            }
            if s.losses != *seen_losses {
                *seen_losses = s.losses;
                return Some(Handover::Lost(s.lost.clone().unwrap_or_else(|| "lost".into())));
            }
            if s.closed {
                return None;
            }
            let now = Instant::now();
            if now >= deadline {
                return Some(Handover::Timeout(s.lost.clone()));
            }
            s = self.cond.wait_timeout(s, deadline - now).unwrap_or_else(PoisonError::into_inner).0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PixelFormat;

    fn frame(seq: u64) -> Frame {
        Frame::new(seq, 1, 1, PixelFormat::Mono8, vec![0u8], seq).unwrap()
    }

    #[test]
    fn only_the_latest_frame_is_kept_and_replacements_are_counted() {
        let l = Latest::default();
        let mut seen = 0;
        for i in 0..5 {
            l.publish(frame(i));
        }
        assert_eq!(l.dropped(), 4);
        let Some(Handover::Frame(f)) = l.wait(&mut seen, Duration::ZERO) else { panic!() };
        assert_eq!(f.seq, 4);
        assert!(matches!(l.wait(&mut seen, Duration::from_millis(5)), Some(Handover::Timeout(None))));
        l.report_lost("gone".into());
        assert!(matches!(l.wait(&mut seen, Duration::ZERO), Some(Handover::Lost(r)) if r == "gone"));
        assert!(matches!(l.wait(&mut seen, Duration::ZERO), Some(Handover::Timeout(Some(_)))));
        l.close();
        assert!(l.wait(&mut seen, Duration::ZERO).is_none());
    }
}
