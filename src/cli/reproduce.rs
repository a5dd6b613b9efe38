//! `uavmec reproduce` (run a figure's points, then merge) and `uavmec merge`
//! (aggregate point files into figures). docs/REPRODUCTION.md.

use super::CliError;
use std::path::{Path, PathBuf};
use uavmec::experiments::reproduce::exec::{self, run_points, ExecOptions, Stage};
use uavmec::experiments::reproduce::merge::{merge_figure, redraw_figure};
use uavmec::experiments::reproduce::plan::{
    self, estimate_eval_s, estimate_train_s, Figure, EXTRA_FIGURES, FIGURES,
};
use uavmec::experiments::reproduce::seeds::{SeedSet, NUM_EVAL_SEEDS};
use uavmec::experiments::reproduce::Scale;

/// Which figures and at which sizes (shared by `reproduce` and `merge`; a
/// merge must be given the same sizes as the run).
#[derive(clap::Args, Clone)]
pub struct FigArgs {
    /// Figure ids, comma-separated or repeated: 6..15, robust-ground, robust-links,
    /// reward-scale, literal, tradeoff, gat2x2; and ablation, which --all leaves out.
    #[arg(long, value_delimiter = ',')]
    pub fig: Vec<String>,
    /// Every figure but the extras (ablation).
    #[arg(long)]
    pub all: bool,
    /// Smoke-test sizes (6 episodes, 2 seeds, 8 test episodes, window 3); default --out results/quick.
    #[arg(long)]
    pub quick: bool,
    /// Seeds of every figure but the headline curves (default 5; quick 2).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Seeds of the headline curves, Fig. 6–8, the GAT 2×2, and of the sweeps of the headline
    /// models (Fig. 11–12, robustness) (default 10; quick 2).
    #[arg(long)]
    pub headline_seeds: Option<usize>,
    /// Training episodes (default 900; quick 6).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Test episodes per evaluation point and seed (default 400; quick 8).
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Trailing window of curves and final scores (default 20; quick 3).
    #[arg(long)]
    pub window: Option<usize>,
    /// Train a model at every R_cov / R_com of Fig. 11–12 instead of evaluating the headline models there.
    #[arg(long)]
    pub sweep_train: bool,
    /// Output directory (default results/, quick: results/quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// evaluation (default: 10 seeds never used for a choice, as `results/full`) or
    /// tuning (the seeds the defaults were chosen on; the default with --quick);
    /// docs/REPRODUCTION.md.
    #[arg(long)]
    pub seed_set: Option<String>,
}

/// Arguments of `uavmec reproduce`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub figs: FigArgs,
    /// Points run at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Update threads per training point (`train.threads`).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Run only points i, i+n, i+2n, … of the sorted point list ("i/n", 0-based).
    #[arg(long)]
    pub shard: Option<String>,
    /// train | eval | all (default): which points to run.
    #[arg(long, default_value = "all")]
    pub stage: String,
    /// Do not merge after running.
    #[arg(long)]
    pub no_merge: bool,
    /// Print the plan (points and estimated wall time) and exit.
    #[arg(long)]
    pub dry_run: bool,
}

impl FigArgs {
    /// The scale after flags.
    pub fn scale(&self) -> Result<Scale, CliError> {
        let mut s = if self.quick {
            Scale::quick()
        } else {
            Scale::full()
        };
        if let Some(v) = self.seeds {
            s.seeds = v;
        }
        if let Some(v) = self.headline_seeds {
            s.headline_seeds = v;
        }
        if let Some(v) = self.episodes {
            s.episodes = v;
        }
        if let Some(v) = self.eval_episodes {
            s.eval_episodes = v;
        }
        if let Some(v) = self.window {
            s.window = v;
        }
        s.sweep_train = self.sweep_train;
        if let Some(set) = &self.seed_set {
            s.seed_set = SeedSet::parse(set).map_err(CliError::usage)?;
        }
        if s.seed_set == SeedSet::Evaluation
            && s.seeds.max(s.headline_seeds) as u64 > NUM_EVAL_SEEDS
        {
            return Err(CliError::usage(format!(
                "--seed-set evaluation has {NUM_EVAL_SEEDS} seeds; --seeds and --headline-seeds must be ≤ {NUM_EVAL_SEEDS}"
            )));
        }
        if s.seeds == 0 || s.headline_seeds == 0 || s.episodes == 0 || s.eval_episodes == 0 {
            return Err(CliError::usage(
                "--seeds, --headline-seeds, --episodes and --eval-episodes must be ≥ 1",
            ));
        }
        s.window = s.window.max(1);
        Ok(s)
    }

    /// The output directory.
    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| {
            PathBuf::from(if self.quick {
                "results/quick"
            } else {
                "results"
            })
        })
    }

    /// The figures' plans.
    pub fn figures(&self, s: &Scale) -> Result<Vec<Figure>, CliError> {
        let ids: Vec<String> = if self.all {
            FIGURES.iter().map(|s| s.to_string()).collect()
        } else {
            self.fig.clone()
        };
        if ids.is_empty() {
            return Err(CliError::usage(format!(
                "give --fig ID or --all; ids: {}",
                figure_ids()
            )));
        }
        ids.iter()
            .map(|id| {
                plan::figure(id, s).ok_or_else(|| {
                    CliError::usage(format!("unknown figure `{id}`; ids: {}", figure_ids()))
                })
            })
            .collect()
    }
}

/// The ids `--fig` accepts: `--all`'s, then the extras it leaves out.
fn figure_ids() -> String {
    format!(
        "{} (--all), {}",
        FIGURES.join(", "),
        EXTRA_FIGURES.join(", ")
    )
}

fn parse_shard(s: &str) -> Result<(usize, usize), CliError> {
    let bad = || CliError::usage(format!("--shard must be i/n with 0 <= i < n, got `{s}`"));
    let (a, b) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Σ seconds; `+ 0.0` turns the empty sum's −0.0 (Rust's float `Sum`) into 0.
fn total_s(v: impl Iterator<Item = f64>) -> f64 {
    v.sum::<f64>() + 0.0
}

/// The plan with its cost model; points already finished in `out` are counted apart.
fn print_plan(figs: &[Figure], jobs: usize, out: &Path) {
    println!("| figure | train points | eval points | est. one-core s (own points) |");
    println!("|---|---|---|---|");
    for f in figs {
        let t = total_s(f.trains.iter().map(estimate_train_s));
        let e = total_s(f.evals.iter().map(estimate_eval_s));
        println!(
            "| {} | {} | {} | {:.0} |",
            f.id,
            f.trains.len(),
            f.evals.len(),
            t + e
        );
    }
    let (ts, es) = plan::points_of(figs);
    let t = total_s(ts.iter().map(estimate_train_s));
    let e = total_s(es.iter().map(estimate_eval_s));
    println!(
        "unique: {} train points ({:.0} s), {} eval points ({:.0} s); at --jobs {jobs}: ≈{:.1} h wall",
        ts.len(),
        t,
        es.len(),
        e,
        (t + e) / jobs.max(1) as f64 / 3600.0
    );
    let models = exec::models_by_key(&ts);
    let current = |s: exec::PointState| s == exec::PointState::Current;
    let stale = |s: exec::PointState| s == exec::PointState::Stale;
    let t_states: Vec<_> = ts.iter().map(|p| exec::train_state(out, p)).collect();
    let e_states: Vec<_> = es
        .iter()
        .map(|p| exec::eval_state(out, p, exec::model_of(p, &models)))
        .collect();
    let n_stale = t_states.iter().filter(|&&s| stale(s)).count()
        + e_states.iter().filter(|&&s| stale(s)).count();
    let ts: Vec<_> = ts
        .iter()
        .zip(&t_states)
        .filter(|(_, &s)| !current(s))
        .map(|(p, _)| p)
        .collect();
    let es: Vec<_> = es
        .iter()
        .zip(&e_states)
        .filter(|(_, &s)| !current(s))
        .map(|(p, _)| p)
        .collect();
    let t = total_s(ts.iter().map(|p| estimate_train_s(p)));
    let e = total_s(es.iter().map(|p| estimate_eval_s(p)));
    println!(
        "not yet in {} (missing, or stale: {n_stale} made with another config): {} train points ({:.0} s), {} eval points ({:.0} s); at --jobs {jobs}: ≈{:.1} h wall",
        out.display(),
        ts.len(),
        t,
        es.len(),
        e,
        (t + e) / jobs.max(1) as f64 / 3600.0
    );
}

/// Runs `job` on each figure and prints what it returns; one that fails does
/// not stop the others, and any failure makes the command fail ("`what`
/// failed for fig …").
fn each_figure(
    figs: &[Figure],
    what: &str,
    mut job: impl FnMut(&Figure) -> Result<String, String>,
) -> Result<(), CliError> {
    let mut failed = Vec::new();
    for f in figs {
        match job(f) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {e}");
                failed.push(f.id.clone());
            }
        }
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::failure(format!(
            "{what} failed for fig {}",
            failed.join(", ")
        )))
    }
}

/// Merges each figure (see [`each_figure`]).
fn merge_all(out: &Path, figs: &[Figure], s: &Scale) -> Result<(), CliError> {
    each_figure(figs, "merge", |f| {
        let sum = merge_figure(out, f, s)?;
        Ok(format!(
            "fig {}: {} of {} points, {} files in {} (Σ point wall {:.1} s)",
            f.id,
            sum.points - sum.missing,
            sum.points,
            sum.files.len(),
            uavmec::experiments::reproduce::merge::figure_dir(out, &f.id).display(),
            sum.point_wall_s
        ))
    })
}

/// Runs `uavmec reproduce`.
pub fn run(args: Args) -> Result<(), CliError> {
    let s = args.figs.scale()?;
    let figs = args.figs.figures(&s)?;
    if args.dry_run {
        print_plan(&figs, args.jobs, &args.figs.out_dir());
        return Ok(());
    }
    let stage = match args.stage.as_str() {
        "train" => Stage::Train,
        "eval" => Stage::Eval,
        "all" => Stage::All,
        o => {
            return Err(CliError::usage(format!(
                "--stage must be train, eval or all, got `{o}`"
            )))
        }
    };
    let shard = match &args.shard {
        Some(x) => parse_shard(x)?,
        None => (0, 1),
    };
    let out = args.figs.out_dir();
    std::fs::create_dir_all(&out).map_err(|e| CliError::io("create directory", &out, &e))?;
    let (ts, es) = plan::points_of(&figs);
    let opts = ExecOptions {
        jobs: args.jobs.max(1),
        threads: args.threads,
        shard,
        stage,
    };
    let rep = run_points(&out, &ts, &es, &opts, &|l| eprintln!("{l}"));
    println!(
        "ran {} points in {:.1} s ({} of them stale: made with another config or model; {} models trained again for want of a checkpoint; {} already done, {} waiting for their model, {} failed)",
        rep.done.len(),
        rep.wall_s,
        rep.stale,
        rep.retrained,
        rep.skipped,
        rep.waiting.len(),
        rep.failed.len()
    );
    if !args.no_merge && shard.1 == 1 {
        merge_all(&out, &figs, &s)?;
    }
    if !rep.failed.is_empty() {
        let list: Vec<String> = rep
            .failed
            .iter()
            .map(|(k, e)| format!("{k}: {e}"))
            .collect();
        return Err(CliError::failure(format!(
            "failed points:\n  {}",
            list.join("\n  ")
        )));
    }
    Ok(())
}

/// Arguments of `uavmec merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    #[command(flatten)]
    pub figs: FigArgs,
    /// Only redraw the SVGs and PNGs from the CSVs already in each figure's
    /// directory (no point file needed; the CSVs and table.md are not touched).
    #[arg(long)]
    pub redraw: bool,
}

/// Runs `uavmec merge`.
pub fn run_merge(args: MergeArgs) -> Result<(), CliError> {
    let s = args.figs.scale()?;
    let figs = args.figs.figures(&s)?;
    let out = args.figs.out_dir();
    if !args.redraw {
        return merge_all(&out, &figs, &s);
    }
    each_figure(&figs, "redraw", |f| {
        let files = redraw_figure(&out, f, &s).map_err(|e| format!("fig {}: {e}", f.id))?;
        Ok(format!(
            "fig {}: redrew {} figure files",
            f.id,
            2 * files.len()
        ))
    })
}
