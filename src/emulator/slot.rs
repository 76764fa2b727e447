//! The hand-over between the renderer's thread and the fake camera's
//! thread: the latest finished mosaic, and the exposure and gain the
//! camera's client set (the fake's registers, reported by each fill).

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// GenICam PFNC code of BayerRG8: the mosaic the slot holds, and the
/// camera's pixel format by default.
pub const BAYER_RG8: u32 = 0x0108_0009;
/// GenICam PFNC code of Mono8: the other format a client may ask for.
pub const MONO8: u32 = 0x0108_0001;

/// The latest mosaic of a `width` x `height` sensor.
pub struct FrameSlot {
    pub width: u32,
    pub height: u32,
    latest: Mutex<Option<Arc<[u8]>>>,
    exposure_us: AtomicU32,
    gain: AtomicU32,
    served: AtomicU64,
    unsupported: AtomicBool,
}

impl FrameSlot {
    #[must_use]
    pub fn new(width: u32, height: u32, exposure_us: u32) -> Self {
        Self {
            width,
            height,
            latest: Mutex::new(None),
            exposure_us: AtomicU32::new(exposure_us),
            gain: AtomicU32::new(0),
            served: AtomicU64::new(0),
            unsupported: AtomicBool::new(false),
        }
    }

    /// Makes `mosaic` (width·height BayerRG8 bytes) the image the next frames carry.
    pub fn publish(&self, mosaic: Arc<[u8]>) {
        if let Ok(mut l) = self.latest.lock() {
            *l = Some(mosaic);
        }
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
    /// (w·h bytes). Mono8 gets the raw mosaic values. Before the first
    /// image, the frame is black.
    pub fn fill(
        &self,
        dst: &mut [u8],
        [x, y, w, h]: [u32; 4],
        pixel_format: u32,
        exposure_us: u32,
        gain: u32,
    ) {
        self.exposure_us.store(exposure_us, Ordering::Relaxed);
        self.gain.store(gain, Ordering::Relaxed);
        if pixel_format != BAYER_RG8 && pixel_format != MONO8 {
            self.note_unsupported(pixel_format);
        }
        let latest = self.latest.lock().ok().and_then(|l| l.clone());
        let Some(src) = latest else {
            dst.fill(0);
            return;
        };
        let (sw, sh) = (self.width as usize, self.height as usize);
        let (x, y, w, h) = (x as usize, y as usize, w as usize, h as usize);
        if x + w > sw || y + h > sh || dst.len() < w * h {
            dst.fill(0);
            return;
        }
        for r in 0..h {
            dst[r * w..(r + 1) * w].copy_from_slice(&src[(y + r) * sw + x..(y + r) * sw + x + w]);
        }
        self.served.fetch_add(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_of_the_latest_mosaic_is_copied() {
        let slot = FrameSlot::new(4, 3, 8000);
        let mut dst = vec![9u8; 4];
        slot.fill(&mut dst, [0, 0, 2, 2], BAYER_RG8, 5000, 3);
        assert_eq!(dst, [0, 0, 0, 0], "black before the first image");
        slot.publish((0u8..12).collect::<Vec<_>>().into());
        slot.fill(&mut dst, [1, 1, 2, 2], BAYER_RG8, 5000, 3);
        assert_eq!(dst, [5, 6, 9, 10]);
        assert_eq!(slot.exposure_and_gain(), (5000, 3));
        assert_eq!(slot.served(), 1);
    }
}
