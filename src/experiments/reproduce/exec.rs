//! Runs training and evaluation points in parallel, one result file per point.
//!
//! A point whose file exists and records the config the plan resolves to now is
//! skipped, so an interrupted `reproduce` picks up where it stopped (a training
//! point with a checkpoint but no file resumes from the checkpoint, if the run
//! was made with the planned config). A point made with another config (a
//! default changed since) is *stale*: it is run again (a training run from
//! scratch unless its run directory already matches the plan). `--shard i/n` runs the points whose index in the plan's
//! point list (`plan::points_of`'s order) is ≡ i (mod n). An evaluation of a trained model waits until that
//! model's training point is current (reported as "waiting", not run).

use super::{merge_json, EvalKind, EvalSpec, PlayerSpec, TrainSpec};
use crate::algo::config::{AlgoName, RunConfig};
use crate::algo::evaluate::{eval_base_seed, evaluate, Player};
use crate::algo::learner::Learner;
use crate::algo::train::{self, Start, METRICS_FILE};
use crate::env::heuristics::{Heuristic, Policy};
use crate::env::runner::{episode_seed, policy_seed};
use crate::env::{Action, Env, EpisodeMetrics};
use crate::report::csv::CsvTable;
use crate::report::files::atomic_write;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Columns kept per test episode (docs/RUNS.md names).
pub const EVAL_COLUMNS: [&str; 8] = [
    "processed_pct",
    "collisions",
    "border_violations",
    "energy_j",
    "energy_per_task_j",
    "return_sum",
    "return_discounted",
    "return_eq19_discounted",
];

/// `points/train/<key>.json`: a finished training point.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainPoint {
    /// What was trained.
    pub spec: TrainSpec,
    /// Wall seconds of the training (this invocation).
    pub wall_s: f64,
    /// Episodes in `metrics.csv`.
    pub episodes_done: usize,
    /// Run directory, relative to `--out`.
    pub run_dir: String,
    /// The resolved config it trained with ([`train_fingerprint`]); absent in
    /// files written before it was recorded (then `manifest.json`'s is used).
    #[serde(default)]
    pub config: Option<Value>,
}

/// Positions of one test episode and the coverage they give (Fig. 9–10).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Trace {
    /// Side L of the area, m.
    pub area_m: f64,
    /// R_cov, m.
    pub r_cov_m: f64,
    /// UAV positions `[M][slots + 1][x, y]` (start of every slot, then the end).
    pub uavs: Vec<Vec<[f64; 2]>>,
    /// Active flag of each UAV at the end `[M]`.
    pub uav_active_end: Vec<bool>,
    /// User positions `[N][slots + 1][x, y]`.
    pub users: Vec<Vec<[f64; 2]>>,
    /// Coverage cell side, m.
    pub cell_m: f64,
    /// Fraction of slots each cell centre was within R_cov of an active UAV,
    /// `[rows = y cells][cols = x cells]`.
    pub coverage: Vec<Vec<f64>>,
}

/// `points/eval/<key>.json`: a finished evaluation point.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvalPoint {
    /// What was evaluated.
    pub spec: EvalSpec,
    /// Wall seconds of the evaluation.
    pub wall_s: f64,
    /// Per-episode values of [`EVAL_COLUMNS`] (`energy_per_task_j` NaN → null).
    pub episodes: BTreeMap<String, Vec<Option<f64>>>,
    /// Means over the episodes (`energy_per_task_j` = Σ energy / Σ processed;
    /// null when not finite, e.g. nothing processed).
    pub mean: BTreeMap<String, Option<f64>>,
    /// Positions, for `EvalKind::Trace`.
    pub trace: Option<Trace>,
    /// The resolved config it ran with ([`eval_fingerprint`]); a file without
    /// it counts as stale.
    #[serde(default)]
    pub config: Option<Value>,
    /// The model's training point `wall_s` when this ran: which training of the
    /// model it played. A file-time comparison would not survive a clone (git
    /// writes files in path order), this does. Absent for heuristics and in
    /// older files (then the file times decide).
    #[serde(default)]
    pub model_wall_s: Option<f64>,
}

/// A point's file against the plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointState {
    /// No file.
    Missing,
    /// A file made with the config the plan resolves to now.
    Current,
    /// A file made with another config (or one not recorded).
    Stale,
}

/// `cfg` as JSON without `train.threads` (results do not depend on it).
fn fingerprint(cfg: &RunConfig) -> Result<Value, String> {
    let mut v = serde_json::to_value(cfg).map_err(|e| e.to_string())?;
    normalise(&mut v);
    Ok(v)
}

/// Drops `train.threads` and the `algo.*` sections the config's learner does
/// not read ([`AlgoName::sections`]: a MADDPG default does not stale a PPO
/// point), and fills fields added since with their behaviour-preserving
/// defaults ([`crate::algo::config::NEUTRAL_FIELDS`]).
fn normalise(v: &mut Value) {
    if let Some(t) = v.get_mut("train").and_then(Value::as_object_mut) {
        t.remove("threads");
    }
    if let Some(a) = v.get_mut("algo").and_then(Value::as_object_mut) {
        let name = a
            .get("name")
            .and_then(|n| serde_json::from_value::<AlgoName>(n.clone()).ok());
        if let Some(name) = name {
            let read = name.sections();
            a.retain(|k, _| k == "name" || read.contains(&k.as_str()));
        }
    }
    crate::algo::config::fill_neutral(v);
}

/// A point file's recorded config, normalised as the plan's is.
fn normalised(config: Option<Value>) -> Option<Value> {
    config.map(|mut c| {
        normalise(&mut c);
        c
    })
}

/// The resolved config a training point trains with, as recorded in its file.
pub fn train_fingerprint(spec: &TrainSpec) -> Result<Value, String> {
    fingerprint(&train_config(spec, 1)?)
}

/// The resolved config an evaluation point plays with; `model` is the training
/// point of a trained player.
pub fn eval_fingerprint(spec: &EvalSpec, model: Option<&TrainSpec>) -> Result<Value, String> {
    let cfg = match (&spec.player, model) {
        (PlayerSpec::Trained(_), Some(t)) => {
            let mut c = train_config(t, 1)?
                .overlay(&spec.overlay)
                .map_err(|e| e.to_string())?;
            c.eval.episodes = spec.episodes;
            c
        }
        (PlayerSpec::Trained(k), None) => return Err(format!("no training point {k} in the plan")),
        (PlayerSpec::Heuristic(_), _) => heuristic_config(spec).map_err(|e| e.to_string())?,
    };
    fingerprint(&cfg)
}

/// State of a training point's file: its recorded config (or, in older files,
/// the run's `manifest.json` config, as written) against the plan's.
pub fn train_state(out: &Path, spec: &TrainSpec) -> PointState {
    let path = train_point_path(out, &spec.key);
    if !path.is_file() {
        return PointState::Missing;
    }
    let recorded = read_json::<TrainPoint>(&path)
        .ok()
        .and_then(|p| normalised(p.config).or_else(|| manifest_config(&run_dir(out, &spec.key))));
    match (recorded, train_fingerprint(spec)) {
        (Some(r), Ok(want)) if r == want => PointState::Current,
        _ => PointState::Stale,
    }
}

/// State of an evaluation point's file; `model` as in [`eval_fingerprint`].
/// It is also stale if its model was trained again since: its training point's
/// `wall_s` is not the one the evaluation recorded ([`EvalPoint::model_wall_s`];
/// in older files without it, if the training point's file is newer).
pub fn eval_state(out: &Path, spec: &EvalSpec, model: Option<&TrainSpec>) -> PointState {
    let path = eval_point_path(out, &spec.key);
    if !path.is_file() {
        return PointState::Missing;
    }
    let Ok(point) = read_json::<EvalPoint>(&path) else {
        return PointState::Stale;
    };
    if let Some(t) = model {
        let model_path = train_point_path(out, &t.key);
        let retrained = match point.model_wall_s {
            Some(w) => {
                read_json::<TrainPoint>(&model_path).map_or(true, |m| !same_wall(m.wall_s, w))
            }
            None => {
                let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
                matches!((modified(&path), modified(&model_path)), (Some(e), Some(m)) if m > e)
            }
        };
        if retrained {
            return PointState::Stale;
        }
    }
    match (normalised(point.config), eval_fingerprint(spec, model)) {
        (Some(r), Ok(want)) if r == want => PointState::Current,
        _ => PointState::Stale,
    }
}

/// Two recorded `wall_s` of one training (equal up to a JSON round trip; two
/// trainings differ by far more).
fn same_wall(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(1.0)
}

/// The training point of each trained player among `evals`, by key.
pub fn models_by_key(trains: &[TrainSpec]) -> BTreeMap<&str, &TrainSpec> {
    trains.iter().map(|t| (t.key.as_str(), t)).collect()
}

/// The training point an evaluation plays, if it plays a trained model.
pub fn model_of<'a>(
    spec: &EvalSpec,
    models: &BTreeMap<&str, &'a TrainSpec>,
) -> Option<&'a TrainSpec> {
    match &spec.player {
        PlayerSpec::Trained(k) => models.get(k.as_str()).copied(),
        PlayerSpec::Heuristic(_) => None,
    }
}

/// Which points to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Training points only.
    Train,
    /// Evaluation points only (their models must be trained).
    Eval,
    /// Training, then evaluation.
    All,
}

/// How to run.
#[derive(Clone, Copy, Debug)]
pub struct ExecOptions {
    /// Points run at once (`--jobs`).
    pub jobs: usize,
    /// Update threads of each training point (`train.threads`).
    pub threads: usize,
    /// `(i, n)`: run points with index ≡ i (mod n).
    pub shard: (usize, usize),
    /// Which points.
    pub stage: Stage,
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct ExecReport {
    /// Points run now.
    pub done: Vec<String>,
    /// Points already done before (current).
    pub skipped: usize,
    /// Points found stale and run again.
    pub stale: usize,
    /// Current training points trained again because their evaluations had
    /// to run and their checkpoint was not here (see [`run_points`]).
    pub retrained: usize,
    /// Evaluations whose model is not trained yet.
    pub waiting: Vec<String>,
    /// `(key, error)`.
    pub failed: Vec<(String, String)>,
    /// Wall seconds.
    pub wall_s: f64,
}

/// `out/points/train/<key>.json`.
pub fn train_point_path(out: &Path, key: &str) -> PathBuf {
    out.join("points").join("train").join(format!("{key}.json"))
}

/// `out/points/eval/<key>.json`.
pub fn eval_point_path(out: &Path, key: &str) -> PathBuf {
    out.join("points").join("eval").join(format!("{key}.json"))
}

/// `out/runs/<key>/`.
pub fn run_dir(out: &Path, key: &str) -> PathBuf {
    out.join("runs").join(key)
}

/// Every n-th item starting at i (`--shard i/n`).
pub fn shard<T: Clone>(items: &[T], i: usize, n: usize) -> Vec<T> {
    items
        .iter()
        .enumerate()
        .filter(|(k, _)| n <= 1 || k % n == i)
        .map(|(_, x)| x.clone())
        .collect()
}

/// Runs `f` on every item with `jobs` worker threads.
fn pool<T: Sync>(items: &[T], jobs: usize, f: &(dyn Fn(&T) + Sync)) {
    let next = AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(x) = items.get(i) else { break };
                f(x);
            });
        }
    });
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), String> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let text = serde_json::to_string(v).map_err(|e| e.to_string())?;
    atomic_write(path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads a point file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The resolved config of a training point.
pub fn train_config(spec: &TrainSpec, threads: usize) -> Result<RunConfig, String> {
    let train =
        json!({"train": {"seed": spec.seed, "episodes": spec.episodes, "threads": threads}});
    RunConfig::resolve(Some(&merge_json(&spec.overlay, &train)), Some(spec.algo))
        .map_err(|e| e.to_string())
}

/// Trains one point in `out/runs/<key>/` and writes its point file. A run there
/// made with this very config (its manifest, as written) resumes from its
/// checkpoint; any other is trained again from scratch.
pub fn run_train(out: &Path, spec: &TrainSpec, threads: usize) -> Result<TrainPoint, String> {
    let cfg = train_config(spec, threads)?;
    let dir = run_dir(out, &spec.key);
    let resumable = manifest_config(&dir).is_some_and(|c| Ok(c) == fingerprint(&cfg));
    let start = if resumable && train::find_checkpoint(&dir).is_ok() {
        Start::Resume
    } else {
        Start::Fresh { force: true }
    };
    let t0 = Instant::now();
    let sum = train::train(&cfg, &dir, start, &mut |_| {}).map_err(|e| e.to_string())?;
    let p = TrainPoint {
        spec: spec.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
        episodes_done: sum.episodes_done,
        run_dir: format!("runs/{}", spec.key),
        config: Some(fingerprint(&cfg)?),
    };
    write_json(&train_point_path(out, &spec.key), &p)?;
    Ok(p)
}

/// The config in `dir/manifest.json` as written (not re-parsed: a field added
/// since would take today's default), without `train.threads`.
fn manifest_config(dir: &Path) -> Option<Value> {
    let m: Value = read_json(&dir.join("manifest.json")).ok()?;
    let mut c = m.get("config")?.clone();
    normalise(&mut c);
    Some(c)
}

/// A training point's per-episode column (from its `metrics.csv`).
pub fn train_curve(out: &Path, key: &str, column: &str) -> Result<Vec<f64>, String> {
    let path = run_dir(out, key).join(METRICS_FILE);
    let t = CsvTable::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    t.column_f64(column)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Why an evaluation cannot run yet.
enum EvalError {
    Waiting,
    Failed(String),
}

/// The config of an evaluation and what plays it (a learner or a heuristic).
type EvalSetup = (RunConfig, Option<Box<dyn Learner>>, Option<Box<dyn Policy>>);

/// A heuristic evaluation's config: the defaults under its overlay.
fn heuristic_config(spec: &EvalSpec) -> Result<RunConfig, crate::env::ConfigError> {
    let mut cfg = RunConfig::resolve(Some(&spec.overlay), None)?;
    cfg.train.seed = spec.seed;
    cfg.eval.episodes = spec.episodes;
    Ok(cfg)
}

fn eval_setup(
    out: &Path,
    spec: &EvalSpec,
    model: Option<&TrainSpec>,
) -> Result<EvalSetup, EvalError> {
    let fail = |e: String| EvalError::Failed(e);
    match &spec.player {
        PlayerSpec::Trained(k) => {
            let current = match model {
                Some(t) => train_state(out, t) == PointState::Current,
                None => train_point_path(out, k).is_file(),
            };
            if !current {
                return Err(EvalError::Waiting);
            }
            let ckpt = train::find_checkpoint(&run_dir(out, k)).map_err(|e| fail(e.to_string()))?;
            let (_, run_cfg) =
                train::read_checkpoint_state(&ckpt).map_err(|e| fail(e.to_string()))?;
            let mut cfg = run_cfg
                .overlay(&spec.overlay)
                .map_err(|e| fail(e.to_string()))?;
            cfg.eval.episodes = spec.episodes;
            let mut l = train::build_learner(&cfg, 1).map_err(|e| fail(e.to_string()))?;
            l.load(&ckpt)
                .map_err(|e| fail(format!("{}: {e}", ckpt.display())))?;
            Ok((cfg, Some(l), None))
        }
        PlayerSpec::Heuristic(h) => {
            let kind = Heuristic::parse(h).ok_or_else(|| fail(format!("unknown heuristic {h}")))?;
            let cfg = heuristic_config(spec).map_err(|e| fail(e.to_string()))?;
            Ok((cfg, None, Some(kind.build())))
        }
    }
}

fn metric_values(m: &EpisodeMetrics) -> [Option<f64>; EVAL_COLUMNS.len()] {
    [
        Some(m.processed_pct),
        Some(m.collisions as f64),
        Some(m.border_violations as f64),
        Some(m.energy_j),
        m.energy_per_task_j,
        Some(m.return_sum),
        Some(m.return_discounted),
        Some(m.return_eq19_discounted),
    ]
}

type Summary = (
    BTreeMap<String, Vec<Option<f64>>>,
    BTreeMap<String, Option<f64>>,
);

fn summarise(ms: &[EpisodeMetrics]) -> Summary {
    let mut eps: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    for m in ms {
        for (c, v) in EVAL_COLUMNS.iter().zip(metric_values(m)) {
            eps.entry(c.to_string()).or_default().push(v);
        }
    }
    let mm = crate::env::runner::mean_metrics(ms);
    let vals = [
        mm.processed_pct,
        mm.collisions,
        mm.border_violations,
        mm.energy_j,
        mm.energy_per_task_j.unwrap_or(f64::NAN),
        mm.return_sum,
        mm.return_discounted,
        mm.return_eq19_discounted,
    ];
    let mean = EVAL_COLUMNS
        .iter()
        .zip(vals)
        .map(|(c, v)| (c.to_string(), v.is_finite().then_some(v)))
        .collect();
    (eps, mean)
}

/// Coverage cell side of the Fig. 10 heat map, m.
pub const COVERAGE_CELL_M: f64 = 10.0;

/// Plays one episode recording positions and coverage.
fn trace_episode(
    env: &mut Env,
    learner: Option<&mut (dyn Learner + '_)>,
    policy: Option<&mut (dyn Policy + '_)>,
    seed: u64,
    explore: bool,
) -> (EpisodeMetrics, Trace) {
    let c = env.config().clone();
    let n_cells = (c.area_m / COVERAGE_CELL_M).ceil() as usize;
    let mut counts = vec![vec![0usize; n_cells]; n_cells];
    let mut tr = Trace {
        area_m: c.area_m,
        r_cov_m: c.r_cov_m,
        uavs: vec![Vec::new(); env.num_uavs()],
        users: vec![Vec::new(); env.num_users()],
        cell_m: COVERAGE_CELL_M,
        ..Trace::default()
    };
    env.reset(seed);
    let (mut learner, mut policy) = (learner, policy);
    if let Some(l) = learner.as_deref_mut() {
        l.begin_episode(seed);
    }
    if let Some(p) = policy.as_deref_mut() {
        p.reset(policy_seed(seed));
    }
    let mut actions = vec![Action::default(); env.num_uavs()];
    let mut covered = vec![vec![false; n_cells]; n_cells];
    let mut slots = 0usize;
    let snap = |env: &Env, tr: &mut Trace| {
        for m in 0..env.num_uavs() {
            tr.uavs[m].push([env.uav_x()[m], env.uav_y()[m]]);
        }
        for u in 0..env.num_users() {
            tr.users[u].push([env.user_x()[u], env.user_y()[u]]);
        }
    };
    loop {
        snap(env, &mut tr);
        for row in covered.iter_mut() {
            row.iter_mut().for_each(|b| *b = false);
        }
        for m in (0..env.num_uavs()).filter(|&m| env.active()[m]) {
            let (x, y) = (env.uav_x()[m], env.uav_y()[m]);
            for (iy, row) in covered.iter_mut().enumerate() {
                let cy = (iy as f64 + 0.5) * COVERAGE_CELL_M;
                for (ix, b) in row.iter_mut().enumerate() {
                    let cx = (ix as f64 + 0.5) * COVERAGE_CELL_M;
                    if (cx - x).powi(2) + (cy - y).powi(2) <= c.r_cov_m * c.r_cov_m {
                        *b = true;
                    }
                }
            }
        }
        for (crow, brow) in counts.iter_mut().zip(&covered) {
            for (n, &b) in crow.iter_mut().zip(brow) {
                *n += b as usize;
            }
        }
        slots += 1;
        if let Some(l) = learner.as_deref_mut() {
            l.act(env, &mut actions, explore);
        }
        if let Some(p) = policy.as_deref_mut() {
            p.act(env, &mut actions);
        }
        if env.step(&actions).done() {
            break;
        }
    }
    snap(env, &mut tr);
    tr.uav_active_end = env.active().to_vec();
    tr.coverage = counts
        .iter()
        .map(|r| r.iter().map(|&n| n as f64 / slots as f64).collect())
        .collect();
    (env.metrics(), tr)
}

fn run_eval(
    out: &Path,
    spec: &EvalSpec,
    model: Option<&TrainSpec>,
) -> Result<EvalPoint, EvalError> {
    let (cfg, mut learner, mut policy) = eval_setup(out, spec, model)?;
    let model_wall_s = match &spec.player {
        PlayerSpec::Trained(k) => Some(
            read_json::<TrainPoint>(&train_point_path(out, k))
                .map_err(EvalError::Failed)?
                .wall_s,
        ),
        PlayerSpec::Heuristic(_) => None,
    };
    let t0 = Instant::now();
    let mut env = Env::new(cfg.env.clone()).map_err(|e| EvalError::Failed(e.to_string()))?;
    let base = eval_base_seed(cfg.train.seed, cfg.eval.seed_offset);
    let explore = !cfg.eval.deterministic;
    let (ms, trace) = match spec.kind {
        EvalKind::Metrics => {
            let mut player = match (&mut learner, &mut policy) {
                (Some(l), _) => Player::Learner {
                    learner: l.as_mut(),
                    explore,
                    record: false,
                },
                (None, Some(p)) => Player::Policy(p.as_mut()),
                (None, None) => unreachable!("eval_setup returns a player"),
            };
            let r = evaluate(&mut env, &mut player, spec.episodes, base, &mut |_, _| {});
            (r.episodes, None)
        }
        EvalKind::Trace => {
            let (m, tr) = trace_episode(
                &mut env,
                learner.as_deref_mut(),
                policy.as_deref_mut(),
                episode_seed(base, 0),
                explore,
            );
            (vec![m], Some(tr))
        }
    };
    let (episodes, mean) = summarise(&ms);
    let p = EvalPoint {
        spec: spec.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
        episodes,
        mean,
        trace,
        config: Some(fingerprint(&cfg).map_err(EvalError::Failed)?),
        model_wall_s,
    };
    write_json(&eval_point_path(out, &spec.key), &p).map_err(EvalError::Failed)?;
    Ok(p)
}

/// Runs the selected points of `trains` and `evals` (already deduplicated and
/// ordered, e.g. by [`super::plan::points_of`]). `log` gets one line per point.
///
/// With [`Stage::All`] each model's evaluations run right after its training,
/// in the same worker, so a finished model is finished with: its point files
/// are complete and its checkpoint is no longer needed (a session can commit
/// the point files and drop the checkpoints). A model whose point is current
/// but has evaluations to run and no checkpoint here (a fresh clone) is trained
/// again: training is deterministic for a seed, so it is the same model.
pub fn run_points(
    out: &Path,
    trains: &[TrainSpec],
    evals: &[EvalSpec],
    opts: &ExecOptions,
    log: &(dyn Fn(&str) + Sync),
) -> ExecReport {
    let t0 = Instant::now();
    let rep = Mutex::new(ExecReport::default());
    let (i, n) = opts.shard;
    let models = models_by_key(trains);
    let evals = match opts.stage {
        Stage::Train => Vec::new(),
        Stage::Eval | Stage::All => shard(evals, i, n),
    };
    let state_of = |e: &EvalSpec| eval_state(out, e, model_of(e, &models));
    let mut evals_of: BTreeMap<&str, Vec<&EvalSpec>> = BTreeMap::new();
    for e in &evals {
        if let PlayerSpec::Trained(k) = &e.player {
            evals_of.entry(k.as_str()).or_default().push(e);
        }
    }
    let pending = |key: &str| {
        evals_of
            .get(key)
            .is_some_and(|es| es.iter().any(|e| state_of(e) != PointState::Current))
    };

    let mut trains_todo = Vec::new();
    if opts.stage != Stage::Eval {
        let mut g = rep.lock().unwrap();
        for t in shard(trains, i, n) {
            match train_state(out, &t) {
                PointState::Missing => trains_todo.push(t),
                PointState::Stale => {
                    log(&format!("[stale] {}: made with another config", t.key));
                    g.stale += 1;
                    trains_todo.push(t);
                }
                PointState::Current => {
                    let no_checkpoint = train::find_checkpoint(&run_dir(out, &t.key)).is_err();
                    if opts.stage == Stage::All && no_checkpoint && pending(&t.key) {
                        log(&format!(
                            "[retrain] {}: evaluations to run and no checkpoint here",
                            t.key
                        ));
                        g.retrained += 1;
                        trains_todo.push(t);
                    } else {
                        g.skipped += 1;
                    }
                }
            }
        }
    }

    // Every evaluation of a model trained now runs (after the training it is
    // stale), so the count is known before the first one.
    let training_now: std::collections::BTreeSet<&str> =
        trains_todo.iter().map(|t| t.key.as_str()).collect();
    let plays_new_model = |e: &EvalSpec| matches!(&e.player, PlayerSpec::Trained(k) if training_now.contains(k.as_str()));
    let eval_total = evals
        .iter()
        .filter(|e| plays_new_model(e) || state_of(e) != PointState::Current)
        .count();
    let eval_count = AtomicUsize::new(0);
    let attempted = Mutex::new(std::collections::BTreeSet::<String>::new());
    let run_one_eval = |e: &EvalSpec| {
        attempted.lock().unwrap().insert(e.key.clone());
        let r = run_eval(out, e, model_of(e, &models));
        let mut g = rep.lock().unwrap();
        match r {
            Ok(p) => {
                let k = eval_count.fetch_add(1, Ordering::Relaxed) + 1;
                if p.wall_s > 1.0 {
                    log(&format!(
                        "[eval {k}/{eval_total}] {} ({:.1} s)",
                        e.key, p.wall_s
                    ));
                }
                g.done.push(e.key.clone());
            }
            Err(EvalError::Waiting) => g.waiting.push(e.key.clone()),
            Err(EvalError::Failed(msg)) => {
                let k = eval_count.fetch_add(1, Ordering::Relaxed) + 1;
                log(&format!("[eval {k}/{eval_total}] {} FAILED: {msg}", e.key));
                g.failed.push((e.key.clone(), msg));
            }
        }
    };
    let run_if_needed = |e: &EvalSpec| match state_of(e) {
        PointState::Current => rep.lock().unwrap().skipped += 1,
        PointState::Stale => {
            rep.lock().unwrap().stale += 1;
            run_one_eval(e);
        }
        PointState::Missing => run_one_eval(e),
    };

    let total = trains_todo.len();
    let count = AtomicUsize::new(0);
    pool(&trains_todo, opts.jobs, &|t: &TrainSpec| {
        let r = run_train(out, t, opts.threads);
        let k = count.fetch_add(1, Ordering::Relaxed) + 1;
        let ok = {
            let mut g = rep.lock().unwrap();
            match r {
                Ok(p) => {
                    log(&format!(
                        "[train {k}/{total}] {} ({} episodes, {:.1} s)",
                        t.key, p.episodes_done, p.wall_s
                    ));
                    g.done.push(t.key.clone());
                    true
                }
                Err(e) => {
                    log(&format!("[train {k}/{total}] {} FAILED: {e}", t.key));
                    g.failed.push((t.key.clone(), e));
                    false
                }
            }
        };
        if ok {
            for e in evals_of.get(t.key.as_str()).into_iter().flatten() {
                run_if_needed(e);
            }
        }
    });
    // The rest: heuristics and models trained before this run.
    let rest: Vec<&EvalSpec> = {
        let seen = attempted.lock().unwrap();
        evals.iter().filter(|e| !seen.contains(&e.key)).collect()
    };
    pool(&rest, opts.jobs, &|e: &&EvalSpec| run_if_needed(e));
    let mut r = rep.into_inner().unwrap();
    r.wall_s = t0.elapsed().as_secs_f64();
    r
}
