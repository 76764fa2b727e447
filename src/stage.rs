//! The contract every long-running stage of a run keeps (the frame source,
//! the vision, the telemetry writer, FlightGear's view, the live view's
//! server, a recorder's writer): it runs on a thread of its own, named for
//! it; it ends by itself when the run's stop token ([`crate::shutdown`])
//! fires or the hand-over feeding it closes; and whoever started it holds
//! the [`Stage`] it returned, which joins it and hands back what it
//! returned, or names it when it did not stop in time.
//!
//! The control loop and the MP sender are tasks of the async runtime and
//! keep the same rules: handed the token, joined at the end. A component
//! that keeps a thread inside itself (the Aravis camera's acquisition)
//! starts it here too, and stops and joins it when it is dropped.

use std::thread::JoinHandle;
use std::time::Duration;

/// A running stage: its name and its thread.
#[derive(Debug)]
pub struct Stage<T> {
    name: &'static str,
    thread: JoinHandle<T>,
}

/// A stage that did not end within the time it was given to stop.
#[derive(Debug, thiserror::Error)]
#[error("the {name} stage did not stop within {limit:?}")]
pub struct Hung {
    pub name: &'static str,
    pub limit: Duration,
}

/// Starts `body` as the stage `name`; fails only when the system cannot
/// start a thread.
pub fn spawn<T, F>(name: &'static str, body: F) -> std::io::Result<Stage<T>>
where
    T: Send + 'static,
    F: FnOnce() -> T + Send + 'static,
{
    let thread = std::thread::Builder::new().name(name.into()).spawn(body)?;
    Ok(Stage { name, thread })
}

impl<T: Send + 'static> Stage<T> {
    #[must_use]
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Blocks until the stage has ended: what it returned, or its panic.
    pub fn join(self) -> std::thread::Result<T> {
        self.thread.join()
    }

    /// Waits, from async code, at most `limit` for the stage to end; a panic
    /// in the stage goes on in the caller.
    pub async fn join_within(self, limit: Duration) -> Result<T, Hung> {
        let name = self.name;
        let joined = tokio::task::spawn_blocking(move || self.thread.join());
        match tokio::time::timeout(limit, joined).await {
            Ok(Ok(Ok(r))) => Ok(r),
            Ok(Ok(Err(panic))) => std::panic::resume_unwind(panic),
            _ => Err(Hung { name, limit }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio_util::sync::CancellationToken;

    #[tokio::test]
    async fn a_stage_that_stops_on_its_token_is_joined_with_its_result() {
        let stop = CancellationToken::new();
        let token = stop.clone();
        let stage = spawn("counter", move || {
            let mut n = 0u64;
            while !token.is_cancelled() {
                n += 1;
                std::thread::sleep(Duration::from_millis(1));
            }
            n
        })
        .unwrap();
        assert_eq!(stage.name(), "counter");
        std::thread::sleep(Duration::from_millis(20));
        stop.cancel();
        assert!(stage.join_within(Duration::from_secs(2)).await.unwrap() > 0);
    }

    #[tokio::test]
    async fn a_stage_that_does_not_stop_is_named() {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let stage = spawn("stuck", move || {
            let _ = rx.recv_timeout(Duration::from_secs(5));
        })
        .unwrap();
        let e = stage.join_within(Duration::from_millis(50)).await.unwrap_err();
        assert_eq!(e.name, "stuck");
        assert!(e.to_string().contains("the stuck stage did not stop"), "{e}");
        drop(tx);
    }
}
