//! `aar-hil sim`: the digital simulation.
//!
//! For now the motion is the scripted approach of [`crate::scripted`]; the
//! control loop (APF stationkeeping, boom control, turbulence) replaces it
//! when it lands. The world is stepped at a fixed rate on a tokio interval and
//! published through a `watch` channel, so the FlightGear sender always reads
//! the latest state and no queue can grow.

use std::time::Duration;

use tokio::sync::watch;
use tokio::time::MissedTickBehavior;
use tokio_util::sync::CancellationToken;
use tracing::info;

use crate::config::Config;
use crate::flightgear::sender::{self, SenderError, SenderStats};
use crate::scripted::ScriptedApproach;

/// Options of one `sim` run beyond the config file.
#[derive(Debug, Clone, Default)]
pub struct SimOptions {
    /// Stop after this long; `None` runs until shutdown.
    pub duration: Option<Duration>,
    /// Replaces `flightgear.hosts` when not empty.
    pub fg_hosts: Vec<String>,
    /// Keep the world still (zero velocities).
    pub hold: bool,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct SimSummary {
    pub sim_time_s: f64,
    pub separation_m: f64,
    pub sender: SenderStats,
}

/// Runs the simulation until `opts.duration` has passed or `shutdown` fires.
pub async fn run(
    cfg: Config,
    opts: SimOptions,
    shutdown: CancellationToken,
) -> Result<SimSummary, SenderError> {
    let hosts = if opts.fg_hosts.is_empty() { cfg.flightgear.hosts.clone() } else { opts.fg_hosts.clone() };
    let mut world = ScriptedApproach::new(&cfg.world, &cfg.scenario, opts.hold);
    let (tx, rx) = watch::channel(world.state());
    let stop = shutdown.child_token();
    let sender = tokio::spawn(sender::run(cfg.flightgear.clone(), hosts, rx, stop.clone()));

    let dt_s = 1.0 / cfg.world.step_rate_hz;
    let mut tick = tokio::time::interval(Duration::from_secs_f64(dt_s));
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let deadline = opts.duration.map(|d| tokio::time::Instant::now() + d);
    let mut last_report = tokio::time::Instant::now();
    info!(
        hold = opts.hold,
        duration_s = opts.duration.map(|d| d.as_secs_f64()),
        "simulation started (scripted approach)"
    );
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            _ = sleep_until_opt(deadline) => break,
            _ = tick.tick() => {}
        }
        world.step(dt_s);
        // The sender only stops on shutdown or error; either way we are done.
        if tx.send(world.state()).is_err() {
            break;
        }
        if last_report.elapsed() >= Duration::from_secs(5) {
            last_report = tokio::time::Instant::now();
            info!(t_s = world.state().t_s, separation_m = world.separation_m(), "sim");
        }
    }
    stop.cancel();
    drop(tx);
    let sender = match sender.await {
        Ok(r) => r?,
        Err(join) => std::panic::resume_unwind(join.into_panic()),
    };
    let state = world.state();
    Ok(SimSummary { sim_time_s: state.t_s, separation_m: world.separation_m(), sender })
}

async fn sleep_until_opt(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}
