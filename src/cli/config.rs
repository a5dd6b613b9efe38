//! `uavmec config`: validates a config file and prints the resolved configuration.

use super::CliError;
use std::path::PathBuf;
use uavmec::algo::config::RunConfig;
use uavmec::env::config::{available_memory_bytes, fmt_bytes};

/// Arguments of `uavmec config`.
#[derive(clap::Args)]
pub struct Args {
    /// Print the resolved configuration (defaults merged with --config) as JSON.
    #[arg(long)]
    pub print: bool,
    /// Config file (JSON, `{"env": {...}, "algo": {...}, "train": {...}, "eval": {...}}`); omitted fields take their defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Loads `path` (or the defaults); a bad file or value is a usage error (exit 2).
pub fn load(path: Option<&PathBuf>) -> Result<RunConfig, CliError> {
    match path {
        None => Ok(RunConfig::default()),
        Some(p) => RunConfig::load(p).map_err(|e| CliError::usage(e.to_string())),
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let cfg = load(args.config.as_ref())?;
    if args.print {
        let text = serde_json::to_string_pretty(&cfg)
            .map_err(|e| CliError::failure(format!("cannot serialise config: {e}")))?;
        println!("{text}");
    } else {
        println!("config ok (use --print to show it)");
    }
    let est = cfg.memory_estimate(true);
    let avail = available_memory_bytes();
    let have = avail.map_or("unknown".to_string(), |a| fmt_bytes(a as f64));
    eprintln!(
        "training it needs an estimated {} of memory ({have} available)",
        fmt_bytes(est.total())
    );
    if let Err(e) = est.check(avail) {
        eprintln!("warning: train would refuse it: {e}");
    }
    Ok(())
}
