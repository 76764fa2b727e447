//! FlightGear's own viewpoint as the tanker camera.
//!
//! In the rig the camera films FlightGear's screen, so FlightGear must draw
//! the scene from where the tanker camera sits. The mechanism: FlightGear's
//! own aircraft (the `ufo` with `--fdm=null`, which keeps whatever position
//! it is given) is moved to the camera's pose every frame through the
//! property server (`--telnet`), and its cockpit view looks along the body x
//! axis with zero offsets and the camera's field of view. The KC-135 and the
//! receiver are MP entries around it.
//!
//! Why not a view attached to the MP tanker: FlightGear 2020.3 has no
//! property-level way to put the main view at an offset of an MP aircraft
//! that the daemon could drive, while own-aircraft position properties are
//! plain, documented and immediate. Because the viewpoint is set directly
//! and MP entries are shown about 1/rate late, the formation display frame
//! (`[flightgear] display_frame = "formation"`) keeps the tanker still so
//! that lag does not misplace the receiver relative to the camera.
//!
//! Camera axes: OpenCV's x right, y down, z forward are FlightGear's body y,
//! z and x for the own aircraft, so the camera's attitude *is* the own
//! aircraft's attitude.

use std::fmt::Write as _;
use std::io::Write;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use super::FlightGearConfig;
use super::camera_pose::displayed_camera_pose;
use crate::control::measurement::CameraMount;
use crate::geometry::{Attitude, Geodetic};
use crate::world::WorldState;

/// Properties written each frame, in this order.
pub const POSE_PROPERTIES: [&str; 6] = [
    "/position/latitude-deg",
    "/position/longitude-deg",
    "/position/altitude-ft",
    "/orientation/heading-deg",
    "/orientation/pitch-deg",
    "/orientation/roll-deg",
];

/// Metres per foot (exact, international foot).
const M_PER_FT: f64 = 0.3048;

/// The `set` lines that put the own aircraft (and so the view) at a pose.
#[must_use]
pub fn pose_commands(at: &Geodetic, attitude: &Attitude) -> String {
    let values = [
        at.lat_deg(),
        at.lon_deg(),
        at.alt_m / M_PER_FT,
        attitude.heading_rad.to_degrees(),
        attitude.pitch_rad.to_degrees(),
        attitude.roll_rad.to_degrees(),
    ];
    let mut s = String::with_capacity(256);
    for (p, v) in POSE_PROPERTIES.iter().zip(values) {
        let _ = write!(s, "set {p} {v:.9}\r\n");
    }
    s
}

/// The `set` lines that make the cockpit view an ideal camera: eye at the
/// reference point, no view offsets, the given horizontal field of view.
/// (`field-of-view` is horizontal: checked live in tests/fg_scene_live.rs,
/// where the vision with the 41° nominal model measures the range to 0.2 %.)
#[must_use]
pub fn camera_view_commands(hfov_deg: f64) -> String {
    let mut s = String::new();
    for (p, v) in [
        ("/sim/current-view/x-offset-m", 0.0),
        ("/sim/current-view/y-offset-m", 0.0),
        ("/sim/current-view/z-offset-m", 0.0),
        ("/sim/current-view/heading-offset-deg", 0.0),
        ("/sim/current-view/pitch-offset-deg", 0.0),
        ("/sim/current-view/roll-offset-deg", 0.0),
        ("/sim/current-view/field-of-view", hfov_deg),
    ] {
        let _ = write!(s, "set {p} {v}\r\n");
    }
    s
}

/// A connection to FlightGear's property server that moves the viewpoint.
pub struct ViewDriver {
    stream: TcpStream,
    addr: String,
    hfov_deg: f64,
}

impl ViewDriver {
    /// Connects (giving up after 2 s), switches to `data` mode (no prompts)
    /// and sets up the view.
    pub fn connect(addr: &str, hfov_deg: f64) -> std::io::Result<Self> {
        let stream = connect_within(addr, Duration::from_secs(2))?;
        stream.set_nodelay(true)?;
        stream.set_write_timeout(Some(Duration::from_secs(2)))?;
        let mut d = Self { stream, addr: addr.to_string(), hfov_deg };
        d.send(&format!("data\r\n{}", camera_view_commands(hfov_deg)))?;
        Ok(d)
    }

    /// Moves the viewpoint, and puts the view's offsets and field of view
    /// back with it. `set` has no reply in data mode, so this never waits on
    /// FlightGear's frame loop.
    ///
    /// Why the view too, every time: FlightGear can put the field of view
    /// back to the aircraft's default (60° for the `ufo` flown here) by
    /// itself or at an operator's hand: a view reset from Nasal, the middle
    /// mouse button, the wheel, a view switch (docs/flightgear-mp.md, "The
    /// view's field of view"). Set once, a field of view lost that way makes
    /// every range after it wrong by the ratio of the half-angle tangents
    /// (+54 % for 60° against 41°) while the LEDs still fit a pose; re-sent
    /// with each pose it is wrong for one tick at most. The commands are a
    /// few dozen bytes at the MP send rate.
    pub fn set_pose(&mut self, at: &Geodetic, attitude: &Attitude) -> std::io::Result<()> {
        let mut text = pose_commands(at, attitude);
        text.push_str(&camera_view_commands(self.hfov_deg));
        self.send(&text)
    }

    fn send(&mut self, text: &str) -> std::io::Result<()> {
        self.stream.write_all(text.as_bytes())
    }
}

fn connect_within(addr: &str, timeout: Duration) -> std::io::Result<TcpStream> {
    let mut last = None;
    for a in addr.to_socket_addrs()? {
        match TcpStream::connect_timeout(&a, timeout) {
            Ok(s) => return Ok(s),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other(format!("{addr}: no address"))))
}

/// Keeps FlightGear's view at the tanker camera of the latest world, on a
/// thread of its own (the property server is a blocking socket).
///
/// The pose is sent with the MP packets' rate (`cfg.rate_hz`), computed by
/// the same display rule as the packets ([`displayed_camera_pose`]) with
/// the same `anchor` the sender is given (the tanker's position in the
/// run's first world; see [`super::sender::run`]). In the
/// formation display frame the tanker is pinned, so the pose changes only
/// with the tanker's attitude; sending it (and the field of view, see
/// [`ViewDriver::set_pose`]) at every tick anyway puts the view back if
/// FlightGear reset it. When FlightGear goes away the thread warns
/// once, retries every 2 s, and says when the view is back; it ends when
/// `stop` fires or the world's sender is dropped.
pub fn follow(
    driver: ViewDriver,
    cfg: FlightGearConfig,
    mount: CameraMount,
    anchor: Geodetic,
    world: watch::Receiver<WorldState>,
    stop: CancellationToken,
) -> std::io::Result<crate::stage::Stage<()>> {
    crate::stage::spawn("view", move || {
        let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
        let (addr, hfov_deg) = (driver.addr.clone(), driver.hfov_deg);
        let mut driver = Some(driver);
        let mut retry_at = Instant::now();
        info!(addr, "FlightGear's view follows the tanker camera");
        while !stop.is_cancelled() && world.has_changed().is_ok() {
            let state = *world.borrow();
            let (at, attitude) = displayed_camera_pose(&cfg, &state, &anchor, &mount);
            match driver.as_mut() {
                Some(d) => {
                    if let Err(e) = d.set_pose(&at, &attitude) {
                        warn!(addr, err = %e, "FlightGear's property server went away; retrying every 2 s");
                        driver = None;
                        retry_at = Instant::now() + Duration::from_secs(2);
                    }
                }
                None if Instant::now() >= retry_at => match ViewDriver::connect(&addr, hfov_deg) {
                    Ok(d) => {
                        info!(addr, "FlightGear's property server is back");
                        driver = Some(d);
                    }
                    Err(_) => retry_at = Instant::now() + Duration::from_secs(2),
                },
                None => {}
            }
            std::thread::sleep(period);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;
    use std::net::TcpListener;

    #[test]
    fn pose_becomes_six_set_lines_in_fg_units() {
        let at = Geodetic::from_degrees(63.5, -22.0, 3048.0);
        let cmds = pose_commands(&at, &Attitude::from_degrees(270.0, -19.0, 0.5));
        let lines: Vec<&str> = cmds.split("\r\n").filter(|l| !l.is_empty()).collect();
        assert_eq!(lines.len(), 6);
        assert!(lines[0].starts_with("set /position/latitude-deg 63.5"));
        assert!(lines[2].starts_with("set /position/altitude-ft 10000.0"), "{}", lines[2]);
        assert!(lines[3].starts_with("set /orientation/heading-deg 270.0"));
        assert!(lines[4].starts_with("set /orientation/pitch-deg -19.0"));
    }

    #[test]
    fn driver_speaks_the_property_protocol() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap().to_string();
        let server = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            let mut text = String::new();
            let mut buf = [0u8; 4096];
            // The pose, then the view's field of view set again with it.
            while !text
                .split_once("roll-deg")
                .is_some_and(|(_, after)| after.contains("field-of-view 41\r\n"))
            {
                let n = s.read(&mut buf).unwrap();
                assert!(n > 0, "closed early: {text}");
                text.push_str(&String::from_utf8_lossy(&buf[..n]));
            }
            text
        });
        let mut d = ViewDriver::connect(&addr, 41.0).unwrap();
        d.set_pose(&Geodetic::from_degrees(1.0, 2.0, 3.0), &Attitude::default()).unwrap();
        let text = server.join().unwrap();
        assert!(text.starts_with("data\r\n"), "{text}");
        assert!(text.contains("set /sim/current-view/field-of-view 41\r\n"));
        assert!(text.contains("set /position/longitude-deg 2.0"));
        // Once at connect, once more with the pose, after it.
        assert_eq!(text.matches("set /sim/current-view/field-of-view 41\r\n").count(), 2, "{text}");
        let after_pose = &text[text.find("roll-deg").unwrap()..];
        assert!(after_pose.contains("set /sim/current-view/field-of-view 41\r\n"), "{text}");
    }
}
