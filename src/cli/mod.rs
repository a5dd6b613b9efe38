//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<(), CliError>`.

pub mod bench;
pub mod cartpole;
pub mod config;
pub mod eval;
pub mod reproduce;
pub mod simulate;
pub mod train;

use uavmec::env::config::MemoryError;
use uavmec::report::files::OutputError;

/// An error to print and exit with: code 2 for bad input (config, arguments,
/// an output the rule refuses, a config too big for the machine), 1 for
/// failures while running (docs/RUNS.md, "Exit codes").
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub code: u8,
}

impl CliError {
    /// Bad input from the user (exit code 2).
    pub fn usage(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 2,
        }
    }
    /// A failure while running (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 1,
        }
    }
    /// An I/O failure naming its operation and path (exit code 1).
    pub fn io(op: &str, path: &std::path::Path, e: &std::io::Error) -> Self {
        Self::failure(uavmec::report::files::io_message(op, path, e))
    }
}

impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        match e {
            OutputError::Refused(s) => CliError::usage(s),
            OutputError::Io(s) => CliError::failure(s),
        }
    }
}

impl From<MemoryError> for CliError {
    fn from(e: MemoryError) -> Self {
        CliError::usage(e.to_string())
    }
}
