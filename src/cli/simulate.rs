//! `uavmec simulate`: runs a heuristic policy and prints SPEC §1 episode metrics.

use super::CliError;
use std::path::PathBuf;
use uavmec::env::config::{available_memory_bytes, short};
use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::{episode_seed, mean_metrics, run_episode, MeanMetrics};
use uavmec::env::trace::{TraceMeta, TraceSource, Tracer};
use uavmec::env::{Env, EpisodeMetrics};

/// Arguments of `uavmec simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Policy: random | hover | greedy | voronoi-greedy | oracle.
    #[arg(long, default_value = "greedy")]
    pub policy: String,
    /// Config file (JSON, `{"env": {...}}`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Base seed; episode k uses `episode_seed(seed, k)`, a hash of (seed, k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Play the one episode with this env seed (as a trace's `seed` shows it) instead of
    /// `--seed`/`--episodes`.
    #[arg(long, value_name = "S", conflicts_with_all = ["seed", "episodes"])]
    pub episode_seed: Option<u64>,
    /// Write a JSON-lines trace (docs/ENVIRONMENT.md "Trace"); `uavmec replay` plays it.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Replace an existing --trace file (refused without it, before any work).
    #[arg(long)]
    pub force: bool,
    /// Print metrics as JSON lines instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let kind = Heuristic::parse(&args.policy).ok_or_else(|| {
        CliError::usage(format!(
            "--policy must be one of random, hover, greedy, voronoi-greedy, oracle; got `{}`",
            args.policy
        ))
    })?;
    if args.episodes == 0 {
        return Err(CliError::usage("--episodes must be at least 1"));
    }
    super::prepare_output(args.trace.as_deref(), args.force)?;
    let run_cfg = super::config::load(args.config.as_ref())?;
    run_cfg
        .env
        .memory_estimate()
        .check(available_memory_bytes())?;
    let e = &run_cfg.env;
    let uav_slots = args.episodes as f64 * e.num_slots as f64 * e.num_uavs as f64;
    if uav_slots > 5e6 {
        // docs/PERFORMANCE.md: ≈ 0.86 M UAV-slots/s at Table II size on one core
        eprintln!(
            "note: {} episodes × {} slots × {} UAVs = {} UAV-slots: at ≈ 0.86 M UAV-slots/s \
             (Table II size, one core) that is at least {:.0} s",
            args.episodes,
            e.num_slots,
            e.num_uavs,
            short(uav_slots),
            uav_slots / 0.86e6
        );
    }
    let mut env = Env::new(run_cfg.env).map_err(|e| CliError::usage(e.to_string()))?;
    let mut policy = kind.build();
    let (base_seed, seeds): (Option<u64>, Vec<u64>) = match args.episode_seed {
        Some(s) => (None, vec![s]),
        None => (
            Some(args.seed),
            (0..args.episodes as u64)
                .map(|k| episode_seed(args.seed, k))
                .collect(),
        ),
    };
    let meta = TraceMeta {
        source: TraceSource::heuristic(kind.name()),
        base_seed,
        episode_seeds: seeds.clone(),
    };
    let mut all = Vec::with_capacity(seeds.len());
    let file = super::open_trace(args.trace.as_deref())?;
    let mut tracer = file.map(|w| Tracer::new(w, &env, &meta));
    for (k, &seed) in seeds.iter().enumerate() {
        let m = run_episode(
            &mut env,
            policy.as_mut(),
            seed,
            k,
            super::as_dyn(&mut tracer),
        );
        print_episode(k, seed, &m, args.json);
        all.push(m);
    }
    super::finish_trace(tracer, args.trace.as_deref())?;
    print_mean(kind.name(), &mean_metrics(&all), args.json);
    Ok(())
}

fn print_episode(k: usize, seed: u64, m: &EpisodeMetrics, json: bool) {
    if json {
        let v = serde_json::json!({"kind": "episode", "episode": k, "seed": seed, "metrics": m});
        println!("{v}");
        return;
    }
    let ept = m
        .energy_per_task_j
        .map_or("-".into(), |e| format!("{e:.2}"));
    let s = &m.energy_split;
    println!(
        "episode {k:3} seed {seed}: return {:.3} (disc {:.3}, per UAV {:.3}) processed {:.1}% ({}/{}) \
         collisions {} border {} unreached {} energy {:.1} J ({ept} J/task; hover {:.1} fly {:.1} rx {:.3e} proc {:.3e}) slots {}",
        m.return_sum,
        m.return_discounted,
        m.return_per_uav,
        m.processed_pct,
        m.processed,
        m.tasks_total,
        m.collisions,
        m.border_violations,
        m.unreached_tasks,
        m.energy_j,
        s.hover,
        s.fly,
        s.receive,
        s.process,
        m.slots
    );
}

fn print_mean(policy: &str, m: &MeanMetrics, json: bool) {
    if json {
        let v = serde_json::json!({"kind": "mean", "policy": policy, "metrics": m});
        println!("{v}");
        return;
    }
    let ept = m
        .energy_per_task_j
        .map_or("-".into(), |e| format!("{e:.2}"));
    let s = &m.energy_split;
    println!(
        "mean of {} ({policy}): return {:.3} (disc {:.3}, per UAV {:.3}) processed {:.2}% (sd {:.2}) \
         collisions {:.2} border {:.2} unreached {:.2} energy {:.1} J ({ept} J/task; hover {:.1} fly {:.1} rx {:.3e} proc {:.3e}) slots {:.1}",
        m.episodes,
        m.return_sum,
        m.return_discounted,
        m.return_per_uav,
        m.processed_pct,
        m.processed_pct_std,
        m.collisions,
        m.border_violations,
        m.unreached_tasks,
        m.energy_j,
        s.hover,
        s.fly,
        s.receive,
        s.process,
        m.slots
    );
}
