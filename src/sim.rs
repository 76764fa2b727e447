//! `aar-hil sim`: the digital simulation.
//!
//! The world of [`crate::control::world`] (turbulence, APF stationkeeping,
//! the boom and its controller, the docking scenario) is stepped in real time
//! on a tokio interval, `step_rate_hz` ticks per second of `1/(step_rate_hz ·
//! dt_s)` world steps each, and published through a `watch` channel, so the
//! FlightGear sender always reads the latest state and no queue can grow.
//! Its pose measurements come from the measurement model until the vision
//! pipeline feeds it (`control.pose_source` switches to the true pose).
//!
//! Without a duration the run ends by itself when the scenario does: contact
//! held for `contact_hold_s`, a disconnect, or an abort.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use tokio::sync::watch;
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::info;

use crate::config::Config;
use crate::control::episode::Episode;
use crate::control::world::{RunSetup, WorldError};
use crate::flightgear::sender::{self, SenderError, SenderStats};

/// Options of one `sim` run beyond the config file.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Stop after this long; `None` runs until the scenario ends (or shutdown).
    pub duration: Option<Duration>,
    /// Replaces `flightgear.hosts` when not empty.
    pub fg_hosts: Vec<String>,
    /// Keep the world still at its start geometry (zero velocities, boom at trail).
    pub hold: bool,
    /// Write a per-tick telemetry CSV here.
    pub telemetry: Option<PathBuf>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct SimSummary {
    pub sim_time_s: f64,
    /// Along-track distance tanker reference → receptacle at the end, m.
    pub separation_m: f64,
    pub sender: SenderStats,
    /// The scenario's phase at the end.
    pub final_state: &'static str,
    /// Contact made and held.
    pub docked: bool,
    /// Tip offset across the boom axis at contact, else the tip's distance
    /// from the receptacle at the end, m.
    pub miss_m: f64,
}

/// What can stop a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Sender(#[from] SenderError),
    #[error("cannot build the simulated world: {0}")]
    World(#[from] WorldError),
    #[error("{path}: telemetry: {source}")]
    Telemetry {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

struct Telemetry {
    path: String,
    out: std::io::BufWriter<std::fs::File>,
}

impl Telemetry {
    fn create(path: &std::path::Path) -> Result<Self, SimError> {
        let p = path.display().to_string();
        let file =
            std::fs::File::create(path).map_err(|source| SimError::Telemetry { path: p.clone(), source })?;
        let mut t = Self { path: p, out: std::io::BufWriter::new(file) };
        t.line(
            "t_s,phase,rcpt_x_m,rcpt_y_m,rcpt_z_m,est_x_m,est_y_m,est_z_m,est_fresh,boom_elevation_deg,boom_azimuth_deg,boom_extension_m,tip_distance_m,contact",
        )?;
        Ok(t)
    }

    fn line(&mut self, s: &str) -> Result<(), SimError> {
        writeln!(self.out, "{s}").map_err(|source| SimError::Telemetry { path: self.path.clone(), source })
    }

    fn record(&mut self, ep: &Episode) -> Result<(), SimError> {
        let w = &ep.world;
        let tr = w.truth();
        let (e, fresh) =
            w.estimate().map_or((nalgebra::Vector3::repeat(f64::NAN), false), |(p, _, f)| (p, f));
        let b = w.boom_pose();
        let phase = w.scenario().phase();
        self.line(&format!(
            "{:.3},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.3},{:.3},{:.4},{:.4},{}",
            w.t_s(),
            phase.name(),
            tr.receptacle_m.x,
            tr.receptacle_m.y,
            tr.receptacle_m.z,
            e.x,
            e.y,
            e.z,
            u8::from(fresh),
            b.elevation_rad.to_degrees(),
            b.azimuth_rad.to_degrees(),
            b.extension_m,
            tr.tip_distance_m,
            u8::from(phase == crate::control::scenario::Phase::Contact)
        ))
    }
}

/// Runs the simulation until `opts.duration` has passed, the scenario has
/// ended (no duration given), or `shutdown` fires.
pub async fn run(cfg: Config, opts: SimOptions, shutdown: CancellationToken) -> Result<SimSummary, SimError> {
    let hosts = if opts.fg_hosts.is_empty() { cfg.flightgear.hosts.clone() } else { opts.fg_hosts.clone() };
    let setup = RunSetup { turbulence_seed: cfg.control.turbulence.seed, ..RunSetup::default() };
    let mut episode = Episode::new(&cfg, &setup, cfg.control.turbulence.seed)?;
    let mut telemetry = opts.telemetry.as_deref().map(Telemetry::create).transpose()?;
    let (tx, rx) = watch::channel(episode.world.snapshot(opts.hold));
    let stop = shutdown.child_token();
    let sender = tokio::spawn(sender::run(cfg.flightgear.clone(), hosts, rx, stop.clone()));

    let tick_s = 1.0 / cfg.world.step_rate_hz;
    let substeps = (tick_s / cfg.control.dt_s).round().max(1.0) as usize;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_s));
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let deadline = opts.duration.map(|d| tokio::time::Instant::now() + d);
    let mut last_report = tokio::time::Instant::now();
    info!(
        hold = opts.hold,
        duration_s = opts.duration.map(|d| d.as_secs_f64()),
        turbulence = cfg.control.turbulence.level.name(),
        pose_source = ?cfg.control.pose_source,
        "simulation started"
    );
    let mut result = Ok(());
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            _ = sleep_until_opt(deadline) => break,
            _ = tick.tick() => {}
        }
        if !opts.hold {
            for _ in 0..substeps {
                episode.step();
            }
        }
        // The sender only stops on shutdown or error; either way we are done.
        if tx.send(episode.world.snapshot(opts.hold)).is_err() {
            break;
        }
        if let Some(t) = telemetry.as_mut()
            && let Err(e) = t.record(&episode)
        {
            result = Err(e);
            break;
        }
        if last_report.elapsed() >= Duration::from_secs(5) {
            last_report = tokio::time::Instant::now();
            let w = &episode.world;
            info!(
                t_s = format!("{:.1}", w.t_s()),
                phase = w.scenario().phase().name(),
                separation_m = format!("{:.2}", w.separation_m()),
                tip_distance_m = format!("{:.2}", w.truth().tip_distance_m),
                "sim"
            );
        }
        if deadline.is_none() && !opts.hold && episode.finished() {
            info!(t_s = episode.world.t_s(), docked = episode.world.scenario().docked, "scenario ended");
            break;
        }
    }
    stop.cancel();
    drop(tx);
    let sender = match sender.await {
        Ok(r) => r?,
        Err(join) => std::panic::resume_unwind(join.into_panic()),
    };
    if let Some(mut t) = telemetry {
        t.out.flush().map_err(|source| SimError::Telemetry { path: t.path.clone(), source })?;
    }
    result?;
    let outcome = episode.outcome();
    Ok(SimSummary {
        sim_time_s: episode.world.t_s(),
        separation_m: episode.world.separation_m(),
        sender,
        final_state: outcome.final_phase.name(),
        docked: outcome.docked,
        miss_m: outcome.miss_m,
    })
}

async fn sleep_until_opt(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}
