//! `uavmec config` (not built yet).

use super::CliError;

/// Arguments of `uavmec config`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::failure("`config` is not built yet"))
}
