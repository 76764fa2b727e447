//! The hand-over from a producer thread to the consumer: the latest frame(s).
//!
//! A stale frame is worthless to a pose estimator, so there is no queue that
//! could grow: with the default depth of one, a new frame replaces one the
//! consumer has not taken yet, and the replacement is counted as a frame
//! dropped downstream. A recorder, which wants every frame and can ride out
//! a short stall, asks for a few frames of depth; the oldest frame is then
//! the one dropped (and counted) when the consumer falls that far behind.
//!
//! A file source (a replay measured as fast as possible) wants the opposite:
//! every frame, and a producer that waits for the consumer rather than
//! running ahead. [`Latest::lossless`] gives that: `publish` blocks while the
//! hand-over is full, and a reported loss keeps its place between the frames
//! around it (the producer waits until the frames before it are taken), so a
//! consumer that writes one row per frame or error sees them in source order.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::{Frame, SourceFault};

/// What the consumer finds when it waits.
#[derive(Debug)]
pub enum Handover {
    Frame(Frame),
    /// The producer reported a loss (once per loss), and why.
    Lost(SourceFault),
    /// Nothing new within the wait; `Some(why)` while the source is lost.
    Timeout(Option<SourceFault>),
}

#[derive(Default)]
struct Slot {
    frames: VecDeque<Frame>,
    /// Incremented per loss; the consumer reports each value once.
    losses: u64,
    /// `Some` while the producer has no camera, with the reason.
    lost: Option<SourceFault>,
    /// The last loss reported (kept once frames flow again, for a consumer
    /// that takes the loss after them).
    last_fault: Option<SourceFault>,
    dropped: u64,
    closed: bool,
    /// Lossless mode: losses the consumer has taken (a loss is reported only
    /// after the previous one was taken, so none is folded into another).
    losses_taken: u64,
}

/// A bounded hand-over (depth frames, default 1) and a condition variable.
pub struct Latest {
    slot: Mutex<Slot>,
    cond: Condvar,
    /// Lossless mode: signalled when the consumer takes something or hangs up.
    space: Condvar,
    depth: usize,
    lossless: bool,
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
        Self {
            slot: Mutex::default(),
            cond: Condvar::new(),
            space: Condvar::new(),
            depth: depth.max(1),
            lossless: false,
        }
    }

    /// Keeps up to `depth` (at least 1) untaken frames and makes the producer
    /// wait when they are all untaken: nothing is dropped, and losses stay in
    /// order with the frames (for file sources, whose every frame counts).
    #[must_use]
    pub fn lossless(depth: usize) -> Self {
        Self { lossless: true, ..Self::with_depth(depth) }
    }

    fn lock(&self) -> MutexGuard<'_, Slot> {
        // A panicking producer leaves a consistent slot (plain stores), so poisoning is not fatal.
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Lossless mode: waits until `ready` holds or the hand-over is closed.
    fn wait_for_space<'a>(
        &self,
        mut s: MutexGuard<'a, Slot>,
        ready: impl Fn(&Slot) -> bool,
    ) -> MutexGuard<'a, Slot> {
        while self.lossless && !s.closed && !ready(&s) {
            s = self.space.wait(s).unwrap_or_else(PoisonError::into_inner);
        }
        s
    }

    /// Producer: publish a frame. Latest-only: drops (and counts) the oldest
    /// untaken one when full. Lossless: waits for room. False (and the frame
    /// discarded) once the hand-over is closed, e.g. the consumer hung up.
    pub fn publish(&self, frame: Frame) -> bool {
        let depth = self.depth;
        let s = self.lock();
        let mut s = self.wait_for_space(s, |s| s.frames.len() < depth && s.losses_taken == s.losses);
        if s.closed {
            return false;
        }
        if s.frames.len() >= self.depth {
            s.frames.pop_front();
            s.dropped += 1;
        }
        s.frames.push_back(frame);
        s.lost = None;
        self.cond.notify_all();
        true
    }

    /// Producer: the source is lost (or still cannot connect), for `reason`.
    /// Lossless: first waits until the frames before it are taken.
    pub fn report_lost(&self, reason: crate::camera::CameraError) {
        let reason = SourceFault::new(reason);
        let s = self.lock();
        let mut s = self.wait_for_space(s, |s| s.frames.is_empty() && s.losses_taken == s.losses);
        s.losses += 1;
        s.lost = Some(reason.clone());
        s.last_fault = Some(reason);
        self.cond.notify_all();
    }

    /// No more frames will come (the producer ended), or none are wanted (the
    /// consumer hung up): wakes both sides; later publishes are refused.
    pub fn close(&self) {
        self.lock().closed = true;
        self.cond.notify_all();
        self.space.notify_all();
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
                self.space.notify_all();
                return Some(Handover::Frame(frame));
            }
            if s.losses != *seen_losses
                && let Some(fault) = s.last_fault.clone()
            {
                *seen_losses = s.losses;
                s.losses_taken = s.losses;
                self.space.notify_all();
                return Some(Handover::Lost(fault));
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

    fn lost(reason: &str) -> crate::camera::CameraError {
        crate::camera::CameraError::Lost { camera: "test".into(), reason: reason.into() }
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
        l.report_lost(lost("gone"));
        assert!(
            matches!(l.wait(&mut seen, Duration::ZERO), Some(Handover::Lost(r)) if r.to_string() == "camera test: gone")
        );
        assert!(matches!(l.wait(&mut seen, Duration::ZERO), Some(Handover::Timeout(Some(_)))));
        l.close();
        assert!(l.wait(&mut seen, Duration::ZERO).is_none());
    }

    #[test]
    fn lossless_keeps_every_frame_and_loss_in_order_and_waits_for_the_consumer() {
        let l = std::sync::Arc::new(Latest::lossless(2));
        let producer = {
            let l = l.clone();
            std::thread::spawn(move || {
                for i in 0..50 {
                    if i % 10 == 5 {
                        l.report_lost(lost(&format!("bad {i}")));
                        l.report_lost(lost(&format!("worse {i}")));
                    }
                    assert!(l.publish(frame(i)));
                }
                l.close();
            })
        };
        let mut seen = 0;
        let mut got = Vec::new();
        while let Some(h) = l.wait(&mut seen, Duration::from_secs(5)) {
            match h {
                Handover::Frame(f) => got.push(format!("{}", f.seq)),
                Handover::Lost(r) => got.push(r.to_string()),
                Handover::Timeout(_) => panic!("the producer stalled"),
            }
            // A slow consumer: the producer must wait, not drop.
            std::thread::sleep(Duration::from_micros(200));
        }
        producer.join().unwrap();
        let mut want = Vec::new();
        for i in 0..50 {
            if i % 10 == 5 {
                want.push(format!("camera test: bad {i}"));
                want.push(format!("camera test: worse {i}"));
            }
            want.push(format!("{i}"));
        }
        assert_eq!(got, want);
        assert_eq!(l.dropped(), 0);
    }

    #[test]
    fn a_consumer_hanging_up_releases_a_waiting_lossless_producer() {
        let l = std::sync::Arc::new(Latest::lossless(1));
        assert!(l.publish(frame(0)));
        let producer = {
            let l = l.clone();
            std::thread::spawn(move || l.publish(frame(1)))
        };
        std::thread::sleep(Duration::from_millis(20));
        l.close();
        assert!(!producer.join().unwrap(), "a publish after the hang-up is refused");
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
