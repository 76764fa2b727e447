//! The hand-over between the renderer's thread and the fake camera's
//! thread: the latest finished mosaic with the time its screen was
//! captured, and the exposure and gain the camera's client set (the fake's
//! registers, reported by each fill).
//!
//! A real camera exposes a new picture every frame period. The emulator
//! renders each picture in software, and on a slow or busy machine that
//! takes longer than the period the client set (65-76 ms a frame on a
//! 2-core 2.0 GHz Xeon against 33 ms at 30 frames/s). Serving the last
//! mosaic again would hand the client the same picture two or three times
//! under new timestamps, and a tracker fed stale pictures closes its loop
//! on old positions. So a fill waits (up to `fresh_wait`) for a mosaic it
//! has not served yet, and stamps the frame with the moment that mosaic's
//! screen was captured: the frame rate drops to what the renderer keeps
//! up with, and every frame's timestamp says when its picture was taken.
//! Only a renderer stalled for longer than `fresh_wait` gets a picture
//! served twice, and those are counted.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// GenICam PFNC code of BayerRG8: the mosaic the slot holds, and the
/// camera's pixel format by default.
pub const BAYER_RG8: u32 = 0x0108_0009;
/// GenICam PFNC code of Mono8: the other format a client may ask for.
pub const MONO8: u32 = 0x0108_0001;

/// A finished mosaic and when its screen was captured.
struct Published {
    mosaic: Arc<[u8]>,
    /// Counts publications from 1, so a fill knows whether it served this one.
    generation: u64,
    /// Wall-clock time of the screen capture, ns since the Unix epoch.
    exposure_ns: u64,
}

/// The latest mosaic of a `width` x `height` sensor.
pub struct FrameSlot {
    pub width: u32,
    pub height: u32,
    latest: Mutex<Option<Published>>,
    published: Condvar,
    /// The longest a fill waits for a mosaic it has not served.
    fresh_wait: Duration,
    last_served: AtomicU64,
    exposure_us: AtomicU32,
    gain: AtomicU32,
    served: AtomicU64,
    repeated: AtomicU64,
    unsupported: AtomicBool,
}

impl FrameSlot {
    /// A slot whose fills wait up to `fresh_wait` for a new mosaic
    /// (`Duration::ZERO`: serve whatever is latest, at once).
    #[must_use]
    pub fn new(width: u32, height: u32, exposure_us: u32, fresh_wait: Duration) -> Self {
        Self {
            width,
            height,
            latest: Mutex::new(None),
            published: Condvar::new(),
            fresh_wait,
            last_served: AtomicU64::new(0),
            exposure_us: AtomicU32::new(exposure_us),
            gain: AtomicU32::new(0),
            served: AtomicU64::new(0),
            repeated: AtomicU64::new(0),
            unsupported: AtomicBool::new(false),
        }
    }

    /// Makes `mosaic` (width·height BayerRG8 bytes), whose screen was
    /// captured at `exposure_ns` (wall clock, ns since the Unix epoch), the
    /// image the next frame carries.
    pub fn publish(&self, mosaic: Arc<[u8]>, exposure_ns: u64) {
        if let Ok(mut l) = self.latest.lock() {
            let generation = l.as_ref().map_or(1, |p| p.generation + 1);
            *l = Some(Published { mosaic, generation, exposure_ns });
            self.published.notify_all();
        }
    }

    /// Frames served with a mosaic an earlier frame had already carried
    /// (the renderer fell behind by more than the fresh wait).
    #[must_use]
    pub fn repeated(&self) -> u64 {
        self.repeated.load(Ordering::Relaxed)
    }

    /// The client's exposure (µs) and raw gain at the last fill.
    #[must_use]
    pub fn exposure_and_gain(&self) -> (u32, u32) {
        (self.exposure_us.load(Ordering::Relaxed), self.gain.load(Ordering::Relaxed))
    }

    /// Frames the fake camera has sent with a rendered image.
    #[must_use]
    pub fn served(&self) -> u64 {
        self.served.load(Ordering::Relaxed)
    }

    pub(super) fn note_unsupported(&self, pixel_format: u32) {
        if !self.unsupported.swap(true, Ordering::Relaxed) {
            tracing::warn!(
                pixel_format = format!("{pixel_format:#010x}"),
                "the client chose a pixel format the emulator does not render (BayerRG8 or Mono8)"
            );
        }
    }

    /// Copies the region `[x, y, w, h]` of the latest mosaic into `dst`
    /// (w·h bytes), once there is one this slot has not served (waiting up
    /// to the fresh wait), and returns that mosaic's exposure time (ns since
    /// the Unix epoch) for the frame's timestamp. Mono8 gets the raw mosaic
    /// values. Before the first image, or for a region outside the sensor,
    /// the frame is black and there is no exposure time.
    pub fn fill(
        &self,
        dst: &mut [u8],
        [x, y, w, h]: [u32; 4],
        pixel_format: u32,
        exposure_us: u32,
        gain: u32,
    ) -> Option<u64> {
        self.exposure_us.store(exposure_us, Ordering::Relaxed);
        self.gain.store(gain, Ordering::Relaxed);
        if pixel_format != BAYER_RG8 && pixel_format != MONO8 {
            self.note_unsupported(pixel_format);
        }
        let (src, generation, exposure_ns) = {
            let last = self.last_served.load(Ordering::Relaxed);
            let deadline = Instant::now() + self.fresh_wait;
            let mut l = self.latest.lock().ok()?;
            // Bounded: at most `fresh_wait` in all, spurious wake-ups included.
            while l.as_ref().is_some_and(|p| p.generation == last) {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                l = self.published.wait_timeout(l, left).ok()?.0;
            }
            match l.as_ref() {
                Some(p) => (p.mosaic.clone(), p.generation, p.exposure_ns),
                None => {
                    dst.fill(0);
                    return None;
                }
            }
        };
        let (sw, sh) = (self.width as usize, self.height as usize);
        let (x, y, w, h) = (x as usize, y as usize, w as usize, h as usize);
        if x + w > sw || y + h > sh || dst.len() < w * h {
            dst.fill(0);
            return None;
        }
        for r in 0..h {
            dst[r * w..(r + 1) * w].copy_from_slice(&src[(y + r) * sw + x..(y + r) * sw + x + w]);
        }
        if self.last_served.swap(generation, Ordering::Relaxed) == generation {
            self.repeated.fetch_add(1, Ordering::Relaxed);
        }
        self.served.fetch_add(1, Ordering::Relaxed);
        Some(exposure_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_of_the_latest_mosaic_is_copied() {
        let slot = FrameSlot::new(4, 3, 8000, Duration::ZERO);
        let mut dst = vec![9u8; 4];
        assert_eq!(slot.fill(&mut dst, [0, 0, 2, 2], BAYER_RG8, 5000, 3), None);
        assert_eq!(dst, [0, 0, 0, 0], "black before the first image");
        slot.publish((0u8..12).collect::<Vec<_>>().into(), 77);
        assert_eq!(slot.fill(&mut dst, [1, 1, 2, 2], BAYER_RG8, 5000, 3), Some(77));
        assert_eq!(dst, [5, 6, 9, 10]);
        assert_eq!(slot.exposure_and_gain(), (5000, 3));
        assert_eq!(slot.served(), 1);
        assert_eq!(slot.repeated(), 0);
    }

    /// A fill waits for a mosaic it has not served and carries that
    /// mosaic's capture time; with none coming, it serves the last one
    /// again after the wait, and counts it.
    #[test]
    fn a_fill_waits_for_a_new_mosaic_and_carries_its_capture_time() {
        let slot = Arc::new(FrameSlot::new(2, 1, 8000, Duration::from_millis(400)));
        let mut dst = vec![0u8; 2];
        slot.publish(vec![1u8, 2].into(), 1_000);
        assert_eq!(slot.fill(&mut dst, [0, 0, 2, 1], BAYER_RG8, 5000, 0), Some(1_000));
        let publisher = {
            let slot = slot.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(100));
                slot.publish(vec![3u8, 4].into(), 2_000);
            })
        };
        let t = Instant::now();
        assert_eq!(slot.fill(&mut dst, [0, 0, 2, 1], BAYER_RG8, 5000, 0), Some(2_000));
        let waited = t.elapsed();
        publisher.join().unwrap();
        assert_eq!(dst, [3, 4], "the new mosaic, not the one already served");
        assert!(waited >= Duration::from_millis(50) && waited < Duration::from_millis(400), "{waited:?}");
        assert_eq!(slot.repeated(), 0);
        // Nothing new: after the wait, the same mosaic again, counted.
        let t = Instant::now();
        assert_eq!(slot.fill(&mut dst, [0, 0, 2, 1], BAYER_RG8, 5000, 0), Some(2_000));
        assert!(t.elapsed() >= Duration::from_millis(400), "{:?}", t.elapsed());
        assert_eq!((slot.served(), slot.repeated()), (3, 1));
    }
}
