//! The training loop: E_max episodes of a [`Learner`] (Algorithm 1's outer
//! loop), one `metrics.csv` row per episode, atomic checkpoints, `--resume`.
//!
//! Run directory (`docs/RUNS.md`): `manifest.json`, `metrics.csv`,
//! `checkpoint/` (the learner's files + `train_state.json` + a copy of
//! `metrics.csv` up to the checkpoint), `reward.svg`, `processed.svg`,
//! `collisions.svg` at the end.
//!
//! Determinism: episode k plays env seed `episode_seed(train.seed, k)`; the
//! learners derive all their randomness from it. Same config + seed ⇒ the
//! same `metrics.csv` bytes except the `wall_s` column, whatever the thread
//! count; a resumed run ⇒ the same file as an uninterrupted one.

use super::config::{diff, fields_newer_than, AlgoName, EpsConfig, RunConfig};
use super::eps_ppo::EpsPpo;
use super::evaluate::{play_episode, EpisodeTimes, Player};
use super::learner::{Learner, TrainError, UpdateStats};
use super::maddpg::Maddpg;
use super::mappo::Mappo;
use crate::env::physics::derive_seed;
use crate::env::runner::episode_seed;
use crate::env::{Env, EpisodeMetrics};
use crate::report::csv::{CsvRecord, CsvTable, CsvWriter};
use crate::report::files::{
    atomic_write, prepare_output, require_run_dir, Manifest, Output, OutputError, MANIFEST_FILE,
};
use crate::report::stats::moving_average;
use crate::report::svg::{line_chart, Chart, Series};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `metrics.csv` of a run directory.
pub const METRICS_FILE: &str = "metrics.csv";
/// The checkpoint directory inside a run directory.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// Training state inside a checkpoint.
pub const TRAIN_STATE_FILE: &str = "train_state.json";

crate::csv_record! {
    /// One row of `metrics.csv` / `eval.csv` (SPEC §1 metrics + update statistics).
    #[derive(Clone, Debug, PartialEq)]
    pub struct MetricsRow {
        /// 0-based episode.
        pub episode: usize,
        /// Σ_t Σ_m r_m(t).
        pub return_sum: f64,
        /// Σ_t γ^t Σ_m r_m(t) (Fig. 6, shaped: with the new-cell bonus).
        pub return_discounted: f64,
        /// Processed tasks / L_total · 100 (Fig. 7).
        pub processed_pct: f64,
        /// Unordered pairs closer than d_min, summed over slots (Fig. 8).
        pub collisions: usize,
        /// Refused border moves, summed over slots and UAVs.
        pub border_violations: usize,
        /// Tasks left with users no UAV ever covered (lost to search).
        pub unreached_tasks: usize,
        /// Σ E_total, J (Fig. 15).
        pub energy_j: f64,
        /// energy_j / processed, NaN if none (Fig. 14).
        pub energy_per_task_j: f64,
        /// Swarm energy split, J.
        pub energy_hover_j: f64,
        pub energy_fly_j: f64,
        pub energy_receive_j: f64,
        pub energy_process_j: f64,
        /// Mean PPO terms of the episode's update(s) (NaN when none).
        pub policy_loss: f64,
        pub value_loss: f64,
        pub entropy: f64,
        pub approx_kl: f64,
        /// Σ_t γ^t Σ_m of eq. 19's reward without the shaping terms (Fig. 6 in
        /// the paper's reward; NaN in rows of a run made before it existed).
        pub return_eq19_discounted: f64,
        /// Wall seconds since the run started (the only non-reproducible column).
        pub wall_s: f64,
    }
}

impl MetricsRow {
    /// The row of episode `episode`.
    pub fn new(episode: usize, m: &EpisodeMetrics, st: &UpdateStats, wall_s: f64) -> Self {
        MetricsRow {
            episode,
            return_sum: m.return_sum,
            return_discounted: m.return_discounted,
            processed_pct: m.processed_pct,
            collisions: m.collisions,
            border_violations: m.border_violations,
            unreached_tasks: m.unreached_tasks,
            energy_j: m.energy_j,
            energy_per_task_j: m.energy_per_task_j.unwrap_or(f64::NAN),
            energy_hover_j: m.energy_split.hover,
            energy_fly_j: m.energy_split.fly,
            energy_receive_j: m.energy_split.receive,
            energy_process_j: m.energy_split.process,
            policy_loss: st.policy_loss,
            value_loss: st.value_loss,
            entropy: st.entropy,
            approx_kl: st.approx_kl,
            return_eq19_discounted: m.return_eq19_discounted,
            wall_s,
        }
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// Bad input: config, a differing `--resume` config, a run dir that would be overwritten.
    Config(String),
    /// Reading or writing the run directory failed.
    Io(String),
    /// The learner failed (non-finite values, checkpoint).
    Train(TrainError),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Config(s) | RunError::Io(s) => f.write_str(s),
            RunError::Train(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<TrainError> for RunError {
    fn from(e: TrainError) -> Self {
        RunError::Train(e)
    }
}

/// An I/O failure naming its operation and path: `cannot <op> <path>: <e>`.
fn io(op: &str, path: &Path, e: impl fmt::Display) -> RunError {
    RunError::Io(format!("cannot {op} {}: {e}", path.display()))
}

/// The output rule's refusal is bad input; a file-system failure is not.
fn out_err(e: OutputError) -> RunError {
    match e {
        OutputError::Refused(s) => RunError::Config(s),
        OutputError::Io(s) => RunError::Io(s),
    }
}

/// The learner of `cfg.algo.name` for `cfg.env`, updating on `threads` threads.
pub fn build_learner(cfg: &RunConfig, threads: usize) -> Result<Box<dyn Learner>, RunError> {
    let a = &cfg.algo;
    match a.name {
        AlgoName::GatEpsPpo | AlgoName::EpsPpo | AlgoName::PsPpo | AlgoName::Ippo => {
            // One init for all UAVs (SPEC §4), different for every run seed.
            let eps = EpsConfig {
                init_seed: derive_seed(cfg.train.seed, a.eps.init_seed),
                ..a.eps.clone()
            };
            let mut l = EpsPpo::new(a.name, &cfg.env, &eps, &a.ppo, threads)?;
            l.set_lr_horizon(cfg.train.episodes);
            Ok(Box::new(l))
        }
        AlgoName::Mappo => {
            let mut l = Mappo::new(&cfg.env, &a.mappo, cfg.train.seed)?;
            l.set_lr_horizon(cfg.train.episodes);
            Ok(Box::new(l))
        }
        AlgoName::Maddpg => {
            let mut m = Maddpg::new(&cfg.env, &a.maddpg, cfg.train.seed)?;
            m.set_threads(threads);
            Ok(Box::new(m))
        }
    }
}

/// `checkpoint/train_state.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    /// Episodes completed (and logged) when the checkpoint was written.
    pub episodes_done: usize,
    /// `wall_s` of the last logged episode.
    pub wall_s: f64,
    /// The run's resolved config.
    pub config: serde_json::Value,
}

/// How [`train`] starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new run directory (`force`: clear a previous run there).
    Fresh { force: bool },
    /// Continue the run in the directory from its checkpoint.
    Resume,
}

/// Passed to the progress callback after every episode.
#[derive(Clone, Debug)]
pub struct EpisodeReport<'a> {
    /// 0-based episode just played.
    pub episode: usize,
    /// Total episodes of the run.
    pub episodes: usize,
    pub metrics: &'a EpisodeMetrics,
    pub stats: &'a UpdateStats,
    /// Wall seconds since the run started (incl. before a resume).
    pub wall_s: f64,
    /// Estimated seconds to go.
    pub eta_s: f64,
}

/// What a finished (or already complete) run reports.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TrainSummary {
    /// Episode the run (re)started at and episodes completed.
    pub start_episode: usize,
    pub episodes_done: usize,
    /// Wall seconds of this invocation and their split.
    pub wall_s: f64,
    pub act_s: f64,
    pub env_s: f64,
    pub update_s: f64,
    pub checkpoint_s: f64,
    /// The learner's own phase split ([`Learner::profile`]).
    pub profile: Vec<(String, f64)>,
    /// Update threads.
    pub threads: usize,
    /// GFLOP of the products this invocation did ([`crate::tensor::flops`]:
    /// gemm, gemv, sparse rows, GAT attention sums; rollout, update and all).
    pub counted_gflop: f64,
    /// Means over the last 20 logged episodes.
    pub last20_processed_pct: f64,
    pub last20_collisions: f64,
    pub last20_return_sum: f64,
}

/// The checkpoint directory of a run (or `path` itself if it is a checkpoint):
/// `checkpoint/`, or `checkpoint.old/` left by a crash between the two renames.
pub fn find_checkpoint(path: &Path) -> Result<PathBuf, RunError> {
    for c in [
        path.to_path_buf(),
        path.join(CHECKPOINT_DIR),
        path.join(format!("{CHECKPOINT_DIR}.old")),
    ] {
        if c.join(TRAIN_STATE_FILE).is_file() {
            return Ok(c);
        }
    }
    Err(RunError::Config(format!(
        "no checkpoint at {} (expected {}/{CHECKPOINT_DIR}/{TRAIN_STATE_FILE})",
        path.display(),
        path.display()
    )))
}

/// Reads a checkpoint's training state and config.
pub fn read_checkpoint_state(ckpt: &Path) -> Result<(TrainState, RunConfig), RunError> {
    let p = ckpt.join(TRAIN_STATE_FILE);
    let text = fs::read_to_string(&p).map_err(|e| io("read", &p, e))?;
    let st: TrainState = serde_json::from_str(&text).map_err(|e| {
        RunError::Train(TrainError::Checkpoint(format!(
            "{} is corrupt: {e}",
            p.display()
        )))
    })?;
    let cfg = RunConfig::from_value(&st.config).map_err(|e| {
        RunError::Train(TrainError::Checkpoint(format!(
            "{}: config does not load: {e}",
            p.display()
        )))
    })?;
    Ok((st, cfg))
}

/// Checks a config to resume a run with against the run's own: any difference
/// except `train.episodes` (which may change, to extend a run) and
/// `train.threads` (results do not depend on it) is an error listing the fields.
pub fn check_resume_config(run: &RunConfig, requested: &RunConfig) -> Result<(), RunError> {
    let mut a = run.clone();
    a.train.episodes = requested.train.episodes;
    a.train.threads = requested.train.threads;
    let d = diff(&a, requested);
    if d.is_empty() {
        Ok(())
    } else {
        Err(RunError::Config(format!(
            "--resume: the requested config differs from the run's:\n  {}",
            d.join("\n  ")
        )))
    }
}

/// The config recorded in `dir/manifest.json`.
pub fn run_config(dir: &Path) -> Result<RunConfig, RunError> {
    require_run_dir(dir).map_err(|e| RunError::Config(e.to_string()))?;
    let m = Manifest::read(dir).map_err(|e| io("read", &dir.join(MANIFEST_FILE), e))?;
    RunConfig::from_value(&m.config).map_err(|e| RunError::Config(format!("manifest.json: {e}")))
}

fn write_checkpoint(dir: &Path, learner: &dyn Learner, st: &TrainState) -> Result<(), RunError> {
    let tmp = dir.join(format!("{CHECKPOINT_DIR}.tmp"));
    let cur = dir.join(CHECKPOINT_DIR);
    let old = dir.join(format!("{CHECKPOINT_DIR}.old"));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(|e| io("remove", &tmp, e))?;
    }
    fs::create_dir_all(&tmp).map_err(|e| io("create directory", &tmp, e))?;
    learner.save(&tmp)?;
    fs::copy(dir.join(METRICS_FILE), tmp.join(METRICS_FILE))
        .map_err(|e| io("copy metrics.csv into", &tmp, e))?;
    let text = serde_json::to_string_pretty(st).expect("plain data");
    atomic_write(&tmp.join(TRAIN_STATE_FILE), text.as_bytes())
        .map_err(|e| io("write", &tmp.join(TRAIN_STATE_FILE), e))?;
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| io("remove", &old, e))?;
    }
    if cur.exists() {
        fs::rename(&cur, &old).map_err(|e| io("rename", &cur, e))?;
    }
    fs::rename(&tmp, &cur).map_err(|e| io("rename", &tmp, e))?;
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| io("remove", &old, e))?;
    }
    Ok(())
}

/// Trains `cfg` in `dir`, calling `on_episode` after every episode.
///
/// `Start::Fresh` creates the run directory (refusing a non-empty one without
/// `force`) and writes `manifest.json`; `Start::Resume` loads `dir`'s checkpoint
/// (its config must equal `cfg` except `train.episodes`, and its manifest must
/// hold every config field but [`super::config::NEUTRAL_FIELDS`]), restores
/// `metrics.csv` to the checkpoint's rows (adding columns newer than the file,
/// as NaN) and continues. A non-finite loss or parameter stops
/// the run with an error; the last good checkpoint stays.
pub fn train(
    cfg: &RunConfig,
    dir: &Path,
    start: Start,
    on_episode: &mut dyn FnMut(&EpisodeReport<'_>),
) -> Result<TrainSummary, RunError> {
    cfg.validate()
        .map_err(|e| RunError::Config(e.to_string()))?;
    cfg.check_memory()
        .map_err(|e| RunError::Config(e.to_string()))?;
    let threads = cfg.train.resolved_threads();
    let mut learner = build_learner(cfg, threads)?;
    let mut env = Env::new(cfg.env.clone()).map_err(|e| RunError::Config(e.to_string()))?;
    let metrics_path = dir.join(METRICS_FILE);
    let (first, wall0, mut csv) = match start {
        Start::Fresh { force } => {
            prepare_output(dir, Output::Dir, force).map_err(out_err)?;
            Manifest::new(cfg.to_value(), cfg.train.seed, threads)
                .write(dir)
                .map_err(|e| io("write", &dir.join(MANIFEST_FILE), e))?;
            let w = CsvWriter::create(&metrics_path, MetricsRow::FIELDS)
                .map_err(|e| io("create", &metrics_path, e))?;
            (0, 0.0, w)
        }
        Start::Resume => {
            let run = run_config(dir)?;
            let recorded =
                Manifest::read(dir).map_err(|e| io("read", &dir.join(MANIFEST_FILE), e))?;
            let newer = fields_newer_than(&recorded.config, &run);
            if !newer.is_empty() {
                return Err(RunError::Config(format!(
                    "--resume: the run predates these config fields, so resuming would continue \
                     its model under today's defaults for them; start a new run instead:\n  {}",
                    newer.join("\n  ")
                )));
            }
            check_resume_config(&run, cfg)?;
            let ckpt = find_checkpoint(dir)?;
            let (st, ck_cfg) = read_checkpoint_state(&ckpt)?;
            check_resume_config(&ck_cfg, cfg)?;
            if cfg.train.episodes < st.episodes_done {
                return Err(RunError::Config(format!(
                    "--resume: train.episodes = {} is fewer than the {} episodes the run in {} \
                     has done; give --episodes N with N > {} to extend it",
                    cfg.train.episodes,
                    st.episodes_done,
                    dir.display(),
                    st.episodes_done
                )));
            }
            learner.load(&ckpt)?;
            let rows = fs::read(ckpt.join(METRICS_FILE))
                .map_err(|e| io("read", &ckpt.join(METRICS_FILE), e))?;
            let table = CsvTable::parse(&String::from_utf8_lossy(&rows)).map_err(|e| {
                RunError::Train(TrainError::Checkpoint(format!(
                    "checkpoint's metrics.csv: {e}"
                )))
            })?;
            if table.rows.len() != st.episodes_done {
                return Err(RunError::Train(TrainError::Checkpoint(format!(
                    "checkpoint's metrics.csv has {} rows, train_state.json says {} episodes",
                    table.rows.len(),
                    st.episodes_done
                ))));
            }
            // A file written before a column was added gets it, as NaN.
            let text = table
                .to_csv_with(MetricsRow::FIELDS, "NaN")
                .ok_or_else(|| {
                    RunError::Train(TrainError::Checkpoint(format!(
                        "checkpoint's metrics.csv has columns this version does not write: {}",
                        table.header.join(",")
                    )))
                })?;
            atomic_write(&metrics_path, text.as_bytes())
                .map_err(|e| io("write", &metrics_path, e))?;
            if run.train.episodes != cfg.train.episodes || run.train.threads != cfg.train.threads {
                let mut m =
                    Manifest::read(dir).map_err(|e| io("read", &dir.join(MANIFEST_FILE), e))?;
                m.config = cfg.to_value();
                m.write(dir)
                    .map_err(|e| io("write", &dir.join(MANIFEST_FILE), e))?;
            }
            let w = CsvWriter::append(&metrics_path, MetricsRow::FIELDS)
                .map_err(|e| io("append to", &metrics_path, e))?;
            (st.episodes_done, st.wall_s, w)
        }
    };
    let t_start = Instant::now();
    let flops0 = crate::tensor::flops::counted();
    let mut sum = TrainSummary {
        start_episode: first,
        episodes_done: first,
        threads,
        ..TrainSummary::default()
    };
    let mut last_ckpt = first;
    let total = cfg.train.episodes;
    for k in first..total {
        let seed = episode_seed(cfg.train.seed, k as u64);
        let mut player = Player::Learner {
            learner: learner.as_mut(),
            explore: true,
            record: true,
        };
        let (metrics, times): (EpisodeMetrics, EpisodeTimes) =
            play_episode(&mut env, &mut player, seed);
        let t_up = Instant::now();
        let stats = learner.end_episode().map_err(|e| match e {
            TrainError::NonFinite(s) => RunError::Train(TrainError::NonFinite(if last_ckpt > 0 {
                format!(
                    "{s} (episode {k}); training stopped, last good checkpoint: {last_ckpt} \
                     episodes in {}",
                    dir.join(CHECKPOINT_DIR).display()
                )
            } else {
                format!(
                    "{s} (episode {k}); training stopped before its first checkpoint \
                     (train.checkpoint_every = {}), so there is nothing to resume; \
                     metrics.csv holds the {k} episodes played",
                    cfg.train.checkpoint_every
                )
            })),
            other => RunError::Train(other),
        })?;
        sum.update_s += t_up.elapsed().as_secs_f64();
        sum.act_s += times.act_s;
        sum.env_s += times.env_s;
        let wall = wall0 + t_start.elapsed().as_secs_f64();
        csv.write_record(&MetricsRow::new(k, &metrics, &stats, wall))
            .map_err(|e| io("write", &metrics_path, e))?;
        sum.episodes_done = k + 1;
        let done_here = (k + 1 - first) as f64;
        let eta = t_start.elapsed().as_secs_f64() / done_here * (total - k - 1) as f64;
        on_episode(&EpisodeReport {
            episode: k,
            episodes: total,
            metrics: &metrics,
            stats: &stats,
            wall_s: wall,
            eta_s: eta,
        });
        if (k + 1).is_multiple_of(cfg.train.checkpoint_every) || k + 1 == total {
            let t_ck = Instant::now();
            let st = TrainState {
                episodes_done: k + 1,
                wall_s: wall,
                config: cfg.to_value(),
            };
            write_checkpoint(dir, learner.as_ref(), &st)?;
            last_ckpt = k + 1;
            sum.checkpoint_s += t_ck.elapsed().as_secs_f64();
        }
    }
    drop(csv);
    sum.wall_s = t_start.elapsed().as_secs_f64();
    sum.counted_gflop = (crate::tensor::flops::counted() - flops0) as f64 / 1e9;
    sum.profile = learner
        .profile()
        .into_iter()
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    let table = CsvTable::read(&metrics_path).map_err(|e| io("read", &metrics_path, e))?;
    let col = |n: &str| {
        table
            .column_f64(n)
            .map_err(|e| io("read", &metrics_path, e))
    };
    let (pp, co, rs) = (
        col("processed_pct")?,
        col("collisions")?,
        col("return_sum")?,
    );
    let tail = |v: &[f64]| {
        let s = &v[v.len().saturating_sub(20)..];
        s.iter().sum::<f64>() / s.len().max(1) as f64
    };
    sum.last20_processed_pct = tail(&pp);
    sum.last20_collisions = tail(&co);
    sum.last20_return_sum = tail(&rs);
    write_curves(dir, cfg.algo.name.as_str(), &rs, &pp, &co)?;
    Ok(sum)
}

/// `reward.svg`, `processed.svg`, `collisions.svg`: per-episode values and their
/// 20-episode trailing mean.
fn write_curves(
    dir: &Path,
    algo: &str,
    rs: &[f64],
    pp: &[f64],
    co: &[f64],
) -> Result<(), RunError> {
    let x: Vec<f64> = (0..rs.len()).map(|i| i as f64).collect();
    let inf = f64::INFINITY;
    for (file, title, y_label, y, bounds) in [
        (
            "reward.svg",
            "Sum reward per episode",
            "Σ_t Σ_m r_m",
            rs,
            (-inf, inf),
        ),
        (
            "processed.svg",
            "Processed tasks",
            "processed %",
            pp,
            (0.0, 100.0),
        ),
        (
            "collisions.svg",
            "Collisions per episode",
            "collisions",
            co,
            (0.0, inf),
        ),
    ] {
        let chart = Chart::new(format!("{title} ({algo})"), "episode", y_label)
            .with_series(Series::new("episode", x.clone(), y.to_vec()))
            .with_series(Series::new(
                "20-episode mean",
                x.clone(),
                moving_average(y, 20),
            ))
            .with_bounds(bounds.0, bounds.1)
            .with_caption(
                "one run: each episode's value and its 20-episode trailing mean; no band",
            );
        line_chart(&dir.join(file), &chart).map_err(|e| io("write", &dir.join(file), e))?;
    }
    Ok(())
}
