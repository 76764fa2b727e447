//! The validation machinery every config section uses: a section
//! implements [`Validate`] and records each bad value in a [`Validator`],
//! which keeps the dotted key path, so one pass reports every problem of a
//! file with its key. A leaf module: the sections import it, and
//! `crate::config`, which composes the sections, turns its findings into a
//! `ConfigError`.

use std::fmt;

/// One value that failed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Issue {
    /// Dotted key path, e.g. `flightgear.tanker.callsign`.
    pub key: String,
    /// The offending value as the user wrote it (rendered).
    pub value: String,
    /// What is wrong with it, phrased as the rule it breaks.
    pub problem: String,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.key, self.value, self.problem)
    }
}

/// Implemented by every config section: check each value, record every problem.
pub trait Validate {
    fn validate(&self, v: &mut Validator);
}

/// Collects validation problems under the current key path.
#[derive(Debug, Default)]
pub struct Validator {
    prefix: Vec<String>,
    issues: Vec<Issue>,
}

impl Validator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Validates a nested section under `name`.
    pub fn section(&mut self, name: &str, f: impl FnOnce(&mut Validator)) {
        self.prefix.push(name.to_string());
        f(self);
        self.prefix.pop();
    }

    fn key(&self, leaf: &str) -> String {
        let mut k = self.prefix.join(".");
        if !leaf.is_empty() {
            if !k.is_empty() {
                k.push('.');
            }
            k.push_str(leaf);
        }
        k
    }

    /// Records a problem with `leaf` unless `ok`.
    pub fn check(&mut self, ok: bool, leaf: &str, value: impl fmt::Debug, problem: impl Into<String>) {
        if !ok {
            self.issues.push(Issue {
                key: self.key(leaf),
                value: format!("{value:?}"),
                problem: problem.into(),
            });
        }
    }

    /// A finite number strictly greater than zero.
    pub fn positive(&mut self, leaf: &str, value: f64) {
        self.check(value.is_finite() && value > 0.0, leaf, value, "must be a finite number > 0");
    }

    /// A finite number at or above zero.
    pub fn non_negative(&mut self, leaf: &str, value: f64) {
        self.check(value.is_finite() && value >= 0.0, leaf, value, "must be a finite number >= 0");
    }

    /// A finite number within `[lo, hi]`.
    pub fn in_range(&mut self, leaf: &str, value: f64, lo: f64, hi: f64) {
        self.check(
            value.is_finite() && (lo..=hi).contains(&value),
            leaf,
            value,
            format!("must be between {lo} and {hi}"),
        );
    }

    /// The problems found so far.
    pub fn issues(&self) -> &[Issue] {
        &self.issues
    }

    /// The problems found, taking them.
    #[must_use]
    pub fn into_issues(self) -> Vec<Issue> {
        self.issues
    }
}
