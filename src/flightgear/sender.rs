//! The FlightGear sender: a tokio task that sends both aircraft to every
//! configured FlightGear at a fixed rate.
//!
//! It owns the sockets and everything that can go wrong with them. A
//! FlightGear that is not running answers with ICMP port-unreachable, which a
//! connected UDP socket reports as `ConnectionRefused` on a later send; that is
//! normal on a rig (FlightGear is started after the daemon, or restarted), so
//! it is counted, logged at most once a minute per host, and never stops the
//! daemon.

use std::net::SocketAddr;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};

use super::aircraft;
use super::config::{FlightGearConfig, parse_host_port};
use super::mp::{self, MpError};
use crate::geometry::Geodetic;
use crate::world::WorldState;

/// How often a failing host is reported.
pub const WARN_PERIOD: Duration = Duration::from_secs(60);
/// How long a host must go without an error before it counts as back. A
/// refused host makes every *other* send fail (each ICMP error is reported on
/// the next send), so a single successful send proves nothing.
pub const RECOVERY_QUIET: Duration = Duration::from_secs(2);

/// Counts kept by the sender, returned when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SenderStats {
    pub ticks: u64,
    pub packets_sent: u64,
    /// Sends that failed because nothing listened (ICMP port unreachable).
    pub refused: u64,
    /// Other send failures.
    pub send_errors: u64,
    /// Packets the encoder refused (a NaN in the state, a packet too long).
    pub encode_errors: u64,
}

/// What stops the sender from starting.
#[derive(Debug, thiserror::Error)]
pub enum SenderError {
    #[error("FlightGear host {host:?}: {reason}")]
    BadHost { host: String, reason: String },
    #[error("FlightGear host {host:?}: cannot resolve: {source}")]
    Resolve {
        host: String,
        #[source]
        source: std::io::Error,
    },
    #[error("FlightGear host {host}: cannot open a UDP socket: {source}")]
    Socket {
        host: String,
        #[source]
        source: std::io::Error,
    },
}

/// The multiplayer protocol clock: UTC seconds since midnight when the sender
/// started, then advanced by the monotonic clock. FlightGear keeps a
/// per-sender offset, so any epoch works as long as time advances at
/// real-time rate and never steps back; anchoring on the wall clock keeps a
/// restarted daemon ahead of its previous run's packets, which a receiver
/// would otherwise drop as out of order (docs/flightgear-mp.md, "Time and lag").
#[derive(Debug, Clone, Copy)]
pub struct MpClock {
    anchor_s: f64,
    start: Instant,
}

impl MpClock {
    #[must_use]
    pub fn start() -> Self {
        let since_epoch = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
        Self {
            anchor_s: (since_epoch.as_secs() % 86_400) as f64 + f64::from(since_epoch.subsec_micros()) * 1e-6,
            start: Instant::now(),
        }
    }

    #[must_use]
    pub fn now_s(&self) -> f64 {
        self.anchor_s + self.start.elapsed().as_secs_f64()
    }
}

/// Logs a recurring failure at most once per period, with a count of what was
/// suppressed in between.
#[derive(Debug, Default)]
struct WarnLimiter {
    last: Option<Instant>,
    suppressed: u64,
}

impl WarnLimiter {
    /// Returns the number suppressed since the last report when it is time to report.
    fn ready(&mut self, now: Instant) -> Option<u64> {
        match self.last {
            Some(t) if now.duration_since(t) < WARN_PERIOD => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}

struct Target {
    host: String,
    socket: UdpSocket,
    warn: WarnLimiter,
    ok_since_warning: bool,
    last_error: Option<Instant>,
}

async fn open_target(host: &str) -> Result<Target, SenderError> {
    parse_host_port(host).map_err(|reason| SenderError::BadHost { host: host.into(), reason })?;
    let addr: SocketAddr = tokio::net::lookup_host(host)
        .await
        .map_err(|source| SenderError::Resolve { host: host.into(), source })?
        .next()
        .ok_or_else(|| SenderError::BadHost { host: host.into(), reason: "resolves to no address".into() })?;
    let bind: SocketAddr =
        if addr.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().expect("literal socket address");
    let socket_err = |source| SenderError::Socket { host: host.into(), source };
    let socket = UdpSocket::bind(bind).await.map_err(socket_err)?;
    // Connected, so ICMP port-unreachable comes back as ConnectionRefused.
    socket.connect(addr).await.map_err(socket_err)?;
    Ok(Target {
        host: host.into(),
        socket,
        warn: WarnLimiter::default(),
        ok_since_warning: true,
        last_error: None,
    })
}

/// Sends the latest world state to `hosts` at `cfg.rate_hz` until `shutdown`
/// fires or the world channel closes.
///
/// `anchor` is where the formation display frame pins the tanker: the
/// tanker's position in the run's first world, the same value the view
/// ([`super::view::follow`]) is given. Each reading it from the world
/// channel when it starts would pin them apart by however far the tanker
/// flew between the two starts (one 20 ms world step at 240 m/s is 4.8 m).
pub async fn run(
    cfg: FlightGearConfig,
    hosts: Vec<String>,
    anchor: Geodetic,
    mut world: watch::Receiver<WorldState>,
    shutdown: CancellationToken,
) -> Result<SenderStats, SenderError> {
    let mut targets = Vec::with_capacity(hosts.len());
    for h in &hosts {
        targets.push(open_target(h).await?);
    }
    info!(hosts = ?hosts, rate_hz = cfg.rate_hz, protocol = ?cfg.protocol, "FlightGear sender started");

    let clock = MpClock::start();
    let mut stats = SenderStats::default();
    let mut buf = Vec::with_capacity(mp::MAX_PACKET_LEN);
    let mut last_time_s = f64::NEG_INFINITY;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / cfg.rate_hz));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);

    loop {
        tokio::select! {
            _ = shutdown.cancelled() => break,
            changed = world.changed() => {
                if changed.is_err() {
                    break; // the world has stopped: nothing more to show
                }
                continue;
            }
            _ = tick.tick() => {}
        }
        stats.ticks += 1;
        let time_s = clock.now_s();
        if time_s <= last_time_s {
            // Cannot happen with a monotonic clock; a receiver would drop it.
            continue;
        }
        last_time_s = time_s;
        let state = *world.borrow_and_update();
        for packet in aircraft::packets(&cfg, &state, &anchor, time_s) {
            if let Err(e) = mp::encode_position(&packet, cfg.protocol, &mut buf) {
                stats.encode_errors += 1;
                log_encode_error(&packet.callsign, &e, stats.encode_errors);
                continue;
            }
            for t in &mut targets {
                send_one(t, &buf, &mut stats);
            }
        }
    }
    info!(
        packets_sent = stats.packets_sent,
        refused = stats.refused,
        send_errors = stats.send_errors,
        "FlightGear sender stopped"
    );
    Ok(stats)
}

fn log_encode_error(callsign: &str, e: &MpError, count: u64) {
    // A NaN in the state is a bug upstream; say so loudly but not every tick.
    if count.is_power_of_two() {
        warn!(callsign, err = %e, count, "MP packet not sent");
    }
}

fn send_one(t: &mut Target, buf: &[u8], stats: &mut SenderStats) {
    match t.socket.try_send(buf) {
        Ok(_) => {
            stats.packets_sent += 1;
            let quiet = t.last_error.is_none_or(|at| at.elapsed() >= RECOVERY_QUIET);
            if !t.ok_since_warning && quiet {
                info!(host = %t.host, "FlightGear host reachable again");
                t.ok_since_warning = true;
            }
        }
        Err(e) => {
            let refused = e.kind() == std::io::ErrorKind::ConnectionRefused;
            if refused {
                stats.refused += 1;
            } else if e.kind() == std::io::ErrorKind::WouldBlock {
                // A full socket buffer on a local socket: skip this packet.
                debug!(host = %t.host, "UDP send buffer full");
                return;
            } else {
                stats.send_errors += 1;
            }
            t.ok_since_warning = false;
            let now = Instant::now();
            t.last_error = Some(now);
            if let Some(suppressed) = t.warn.ready(now) {
                if refused {
                    warn!(host = %t.host, suppressed, "FlightGear not listening (port unreachable); still sending");
                } else {
                    warn!(host = %t.host, err = %e, suppressed, "MP send failed; still sending");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warn_limiter_reports_once_a_period() {
        let mut w = WarnLimiter::default();
        let t0 = Instant::now();
        assert_eq!(w.ready(t0), Some(0));
        assert_eq!(w.ready(t0 + Duration::from_secs(1)), None);
        assert_eq!(w.ready(t0 + Duration::from_secs(59)), None);
        assert_eq!(w.ready(t0 + Duration::from_secs(61)), Some(2));
    }

    /// The formation frame pins the tanker at the anchor it is given, even
    /// when the world has moved on before the sender starts: the view,
    /// started at another moment, is given the same anchor.
    #[tokio::test]
    async fn the_tanker_is_pinned_at_the_given_anchor_not_where_the_world_is_now() {
        use crate::flightgear::config::{AircraftConfig, DisplayFrame, WindowConfig};
        use crate::geometry::Attitude;
        use crate::world::{AircraftState, BoomState};
        use nalgebra::Vector3;

        let anchor = Geodetic::from_degrees(63.5, -22.0, 4000.0);
        let flying = |at: Geodetic| AircraftState {
            position: at,
            attitude: Attitude::from_degrees(90.0, 0.0, 0.0),
            vel_body_mps: Vector3::new(240.0, 0.0, 0.0),
            rates_body_rps: Vector3::zeros(),
        };
        let world_at = |east_m: f64| {
            let tanker = anchor.offset_ned(&Vector3::new(0.0, east_m, 0.0));
            WorldState {
                t_s: east_m / 240.0,
                tanker: flying(tanker),
                receiver: flying(tanker.offset_ned(&Vector3::new(0.0, -30.0, 9.0))),
                boom: BoomState::default(),
            }
        };
        // FlightGear's MP ports are below 32768 (the sender checks), so not
        // an ephemeral one: the first free port from a per-process start.
        let start = 20_000 + (std::process::id() % 10_000) as u16;
        let listener =
            (start..32_767).find_map(|port| std::net::UdpSocket::bind(("127.0.0.1", port)).ok()).unwrap();
        listener.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let cfg = FlightGearConfig {
            hosts: vec![],
            rate_hz: 50.0,
            protocol: Default::default(),
            display_frame: DisplayFrame::Formation,
            tanker: AircraftConfig { callsign: "TNK".into(), model: "Aircraft/t.xml".into() },
            receiver: AircraftConfig { callsign: "RCV".into(), model: "Aircraft/r.xml".into() },
            window: WindowConfig::default(),
        };
        // The world one 20 ms step later: the tanker 4.8 m further east.
        let (_tx, rx) = watch::channel(world_at(4.8));
        let stop = CancellationToken::new();
        let host = listener.local_addr().unwrap().to_string();
        let sender = tokio::spawn(run(cfg, vec![host], anchor, rx, stop.clone()));
        let mut buf = [0u8; mp::MAX_PACKET_LEN];
        let got = tokio::task::spawn_blocking(move || {
            // Bounded: the first tanker packet, or the read timeout.
            for _ in 0..10 {
                let n = listener.recv(&mut buf).ok()?;
                if let Ok(mp::Message::Position(p)) = mp::decode(&buf[..n])
                    && p.header.callsign == "TNK"
                {
                    return Some(p.position.position_ecef_m);
                }
            }
            None
        })
        .await
        .unwrap();
        stop.cancel();
        let stats = sender.await.unwrap();
        let got = got.unwrap_or_else(|| panic!("no tanker packet; the sender: {stats:?}"));
        let sent = Vector3::from(got);
        assert!(
            (sent - anchor.to_ecef()).norm() < 1e-3,
            "tanker {:.3} m from the anchor",
            (sent - anchor.to_ecef()).norm()
        );
    }

    #[test]
    fn mp_clock_advances() {
        let c = MpClock::start();
        let a = c.now_s();
        std::thread::sleep(Duration::from_millis(5));
        assert!(c.now_s() > a);
    }
}
