//! The hand-over from a producer thread to the consumer: the latest frame(s).
//!
//! A stale frame is worthless to a pose estimator, so there is no queue that
//! could grow: with the default depth of one, a new frame replaces one the
//! consumer has not taken yet, and the replacement is counted as a frame
//! dropped downstream. A recorder, which wants every frame and can ride out
//! a short stall, asks for a few frames of depth; the oldest frame is then
//! the one dropped (and counted) when the consumer falls that far behind.

use std::collections::VecDeque;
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
    frames: VecDeque<Frame>,
    /// Incremented per loss; the consumer reports each value once.
    losses: u64,
    /// `Some` while the producer has no camera, with the reason.
    lost: Option<String>,
    dropped: u64,
    closed: bool,
}

/// A bounded hand-over (depth frames, default 1) and a condition variable.
pub struct Latest {
    slot: Mutex<Slot>,
    cond: Condvar,
    depth: usize,
}

impl Default for Latest {
    fn default() -> Self {
        Self::with_depth(1)
    }
}

impl Latest {
    /// Keeps up to `depth` (at least 1) untaken frames.
    #[must_use]
    pub fn with_depth(depth: usize) -> Self {
        Self { slot: Mutex::default(), cond: Condvar::new(), depth: depth.max(1) }
    }

    fn lock(&self) -> MutexGuard<'_, Slot> {
        // A panicking producer leaves a consistent slot (plain stores), so poisoning is not fatal.
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Producer: publish a frame, dropping (and counting) the oldest untaken one when full.
    pub fn publish(&self, frame: Frame) {
        let mut s = self.lock();
        if s.frames.len() >= self.depth {
            s.frames.pop_front();
            s.dropped += 1;
        }
        s.frames.push_back(frame);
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
            if let Some(frame) = s.frames.pop_front() {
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

    #[test]
    fn a_deeper_handover_keeps_the_newest_frames_in_order() {
        let l = Latest::with_depth(3);
        let mut seen = 0;
        for i in 0..5 {
            l.publish(frame(i));
        }
        assert_eq!(l.dropped(), 2);
        for want in 2..5 {
            let Some(Handover::Frame(f)) = l.wait(&mut seen, Duration::ZERO) else { panic!() };
            assert_eq!(f.seq, want);
        }
    }
}
