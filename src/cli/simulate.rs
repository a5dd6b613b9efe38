//! `uavmec simulate` (not built yet).

use super::CliError;

/// Arguments of `uavmec simulate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::failure("`simulate` is not built yet"))
}
