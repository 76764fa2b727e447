//! The X11 frame source against a real X server (Xvfb): a window this test
//! draws in known colours is found by name, read back pixel for pixel, and
//! paced at the requested rate.

mod common;

use std::time::{Duration, Instant};

use aar_hil::camera::x11::{Region, WindowSelect, X11Capture};
use aar_hil::camera::{FrameSource, PixelFormat};
use x11rb::connection::Connection;
use x11rb::protocol::xproto::{
    AtomEnum, ChangeGCAux, ConnectionExt, CreateGCAux, CreateWindowAux, PropMode, Rectangle, WindowClass,
};
use x11rb::wrapper::ConnectionExt as _;

/// Draws a 200x100 window named "fake FlightGear": left half pure red,
/// right half (0, 128, 255), a white 10x10 square at (20, 30).
fn draw_window(display: &str) -> (x11rb::rust_connection::RustConnection, u32) {
    let (conn, screen_num) = x11rb::connect(Some(display)).unwrap();
    let screen = conn.setup().roots[screen_num].clone();
    let win = conn.generate_id().unwrap();
    conn.create_window(
        screen.root_depth,
        win,
        screen.root,
        50,
        40,
        200,
        100,
        0,
        WindowClass::INPUT_OUTPUT,
        screen.root_visual,
        &CreateWindowAux::new().background_pixel(0),
    )
    .unwrap();
    conn.change_property8(
        PropMode::REPLACE,
        win,
        AtomEnum::WM_NAME,
        AtomEnum::STRING,
        b"fake FlightGear 2020.3",
    )
    .unwrap();
    conn.map_window(win).unwrap();
    let gc = conn.generate_id().unwrap();
    conn.create_gc(gc, win, &CreateGCAux::new()).unwrap();
    let fill = |pixel: u32, r: Rectangle| {
        conn.change_gc(gc, &ChangeGCAux::new().foreground(pixel)).unwrap();
        conn.poly_fill_rectangle(win, gc, &[r]).unwrap();
    };
    // TrueColor 24-bit: pixel value 0xRRGGBB.
    fill(0xFF0000, Rectangle { x: 0, y: 0, width: 100, height: 100 });
    fill(0x0080FF, Rectangle { x: 100, y: 0, width: 100, height: 100 });
    fill(0xFFFFFF, Rectangle { x: 20, y: 30, width: 10, height: 10 });
    conn.sync().unwrap();
    (conn, win)
}

#[test]
fn captures_a_named_window_pixel_for_pixel_at_the_requested_rate() {
    let x = common::xvfb::Xvfb::start(640, 480);
    let (_conn, win) = draw_window(&x.display);

    let mut cap =
        X11Capture::open(Some(&x.display), &WindowSelect::NameContains("FlightGear".into()), None, 30.0)
            .unwrap();
    assert_eq!(cap.window(), win);
    let f = cap.next_frame().unwrap().unwrap();
    assert_eq!((f.width, f.height, f.format), (200, 100, PixelFormat::Bgr8));
    let px = |x: usize, y: usize| {
        let i = (y * 200 + x) * 3;
        [f.data[i], f.data[i + 1], f.data[i + 2]]
    };
    assert_eq!(px(5, 5), [0, 0, 255], "red as BGR");
    assert_eq!(px(150, 50), [255, 128, 0], "(0,128,255) as BGR");
    assert_eq!(px(25, 35), [255, 255, 255]);
    assert_eq!(px(31, 35), [0, 0, 255], "square ends at x = 29");

    // A region, and pacing: 30 frames at 30 Hz take about one second.
    let region = Region { x: 15, y: 25, width: 20, height: 20 };
    let mut cap = X11Capture::open(Some(&x.display), &WindowSelect::Id(win), Some(region), 30.0).unwrap();
    let t0 = Instant::now();
    let mut last = None;
    for _ in 0..31 {
        last = cap.next_frame().unwrap();
    }
    let fps = 30.0 / t0.elapsed().as_secs_f64();
    eprintln!("X11 capture paced at {fps:.1} frames/s (asked 30)");
    assert!((fps - 30.0).abs() < 2.0, "{fps}");
    let f = last.unwrap();
    assert_eq!((f.width, f.height, f.seq), (20, 20, 30));
    assert_eq!(&f.data[(10 * 20 + 10) * 3..][..3], &[255, 255, 255]);
}

#[test]
fn missing_window_and_bad_region_are_clear_errors() {
    let x = common::xvfb::Xvfb::start(320, 240);
    let err = X11Capture::open(Some(&x.display), &WindowSelect::NameContains("nope".into()), None, 10.0)
        .err()
        .unwrap();
    assert!(err.to_string().contains("nope"), "{err}");
    let big = Region { x: 0, y: 0, width: 400, height: 10 };
    let err = X11Capture::open(Some(&x.display), &WindowSelect::Root, Some(big), 10.0).err().unwrap();
    assert!(err.to_string().contains("outside"), "{err}");
    let err = X11Capture::open(Some(":999"), &WindowSelect::Root, None, 10.0).err().unwrap();
    assert!(err.to_string().contains(":999"), "{err}");
}

/// `sim --camera flightgear` checks the window against the vision camera
/// before it touches FlightGear: a 640x480 screen is refused (exit 2, the
/// sizes named); a 700x540 region of a larger screen passes that check and
/// then fails on the property server nobody serves (exit 1, its address).
#[test]
fn sim_checks_the_window_size_and_then_the_property_server() {
    let x = common::xvfb::Xvfb::start(640, 480);
    let run = |config: &std::path::Path| {
        common::aar_hil()
            .current_dir(common::fgfs::repo())
            .args(["sim", "--camera", "flightgear", "--duration", "1", "--fg-display", &x.display])
            .args(["--fg-telnet", "127.0.0.1:9", "--config"])
            .arg(config)
            .output()
            .unwrap()
    };
    let repo = common::fgfs::repo();
    let small = run(&repo.join("config/fg-loop.toml"));
    let err = String::from_utf8_lossy(&small.stderr);
    assert_eq!(small.status.code(), Some(2), "{err}");
    assert!(err.contains("640x480") && err.contains("700x540"), "{err}");
    drop(x);

    let x = common::xvfb::Xvfb::start(1024, 768);
    let text = std::fs::read_to_string(repo.join("config/fg-loop.toml"))
        .unwrap()
        .replace("# region = [0, 0, 700, 540]", "region = [100, 50, 700, 540]\n#");
    let (_config_dir, config) = common::config_in_temp("fg-loop.toml", &text);
    let out = common::aar_hil()
        .current_dir(&repo)
        .args(["sim", "--camera", "flightgear", "--duration", "1", "--fg-display", &x.display])
        .args(["--fg-telnet", "127.0.0.1:9", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("property server at 127.0.0.1:9"), "{err}");
}

/// FlightGear restarted on the same display: the capture fails while the
/// server is gone, then reconnects by itself and numbers frames on.
#[test]
fn capture_reconnects_when_the_display_comes_back() {
    let x = common::xvfb::Xvfb::start(320, 240);
    let mut cap = X11Capture::open(Some(&x.display), &WindowSelect::Root, None, 50.0).unwrap();
    let first = cap.next_frame().unwrap().unwrap();
    // Stopped so that no other test's server takes the number meanwhile.
    let stopped = x.stop();
    std::thread::sleep(Duration::from_millis(300));
    assert!(cap.next_frame().is_err(), "a frame from a stopped server");
    let _back = stopped.start_again(320, 240);
    let t0 = Instant::now();
    let frame = loop {
        match cap.next_frame() {
            Ok(Some(f)) => break f,
            _ => assert!(t0.elapsed() < Duration::from_secs(10), "no frame 10 s after the display came back"),
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(frame.seq > first.seq, "{} after {}", frame.seq, first.seq);
    assert_eq!((frame.width, frame.height), (320, 240));
}
