//! One file per subcommand. Each has `Args` (clap) and `run(Args) -> Result<(), CliError>`.

pub mod bench;
pub mod cartpole;
pub mod config;
pub mod eval;
pub mod reproduce;
pub mod simulate;
pub mod train;

/// An error to print and exit with: code 2 for bad input (config, arguments),
/// 1 for failures while running.
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub code: u8,
}

impl CliError {
    /// Bad input from the user (exit code 2).
    #[allow(dead_code)] // used by subcommands as they land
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
}
