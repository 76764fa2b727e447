//! FlightGear's window as a camera: an X11 screen grab as a [`FrameSource`].
//!
//! In the rig a GigE camera films the monitor FlightGear draws on. On one
//! machine the same loop closes by reading FlightGear's window straight from
//! the X server (Xvfb in tests, the real display on a desk): `GetImage` in
//! Z-pixmap format, converted to BGR8, at a fixed rate. The pixel layout comes
//! from the server (byte order, bits per pixel, the visual's channel masks),
//! so any 24/32-bit TrueColor display works.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use x11rb::connection::Connection;
use x11rb::protocol::xproto::{self, AtomEnum, ConnectionExt, ImageFormat, Window};
use x11rb::rust_connection::RustConnection;

use super::{CameraError, Frame, FrameSource, PixelFormat};

/// Which window to read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WindowSelect {
    /// The whole screen (the root window).
    Root,
    /// The first window, depth first from the root, whose name contains this text.
    NameContains(String),
    /// An X window id.
    Id(u32),
}

/// A rectangle in window pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    pub x: i16,
    pub y: i16,
    pub width: u16,
    pub height: u16,
}

/// Why a capture could not start or a frame could not be read.
#[derive(Debug, thiserror::Error)]
pub enum X11Error {
    #[error("cannot connect to X display {display:?}: {source}")]
    Connect {
        display: String,
        #[source]
        source: x11rb::errors::ConnectError,
    },
    #[error("X display {display:?}: {what}")]
    Protocol { display: String, what: String },
    #[error("no window named like {0:?} on the display")]
    NoSuchWindow(String),
    #[error(
        "X display {0:?}: the display number must be at most {MAX_DISPLAY} (its TCP port is 6000 + number)"
    )]
    BadDisplay(String),
    #[error("region {region:?} is outside the {width}x{height} window")]
    RegionOutside { region: Region, width: u16, height: u16 },
    #[error("unsupported pixel layout: {0}")]
    Unsupported(String),
}

/// The largest X display number whose TCP port (6000 + number) exists.
pub const MAX_DISPLAY: u32 = 59_535;

/// The display number of an X display name `[host]:N[.screen]`, if it has one.
fn display_number(name: &str) -> Option<u32> {
    let (_, rest) = name.rsplit_once(':')?;
    rest.split('.').next()?.parse().ok()
}

/// Reads one window at a fixed rate.
pub struct X11Capture {
    conn: RustConnection,
    display: String,
    window: Window,
    region: Region,
    period: Duration,
    next_due: Instant,
    seq: u64,
    layout: PixelLayout,
    /// What `open` was asked for, to open again after the server went away.
    reopen: Reopen,
    /// The connection failed; the next frame reconnects first.
    broken: bool,
}

#[derive(Debug, Clone)]
struct Reopen {
    select: WindowSelect,
    region: Option<Region>,
    rate_hz: f64,
}

/// How a Z-pixmap pixel is laid out.
#[derive(Debug, Clone, Copy)]
struct PixelLayout {
    bytes_per_pixel: usize,
    lsb_first: bool,
    shifts: [u32; 3], // red, green, blue bit offsets in the pixel word
}

impl X11Capture {
    /// Connects to `display` (`None`: `$DISPLAY`), finds the window and
    /// checks the region. `rate_hz` paces [`FrameSource::next_frame`].
    pub fn open(
        display: Option<&str>,
        select: &WindowSelect,
        region: Option<Region>,
        rate_hz: f64,
    ) -> Result<Self, X11Error> {
        let display_name =
            display.map(str::to_string).or_else(|| std::env::var("DISPLAY").ok()).unwrap_or_default();
        // x11rb 0.14 adds 6000 to the number in a u16 and overflows (a panic
        // in debug builds) past 59535: refuse such a name here.
        if display_number(&display_name).is_some_and(|n| n > MAX_DISPLAY) {
            return Err(X11Error::BadDisplay(display_name));
        }
        let (conn, screen_num) = x11rb::connect(display)
            .map_err(|source| X11Error::Connect { display: display_name.clone(), source })?;
        let proto = |what: String| X11Error::Protocol { display: display_name.clone(), what };
        let setup = conn.setup();
        let screen = &setup.roots[screen_num];
        let window = match select {
            WindowSelect::Root => screen.root,
            WindowSelect::Id(id) => *id,
            WindowSelect::NameContains(name) => find_window(&conn, screen.root, name)
                .map_err(|e| proto(e.to_string()))?
                .ok_or_else(|| X11Error::NoSuchWindow(name.clone()))?,
        };
        let geometry = conn
            .get_geometry(window)
            .map_err(|e| proto(e.to_string()))?
            .reply()
            .map_err(|e| proto(format!("window {window:#x}: {e}")))?;
        let full = Region { x: 0, y: 0, width: geometry.width, height: geometry.height };
        let requested_region = region;
        let region = region.unwrap_or(full);
        let inside = region.x >= 0
            && region.y >= 0
            && region.width > 0
            && region.height > 0
            && i32::from(region.x) + i32::from(region.width) <= i32::from(geometry.width)
            && i32::from(region.y) + i32::from(region.height) <= i32::from(geometry.height);
        if !inside {
            return Err(X11Error::RegionOutside { region, width: geometry.width, height: geometry.height });
        }
        let layout = pixel_layout(setup, screen, geometry.depth)?;
        let period = Duration::from_secs_f64(1.0 / rate_hz.max(1e-3));
        Ok(Self {
            conn,
            display: display_name,
            window,
            region,
            period,
            next_due: Instant::now(),
            seq: 0,
            layout,
            reopen: Reopen { select: select.clone(), region: requested_region, rate_hz },
            broken: false,
        })
    }

    /// The X window being read.
    #[must_use]
    pub fn window(&self) -> Window {
        self.window
    }

    /// The part of the window each frame holds.
    #[must_use]
    pub fn region(&self) -> Region {
        self.region
    }

    /// Reads the region now, without pacing.
    pub fn grab(&mut self) -> Result<Frame, CameraError> {
        let r = self.region;
        let reply = self
            .conn
            .get_image(ImageFormat::Z_PIXMAP, self.window, r.x, r.y, r.width, r.height, !0)
            .map(|cookie| cookie.reply())
            .map_err(|e| self.lost(e.to_string()))?
            .map_err(|e| self.lost(e.to_string()))?;
        let stamp_ns = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_nanos() as u64;
        let (w, h) = (usize::from(r.width), usize::from(r.height));
        let bgr = to_bgr(&reply.data, w, h, self.layout).ok_or_else(|| {
            self.lost(format!("image of {} bytes does not hold {w}x{h} pixels", reply.data.len()))
        })?;
        let frame =
            Frame::new(self.seq, u32::from(r.width), u32::from(r.height), PixelFormat::Bgr8, bgr, stamp_ns)?;
        self.seq += 1;
        Ok(frame)
    }

    /// Opens the display again after its server went away (FlightGear
    /// restarted on the same display), keeping the frame numbering.
    fn reconnect(&mut self) -> Result<(), CameraError> {
        let r = &self.reopen;
        let fresh =
            Self::open(Some(&self.display), &r.select, r.region, r.rate_hz).map_err(|e| CameraError::Io {
                path: format!("X display {:?}", self.display),
                source: std::io::Error::other(e),
            })?;
        tracing::info!(display = self.display, window = format!("{:#x}", fresh.window), "X display is back");
        let seq = self.seq;
        *self = Self { seq, next_due: self.next_due, ..fresh };
        Ok(())
    }

    fn lost(&self, what: String) -> CameraError {
        CameraError::Io {
            path: format!("X display {:?} window {:#x}", self.display, self.window),
            source: std::io::Error::other(what),
        }
    }
}

impl FrameSource for X11Capture {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        let now = Instant::now();
        if self.next_due > now {
            std::thread::sleep(self.next_due - now);
        }
        // Fixed rate without drift; after a stall, restart the schedule
        // rather than bursting to catch up.
        self.next_due = (self.next_due + self.period).max(Instant::now());
        if self.broken {
            self.reconnect()?;
        }
        let frame = self.grab();
        // Any failure may be a dead connection (x11rb's errors do not say
        // reliably): reconnect before the next grab.
        self.broken = frame.is_err();
        frame.map(Some)
    }

    fn describe(&self) -> String {
        format!("x11 {} window {:#x}", self.display, self.window)
    }
}

fn window_name(conn: &RustConnection, w: Window) -> Option<String> {
    let reply = conn.get_property(false, w, AtomEnum::WM_NAME, AtomEnum::ANY, 0, 256).ok()?.reply().ok()?;
    (!reply.value.is_empty()).then(|| String::from_utf8_lossy(&reply.value).into_owned())
}

/// Depth-first search for a window whose WM_NAME contains `needle`.
fn find_window(
    conn: &RustConnection,
    root: Window,
    needle: &str,
) -> Result<Option<Window>, x11rb::errors::ReplyError> {
    let mut stack = vec![root];
    while let Some(w) = stack.pop() {
        if w != root && window_name(conn, w).is_some_and(|n| n.contains(needle)) {
            return Ok(Some(w));
        }
        let children = conn.query_tree(w)?.reply()?.children;
        stack.extend(children.into_iter().rev());
    }
    Ok(None)
}

fn pixel_layout(setup: &xproto::Setup, screen: &xproto::Screen, depth: u8) -> Result<PixelLayout, X11Error> {
    let format = setup
        .pixmap_formats
        .iter()
        .find(|f| f.depth == depth)
        .ok_or_else(|| X11Error::Unsupported(format!("no pixmap format for depth {depth}")))?;
    let visual = screen
        .allowed_depths
        .iter()
        .filter(|d| d.depth == depth)
        .flat_map(|d| d.visuals.iter())
        .find(|v| v.class == xproto::VisualClass::TRUE_COLOR || v.class == xproto::VisualClass::DIRECT_COLOR)
        .ok_or_else(|| X11Error::Unsupported(format!("no TrueColor visual at depth {depth}")))?;
    if format.bits_per_pixel != 32 && format.bits_per_pixel != 24 {
        return Err(X11Error::Unsupported(format!("{} bits per pixel", format.bits_per_pixel)));
    }
    let shift = |mask: u32| -> Result<u32, X11Error> {
        // Each channel must be 8 contiguous bits for a lossless copy.
        if mask.count_ones() == 8 && (mask >> mask.trailing_zeros()) == 0xFF {
            Ok(mask.trailing_zeros())
        } else {
            Err(X11Error::Unsupported(format!("channel mask {mask:#x}")))
        }
    };
    Ok(PixelLayout {
        bytes_per_pixel: usize::from(format.bits_per_pixel / 8),
        lsb_first: setup.image_byte_order == xproto::ImageOrder::LSB_FIRST,
        shifts: [shift(visual.red_mask)?, shift(visual.green_mask)?, shift(visual.blue_mask)?],
    })
}

/// Converts Z-pixmap rows (padded to 32 bits) to tightly packed BGR8.
fn to_bgr(data: &[u8], w: usize, h: usize, l: PixelLayout) -> Option<Vec<u8>> {
    let stride = (w * l.bytes_per_pixel).next_multiple_of(4);
    if data.len() < stride * h.saturating_sub(1) + w * l.bytes_per_pixel {
        return None;
    }
    let mut out = Vec::with_capacity(w * h * 3);
    for row in data.chunks(stride).take(h) {
        for px in row[..w * l.bytes_per_pixel].chunks_exact(l.bytes_per_pixel) {
            let mut word = 0u32;
            if l.lsb_first {
                for (i, b) in px.iter().enumerate() {
                    word |= u32::from(*b) << (8 * i);
                }
            } else {
                for b in px {
                    word = (word << 8) | u32::from(*b);
                }
            }
            let [r, g, b] = l.shifts.map(|s| (word >> s) as u8);
            out.extend_from_slice(&[b, g, r]);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_numbers_of_x_names() {
        assert_eq!(display_number(":0"), Some(0));
        assert_eq!(display_number("localhost:12.1"), Some(12));
        assert_eq!(display_number(":59999"), Some(59_999));
        assert_eq!(display_number("no-colon"), None);
        assert_eq!(display_number(":x"), None);
    }

    #[test]
    fn bgrx_lsb_first_to_bgr() {
        let l = PixelLayout { bytes_per_pixel: 4, lsb_first: true, shifts: [16, 8, 0] };
        // Two pixels, red then blue, as a little-endian 0x00RRGGBB word each.
        let data = [0x00, 0x00, 0xFF, 0x00, 0xFF, 0x00, 0x00, 0x00];
        assert_eq!(to_bgr(&data, 2, 1, l), Some(vec![0, 0, 255, 255, 0, 0]));
        assert_eq!(to_bgr(&data[..7], 2, 1, l), None);
    }

    #[test]
    fn rows_are_padded_to_32_bits() {
        let l = PixelLayout { bytes_per_pixel: 3, lsb_first: true, shifts: [16, 8, 0] };
        // 1 pixel of 3 bytes per row, padded to 4; two rows.
        let data = [0x01, 0x02, 0x03, 0xEE, 0x04, 0x05, 0x06];
        assert_eq!(to_bgr(&data, 1, 2, l), Some(vec![1, 2, 3, 4, 5, 6]));
    }
}
