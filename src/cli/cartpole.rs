//! `uavmec cartpole`: PPO on CartPole-v1, the sanity bed of our PPO (docs/CARTPOLE.md).

use super::CliError;
use std::path::PathBuf;
use uavmec::algo::cartpole_ppo::{cartpole_experiment, CartPoleConfig};
use uavmec::report::files::{prepare_output, Manifest, Output, MANIFEST_FILE};
use uavmec::report::stats::{mean, std};

/// Arguments of `uavmec cartpole`.
#[derive(clap::Args)]
pub struct Args {
    /// Comma list of seeds.
    #[arg(long, default_value = "1,2,3")]
    pub seeds: String,
    /// Environment steps per seed (CleanRL: 500000).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Output directory (manifest.json, curves.csv, summary.json, learning_curve.svg);
    /// an existing one is refused unless --force. The committed results are in results/cartpole.
    #[arg(long, default_value = "runs/cartpole")]
    pub out: PathBuf,
    /// Replace a previous `cartpole` output in --out.
    #[arg(long)]
    pub force: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let seeds = args
        .seeds
        .split(',')
        .map(|s| s.trim().parse::<u64>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|_| {
            CliError::usage(format!(
                "--seeds: not a comma list of integers: `{}`",
                args.seeds
            ))
        })?;
    if seeds.is_empty() {
        return Err(CliError::usage("--seeds: give at least one seed"));
    }
    let mut cfg = CartPoleConfig::default();
    if let Some(s) = args.steps {
        if s < cfg.batch_size() {
            return Err(CliError::usage(format!(
                "--steps must be at least one rollout ({} steps), got {s}",
                cfg.batch_size()
            )));
        }
        cfg.total_timesteps = s;
    }
    prepare_output(&args.out, Output::Dir, args.force)?;
    let record = serde_json::json!({"cartpole": &cfg, "seeds": &seeds});
    Manifest::new(record, seeds[0], 1)
        .write(&args.out)
        .map_err(|e| CliError::io("write", &args.out.join(MANIFEST_FILE), &e))?;
    println!("| seed | final mean of last 20 | steps to first reach 475 | greedy eval (10 ep) | wall s |");
    println!("|---|---|---|---|---|");
    let summary = cartpole_experiment(&cfg, &seeds, &args.out, |s| {
        let to = s
            .steps_to_475
            .map_or("not reached".to_string(), |v| v.to_string());
        println!(
            "| {} | {:.1} | {to} | {:.1} | {:.1} |",
            s.seed, s.final_mean_return_last20, s.greedy_eval_mean_10, s.wall_seconds
        );
    })
    .map_err(|e| CliError::io("write into", &args.out, &e))?;
    let finals: Vec<f64> = summary.iter().map(|s| s.final_mean_return_last20).collect();
    println!(
        "mean ± std over seeds of final mean-of-last-20: {:.1} ± {:.1}",
        mean(&finals),
        std(&finals)
    );
    println!("wrote {}", args.out.display());
    Ok(())
}
