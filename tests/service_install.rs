//! The service as the README installs it: `make install` into a temporary
//! root, then the installed unit's `ExecStart` started as systemd starts it
//! (from `/`, with a clean environment holding what the unit gives it:
//! `STATE_DIRECTORY`, `CONFIGURATION_DIRECTORY`, `INVOCATION_ID`,
//! `WATCHDOG_USEC`, and a `NOTIFY_SOCKET` this test listens on), against the
//! GigE Vision emulator named by its serial number, as an operator types it
//! from the camera's label.
//!
//! Absolute paths of the unit's command line are taken inside the temporary
//! root (it is the system's `/` for the installed files); the config's own
//! files are found relative to the config, so they need no mapping.

mod common;

use std::fs::File;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use aar_hil::config::Config;
use common::emulator::{Emulator, lock_emulator};

/// `key=value` lines of a unit file, in order (sections and comments dropped).
struct Unit(Vec<(String, String)>);

impl Unit {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        Self(
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#') && !l.starts_with('['))
                .filter_map(|l| l.split_once('=').map(|(k, v)| (k.trim().to_string(), v.trim().to_string())))
                .collect(),
        )
    }

    fn values(&self, key: &str) -> Vec<&str> {
        self.0.iter().filter(|(k, _)| k == key).map(|(_, v)| v.as_str()).collect()
    }

    fn one(&self, key: &str) -> &str {
        match self.values(key)[..] {
            [v] => v,
            ref all => panic!("unit has {} {key}= lines: {all:?}", all.len()),
        }
    }
}

/// The README's install step, into `root`, with the binary under test.
fn make_install(root: &Path) {
    let out = Command::new("make")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["-s", "install"])
        .arg(format!("DESTDIR={}", root.display()))
        .arg(format!("AAR_HIL_BIN={}", env!("CARGO_BIN_EXE_aar-hil")))
        .output()
        .expect("make is installed");
    assert!(
        out.status.success(),
        "make install: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn in_root(root: &Path, arg: &str) -> String {
    match arg.strip_prefix('/') {
        Some(rel) => root.join(rel).display().to_string(),
        None => arg.to_string(),
    }
}

/// A loopback UDP port below FlightGear's limit of 32767, standing in for
/// FlightGear's MP input, so the service's packets go to this test only.
fn flightgear_stand_in() -> std::net::UdpSocket {
    let base = 20_000 + (std::process::id() % 10_000) as u16;
    (0..200)
        .find_map(|i| std::net::UdpSocket::bind(("127.0.0.1", base + i)).ok())
        .expect("a free loopback UDP port")
}

/// The service process, killed by its PID if the test ends early.
struct Service {
    child: Child,
    stderr: PathBuf,
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Service {
    fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Waits for `READY=1` on the notify socket; `None` if the process
    /// exited first or `limit` passed.
    fn ready(&mut self, notify: &UnixDatagram, limit: Duration) -> Option<Vec<String>> {
        let t0 = Instant::now();
        let mut messages = Vec::new();
        let mut buf = [0u8; 4096];
        while t0.elapsed() < limit {
            if let Ok(n) = notify.recv(&mut buf) {
                let text = String::from_utf8_lossy(&buf[..n]).to_string();
                let ready = text.lines().any(|l| l == "READY=1");
                messages.push(text);
                if ready {
                    return Some(messages);
                }
            } else if self.child.try_wait().ok().flatten().is_some() {
                return None;
            }
        }
        None
    }

    /// SIGTERM, as `systemctl stop` sends it; the exit status within `limit`.
    fn stop(&mut self, limit: Duration) -> Option<ExitStatus> {
        let pid = self.child.id().to_string();
        assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if let Some(status) = self.child.try_wait().unwrap() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }
}

/// Starts the unit's `ExecStart` as systemd would: cwd `/`, only the
/// unit's environment.
fn start(root: &Path, unit: &Unit, notify_socket: &Path, log: &Path) -> Service {
    let argv: Vec<String> = unit.one("ExecStart").split_whitespace().map(|a| in_root(root, a)).collect();
    let watchdog_usec = unit
        .one("WatchdogSec")
        .strip_suffix('s')
        .and_then(|s| s.parse::<u64>().ok())
        .expect("WatchdogSec in seconds")
        * 1_000_000;
    let state = root.join("var/lib").join(unit.one("StateDirectory"));
    std::fs::create_dir_all(&state).unwrap();
    let child = Command::new(&argv[0])
        .args(&argv[1..])
        .current_dir("/")
        .env_clear()
        .env("PATH", "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin")
        .env("STATE_DIRECTORY", &state)
        .env("CONFIGURATION_DIRECTORY", root.join("etc").join(unit.one("ConfigurationDirectory")))
        .env("INVOCATION_ID", format!("{:032x}", std::process::id()))
        .env("NOTIFY_SOCKET", notify_socket)
        .env("WATCHDOG_USEC", watchdog_usec.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(File::create(log).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("{argv:?}: {e}"));
    Service { child, stderr: log.to_path_buf() }
}

fn run_dirs(runs: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> =
        std::fs::read_dir(runs).map(|d| d.map(|e| e.unwrap().path()).collect()).unwrap_or_default();
    dirs.sort();
    dirs
}

#[test]
fn the_installed_unit_starts_from_root_and_each_start_gets_its_own_run_directory() {
    let _lock = lock_emulator();
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("root");
    make_install(&root);

    let unit = Unit::read(&root.join("etc/systemd/system/aar-hil.service"));
    assert_eq!(unit.one("Type"), "notify");
    assert_eq!(unit.one("Restart"), "on-failure");
    assert!(
        unit.one("RestartPreventExitStatus").split_whitespace().any(|s| s == "2"),
        "exit 2 must not restart"
    );
    assert!(unit.values("WorkingDirectory").is_empty(), "systemd starts it from /");
    let exec: Vec<&str> = unit.one("ExecStart").split_whitespace().collect();
    let config_arg = exec.iter().position(|a| *a == "--config").map(|i| exec[i + 1]).expect("--config");
    let runs_arg = exec.iter().position(|a| *a == "--runs-in").map(|i| exec[i + 1]).expect("--runs-in");
    assert!(
        runs_arg.starts_with(&format!("/var/lib/{}/", unit.one("StateDirectory"))),
        "runs go to the state directory, the one writable path: {runs_arg}"
    );

    // Every file the installed config names is installed, inside the root.
    let config = PathBuf::from(in_root(&root, config_arg));
    let cfg = Config::load(&config).unwrap_or_else(|e| panic!("{e}"));
    let files = cfg.files();
    for key in ["vision.markers_csv", "camera.calibration", "camera.screen.homography"] {
        assert!(files.iter().any(|(k, _)| *k == key), "the shipped config names no {key}: {files:?}");
    }
    for (key, path) in &files {
        assert!(path.starts_with(&root) && path.is_file(), "{key} = {} is not installed", path.display());
    }

    // The operator's edit: the camera by its serial (the emulator is no
    // Manta: its sensor is cut to the Manta's size), and where FlightGear is.
    let fg = flightgear_stand_in();
    fg.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let text = std::fs::read_to_string(&config).unwrap();
    let edited = text
        .replace(
            "address = \"192.168.10.20\"",
            "address = \"PROBE1\"\nregion = { x = 0, y = 0, width = 1292, height = 964 }",
        )
        .replace("hosts = [\"127.0.0.1:5000\"]", &format!("hosts = [\"{}\"]", fg.local_addr().unwrap()));
    assert!(
        edited.contains("PROBE1") && !edited.contains("127.0.0.1:5000"),
        "the installed config changed shape"
    );
    std::fs::write(&config, edited).unwrap();
    let _emu = Emulator::start("PROBE1");

    let notify_path = tmp.path().join("notify.sock");
    let notify = UnixDatagram::bind(&notify_path).unwrap();
    notify.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let runs = PathBuf::from(in_root(&root, runs_arg));
    let mut first_telemetry = None;
    for start_no in 1..=2 {
        let mut service =
            start(&root, &unit, &notify_path, &tmp.path().join(format!("stderr-{start_no}.log")));
        let t0 = Instant::now();
        let messages = service.ready(&notify, Duration::from_secs(90));
        assert!(messages.is_some(), "start {start_no}: no READY=1 within 90 s:\n{}", service.stderr());
        eprintln!("start {start_no}: READY=1 after {:.1} s", t0.elapsed().as_secs_f64());
        let mut packet = [0u8; 2048];
        let got = fg.recv(&mut packet);
        assert!(
            got.is_ok_and(|n| n > 0),
            "start {start_no}: no MP packet for FlightGear:\n{}",
            service.stderr()
        );

        let dirs = run_dirs(&runs);
        assert_eq!(dirs.len(), start_no, "start {start_no}: one new run directory per start: {dirs:?}");
        let this = dirs.last().unwrap().clone();
        assert!(this.join("telemetry.csv").is_file(), "{}", this.display());
        if let Some((dir, bytes)) = &first_telemetry {
            assert_ne!(dir, &this);
            let now = std::fs::read(PathBuf::from(dir).join("telemetry.csv")).unwrap();
            assert_eq!(&now, bytes, "the first run's telemetry was touched by the second");
        }

        // `systemctl stop`: SIGTERM, and an exit within TimeoutStopSec.
        let stop_s: u64 = unit.one("TimeoutStopSec").trim_end_matches('s').parse().unwrap();
        let t_stop = Instant::now();
        let status = service.stop(Duration::from_secs(stop_s));
        eprintln!(
            "start {start_no}: exited {status:?} {:.1} s after SIGTERM",
            t_stop.elapsed().as_secs_f64()
        );
        assert!(status.is_some_and(|s| s.success()), "start {start_no}: {status:?}\n{}", service.stderr());
        let telemetry = std::fs::read(this.join("telemetry.csv")).unwrap();
        let rows = telemetry.iter().filter(|&&b| b == b'\n').count();
        assert!(rows >= 2, "start {start_no}: {rows} lines of telemetry");
        if first_telemetry.is_none() {
            first_telemetry = Some((this, telemetry));
        }
    }

    // A file the config names gone: exit 2 naming it, which the unit does not restart.
    let markers = files.iter().find(|(k, _)| *k == "vision.markers_csv").unwrap().1.clone();
    std::fs::remove_file(&markers).unwrap();
    let mut service = start(&root, &unit, &notify_path, &tmp.path().join("stderr-bad.log"));
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = service.child.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "still running with its LED file gone");
        std::thread::sleep(Duration::from_millis(50));
    };
    let err = service.stderr();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("vision.markers_csv") && err.contains(&markers.display().to_string()), "{err}");
}

/// `systemd-analyze security` of the unit as installed stays at most 3.0.
#[test]
fn the_installed_unit_keeps_its_exposure_at_most_3() {
    let tmp = tempfile::tempdir().unwrap();
    make_install(tmp.path());
    let (score, line) = common::systemd_exposure(&tmp.path().join("etc/systemd/system/aar-hil.service"));
    eprintln!("{line}");
    assert!(score <= 3.0, "{line}");
}

/// A second `make install` keeps the operator's edited config (the shipped
/// one goes beside it as `.new`); `PREFIX` and `SYSCONFDIR` move the binary
/// and the config, and the installed unit names them where they went.
#[test]
fn reinstalling_keeps_edited_files_and_prefix_moves_what_the_unit_names() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let install = |extra: &[&str]| {
        let out = Command::new("make")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["-s", "install"])
            .arg(format!("DESTDIR={}", root.display()))
            .arg(format!("AAR_HIL_BIN={}", env!("CARGO_BIN_EXE_aar-hil")))
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    install(&["PREFIX=/opt/aar", "SYSCONFDIR=/srv/conf"]);
    let config = root.join("srv/conf/aar-hil/config/hil.toml");
    assert!(root.join("opt/aar/bin/aar-hil").is_file());
    let unit = Unit::read(&root.join("etc/systemd/system/aar-hil.service"));
    assert!(
        unit.one("ExecStart")
            .starts_with("/opt/aar/bin/aar-hil run --config /srv/conf/aar-hil/config/hil.toml "),
        "{}",
        unit.one("ExecStart")
    );
    let edited = std::fs::read_to_string(&config).unwrap().replace("192.168.10.20", "PROBE1");
    std::fs::write(&config, &edited).unwrap();
    let said = install(&["PREFIX=/opt/aar", "SYSCONFDIR=/srv/conf"]);
    assert_eq!(std::fs::read_to_string(&config).unwrap(), edited, "{said}");
    let shipped = std::fs::read_to_string(config.with_file_name("hil.toml.new")).unwrap();
    assert!(shipped.contains("192.168.10.20") && said.contains("hil.toml.new"), "{said}");
    assert!(
        !config.with_file_name("markers.csv.new").exists(),
        "an unchanged file is simply installed again"
    );
}
