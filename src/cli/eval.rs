//! `uavmec eval`: tests a trained checkpoint (or a heuristic) on K episodes.

use super::CliError;
use std::path::PathBuf;
use uavmec::algo::config::{diff, fields_newer_than, read_file, RunConfig};
use uavmec::algo::evaluate::{eval_base_seed, eval_seeds, evaluate_seeds, EvalResult, Player};
use uavmec::algo::learner::UpdateStats;
use uavmec::algo::train::{self, MetricsRow, RunError};
use uavmec::env::config::available_memory_bytes;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::trace::{TraceMeta, TraceSource, Tracer};
use uavmec::env::Env;
use uavmec::report::csv::{CsvRecord, CsvWriter};
use uavmec::report::files::{check_output, prepare_output, Manifest, Output};

/// Arguments of `uavmec eval`.
#[derive(clap::Args)]
pub struct Args {
    /// A run directory (or its checkpoint/); its own config is used unless --config overrides fields.
    #[arg(long, value_name = "DIR", conflicts_with = "policy")]
    pub checkpoint: Option<PathBuf>,
    /// Evaluate a heuristic instead: random | hover | greedy | voronoi-greedy | oracle.
    #[arg(long)]
    pub policy: Option<String>,
    /// Config file laid over the run's config (e.g. another num_uavs or r_cov_m).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Test episodes (`eval.episodes`, default 400).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Training seed the test seeds derive from (`train.seed`; test episode k plays
    /// episode_seed(seed + eval.seed_offset, k)).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sample actions instead of the deterministic mean / argmax.
    #[arg(long)]
    pub stochastic: bool,
    /// Play the one episode with this env seed (as a trace's `seed` shows it) instead of
    /// the test episodes.
    #[arg(long, value_name = "S", conflicts_with = "episodes")]
    pub episode_seed: Option<u64>,
    /// Write a JSON-lines trace of the test episodes (docs/ENVIRONMENT.md "Trace");
    /// `uavmec replay` plays it. --force overwrites an existing file.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Write manifest.json and eval.csv (one row per episode) into this directory
    /// (checked before the evaluation starts; an existing one is refused unless --force).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace a previous evaluation or run in --out (and an existing --trace file).
    #[arg(long)]
    pub force: bool,
}

fn run_err(e: RunError) -> CliError {
    match e {
        RunError::Config(_) => CliError::usage(e.to_string()),
        _ => CliError::failure(e.to_string()),
    }
}

fn apply_flags(cfg: &mut RunConfig, a: &Args) -> Result<(), CliError> {
    if let Some(e) = a.episodes {
        cfg.eval.episodes = e;
    }
    if let Some(s) = a.seed {
        cfg.train.seed = s;
    }
    if a.stochastic {
        cfg.eval.deterministic = false;
    }
    cfg.validate().map_err(|e| CliError::usage(e.to_string()))
}

/// The test seeds and the trace header's seed fields.
fn seeds(cfg: &RunConfig, a: &Args) -> (Option<u64>, Vec<u64>) {
    match a.episode_seed {
        Some(s) => (None, vec![s]),
        None => {
            let base = eval_base_seed(cfg.train.seed, cfg.eval.seed_offset);
            (Some(base), eval_seeds(base, cfg.eval.episodes))
        }
    }
}

/// Plays `player` on the test seeds, tracing to --trace if given.
fn play(
    cfg: &RunConfig,
    a: &Args,
    player: &mut Player<'_>,
    source: TraceSource,
) -> Result<EvalResult, CliError> {
    let mut env = Env::new(cfg.env.clone()).map_err(|e| CliError::usage(e.to_string()))?;
    let (base_seed, seeds) = seeds(cfg, a);
    let meta = TraceMeta {
        source,
        base_seed,
        episode_seeds: seeds.clone(),
    };
    let file = super::open_trace(a.trace.as_deref())?;
    let mut tracer = file.map(|w| Tracer::new(w, &env, &meta));
    let r = evaluate_seeds(
        &mut env,
        player,
        &seeds,
        super::as_dyn(&mut tracer),
        &mut |_, _| {},
    );
    super::finish_trace(tracer, a.trace.as_deref())?;
    Ok(r)
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    if let Some(out) = &args.out {
        check_output(out, Output::Dir, args.force)?;
    }
    super::prepare_output(args.trace.as_deref(), args.force)?;
    let file = match &args.config {
        Some(p) => Some(read_file(p).map_err(|e| CliError::usage(e.to_string()))?),
        None => None,
    };
    let (cfg, label, result) = if let Some(path) = &args.checkpoint {
        let ckpt = train::find_checkpoint(path).map_err(run_err)?;
        let (st, run_cfg) = train::read_checkpoint_state(&ckpt).map_err(run_err)?;
        for f in fields_newer_than(&st.config, &run_cfg) {
            eprintln!(
                "warning: the run predates `{f}` (today's default, used here); \
                 if it was trained without it, set the old value with --config"
            );
        }
        let mut cfg = match &file {
            Some(f) => run_cfg
                .overlay(f)
                .map_err(|e| CliError::usage(e.to_string()))?,
            None => run_cfg.clone(),
        };
        apply_flags(&mut cfg, &args)?;
        for line in diff(&run_cfg, &cfg) {
            println!("override: {line}");
        }
        cfg.memory_estimate(false).check(available_memory_bytes())?;
        let mut learner = train::build_learner(&cfg, 1).map_err(run_err)?;
        learner
            .load(&ckpt)
            .map_err(|e| CliError::failure(format!("{}: {e}", ckpt.display())))?;
        let source = TraceSource {
            kind: "checkpoint",
            policy: cfg.algo.name.as_str().to_string(),
            checkpoint: Some(path.display().to_string()),
            deterministic: Some(cfg.eval.deterministic),
        };
        let mut player = Player::Learner {
            learner: learner.as_mut(),
            explore: !cfg.eval.deterministic,
            record: false,
        };
        let r = play(&cfg, &args, &mut player, source)?;
        (cfg.clone(), cfg.algo.name.as_str().to_string(), r)
    } else if let Some(name) = &args.policy {
        let kind = Heuristic::parse(name).ok_or_else(|| {
            CliError::usage(format!(
                "--policy must be one of random, hover, greedy, voronoi-greedy, oracle; got `{name}`"
            ))
        })?;
        let mut cfg =
            RunConfig::resolve(file.as_ref(), None).map_err(|e| CliError::usage(e.to_string()))?;
        apply_flags(&mut cfg, &args)?;
        cfg.env.memory_estimate().check(available_memory_bytes())?;
        let mut policy = kind.build();
        let mut player = Player::Policy(policy.as_mut());
        let r = play(
            &cfg,
            &args,
            &mut player,
            TraceSource::heuristic(kind.name()),
        )?;
        (cfg, kind.name().to_string(), r)
    } else {
        return Err(CliError::usage("give --checkpoint DIR or --policy NAME"));
    };
    print_mean(&label, &result);
    if let Some(out) = &args.out {
        write_out(out, args.force, &cfg, &result)?;
        println!("wrote {}", out.join("eval.csv").display());
    }
    if let Some(t) = &args.trace {
        println!("wrote {}", t.display());
    }
    Ok(())
}

fn write_out(
    out: &std::path::Path,
    force: bool,
    cfg: &RunConfig,
    r: &EvalResult,
) -> Result<(), CliError> {
    prepare_output(out, Output::Dir, force)?;
    let manifest = out.join(uavmec::report::files::MANIFEST_FILE);
    Manifest::new(cfg.to_value(), cfg.train.seed, 1)
        .write(out)
        .map_err(|e| CliError::io("write", &manifest, &e))?;
    let path = out.join("eval.csv");
    let io = |e: std::io::Error| CliError::io("write", &path, &e);
    let mut w = CsvWriter::create(&path, MetricsRow::FIELDS).map_err(io)?;
    let none = UpdateStats {
        policy_loss: f64::NAN,
        value_loss: f64::NAN,
        entropy: f64::NAN,
        approx_kl: f64::NAN,
        clip_frac: f64::NAN,
        update_s: 0.0,
    };
    for (k, m) in r.episodes.iter().enumerate() {
        w.write_record(&MetricsRow::new(k, m, &none, 0.0))
            .map_err(io)?;
    }
    Ok(())
}

fn print_mean(label: &str, r: &EvalResult) {
    let m = &r.mean;
    let ept = m
        .energy_per_task_j
        .map_or("-".into(), |e| format!("{e:.2}"));
    println!(
        "{label}: {} episodes: processed {:.2}% (sd {:.2}), return {:.3} (disc {:.3}), collisions {:.2}, \
         border {:.2}, unreached {:.2} tasks, energy {:.1} J ({ept} J/task)",
        m.episodes,
        m.processed_pct,
        m.processed_pct_std,
        m.return_sum,
        m.return_discounted,
        m.collisions,
        m.border_violations,
        m.unreached_tasks,
        m.energy_j
    );
}
