//! The first stage: where frames come from.
//!
//! Everything downstream sees a [`FrameSource`]; the GigE camera, a replay of
//! recorded footage and the synthetic renderer implement it. The trait is
//! blocking on purpose: Aravis objects are `Send` but not `Sync`, so one
//! thread owns a camera, and the other sources are simplest as plain loops.

pub mod frame;
pub mod synthetic;

pub use frame::{Frame, PixelFormat};

/// A source of frames.
pub trait FrameSource: Send {
    /// The next frame. `Ok(None)` is a clean end (a recording finished);
    /// `Err` is a fault the caller may log and retry after.
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError>;

    /// A short human-readable name for logs, e.g. `aravis 192.168.1.20`.
    fn describe(&self) -> String;
}

/// What a frame source can fail with. Each variant names what is at fault.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A frame whose buffer does not match its width, height and format.
    #[error("frame {seq}: {len} bytes do not hold {width}x{height} {format:?}")]
    BadFrame { seq: u64, width: u32, height: u32, format: PixelFormat, len: usize },
    /// An I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}
