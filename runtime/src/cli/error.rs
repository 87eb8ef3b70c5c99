//! The one error type of the `mission` commands, and their exit statuses.

use std::path::PathBuf;

use crate::model::diag::Report;

/// Exit status: the mission ended in a success outcome / the files are valid.
pub const EXIT_OK: u8 = 0;
/// Exit status: the mission ended in a failure outcome.
pub const EXIT_FAILURE: u8 = 1;
/// Exit status: invalid input (mission file, journal, arguments).
pub const EXIT_INVALID: u8 = 2;
/// Exit status: the run ended but its journal is incomplete (a write
/// failed: a full disk, a lost mount).
pub const EXIT_JOURNAL: u8 = 3;
/// Exit status: interrupted by Ctrl-C.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Why a command did not do what it was asked. [`run_cli`](super::run_cli)
/// prints it, once, on standard error, and exits with
/// [`EXIT_INVALID`](super::EXIT_INVALID).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input, or a failure before anything ran: printed as
    /// `COMMAND: error: MESSAGE`.
    #[error("{command}: error: {message}")]
    Failed {
        /// The command, as it prefixes the line (`mission`, `mission sweep`).
        command: &'static str,
        /// What went wrong and what to do.
        message: String,
    },
    /// A mission file that does not check: its located diagnostics, then
    /// how many there were.
    #[error("{report}{}: {} error(s){}", file.display(), report.error_count(), if *ran_nothing { "; nothing was run" } else { "" })]
    Mission {
        /// The diagnostics.
        report: Report,
        /// The mission file.
        file: PathBuf,
        /// Whether the command would have run it (`run`, `sweep`).
        ran_nothing: bool,
    },
    /// Already said where it happened (a journal that cannot be read by
    /// `replay`): printed as it is.
    #[error("{0}")]
    Plain(String),
}

impl CliError {
    /// A [`CliError::Failed`] of `command`.
    pub fn failed(command: &'static str, message: impl Into<String>) -> Self {
        Self::Failed {
            command,
            message: message.into(),
        }
    }
}

/// The result of a command: its exit status when it ran.
pub type CliResult = Result<u8, CliError>;
