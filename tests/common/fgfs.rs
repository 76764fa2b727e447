//! A headless FlightGear for integration tests: started with
//! `flightgear/fgfs-headless.sh`, read through its telnet property server,
//! and stopped by the PIDs the script printed — also when a test fails, since
//! the guard stops them on drop.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Root of the crate, where the scripts live.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Installs FlightGear and Xvfb if missing, as the README's test command
/// does; panics with the installer's message if that fails.
pub fn ensure_installed() {
    if Path::new("/usr/games/fgfs").exists() && which("Xvfb") && which("dbus-run-session") {
        return;
    }
    let status = Command::new("bash")
        .arg(repo().join(".ci/apt-install"))
        .args(["flightgear", "xvfb", "dbus-daemon", "libgl1-mesa-dri"])
        .status()
        .expect("run .ci/apt-install");
    assert!(status.success(), "installing FlightGear failed: {status}");
}

fn which(tool: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {tool}")]).output().is_ok_and(|o| o.status.success())
}

/// Three ports (MP in, MP out, telnet) that are free now, all at most 32767
/// (FlightGear keeps MP ports in a short). Chosen from the test's PID so that
/// parallel test binaries do not pick the same ones.
pub fn free_ports() -> (u16, u16, u16) {
    let mut base = 20_000 + (std::process::id() % 4000) as u16 * 3;
    for _ in 0..400 {
        let ports = (base, base + 1, base + 2);
        let free = UdpSocket::bind(("127.0.0.1", ports.0)).is_ok()
            && UdpSocket::bind(("127.0.0.1", ports.1)).is_ok()
            && TcpListener::bind(("127.0.0.1", ports.2)).is_ok();
        if free {
            return ports;
        }
        base = if base > 32_000 { 20_000 } else { base + 3 };
    }
    panic!("no free port triple below 32767");
}

/// A running FlightGear that this test started.
pub struct Fgfs {
    pids: Vec<u32>,
    pub mp_in: u16,
    /// Where FlightGear sends its own MP packets (nothing listens unless a test binds it).
    pub mp_out: u16,
    pub telnet: u16,
    pub log: PathBuf,
    /// The X display FlightGear draws on, e.g. `:100`.
    pub display: String,
}

impl Fgfs {
    /// Starts FlightGear and waits until scenery is loaded and MP is online.
    pub fn start(extra_args: &[&str]) -> Fgfs {
        ensure_installed();
        let (mp_in, mp_out, telnet) = free_ports();
        let t0 = Instant::now();
        let out = Command::new("bash")
            .arg(repo().join("flightgear/fgfs-headless.sh"))
            .args(["--mp-in", &mp_in.to_string(), "--mp-out", &mp_out.to_string()])
            .args(["--telnet", &telnet.to_string(), "--timeout", "240"])
            .args(extra_args)
            .output()
            .expect("run fgfs-headless.sh");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let value =
            |key: &str| stdout.lines().find_map(|l| l.strip_prefix(&format!("{key}="))).map(str::to_string);
        let pids: Vec<u32> = ["FGFS_PID", "DBUS_PID", "XVFB_PID"]
            .iter()
            .filter_map(|k| value(k).and_then(|v| v.parse().ok()))
            .collect();
        let fg = Fgfs {
            pids,
            mp_in,
            mp_out,
            telnet,
            log: value("FG_LOG").unwrap_or_default().into(),
            display: value("DISPLAY").unwrap_or_default(),
        };
        assert!(
            out.status.success() && fg.pids.len() == 3,
            "fgfs-headless.sh failed ({}):\n{stdout}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!("FlightGear ready in {:.1} s (pids {:?})", t0.elapsed().as_secs_f64(), fg.pids);
        fg
    }

    pub fn telnet(&self) -> Telnet {
        Telnet::connect(self.telnet)
    }
}

impl Drop for Fgfs {
    fn drop(&mut self) {
        // fgfs first; dbus-run-session then ends on its own; Xvfb last.
        for pid in &self.pids {
            let _ = Command::new("kill").arg(pid.to_string()).status();
        }
        std::thread::sleep(Duration::from_millis(500));
        for pid in &self.pids {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).output();
        }
    }
}

/// A connection to FlightGear's property server in `data` mode.
pub struct Telnet {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
}

impl Telnet {
    pub fn connect(port: u16) -> Telnet {
        let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the property server");
        // Replies come only when FlightGear's main loop runs: allow seconds.
        stream.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut writer = stream.try_clone().unwrap();
        writer.write_all(b"data\r\n").unwrap();
        Telnet { reader: BufReader::new(stream), writer }
    }

    /// `get PATH`: the raw value, empty when the property does not exist.
    pub fn get(&mut self, path: &str) -> String {
        self.writer.write_all(format!("get {path}\r\n").as_bytes()).unwrap();
        let mut line = String::new();
        self.reader.read_line(&mut line).unwrap_or_else(|e| panic!("get {path}: {e}"));
        line.trim_end_matches(['\r', '\n']).to_string()
    }

    pub fn get_f64(&mut self, path: &str) -> f64 {
        let v = self.get(path);
        v.parse().unwrap_or_else(|_| panic!("{path} = {v:?} is not a number"))
    }
}

/// A loopback UDP socket on a port FlightGear-style validation accepts (≤ 32767).
pub fn bind_udp_low() -> UdpSocket {
    let start = 21_000 + (std::process::id() % 5000) as u16 * 2;
    (0..5000u16)
        .map(|i| 21_000 + (start - 21_000 + i * 7) % 11_000)
        .find_map(|port| UdpSocket::bind(("127.0.0.1", port)).ok())
        .expect("a free UDP port below 32767")
}

/// Holds the FlightGear lock for the life of a test: one FlightGear on the
/// machine at a time under plain `cargo test` too (nextest's group does the
/// same for its runs).
pub struct FlightGearLock(#[allow(dead_code)] std::fs::File);

pub fn lock_flightgear() -> FlightGearLock {
    let path = std::env::temp_dir().join("aar-hil-fgfs.lock");
    let file = std::fs::File::options().create(true).truncate(false).write(true).open(&path).unwrap();
    file.lock().unwrap();
    FlightGearLock(file)
}
