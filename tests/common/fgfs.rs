//! A headless FlightGear for integration tests: started with
//! `flightgear/fgfs-headless.sh`, read through its telnet property server,
//! and stopped by the PIDs the script printed — also when a test fails, since
//! the guard stops them on drop.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, UdpSocket};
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
/// (FlightGear keeps MP ports in a short), and that no other test gets (see
/// `ports`).
pub fn free_ports() -> (u16, u16, u16) {
    (super::ports::free(), super::ports::free(), super::ports::free())
}

/// The lock that lets one test's FlightGear run at a time: nextest's
/// `flightgear` test group does that across processes, this file lock does it
/// for the tests of one binary under plain `cargo test` too. It is not
/// `/tmp/aar-hil-fgfs.lock`: whole test runs are wrapped in
/// `flock /tmp/aar-hil-fgfs.lock`, and a test asking for that lock again
/// would wait for its own run forever.
fn lock_flightgear() -> File {
    let path = std::env::temp_dir().join("aar-hil-fgfs-test.lock");
    let file = super::lock_file(&path);
    file.lock().unwrap_or_else(|e| panic!("cannot lock {}: {e}", path.display()));
    file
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
    /// FlightGear's private home (its navigation data cache alone is about
    /// 170 MB), removed once FlightGear is stopped.
    home: Option<PathBuf>,
    /// The FlightGear test lock, released once `drop` has stopped FlightGear.
    _lock: File,
}

impl Fgfs {
    /// Starts FlightGear and waits until scenery is loaded and MP is online.
    pub fn start(extra_args: &[&str]) -> Fgfs {
        ensure_installed();
        let t_lock = Instant::now();
        let lock = lock_flightgear();
        if t_lock.elapsed() > Duration::from_secs(1) {
            eprintln!("waited {:.1} s for the FlightGear test lock", t_lock.elapsed().as_secs_f64());
        }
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
            home: value("FG_HOME").map(PathBuf::from),
            _lock: lock,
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

    /// FlightGear drawing the repository's aircraft (the KC-135 and the
    /// receiver with its LEDs) in a `width`x`height` window at 30 frames/s,
    /// its menu bar hidden: the picture the vision measures.
    pub fn start_with_aircraft(width: u32, height: u32) -> Fgfs {
        let aircraft_dir = repo().join("flightgear/Aircraft");
        Fgfs::start(&[
            "--models",
            "--geometry",
            &format!("{width}x{height}"),
            "--fps",
            "30",
            "--",
            &format!("--fg-aircraft={}", aircraft_dir.display()),
            "--prop:/sim/menubar/visibility=false",
        ])
    }

    /// `aar-hil sim --config CONFIG --camera flightgear --duration S` on
    /// this FlightGear: its window as the camera, its telnet and MP ports.
    pub fn sim_on_window(&self, config: &str, duration_s: &str) -> Command {
        let mut cmd = super::aar_hil();
        cmd.current_dir(repo())
            .args(["sim", "--config", config, "--camera", "flightgear", "--duration", duration_s])
            .args(["--fg-display", &self.display])
            .args(["--fg-telnet", &format!("127.0.0.1:{}", self.telnet)])
            .args(["--fg-addr", &format!("127.0.0.1:{}", self.mp_in)]);
        cmd
    }

    pub fn telnet(&self) -> Telnet {
        Telnet::connect(self.telnet)
    }

    /// The fgfs process itself (the script prints it first).
    pub fn fgfs_pid(&self) -> u32 {
        self.pids[0]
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
        // Kept when the test fails, for FlightGear's log.
        if let Some(home) = self.home.take().filter(|h| h.starts_with(std::env::temp_dir())) {
            if std::thread::panicking() {
                eprintln!("FlightGear's home is kept: {}", home.display());
            } else {
                let _ = std::fs::remove_dir_all(home);
            }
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
        self.get_all(&[path.to_string()]).remove(0)
    }

    /// `get` of each path, sent at once: FlightGear answers the requests
    /// waiting on its socket in one pass of its main loop, so this costs
    /// about one frame however many paths are asked.
    pub fn get_all(&mut self, paths: &[String]) -> Vec<String> {
        let asked: String = paths.iter().map(|p| format!("get {p}\r\n")).collect();
        self.writer.write_all(asked.as_bytes()).unwrap();
        paths
            .iter()
            .map(|p| {
                let mut line = String::new();
                self.reader.read_line(&mut line).unwrap_or_else(|e| panic!("get {p}: {e}"));
                line.trim_end_matches(['\r', '\n']).to_string()
            })
            .collect()
    }

    /// Where the property tree puts the entity at `root` ("" for the user's
    /// aircraft, `/ai/models/multiplayer[i]` for a multiplayer entry): its
    /// latitude, longitude and altitude, read in one pass of FlightGear's
    /// loop; `None` while one of them is not a number (an entry just gone).
    pub fn geodetic(&mut self, root: &str) -> Option<aar_hil::geometry::Geodetic> {
        let paths = ["latitude-deg", "longitude-deg", "altitude-ft"].map(|p| format!("{root}/position/{p}"));
        let v = self.get_all(&paths);
        let number = |i: usize| v[i].parse::<f64>().ok();
        Some(aar_hil::geometry::Geodetic::from_degrees(number(0)?, number(1)?, 0.3048 * number(2)?))
    }

    pub fn get_f64(&mut self, path: &str) -> f64 {
        let v = self.get(path);
        v.parse().unwrap_or_else(|_| panic!("{path} = {v:?} is not a number"))
    }
}

/// A loopback UDP socket on a port FlightGear-style validation accepts
/// (≤ 32767) that no other test gets, also once it is closed (see `ports`).
pub fn bind_udp_low() -> UdpSocket {
    super::ports::udp()
}
