//! A GigE Vision camera (the rig's AVT Manta G-125C) through Aravis 0.8.
//!
//! [`AravisCamera::open`] starts one acquisition thread that owns the camera
//! and its stream ([`acquisition`]); the consumer calls
//! [`FrameSource::next_frame`] and gets the latest frame through a
//! one-frame hand-over ([`crate::camera::latest`]), never a growing queue.
//! The source never gives up: a lost camera is reported as
//! [`CameraError::Lost`] and reconnected in the background.

mod acquisition;
pub mod config;
pub mod counters;

use std::sync::{Arc, Mutex, OnceLock};

use aravis::prelude::*;
use tokio_util::sync::CancellationToken;

use super::latest::{Handover, Latest};
use super::{CameraError, Frame, FrameSource, PixelFormat, StreamCounters};
use crate::stage::{self, Stage};
pub use config::{AravisConfig, pixel_format_from_name};

/// The settings as the camera reports them after they were applied.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadBack {
    pub vendor: String,
    pub model: String,
    pub serial: String,
    pub pixel_format: String,
    pub exposure_us: f64,
    pub gain_db: f64,
    pub frame_rate_hz: f64,
    /// `FixedRate` (or another trigger source) when triggered, else `free run`.
    pub trigger: String,
    /// x, y, width, height.
    pub region: [u32; 4],
    pub binning: Option<[u32; 2]>,
    pub packet_size_bytes: Option<u32>,
    pub payload_bytes: usize,
}

/// State shared by the acquisition thread and the source handle.
struct Shared {
    latest: Latest,
    counters: counters::Counters,
    read_back: Mutex<Option<ReadBack>>,
    stop: CancellationToken,
}

/// A GigE Vision camera as a frame source.
pub struct AravisCamera {
    address: String,
    shared: Arc<Shared>,
    thread: Option<Stage<()>>,
    seen_losses: u64,
    wait: std::time::Duration,
}

impl AravisCamera {
    /// Starts acquisition in the background and returns at once; whether the
    /// camera is there shows in [`FrameSource::next_frame`]. The consumer
    /// gets the latest frame only.
    pub fn open(cfg: &AravisConfig) -> Result<Self, CameraError> {
        Self::open_with_depth(cfg, 1)
    }

    /// Like [`Self::open`], but up to `depth` untaken frames wait for the
    /// consumer (a recorder that must not lose frames to a short stall).
    pub fn open_with_depth(cfg: &AravisConfig, depth: usize) -> Result<Self, CameraError> {
        init_aravis();
        let shared = Arc::new(Shared {
            latest: Latest::with_depth(depth),
            counters: counters::Counters::default(),
            read_back: Mutex::new(None),
            stop: CancellationToken::new(),
        });
        let thread_shared = shared.clone();
        let thread_cfg = cfg.clone();
        let thread = stage::spawn("aravis", move || acquisition::run(thread_cfg, thread_shared))
            .map_err(|source| CameraError::Io { path: format!("aravis {} thread", cfg.address), source })?;
        Ok(Self {
            address: cfg.address.clone(),
            shared,
            thread: Some(thread),
            seen_losses: 0,
            wait: cfg.frame_timeout(),
        })
    }

    /// The counters so far.
    #[must_use]
    pub fn counters(&self) -> StreamCounters {
        self.shared.counters.snapshot(self.shared.latest.dropped())
    }

    /// The settings the camera reported at the last (re)connection.
    #[must_use]
    pub fn read_back(&self) -> Option<ReadBack> {
        self.shared.read_back.lock().ok().and_then(|r| r.clone())
    }
}

impl FrameSource for AravisCamera {
    /// Blocks for the next frame. While the camera is lost this returns
    /// `Err(Lost)` once per loss and then again every `frame_timeout_ms`, so the
    /// caller keeps control (and can shut down) while the source reconnects.
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        loop {
            match self.shared.latest.wait(&mut self.seen_losses, self.wait) {
                Some(Handover::Frame(f)) => return Ok(Some(f)),
                Some(Handover::Lost(fault)) | Some(Handover::Timeout(Some(fault))) => {
                    // The acquisition thread reports only losses, each its own.
                    let reason = match fault.error() {
                        CameraError::Lost { reason, .. } => reason.clone(),
                        other => other.to_string(),
                    };
                    return Err(CameraError::Lost { camera: self.address.clone(), reason });
                }
                Some(Handover::Timeout(None)) => {}
                None => return Ok(None),
            }
        }
    }

    fn describe(&self) -> String {
        format!("aravis {}", self.address)
    }

    fn counters(&self) -> Option<StreamCounters> {
        Some(AravisCamera::counters(self))
    }
}

impl Drop for AravisCamera {
    fn drop(&mut self) {
        self.shared.stop.cancel();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Aravis' global state is guarded by a token that `Aravis::initialize`
/// hands out once per process; it is kept here for discovery.
static ARAVIS: OnceLock<Mutex<Option<aravis::Aravis>>> = OnceLock::new();

fn init_aravis() -> &'static Mutex<Option<aravis::Aravis>> {
    ARAVIS.get_or_init(|| Mutex::new(aravis::Aravis::initialize().ok()))
}

/// A buffer's pixel format → ours, and whether red and blue must be swapped.
fn pixel_format_from_aravis(f: aravis::PixelFormat) -> Option<(PixelFormat, bool)> {
    match f {
        aravis::PixelFormat::BAYER_RG_8 => Some((PixelFormat::BayerRg8, false)),
        aravis::PixelFormat::BAYER_GR_8 => Some((PixelFormat::BayerGr8, false)),
        aravis::PixelFormat::BAYER_GB_8 => Some((PixelFormat::BayerGb8, false)),
        aravis::PixelFormat::BAYER_BG_8 => Some((PixelFormat::BayerBg8, false)),
        aravis::PixelFormat::MONO_8 => Some((PixelFormat::Mono8, false)),
        aravis::PixelFormat::BGR_8_PACKED => Some((PixelFormat::Bgr8, false)),
        aravis::PixelFormat::RGB_8_PACKED => Some((PixelFormat::Bgr8, true)),
        _ => None,
    }
}

/// Opens the camera `address` names. Aravis itself matches a device id
/// (`Aravis-Fake-PROBE1`), an IP address or a MAC address, but not the
/// serial number printed on a camera's label; a name it does not know is
/// looked up among the serial numbers of the cameras that answer discovery.
fn open_camera(address: &str) -> Result<aravis::Camera, String> {
    let direct = match aravis::Camera::new(Some(address)) {
        Ok(camera) => return Ok(camera),
        Err(e) => format!("open: {e}"),
    };
    if address.parse::<std::net::IpAddr>().is_ok() {
        return Err(direct);
    }
    let found = discover();
    let by_serial: Vec<&Discovered> = found.iter().filter(|d| d.serial == address).collect();
    match by_serial[..] {
        [one] => {
            tracing::info!(serial = address, id = %one.id, address = %one.address, "camera found by its serial number");
            aravis::Camera::new(Some(&one.id)).map_err(|e| format!("open {} (serial {address}): {e}", one.id))
        }
        [] => {
            let seen: Vec<String> = found.iter().map(|d| format!("{} (serial {})", d.id, d.serial)).collect();
            Err(format!(
                "{direct}; no camera that answers discovery has the serial number {address:?} (found: {})",
                if seen.is_empty() { "none".to_string() } else { seen.join(", ") }
            ))
        }
        ref many => Err(format!(
            "{} cameras have the serial number {address:?} ({}); name one by its device id or IP address",
            many.len(),
            many.iter().map(|d| d.id.as_str()).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// One discovered camera.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discovered {
    pub vendor: String,
    pub model: String,
    pub serial: String,
    pub address: String,
    pub id: String,
    pub protocol: String,
}

/// Lists the GigE Vision (and other Aravis) cameras that answer discovery.
/// The serial number is read from each device (discovery does not carry it);
/// `?` when the device does not answer.
pub fn discover() -> Vec<Discovered> {
    let guard = init_aravis().lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let Some(token) = guard.as_ref() else {
        tracing::warn!("Aravis was initialised elsewhere in this process; cannot list cameras");
        return Vec::new();
    };
    token
        .get_device_list()
        .into_iter()
        .map(|d| {
            let s = |c: &std::ffi::CString| c.to_string_lossy().into_owned();
            let id = s(&d.id);
            let serial = aravis::Camera::new(Some(&id))
                .ok()
                .and_then(|c| c.device_serial_number().ok().map(|g| g.to_string()))
                .unwrap_or_else(|| "?".into());
            Discovered {
                vendor: s(&d.vendor),
                model: s(&d.model),
                serial,
                address: s(&d.address),
                id,
                protocol: s(&d.protocol),
            }
        })
        .collect()
}
