//! Progress of long work (a replay, a calibration, a Monte Carlo campaign):
//! an `indicatif` bar when stderr is a terminal, nothing of its own
//! otherwise, so that logs, pipes and the journal keep their plain lines.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The bar's template when the total is known.
const BAR: &str = "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, {eta} left) {msg}";
/// …and when it is not (a recording without its summary section).
const SPINNER: &str = "{prefix} [{elapsed_precise}] {spinner} {pos} ({per_sec}) {msg}";

/// `-q`: no bars either.
static QUIET: AtomicBool = AtomicBool::new(false);

/// Called once from `main` with whether `-q` was given.
pub(crate) fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// A bar on a terminal, or nothing.
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A bar for `what` over `total` items (`None`: unknown) if stderr is a
    /// terminal and `-q` was not given; otherwise none.
    pub(crate) fn new(what: &str, total: Option<u64>) -> Self {
        if QUIET.load(Ordering::Relaxed) || !std::io::stderr().is_terminal() {
            return Self { bar: None };
        }
        Self { bar: Some(Self::bar(what, total, ProgressDrawTarget::stderr())) }
    }

    fn bar(what: &str, total: Option<u64>, target: ProgressDrawTarget) -> ProgressBar {
        let (bar, template) = match total {
            Some(n) => (ProgressBar::with_draw_target(Some(n), target), BAR),
            None => (ProgressBar::with_draw_target(None, target), SPINNER),
        };
        // The templates are constants: a template error is ours, and then
        // the default style is as good.
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style);
        }
        bar.set_prefix(what.to_string());
        bar.enable_steady_tick(Duration::from_millis(250));
        bar
    }

    /// Whether a bar is shown (else the caller keeps its plain log lines).
    pub(crate) fn shown(&self) -> bool {
        self.bar.is_some()
    }

    /// `done` items finished; `msg` beside the bar.
    pub(crate) fn set(&self, done: u64, msg: impl Into<std::borrow::Cow<'static, str>>) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            bar.set_message(msg);
        }
    }

    /// A line on stderr above the bar (or plainly, without one).
    pub(crate) fn println(&self, line: impl AsRef<str>) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("{}", line.as_ref()),
        }
    }

    /// Takes the bar off the screen, leaving no trace between the output
    /// before it and the output after.
    pub(crate) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_means_no_bar_even_on_a_terminal() {
        QUIET.store(true, Ordering::Relaxed);
        assert!(!Progress::new("replay", Some(10)).shown());
    }

    #[test]
    fn a_bar_counts_to_its_total() {
        let bar = Progress::bar("calibrate", Some(4), ProgressDrawTarget::hidden());
        let p = Progress { bar: Some(bar) };
        p.set(3, "img3.png");
        let bar = p.bar.as_ref().unwrap();
        assert_eq!((bar.position(), bar.length()), (3, Some(4)));
        assert_eq!(bar.message(), "img3.png");
    }
}
