//! Reading ahead on a thread of its own, for consumers that want every frame
//! (a replay as fast as possible): decoding the next frames overlaps with
//! measuring this one, and a bounded channel caps how far it reads ahead.
//! Live sources do not need it; their hand-over keeps only the latest frame.

use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;

use super::{CameraError, Frame, FrameSource};

/// A [`FrameSource`] that reads its inner source up to `depth` frames ahead.
pub struct Prefetch {
    rx: Option<Receiver<Result<Option<Frame>, CameraError>>>,
    thread: Option<JoinHandle<()>>,
    name: String,
}

impl Prefetch {
    #[must_use]
    pub fn new(mut inner: Box<dyn FrameSource>, depth: usize) -> Self {
        let name = format!("{} (read ahead {depth})", inner.describe());
        let (tx, rx) = sync_channel(depth.max(1));
        let thread = std::thread::Builder::new().name("prefetch".into()).spawn(move || {
            loop {
                let next = inner.next_frame();
                let end = matches!(next, Ok(None));
                // The consumer hung up: stop reading.
                if tx.send(next).is_err() || end {
                    break;
                }
            }
        });
        match thread {
            Ok(t) => Self { rx: Some(rx), thread: Some(t), name },
            // No thread to be had: fail the first read with the reason.
            Err(e) => {
                let (tx, rx) = sync_channel(1);
                let _ = tx.send(Err(CameraError::Io { path: "prefetch thread".into(), source: e }));
                Self { rx: Some(rx), thread: None, name }
            }
        }
    }
}

impl FrameSource for Prefetch {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        match self.rx.as_ref().map(Receiver::recv) {
            Some(Ok(r)) => r,
            // The reader thread ended after the last frame (or died).
            _ => Ok(None),
        }
    }

    fn describe(&self) -> String {
        self.name.clone()
    }
}

impl Drop for Prefetch {
    fn drop(&mut self) {
        // Dropping the receiver makes the reader's next send fail, so it stops.
        self.rx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PixelFormat;

    struct Counting(u64, u64);

    impl FrameSource for Counting {
        fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
            if self.0 == self.1 {
                return Ok(None);
            }
            self.0 += 1;
            Frame::new(self.0, 1, 1, PixelFormat::Mono8, vec![0u8], self.0).map(Some)
        }
        fn describe(&self) -> String {
            "counting".into()
        }
    }

    #[test]
    fn every_frame_in_order_then_the_end() {
        let mut p = Prefetch::new(Box::new(Counting(0, 50)), 4);
        for i in 1..=50 {
            assert_eq!(p.next_frame().unwrap().unwrap().seq, i);
        }
        assert!(p.next_frame().unwrap().is_none());
        assert!(p.next_frame().unwrap().is_none());
    }

    #[test]
    fn dropping_early_stops_the_reader() {
        let mut p = Prefetch::new(Box::new(Counting(0, u64::MAX)), 2);
        assert!(p.next_frame().unwrap().is_some());
        drop(p); // joins the reader thread; would hang if it did not stop
    }
}
