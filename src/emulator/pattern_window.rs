//! `aar-hil show-pattern`: the screen calibration pattern full screen on an
//! X display, on top of FlightGear's window, as an operator would show it on
//! the rig's monitor before `calibrate-screen`. The pattern is drawn once
//! into a pixmap that is the window's background, so the X server repaints
//! it by itself; the window has override-redirect so that no window manager
//! moves it or adds a frame.

use x11rb::connection::{Connection, RequestConnection};
use x11rb::protocol::xproto::{self, ConnectionExt, CreateWindowAux, ImageFormat, WindowClass};
use x11rb::rust_connection::RustConnection;
use x11rb::wrapper::ConnectionExt as _;

use crate::calibration::screen::ScreenBoard;
use crate::camera::x11::X11Error;

/// The window shown; it goes away with the connection when dropped.
pub struct PatternWindow {
    conn: RustConnection,
    pub width: u16,
    pub height: u16,
}

impl PatternWindow {
    /// Covers the whole screen of `display` with the pattern of `board`
    /// (made for that screen's size by the caller: [`Self::screen_size`]).
    pub fn show(display: Option<&str>, board: &ScreenBoard) -> Result<Self, X11Error> {
        let name = display.map(str::to_string).or_else(|| std::env::var("DISPLAY").ok()).unwrap_or_default();
        let (conn, screen_num) =
            x11rb::connect(display).map_err(|source| X11Error::Connect { display: name.clone(), source })?;
        let proto = |what: String| X11Error::Protocol { display: name.clone(), what };
        let screen = conn.setup().roots[screen_num].clone();
        let (w, h) = (screen.width_in_pixels, screen.height_in_pixels);
        if (u32::from(w), u32::from(h)) != (board.screen_width, board.screen_height) {
            return Err(proto(format!(
                "the screen is {w}x{h}, the pattern is for {}x{}",
                board.screen_width, board.screen_height
            )));
        }
        let img = board.render().map_err(|e| proto(e.to_string()))?;
        let grey = opencv::prelude::MatTraitConstManual::data_bytes(&img)
            .map_err(|e| proto(e.to_string()))?
            .to_vec();
        let depth = screen.root_depth;
        let format = conn.setup().pixmap_formats.iter().find(|f| f.depth == depth).copied();
        if depth != 24 || format.is_none_or(|f| f.bits_per_pixel != 32) {
            return Err(X11Error::Unsupported(format!(
                "depth {depth}; the pattern window needs a 24-bit display with 32-bit pixels"
            )));
        }
        let e = |x: x11rb::errors::ConnectionError| proto(x.to_string());
        let pixmap = conn.generate_id().map_err(|x| proto(x.to_string()))?;
        conn.create_pixmap(depth, pixmap, screen.root, w, h).map_err(e)?;
        let gc = conn.generate_id().map_err(|x| proto(x.to_string()))?;
        conn.create_gc(gc, pixmap, &xproto::CreateGCAux::new()).map_err(e)?;
        // Strips that fit the server's largest request.
        let max_bytes = (conn.maximum_request_bytes() - 64).max(4 * usize::from(w));
        let rows_per_strip = (max_bytes / (4 * usize::from(w))).clamp(1, usize::from(h));
        for y0 in (0..usize::from(h)).step_by(rows_per_strip) {
            let rows = rows_per_strip.min(usize::from(h) - y0);
            let mut data = Vec::with_capacity(rows * usize::from(w) * 4);
            for &g in &grey[y0 * usize::from(w)..(y0 + rows) * usize::from(w)] {
                // A grey level in every channel: byte order does not matter.
                data.extend_from_slice(&[g, g, g, 0]);
            }
            conn.put_image(ImageFormat::Z_PIXMAP, pixmap, gc, w, rows as u16, 0, y0 as i16, 0, depth, &data)
                .map_err(e)?;
        }
        let window = conn.generate_id().map_err(|x| proto(x.to_string()))?;
        let aux = CreateWindowAux::new().background_pixmap(pixmap).override_redirect(1);
        conn.create_window(
            depth,
            window,
            screen.root,
            0,
            0,
            w,
            h,
            0,
            WindowClass::INPUT_OUTPUT,
            screen.root_visual,
            &aux,
        )
        .map_err(e)?;
        conn.change_property8(
            xproto::PropMode::REPLACE,
            window,
            xproto::AtomEnum::WM_NAME,
            xproto::AtomEnum::STRING,
            b"aar-hil screen pattern",
        )
        .map_err(e)?;
        conn.map_window(window).map_err(e)?;
        conn.configure_window(
            window,
            &xproto::ConfigureWindowAux::new().stack_mode(xproto::StackMode::ABOVE),
        )
        .map_err(e)?;
        // A round trip: the window is up when this returns.
        conn.get_input_focus().map_err(e)?.reply().map_err(|x| proto(x.to_string()))?;
        Ok(Self { conn, width: w, height: h })
    }

    /// The size of the screen of `display`.
    pub fn screen_size(display: Option<&str>) -> Result<(u32, u32), X11Error> {
        let name = display.map(str::to_string).or_else(|| std::env::var("DISPLAY").ok()).unwrap_or_default();
        let (conn, n) =
            x11rb::connect(display).map_err(|source| X11Error::Connect { display: name, source })?;
        let s = &conn.setup().roots[n];
        Ok((u32::from(s.width_in_pixels), u32::from(s.height_in_pixels)))
    }

    /// Whether the X server is still there.
    #[must_use]
    pub fn alive(&self) -> bool {
        self.conn.get_input_focus().ok().and_then(|c| c.reply().ok()).is_some()
    }
}
