//! The evidence beside a figure's table (docs/REPRODUCTION.md, "Statistics"):
//! its per-seed scores (`scores.csv`, [`crate::report::claims`]), the
//! per-test-episode values behind its paired differences (`episodes.csv`,
//! headline figures only), paired differences against local greedy and
//! voronoi-greedy (`paired.csv`), the probability of improvement of
//! GAT-EPS-PPO over every other series (`improvement.csv`), and Fig. 7 as a
//! marl-eval JSON (`marl_eval.json`).

use super::plan::TEST_SUFFIX;
use crate::report::claims::{paired_by_seed, same_x, select, Score};
use crate::report::csv::{format_f64, CsvTable};
use crate::report::stats::{
    interval_of_mean, mean, poi_interval, probability_of_improvement, t_interval, IntervalKind,
    BOOTSTRAP_RESAMPLES, T_INTERVAL_MAX_N,
};
use serde_json::{json, Map, Value};

/// Columns of `episodes.csv`.
pub const EPISODE_COLUMNS: [&str; 7] = [
    "figure", "series", "x", "seed", "episode", "metric", "value",
];

/// Columns of `paired.csv`.
pub const PAIRED_COLUMNS: [&str; 13] = [
    "metric",
    "series",
    "x",
    "baseline",
    "n_seeds",
    "mean_diff",
    "ci_lo",
    "ci_hi",
    "ci_kind",
    "n_episodes",
    "episode_mean_diff",
    "episode_ci_lo",
    "episode_ci_hi",
];

/// Columns of `improvement.csv`.
pub const IMPROVEMENT_COLUMNS: [&str; 10] = [
    "metric",
    "x",
    "series",
    "baseline",
    "n",
    "n_baseline",
    "poi",
    "ci_lo",
    "ci_hi",
    "ci_kind",
];

/// The references every evaluated series is paired with.
pub const PAIRED_BASELINES: [&str; 2] = ["greedy", "voronoi-greedy"];

/// Figures whose `episodes.csv` is written (the headline figures, the GAT
/// 2×2 and the sensing figure; a sweep's would be ≈ 10–20 MB, and its paired differences over seeds
/// are recomputed from `scores.csv` alone).
pub const EPISODE_FIGURES: [&str; 5] = ["6", "7", "8", "gat2x2", "sensing"];

/// The series whose probability of improvement over the others is reported.
pub const FOCUS: &str = "GAT-EPS-PPO";

pub use crate::report::stats::higher_is_better;

/// One evaluation point's per-test-episode values of one metric.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeValues {
    /// Series label.
    pub series: String,
    /// Sweep x (NaN for a reference or a test row).
    pub x: f64,
    /// Base seed.
    pub seed: u64,
    /// Metric column.
    pub metric: String,
    /// Values `[episodes]` (NaN where not finite).
    pub values: Vec<f64>,
}

fn fs(v: f64) -> String {
    let mut s = String::new();
    format_f64(v, &mut s);
    s
}

/// `episodes` of figure `fig` as an `episodes.csv` table ([`EPISODE_COLUMNS`]).
pub fn episodes_table(fig: &str, episodes: &[EpisodeValues]) -> CsvTable {
    let mut rows = Vec::new();
    for e in episodes {
        for (k, v) in e.values.iter().enumerate() {
            rows.push(vec![
                fig.to_string(),
                e.series.clone(),
                fs(e.x),
                e.seed.to_string(),
                k.to_string(),
                e.metric.clone(),
                fs(*v),
            ]);
        }
    }
    CsvTable {
        header: EPISODE_COLUMNS.iter().map(|s| s.to_string()).collect(),
        rows,
    }
}

/// [`BOOTSTRAP_RESAMPLES`] as tables write it (`50 000`).
pub fn resamples_text() -> String {
    let n = BOOTSTRAP_RESAMPLES;
    if n >= 1000 {
        format!("{} {:03}", n / 1000, n % 1000)
    } else {
        n.to_string()
    }
}

/// A paired difference `series − baseline` on the same test episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct PairedRow {
    /// Metric column.
    pub metric: String,
    /// Evaluated series.
    pub series: String,
    /// Sweep x.
    pub x: f64,
    /// Heuristic it is paired with.
    pub baseline: String,
    /// Seeds both have.
    pub n_seeds: usize,
    /// Mean over seeds of the per-seed difference of test means.
    pub mean_diff: f64,
    /// Its 95 % interval ([`interval_of_mean`] of the per-seed differences).
    pub ci: (f64, f64),
    /// Which interval (`t` / `bootstrap`).
    pub ci_kind: IntervalKind,
    /// Episodes pooled over seeds (0 where `episodes.csv` is not written).
    pub n_episodes: usize,
    /// Mean of the per-episode differences, pooled over seeds.
    pub episode_mean_diff: f64,
    /// Student's t 95 % interval of the pooled per-episode differences (it
    /// treats episodes as independent, ignoring seeds: a second view, narrower).
    pub episode_ci: (f64, f64),
}

/// Distinct `(metric, x, series)` of `scores`, in order of first appearance.
fn keys(scores: &[Score]) -> Vec<(String, f64, String)> {
    let mut out: Vec<(String, f64, String)> = Vec::new();
    for s in scores {
        if !out
            .iter()
            .any(|(m, x, l)| *m == s.metric && same_x(*x, s.x) && *l == s.series)
        {
            out.push((s.metric.clone(), s.x, s.series.clone()));
        }
    }
    out
}

/// Paired differences of every evaluated series (`tested`) but the baselines
/// against each of [`PAIRED_BASELINES`] at the same metric and x, over the
/// seeds both have; `episodes` adds the pooled per-episode view.
pub fn paired_rows(
    scores: &[Score],
    tested: &dyn Fn(&str) -> bool,
    episodes: &[EpisodeValues],
) -> Vec<PairedRow> {
    let mut out = Vec::new();
    for (metric, x, series) in keys(scores) {
        if !tested(&series) || PAIRED_BASELINES.contains(&series.as_str()) {
            continue;
        }
        let own = select(scores, &series, x, &metric);
        for base in PAIRED_BASELINES {
            let d = paired_by_seed(&own, &select(scores, base, x, &metric));
            let d: Vec<f64> = d.into_iter().filter(|v| v.is_finite()).collect();
            if d.is_empty() {
                continue;
            }
            let (ci, kind) = interval_of_mean(&d, BOOTSTRAP_RESAMPLES, 0.95, 0);
            let find = |name: &str, seed: u64| {
                episodes.iter().find(|e| {
                    e.series == name && e.metric == metric && e.seed == seed && same_x(e.x, x)
                })
            };
            let mut pooled = Vec::new();
            for (seed, _) in &own {
                if let (Some(a), Some(b)) = (find(&series, *seed), find(base, *seed)) {
                    let pairs = a.values.iter().zip(&b.values).map(|(u, v)| u - v);
                    pooled.extend(pairs.filter(|v| v.is_finite()));
                }
            }
            let ep = t_interval(&pooled, 0.95);
            out.push(PairedRow {
                metric: metric.clone(),
                series: series.clone(),
                x,
                baseline: base.to_string(),
                n_seeds: d.len(),
                mean_diff: mean(&d),
                ci: (ci.lo, ci.hi),
                ci_kind: kind,
                n_episodes: pooled.len(),
                episode_mean_diff: ep.point,
                episode_ci: (ep.lo, ep.hi),
            });
        }
    }
    out
}

/// `paired.csv` ([`PAIRED_COLUMNS`]).
pub fn paired_table(rows: &[PairedRow]) -> CsvTable {
    CsvTable {
        header: PAIRED_COLUMNS.iter().map(|s| s.to_string()).collect(),
        rows: rows
            .iter()
            .map(|r| {
                vec![
                    r.metric.clone(),
                    r.series.clone(),
                    fs(r.x),
                    r.baseline.clone(),
                    r.n_seeds.to_string(),
                    fs(r.mean_diff),
                    fs(r.ci.0),
                    fs(r.ci.1),
                    r.ci_kind.label().to_string(),
                    r.n_episodes.to_string(),
                    fs(r.episode_mean_diff),
                    fs(r.episode_ci.0),
                    fs(r.episode_ci.1),
                ]
            })
            .collect(),
    }
}

/// The probability that `series` does better than `baseline` (rliable's
/// P(X > Y); for a metric where lower is better, P(X < Y)).
#[derive(Clone, Debug, PartialEq)]
pub struct ImprovementRow {
    /// Metric column.
    pub metric: String,
    /// Sweep x.
    pub x: f64,
    /// X: [`FOCUS`] or its test row.
    pub series: String,
    /// Y.
    pub baseline: String,
    /// Runs of X and of Y.
    pub n: (usize, usize),
    /// P(X better than Y).
    pub poi: f64,
    /// Its 95 % stratified-bootstrap CI (NaN when either side has ≤ 5 runs:
    /// a percentile interval of so few runs is not a 95 % interval).
    pub ci: (f64, f64),
}

/// [`ImprovementRow`]s of [`FOCUS`] (and `FOCUS (test)`) over every other
/// series of the same kind (tested against tested, training against
/// training) at each metric and x of `scores`.
pub fn improvement_rows(scores: &[Score], tested: &dyn Fn(&str) -> bool) -> Vec<ImprovementRow> {
    let mut out = Vec::new();
    let ks = keys(scores);
    let focus_test = format!("{FOCUS}{TEST_SUFFIX}");
    for (metric, x, series) in &ks {
        if series != FOCUS && *series != focus_test {
            continue;
        }
        let sign = if higher_is_better(metric) { 1.0 } else { -1.0 };
        let vals = |name: &str| -> Vec<f64> {
            select(scores, name, *x, metric)
                .into_iter()
                .map(|p| sign * p.1)
                .filter(|v| v.is_finite())
                .collect()
        };
        let xs = vals(series);
        for (m2, x2, other) in &ks {
            let same = m2 == metric && same_x(*x2, *x) && other != series;
            if !same || tested(other) != tested(series) || other == FOCUS || *other == focus_test {
                continue;
            }
            let ys = vals(other);
            if xs.is_empty() || ys.is_empty() {
                continue;
            }
            let poi =
                probability_of_improvement(std::slice::from_ref(&xs), std::slice::from_ref(&ys));
            let ci = poi_interval(&xs, &ys).map_or((f64::NAN, f64::NAN), |c| (c.lo, c.hi));
            out.push(ImprovementRow {
                metric: metric.clone(),
                x: *x,
                series: series.clone(),
                baseline: other.clone(),
                n: (xs.len(), ys.len()),
                poi,
                ci,
            });
        }
    }
    out
}

/// `improvement.csv` ([`IMPROVEMENT_COLUMNS`]).
pub fn improvement_table(rows: &[ImprovementRow]) -> CsvTable {
    CsvTable {
        header: IMPROVEMENT_COLUMNS.iter().map(|s| s.to_string()).collect(),
        rows: rows
            .iter()
            .map(|r| {
                let kind = if r.ci.0.is_finite() {
                    format!("bootstrap ({})", resamples_text())
                } else {
                    format!("none (n ≤ {T_INTERVAL_MAX_N})")
                };
                vec![
                    r.metric.clone(),
                    fs(r.x),
                    r.series.clone(),
                    r.baseline.clone(),
                    r.n.0.to_string(),
                    r.n.1.to_string(),
                    fs(r.poi),
                    fs(r.ci.0),
                    fs(r.ci.1),
                    kind,
                ]
            })
            .collect(),
    }
}

/// One learner's runs for [`marl_eval_json`]: `(seed, training curve
/// [episodes], test episodes [episodes])`.
pub type MarlRun = (u64, Vec<f64>, Vec<f64>);

/// A learning-curve figure in marl-eval's raw-data layout
/// `{env: {task: {algo: {run_<i>: {step_<k>: {step_count, metric: [...]},
/// absolute_metrics: {metric: [...]}}}}}}` (instadeepai/marl-eval README):
/// `step_<k>` holds training episodes k·window … (k+1)·window − 1 (sampled
/// actions; `step_count` = training episodes done), `absolute_metrics` the
/// final model's test episodes (mean action). Runs are numbered in seed order.
pub fn marl_eval_json(
    task: &str,
    metric: &str,
    window: usize,
    algos: &[(String, Vec<MarlRun>)],
) -> Value {
    let w = window.max(1);
    let mut per_algo = Map::new();
    for (label, runs) in algos {
        let mut rs = runs.clone();
        rs.sort_by_key(|r| r.0);
        let mut per_run = Map::new();
        for (i, (_, curve, test)) in rs.iter().enumerate() {
            let mut steps = Map::new();
            for (k, chunk) in curve.chunks(w).enumerate() {
                let done = (k * w + chunk.len()) as u64;
                steps.insert(
                    format!("step_{k}"),
                    json!({"step_count": done, metric: chunk}),
                );
            }
            steps.insert("absolute_metrics".into(), json!({ metric: test }));
            per_run.insert(format!("run_{i}"), Value::Object(steps));
        }
        per_algo.insert(label.clone(), Value::Object(per_run));
    }
    json!({ "uavmec": { task: Value::Object(per_algo) } })
}
