//! What a subcommand returns when it cannot do its job, and the one place
//! that turns it into the process's exit status.
//!
//! The two statuses mean different things to whoever started the command:
//! 2 says the operator's input (arguments, a config or calibration file, a
//! recording) is wrong, so running it again unchanged cannot help; the
//! systemd unit's `RestartPreventExitStatus=2` relies on that to stop
//! restarting the service. 1 says the run itself failed (a camera, a
//! socket, a file that could not be written), which a restart may cure.

use std::fmt;
use std::process::ExitCode;

/// Why a subcommand stopped; its message is what follows `error: ` on stderr.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum CliError {
    /// The operator's input is wrong: exit 2, and systemd does not restart.
    BadInput(String),
    /// The run failed: exit 1.
    Failed(String),
}

impl CliError {
    /// Bad input (exit 2): fixing the arguments or files is the only cure.
    pub(crate) fn bad(message: impl fmt::Display) -> Self {
        Self::BadInput(message.to_string())
    }

    /// A failed run (exit 1).
    pub(crate) fn failed(message: impl fmt::Display) -> Self {
        Self::Failed(message.to_string())
    }

    /// Bad input when `bad_input` says so, else a failed run: for the
    /// library's errors, which know which of the two they are.
    pub(crate) fn bad_if(bad_input: bool, message: impl fmt::Display) -> Self {
        if bad_input { Self::bad(message) } else { Self::failed(message) }
    }

    /// 2 for bad input, 1 for a failed run.
    pub(crate) fn code(&self) -> u8 {
        match self {
            Self::BadInput(_) => 2,
            Self::Failed(_) => 1,
        }
    }

    /// The process's exit status for this error.
    pub(crate) fn exit_code(&self) -> ExitCode {
        ExitCode::from(self.code())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadInput(message) | Self::Failed(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for CliError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_is_2_and_a_failure_is_1() {
        assert_eq!(CliError::bad("x").code(), 2);
        assert_eq!(CliError::failed("x").code(), 1);
        assert_eq!(CliError::bad_if(true, "x").code(), 2);
        assert_eq!(CliError::bad_if(false, "x").code(), 1);
    }

    #[test]
    fn the_message_is_shown_as_given() {
        assert_eq!(CliError::bad("--runs must be at least 1").to_string(), "--runs must be at least 1");
        assert_eq!(
            CliError::failed(format_args!("camera {}: down", "10.0.0.2")).to_string(),
            "camera 10.0.0.2: down"
        );
    }
}
