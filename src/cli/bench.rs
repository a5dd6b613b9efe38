//! `uavmec bench` (not built yet).

use super::CliError;

/// Arguments of `uavmec bench`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::failure("`bench` is not built yet"))
}
