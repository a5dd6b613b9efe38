//! `uavmec train`: trains a learner and writes a run directory (`docs/RUNS.md`).

use super::CliError;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use uavmec::algo::config::{read_file, AlgoName, RunConfig};
use uavmec::algo::train::{self, EpisodeReport, RunError, Start, TrainSummary};

/// Arguments of `uavmec train`.
#[derive(clap::Args)]
pub struct Args {
    /// gat-eps-ppo | eps-ppo | ps-ppo | ippo | mappo | maddpg (default: the config's `algo.name`, else gat-eps-ppo).
    #[arg(long)]
    pub algo: Option<String>,
    /// Config file (JSON; omitted fields take their defaults = the paper's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Master seed (`train.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Episodes (`train.episodes`, default 900).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Update threads (`train.threads`; 0 = available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run directory (default runs/<algo>-seed<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite a previous run in --out.
    #[arg(long)]
    pub force: bool,
    /// Continue the run in DIR from its checkpoint (its own config; --episodes may extend it).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// After the run, probe this machine's FMA peak on the run's threads and print
    /// the compute bound (counted FLOPs ÷ peak) next to the wall.
    #[arg(long)]
    pub compute_bound: bool,
}

fn run_err(e: RunError) -> CliError {
    match e {
        RunError::Config(_) => CliError::usage(e.to_string()),
        _ => CliError::failure(e.to_string()),
    }
}

fn apply_flags(cfg: &mut RunConfig, a: &Args) -> Result<(), CliError> {
    if let Some(s) = a.seed {
        cfg.train.seed = s;
    }
    if let Some(e) = a.episodes {
        cfg.train.episodes = e;
    }
    if let Some(t) = a.threads {
        cfg.train.threads = t;
    }
    cfg.validate().map_err(|e| CliError::usage(e.to_string()))
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let algo = match &args.algo {
        Some(s) => Some(AlgoName::parse(s).map_err(|e| CliError::usage(e.to_string()))?),
        None => None,
    };
    let file = match &args.config {
        Some(p) => Some(read_file(p).map_err(|e| CliError::usage(e.to_string()))?),
        None => None,
    };
    let (cfg, dir, start) = if let Some(dir) = &args.resume {
        if args.out.as_ref().is_some_and(|o| o != dir) {
            return Err(CliError::usage(
                "--out and --resume name different directories",
            ));
        }
        let run_cfg = train::run_config(dir).map_err(run_err)?;
        let mut cfg = match &file {
            Some(f) => run_cfg
                .overlay(f)
                .map_err(|e| CliError::usage(e.to_string()))?,
            None => run_cfg.clone(),
        };
        if let Some(a) = algo {
            cfg.algo.name = a;
        }
        apply_flags(&mut cfg, &args)?;
        train::check_resume_config(&run_cfg, &cfg).map_err(run_err)?;
        (cfg, dir.clone(), Start::Resume)
    } else {
        let mut cfg =
            RunConfig::resolve(file.as_ref(), algo).map_err(|e| CliError::usage(e.to_string()))?;
        apply_flags(&mut cfg, &args)?;
        let dir = args.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "runs/{}-seed{}",
                cfg.algo.name.as_str(),
                cfg.train.seed
            ))
        });
        (cfg, dir, Start::Fresh { force: args.force })
    };
    let total = cfg.train.episodes as u64;
    let tty = std::io::stderr().is_terminal();
    let bar = (!args.quiet && tty).then(|| {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} ep  {msg}  ETA {eta}")
                .expect("static template"),
        );
        b
    });
    let log_every = cfg.train.log_every;
    let quiet = args.quiet;
    let mut on_episode = |r: &EpisodeReport<'_>| {
        let msg = format!(
            "reward {:.2}  processed {:.1}%  collisions {}",
            r.metrics.return_sum, r.metrics.processed_pct, r.metrics.collisions
        );
        if let Some(b) = &bar {
            b.set_position(r.episode as u64 + 1);
            b.set_message(msg);
        } else if !quiet
            && ((r.episode + 1).is_multiple_of(log_every) || r.episode + 1 == r.episodes)
        {
            eprintln!(
                "episode {}/{}  {msg}  wall {:.0} s  ETA {:.0} s",
                r.episode + 1,
                r.episodes,
                r.wall_s,
                r.eta_s
            );
        }
    };
    if !quiet {
        eprintln!(
            "training {} in {} ({} episodes, seed {}, {} threads)",
            cfg.algo.name.as_str(),
            dir.display(),
            cfg.train.episodes,
            cfg.train.seed,
            cfg.train.resolved_threads()
        );
    }
    let sum = train::train(&cfg, &dir, start, &mut on_episode).map_err(run_err)?;
    if let Some(b) = &bar {
        b.finish();
    }
    if sum.start_episode == sum.episodes_done {
        eprintln!(
            "nothing to do: the run in {} already has {} episodes; give --episodes N with N > {} \
             to extend it",
            dir.display(),
            sum.episodes_done,
            sum.episodes_done
        );
    }
    print_summary(&dir, &sum);
    if args.compute_bound && sum.episodes_done > sum.start_episode {
        let peak = uavmec::tensor::fma_peak(sum.threads, 0.5);
        let bound = sum.counted_gflop / peak.gflops;
        println!(
            "compute bound: {:.3} GFLOP counted / {:.1} GFLOP/s peak ({}, {} threads) = {:.4} s; \
             wall {:.3} s = {:.2}× the bound",
            sum.counted_gflop,
            peak.gflops,
            peak.impl_name,
            peak.threads,
            bound,
            sum.wall_s,
            sum.wall_s / bound
        );
    }
    Ok(())
}

fn print_summary(dir: &std::path::Path, s: &TrainSummary) {
    println!(
        "done: episodes {}..{} in {:.1} s ({:.3} s/episode; act {:.1} s, env {:.1} s, update {:.1} s, checkpoints {:.1} s; {} threads)",
        s.start_episode,
        s.episodes_done,
        s.wall_s,
        s.wall_s / (s.episodes_done - s.start_episode).max(1) as f64,
        s.act_s,
        s.env_s,
        s.update_s,
        s.checkpoint_s,
        s.threads
    );
    let prof: Vec<String> = s
        .profile
        .iter()
        .map(|(n, v)| format!("{n} {v:.1}"))
        .collect();
    if !prof.is_empty() {
        println!("learner phases (s): {}", prof.join(", "));
    }
    println!(
        "products: {:.3} GFLOP counted, {:.1} GFLOP/s over the wall",
        s.counted_gflop,
        s.counted_gflop / s.wall_s.max(1e-9)
    );
    println!(
        "last 20 episodes: processed {:.2}%, collisions {:.2}, return {:.3}",
        s.last20_processed_pct, s.last20_collisions, s.last20_return_sum
    );
    println!("run directory: {}", dir.display());
}
