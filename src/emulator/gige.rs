//! The FFI edge: libaravis's own GigE Vision fake camera
//! (`arv_gv_fake_camera_new_full`) serving pixels this program supplies,
//! through the fill callback `arv_fake_camera_set_fill_pattern` installs.
//! This is the only module of the crate with `unsafe`.
//!
//! The callback runs on the fake camera's thread once per frame, at the
//! frame rate the client set. It does no rendering: it copies the latest
//! finished mosaic out of a [`FrameSlot`] into the buffer the fake is about
//! to send (waiting, bounded, for one it has not sent: the slot's doc), and
//! stamps the buffer with the time that mosaic's screen was captured.

use std::ffi::c_void;
use std::sync::Arc;

use aravis::glib::translate::ToGlibPtr;
use aravis_sys as ffi;

use super::slot::{BAYER_RG8, FrameSlot};

/// Registers of the fake camera's own GenICam description (libaravis
/// `arvfakecamera.h`), written once at start so that the device presents
/// the emulated sensor.
mod reg {
    pub const SENSOR_WIDTH: u32 = 0x11c;
    pub const SENSOR_HEIGHT: u32 = 0x118;
    pub const WIDTH: u32 = 0x100;
    pub const HEIGHT: u32 = 0x104;
    pub const PIXEL_FORMAT: u32 = 0x128;
    pub const FRAME_PERIOD_US: u32 = 0x138;
    /// GigE Vision bootstrap registers: manufacturer and model names, 32 bytes each.
    pub const MANUFACTURER_NAME: u32 = 0x48;
    pub const MODEL_NAME: u32 = 0x68;
}

/// What the device presents.
#[derive(Debug, Clone, PartialEq)]
pub struct Identity {
    pub interface: String,
    pub serial: String,
    pub vendor: String,
    pub model: String,
    pub width: u32,
    pub height: u32,
    pub frame_rate_hz: f64,
}

/// A running fake GigE Vision camera; stops when dropped.
pub struct FakeGigE {
    gv: Option<aravis::GvFakeCamera>,
    fake: aravis::FakeCamera,
    slot: *const FrameSlot,
}

// SAFETY: the GObjects are reference counted with atomic counts and the fake
// camera guards its own state; the raw slot pointer is an `Arc<FrameSlot>`
// (itself `Send + Sync`) this handle owns until `drop`.
unsafe impl Send for FakeGigE {}

impl FakeGigE {
    /// Starts serving `id` on its interface with frames from `slot`.
    pub fn start(id: &Identity, slot: Arc<FrameSlot>) -> Result<Self, String> {
        let gv = aravis::GvFakeCamera::new_full(Some(&id.interface), Some(&id.serial), None);
        if !gv.is_running() {
            return Err(format!("the fake camera could not listen on {}:3956 (GVCP)", id.interface));
        }
        let fake = gv.fake_camera().ok_or("the fake camera has no device")?;
        for (addr, value) in [
            (reg::SENSOR_WIDTH, id.width),
            (reg::SENSOR_HEIGHT, id.height),
            (reg::WIDTH, id.width),
            (reg::HEIGHT, id.height),
            (reg::PIXEL_FORMAT, BAYER_RG8),
            (reg::FRAME_PERIOD_US, (1e6 / id.frame_rate_hz).round() as u32),
        ] {
            if !fake.write_register(addr, value) {
                return Err(format!("cannot write the fake camera's register {addr:#x}"));
            }
        }
        let raw: *mut ffi::ArvFakeCamera = fake.to_glib_none().0;
        for (addr, text) in [(reg::MANUFACTURER_NAME, &id.vendor), (reg::MODEL_NAME, &id.model)] {
            let mut field = [0u8; 32];
            let n = text.len().min(31);
            field[..n].copy_from_slice(&text.as_bytes()[..n]);
            // SAFETY: `raw` is the live fake camera; the 32-byte field lies
            // inside its 64 KiB register memory and is copied from `field`.
            let ok = unsafe { ffi::arv_fake_camera_write_memory(raw, addr, 32, field.as_mut_ptr().cast()) };
            if ok == 0 {
                return Err(format!("cannot write the fake camera's bootstrap field {addr:#x}"));
            }
        }
        let slot = Arc::into_raw(slot);
        // SAFETY: `slot` stays valid until `drop` has removed the callback
        // (under the fake's fill mutex, so no call is running then).
        unsafe { ffi::arv_fake_camera_set_fill_pattern(raw, Some(fill), slot.cast_mut().cast()) };
        Ok(Self { gv: Some(gv), fake, slot })
    }

    /// The frame period the client set (`AcquisitionFrameRate` is this
    /// register of the fake's GenICam description), µs.
    #[must_use]
    pub fn frame_period_us(&self) -> Option<u32> {
        self.fake.read_register(reg::FRAME_PERIOD_US).filter(|&p| p > 0)
    }

    #[must_use]
    pub fn is_running(&self) -> bool {
        self.gv.as_ref().is_some_and(aravis::GvFakeCamera::is_running)
    }
}

impl Drop for FakeGigE {
    fn drop(&mut self) {
        let raw: *mut ffi::ArvFakeCamera = self.fake.to_glib_none().0;
        // SAFETY: back to the fake's own pattern; this takes the fill mutex,
        // so once it returns no callback uses the slot.
        unsafe { ffi::arv_fake_camera_set_fill_pattern(raw, None, std::ptr::null_mut()) };
        self.gv = None;
        // SAFETY: the pointer came from `Arc::into_raw` in `start` and nothing else holds it now.
        drop(unsafe { Arc::from_raw(self.slot) });
    }
}

/// The fill callback: hands the buffer's pixels to the slot as a slice.
unsafe extern "C" fn fill(
    buffer: *mut ffi::ArvBuffer,
    user: *mut c_void,
    exposure_us: u32,
    gain: u32,
    pixel_format: ffi::ArvPixelFormat,
) {
    if buffer.is_null() || user.is_null() {
        return;
    }
    // SAFETY: `user` is the `FrameSlot` installed in `start`, alive until
    // the callback is removed; `buffer` is the fake's buffer for this frame.
    let slot = unsafe { &*(user as *const FrameSlot) };
    let (w, h, x, y) = unsafe {
        (
            ffi::arv_buffer_get_image_width(buffer),
            ffi::arv_buffer_get_image_height(buffer),
            ffi::arv_buffer_get_image_x(buffer),
            ffi::arv_buffer_get_image_y(buffer),
        )
    };
    let (Ok(w), Ok(h), Ok(x), Ok(y)) =
        (u32::try_from(w), u32::try_from(h), u32::try_from(x), u32::try_from(y))
    else {
        return;
    };
    let bits = (pixel_format >> 16) & 0xff;
    if bits != 8 {
        slot.note_unsupported(pixel_format);
        return;
    }
    let mut size = 0usize;
    // SAFETY: the fake allocated this buffer for the payload of the current
    // width, height and pixel format (width·height bytes at 8 bits per
    // pixel), the values these getters return; `size` (the received size)
    // is only used to refuse a buffer known to be smaller.
    let data = unsafe { ffi::arv_buffer_get_data(buffer, &mut size) };
    let len = w as usize * h as usize;
    if data.is_null() || (size != 0 && size < len) {
        return;
    }
    // SAFETY: see above: `len` bytes at `data` belong to the buffer, which
    // nothing else touches while the fake fills it.
    let dst = unsafe { std::slice::from_raw_parts_mut(data, len) };
    if let Some(exposure_ns) = slot.fill(dst, [x, y, w, h], pixel_format, exposure_us, gain) {
        // The fake stamped the buffer when the fill began; the picture is
        // from when its screen was captured, and the GVSP leader the fake
        // sends next carries this timestamp.
        // SAFETY: `buffer` is the fake's buffer for this frame (above).
        unsafe { ffi::arv_buffer_set_timestamp(buffer, exposure_ns) };
    }
}
