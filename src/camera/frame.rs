//! A frame and its pixel format.

use std::sync::Arc;
use std::time::Instant;

use super::CameraError;

/// Pixel layouts the pipeline understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// One byte per pixel, grey.
    Mono8,
    /// One byte per pixel, Bayer mosaic whose first row starts R G R G
    /// (GenICam `BayerRG8`; OpenCV names this pattern by its second row: see
    /// `docs/aravis.md`, "Demosaicing BayerRG8").
    BayerRg8,
    /// One byte per pixel, Bayer mosaic whose first row starts G R G R
    /// (GenICam `BayerGR8`).
    BayerGr8,
    /// One byte per pixel, Bayer mosaic whose first row starts G B G B
    /// (GenICam `BayerGB8`).
    BayerGb8,
    /// One byte per pixel, Bayer mosaic whose first row starts B G B G
    /// (GenICam `BayerBG8`).
    BayerBg8,
    /// Three bytes per pixel, blue, green, red (OpenCV's native order).
    Bgr8,
}

impl PixelFormat {
    /// Bytes per pixel.
    #[must_use]
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Bgr8 => 3,
            _ => 1,
        }
    }

    /// Every format.
    pub const ALL: [PixelFormat; 6] = [
        PixelFormat::Mono8,
        PixelFormat::BayerRg8,
        PixelFormat::BayerGr8,
        PixelFormat::BayerGb8,
        PixelFormat::BayerBg8,
        PixelFormat::Bgr8,
    ];

    /// Its GenICam pixel format name (SFNC), as config and map files write it.
    #[must_use]
    pub fn genicam_name(self) -> &'static str {
        match self {
            PixelFormat::Mono8 => "Mono8",
            PixelFormat::BayerRg8 => "BayerRG8",
            PixelFormat::BayerGr8 => "BayerGR8",
            PixelFormat::BayerGb8 => "BayerGB8",
            PixelFormat::BayerBg8 => "BayerBG8",
            PixelFormat::Bgr8 => "BGR8",
        }
    }

    /// The format of a GenICam name ([`Self::genicam_name`]).
    #[must_use]
    pub fn from_genicam_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.genicam_name() == name)
    }

    /// Whether the pixels are a Bayer mosaic (of any of the four orders).
    #[must_use]
    pub fn is_bayer(self) -> bool {
        matches!(
            self,
            PixelFormat::BayerRg8 | PixelFormat::BayerGr8 | PixelFormat::BayerGb8 | PixelFormat::BayerBg8
        )
    }
}

/// What coding a frame's pixels went through before they reached us.
///
/// A DCT block codec (JPEG, MJPEG) codes colour at a quarter of the
/// resolution of luminance (4:2:0, what OpenCV's and most cameras' encoders
/// write) and quantises it per 8x8 block, which moves an LED's colour
/// centroid by tenths of a pixel; the vision then leans on the luminance
/// (`docs/vision.md`, "Averaging chroma and luminance"). A source that
/// decodes such pictures says so; the vision also looks for the block grid
/// itself in frames that do not say.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FrameCoding {
    /// As the sensor gave them (demosaiced, undistorted or rendered
    /// pictures included), or not known.
    #[default]
    Uncoded,
    /// Decoded from JPEG or MJPEG.
    Jpeg,
}

/// One image with its identity and time.
///
/// `seq` and the timestamps travel forward with everything computed from the
/// frame (measurement, commands, telemetry), so every stage knows when the
/// image was true and latency can be measured from `received_at`.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Frame id from the source (camera frame id, recording index).
    pub seq: u64,
    pub width: u32,
    pub height: u32,
    pub format: PixelFormat,
    /// Row-major pixels, no padding between rows. Shared, so handing the
    /// latest frame to another thread does not copy it.
    pub data: Arc<[u8]>,
    /// The camera's (or recording's) timestamp of exposure, nanoseconds.
    pub stamp_ns: u64,
    /// When this process received the frame (monotonic).
    pub received_at: Instant,
    /// The coding the pixels went through ([`FrameCoding::Uncoded`] unless
    /// the source sets it with [`Frame::coded`]).
    pub coding: FrameCoding,
}

/// How old a frame's exposure was when it arrived, ms: the host's wall
/// clock at `received_at` minus `stamp_ns`, for a camera whose timestamps
/// are on the host's wall clock (the GigE Vision emulator stamps each frame
/// with the moment its screen was captured; a camera synchronised to the
/// host by PTP would too). `None` when the stamp cannot be on that clock:
/// more than 10 s before arrival or after it (a camera's ticks since power
/// on, a recording's or a simulation's time).
#[must_use]
pub fn exposure_age_ms(stamp_ns: u64, received_at: Instant) -> Option<f64> {
    let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).ok()?.as_nanos();
    let arrived_ns = now_ns.checked_sub(received_at.elapsed().as_nanos())?;
    let age_ns = arrived_ns.checked_sub(u128::from(stamp_ns))?;
    (age_ns < 10_000_000_000).then_some(age_ns as f64 * 1e-6)
}

impl Frame {
    /// Builds a frame, checking that `data` holds exactly `width × height` pixels.
    pub fn new(
        seq: u64,
        width: u32,
        height: u32,
        format: PixelFormat,
        data: impl Into<Arc<[u8]>>,
        stamp_ns: u64,
    ) -> Result<Self, CameraError> {
        let data = data.into();
        let expected = width as usize * height as usize * format.bytes_per_pixel();
        if data.len() != expected || width == 0 || height == 0 {
            return Err(CameraError::BadFrame { seq, width, height, format, len: data.len() });
        }
        Ok(Self {
            seq,
            width,
            height,
            format,
            data,
            stamp_ns,
            received_at: Instant::now(),
            coding: FrameCoding::Uncoded,
        })
    }

    /// The same frame, marked as decoded from `coding`.
    #[must_use]
    pub fn coded(self, coding: FrameCoding) -> Self {
        Self { coding, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_is_checked() {
        assert!(Frame::new(0, 4, 2, PixelFormat::Bgr8, vec![0u8; 24], 0).is_ok());
        assert!(Frame::new(0, 4, 2, PixelFormat::Bgr8, vec![0u8; 23], 0).is_err());
        assert!(Frame::new(0, 0, 2, PixelFormat::Mono8, Vec::<u8>::new(), 0).is_err());
    }
}
