//! Aggregates a figure's point files into `out/fig<id>/`: `table.csv` and
//! `table.md` (mean with its interval, std, IQM with its interval or range,
//! the score normalised between local greedy and the oracle), the per-seed
//! evidence of [`super::evidence`] (`scores.csv`, paired differences,
//! probability of improvement, …), the figure's data CSV and its SVG(s).
//! Missing points are counted and left out (a partial figure says so in
//! `table.md`).
//!
//! Per-seed score: a learning curve's mean over its last `window` episodes; an
//! evaluation's mean over its test episodes. Curves are drawn as the mean over
//! seeds of the trailing `window`-episode mean, ± the std over seeds shaded.

use super::evidence::{self, EpisodeValues, MarlRun};
use super::exec::{
    eval_point_path, read_json, train_curve, train_point_path, EvalPoint, TrainPoint,
};
use super::plan::{CurveSeries, Draw, Figure, Metric, SweepSeries, PROCESSED, TEST_SUFFIX};
use super::{PlayerSpec, Scale};
use crate::report::claims::{same_x, scores_table, Score};
use crate::report::csv::{format_f64, CsvTable};
use crate::report::files::atomic_write;
use crate::report::stats::{
    interval_of_mean, iqm, iqm_interval, mean, mean_std_across, moving_average, normalized_score,
    std, IntervalKind, BOOTSTRAP_RESAMPLES, T_INTERVAL_MAX_N,
};
use crate::report::style::lookup;
use crate::report::svg::{
    heat_map, line_chart, scatter_chart, Chart, HeatMap, PointSet, Polyline, ScatterChart, Series,
};
use ndarray::Array2;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Columns of every figure's `table.csv`.
pub const TABLE_COLUMNS: [&str; 14] = [
    "metric",
    "series",
    "x",
    "n_seeds",
    "mean",
    "std",
    "iqm",
    "mean_ci_lo",
    "mean_ci_hi",
    "mean_ci_kind",
    "iqm_ci_lo",
    "iqm_ci_hi",
    "iqm_ci_kind",
    "normalized",
];

/// Columns of a learning-curve figure's `curves.csv`.
pub const CURVE_COLUMNS: [&str; 6] = ["metric", "series", "episode", "mean", "std", "n_seeds"];

/// One row of `table.csv`: statistics of per-seed scores.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    /// Column of the metric.
    pub metric: String,
    /// Series (learner or heuristic).
    pub series: String,
    /// Sweep x (NaN for a learning curve's final score or a reference).
    pub x: f64,
    /// Seeds with a score.
    pub n: usize,
    /// Mean and sample std of the seed scores.
    pub mean: f64,
    pub std: f64,
    /// Interquartile mean (= mean for n < 4).
    pub iqm: f64,
    /// 95 % interval of the mean ([`interval_of_mean`]: Student's t for n ≤ 5,
    /// a percentile bootstrap of [`BOOTSTRAP_RESAMPLES`] resamples above).
    pub mean_ci: (f64, f64),
    /// `t` or `bootstrap` ([`IntervalKind::label`]).
    pub mean_ci_kind: String,
    /// 95 % stratified-bootstrap CI of the IQM for n > 5; for n ≤ 5 the
    /// range [min, max] of the seeds (no interval is claimed).
    pub iqm_ci: (f64, f64),
    /// `bootstrap` or `range`.
    pub iqm_ci_kind: String,
    /// The mean with local greedy = 0 and the oracle = 1 at the same metric
    /// and x (`report::stats::normalized_score`); processed % only, else NaN.
    pub normalized: f64,
}

/// `iqm_ci_kind` of n ≤ [`T_INTERVAL_MAX_N`] seeds.
pub const RANGE: &str = "range";

impl TableRow {
    /// Statistics of `scores` (non-finite scores dropped).
    pub fn of(metric: &str, series: &str, x: f64, scores: &[f64]) -> TableRow {
        let v: Vec<f64> = scores.iter().copied().filter(|s| s.is_finite()).collect();
        let nan = f64::NAN;
        if v.is_empty() {
            return TableRow {
                metric: metric.into(),
                series: series.into(),
                x,
                n: 0,
                mean: nan,
                std: nan,
                iqm: nan,
                mean_ci: (nan, nan),
                mean_ci_kind: IntervalKind::StudentT.label().into(),
                iqm_ci: (nan, nan),
                iqm_ci_kind: RANGE.into(),
                normalized: nan,
            };
        }
        let (m, kind) = interval_of_mean(&v, BOOTSTRAP_RESAMPLES, 0.95, 0);
        let (q, q_kind) = if let Some(q) = iqm_interval(&v) {
            ((q.lo, q.hi), "bootstrap")
        } else {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            (
                (lo, v.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
                RANGE,
            )
        };
        TableRow {
            metric: metric.into(),
            series: series.into(),
            x,
            n: v.len(),
            mean: mean(&v),
            std: std(&v),
            iqm: iqm(&v),
            mean_ci: (m.lo, m.hi),
            mean_ci_kind: kind.label().into(),
            iqm_ci: q,
            iqm_ci_kind: q_kind.into(),
            normalized: f64::NAN,
        }
    }

    fn fields(&self) -> Vec<String> {
        let f = |v: f64| {
            let mut s = String::new();
            format_f64(v, &mut s);
            s
        };
        vec![
            self.metric.clone(),
            self.series.clone(),
            f(self.x),
            self.n.to_string(),
            f(self.mean),
            f(self.std),
            f(self.iqm),
            f(self.mean_ci.0),
            f(self.mean_ci.1),
            self.mean_ci_kind.clone(),
            f(self.iqm_ci.0),
            f(self.iqm_ci.1),
            self.iqm_ci_kind.clone(),
            f(self.normalized),
        ]
    }
}

/// What a merge wrote and found.
#[derive(Clone, Debug, Default)]
pub struct MergeSummary {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Points of the figure not (yet) done.
    pub missing: usize,
    /// Points of the figure.
    pub points: usize,
    /// Σ wall seconds of the figure's points, the training points of the
    /// models it evaluates included (CPU cost, one core each).
    pub point_wall_s: f64,
    /// The table.
    pub rows: Vec<TableRow>,
    /// Per-seed scores (`scores.csv`).
    pub scores: Vec<Score>,
    /// Paired differences against the heuristics (`paired.csv`).
    pub paired: Vec<evidence::PairedRow>,
    /// Probability of improvement of GAT-EPS-PPO (`improvement.csv`).
    pub improvement: Vec<evidence::ImprovementRow>,
}

/// The directory of figure `id`: `out/fig<id>` (`fig7`, `figrobust-ground`).
pub fn figure_dir(out: &Path, id: &str) -> PathBuf {
    out.join(format!("fig{id}"))
}

struct Ctx<'a> {
    out: &'a Path,
    sum: MergeSummary,
    /// Keys looked up so far (a point used by several series or metrics counts once).
    seen: BTreeSet<String>,
    /// Figure id.
    fig: String,
    /// Per-test-episode values, kept for [`evidence::EPISODE_FIGURES`].
    episodes: Option<Vec<EpisodeValues>>,
    /// Series scored on test episodes (pairable).
    tested: BTreeSet<String>,
}

impl Ctx<'_> {
    /// Counts `key` once: its wall time if found, else one missing point.
    fn count(&mut self, key: &str, wall_s: Option<f64>) {
        if self.seen.insert(key.to_string()) {
            match wall_s {
                Some(w) => self.sum.point_wall_s += w,
                None => self.sum.missing += 1,
            }
        }
    }

    /// An evaluation point; its wall time counts, and so does the training
    /// point of the model it evaluated (once per figure).
    fn eval(&mut self, key: &str) -> Option<EvalPoint> {
        let p = read_json::<EvalPoint>(&eval_point_path(self.out, key)).ok();
        self.count(key, p.as_ref().map(|p| p.wall_s));
        if let Some(PlayerSpec::Trained(model)) = p.as_ref().map(|p| &p.spec.player) {
            let t = read_json::<TrainPoint>(&train_point_path(self.out, model)).ok();
            self.count(model, t.map(|t| t.wall_s));
        }
        p
    }

    /// The test-mean scores of evaluations `keys` of `series` at `x`, recorded
    /// per seed (and, where kept, per episode).
    fn eval_scores(&mut self, series: &str, x: f64, keys: &[String], column: &str) -> Vec<f64> {
        self.tested.insert(series.to_string());
        let mut out = Vec::new();
        for k in keys {
            let Some(p) = self.eval(k) else { continue };
            let Some(v) = p.mean.get(column).copied().flatten() else {
                continue;
            };
            let seed = test_seed(&p);
            self.score(series, x, seed, column, v);
            if let (Some(eps), Some(vals)) = (self.episodes.as_mut(), p.episodes.get(column)) {
                eps.push(EpisodeValues {
                    series: series.to_string(),
                    x,
                    seed,
                    metric: column.to_string(),
                    values: vals.iter().map(|v| v.unwrap_or(f64::NAN)).collect(),
                });
            }
            out.push(v);
        }
        out
    }

    fn score(&mut self, series: &str, x: f64, seed: u64, metric: &str, value: f64) {
        self.sum.scores.push(Score {
            figure: self.fig.clone(),
            series: series.to_string(),
            x,
            seed,
            metric: metric.to_string(),
            value,
        });
    }

    /// A training point's seed and per-episode `column`.
    fn curve(&mut self, key: &str, column: &str) -> Option<(u64, Vec<f64>)> {
        let p = read_json::<TrainPoint>(&train_point_path(self.out, key)).ok();
        let c = p
            .as_ref()
            .and_then(|_| train_curve(self.out, key, column).ok());
        let seed = p.as_ref().map(|p| p.spec.seed);
        self.count(key, c.as_ref().and(p.map(|p| p.wall_s)));
        seed.zip(c)
    }
}

/// The base seed whose test episodes an evaluation played: its config's
/// `train.seed` (a trained model's own), else its spec's.
fn test_seed(p: &EvalPoint) -> u64 {
    p.config
        .as_ref()
        .and_then(|c| c.pointer("/train/seed"))
        .and_then(Value::as_u64)
        .unwrap_or(p.spec.seed)
}

/// Fills [`TableRow::normalized`] of every processed-% row from the local
/// greedy and oracle rows at the same x.
fn fill_normalized(rows: &mut [TableRow]) {
    let refs: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.metric == PROCESSED.column && r.series == "greedy")
        .filter_map(|g| {
            rows.iter()
                .find(|o| o.metric == g.metric && o.series == "oracle" && same_x(o.x, g.x))
                .map(|o| (g.x, g.mean, o.mean))
        })
        .collect();
    for r in rows.iter_mut().filter(|r| r.metric == PROCESSED.column) {
        if let Some((_, g, o)) = refs.iter().find(|(x, _, _)| same_x(*x, r.x)) {
            r.normalized = normalized_score(r.mean, *g, *o);
        }
    }
}

fn write_csv(path: &Path, t: &CsvTable) -> Result<(), String> {
    t.write(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn write_table(path: &Path, header: &[&str], rows: Vec<Vec<String>>) -> Result<(), String> {
    let t = CsvTable {
        header: header.iter().map(|s| s.to_string()).collect(),
        rows,
    };
    t.write(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "–".into()
    }
}

fn table_md(fig: &Figure, scale: &Scale, sum: &MergeSummary) -> String {
    let reps = evidence::resamples_text();
    let mut s = format!("# {}\n\nPaper's claim: {}\n\n", fig.title, fig.claim);
    s.push_str(&format!(
        "Scale: {} ({} episodes, {} seeds / {} headline, {} test episodes, window {}). \
         Points: {} of {} done; Σ point wall time {:.0} s.\n\n",
        if scale.quick {
            "QUICK (smoke test, not a reproduction)"
        } else {
            "full"
        },
        scale.episodes,
        scale.seeds,
        scale.headline_seeds,
        scale.eval_episodes,
        scale.window,
        sum.points - sum.missing,
        sum.points,
        sum.point_wall_s
    ));
    s.push_str(&format!(
        "Per seed: a learner's score is the mean of its last {w} training episodes, or, in a \
         `(test)` row and every sweep, the mean over its model's test episodes; a heuristic's the \
         mean over the same seeds' test episodes. Mean's interval: 95 % Student's t for n ≤ \
         {T_INTERVAL_MAX_N} seeds, a 95 % percentile bootstrap of {reps} \
         resamples above. IQM: a 95 % stratified bootstrap ({reps}) for n > \
         {T_INTERVAL_MAX_N}, else the range [min, max] of the seeds (no interval). Normalised: \
         (mean − local greedy) / (oracle − local greedy) at the same x. Per-seed scores: \
         `scores.csv`.\n\n",
        w = scale.window
    ));
    s.push_str("| metric | series | x | n | mean ± std | mean's interval | IQM | IQM's interval / range | normalised |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in &sum.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} ± {} | {} | {} | {} | {} |\n",
            r.metric,
            r.series,
            x_text(r.x),
            r.n,
            num(r.mean),
            num(r.std),
            interval_text(r.mean_ci, &r.mean_ci_kind),
            num(r.iqm),
            interval_text(r.iqm_ci, &r.iqm_ci_kind),
            num(r.normalized)
        ));
    }
    if !sum.paired.is_empty() {
        s.push_str(&format!(
            "\n## Paired differences on the same test episodes (`paired.csv`)\n\n\
             Series − heuristic, per seed (the same seed's test episodes), then over seeds: mean \
             with its 95 % interval (t for n ≤ {T_INTERVAL_MAX_N}, bootstrap ({reps}) \
             above). Pooled: every test episode's difference over all seeds, 95 % t (treats \
             episodes as independent; narrower than the seed interval).\n\n\
             | metric | series | x | − baseline | n seeds | mean diff | interval | n episodes | pooled diff | pooled 95 % t |\n\
             |---|---|---|---|---|---|---|---|---|---|\n"
        ));
        for r in &sum.paired {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | [{}, {}] |\n",
                r.metric,
                r.series,
                x_text(r.x),
                r.baseline,
                r.n_seeds,
                num(r.mean_diff),
                interval_text(r.ci, r.ci_kind.label()),
                r.n_episodes,
                num(r.episode_mean_diff),
                num(r.episode_ci.0),
                num(r.episode_ci.1)
            ));
        }
    }
    if !sum.improvement.is_empty() {
        s.push_str(&format!(
            "\n## Probability of improvement (`improvement.csv`)\n\n\
             P(X better than Y) over seeds (rliable: X > Y for processed % and returns, X < Y for \
             counts and energies; ties ½), with a 95 % two-sample stratified bootstrap CI \
             ({reps}) when both have more than {T_INTERVAL_MAX_N} seeds.\n\n\
             | metric | x | X | Y | n (X, Y) | P(X better) | 95 % CI |\n|---|---|---|---|---|---|---|\n"
        ));
        for r in &sum.improvement {
            let ci = if r.ci.0.is_finite() {
                format!("[{}, {}]", num(r.ci.0), num(r.ci.1))
            } else {
                format!("– (n ≤ {T_INTERVAL_MAX_N})")
            };
            s.push_str(&format!(
                "| {} | {} | {} | {} | {}, {} | {} | {ci} |\n",
                r.metric,
                x_text(r.x),
                r.series,
                r.baseline,
                r.n.0,
                r.n.1,
                num(r.poi)
            ));
        }
    }
    s
}

/// `[lo, hi] <kind>` of a table cell.
fn interval_text(ci: (f64, f64), kind: &str) -> String {
    format!("[{}, {}] {}", num(ci.0), num(ci.1), kind_text(kind))
}

fn x_text(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        "final".into()
    }
}

/// A table's name of an interval kind.
fn kind_text(kind: &str) -> String {
    let reps = evidence::resamples_text();
    match kind {
        "t" => "95 % t".into(),
        "bootstrap" => format!("95 % bootstrap ({reps})"),
        other => other.to_string(),
    }
}

/// Merges figure `fig` from the point files under `out`.
pub fn merge_figure(out: &Path, fig: &Figure, scale: &Scale) -> Result<MergeSummary, String> {
    let dir = figure_dir(out, &fig.id);
    let any_point = fig
        .trains
        .iter()
        .any(|t| train_point_path(out, &t.key).exists())
        || fig
            .evals
            .iter()
            .any(|e| eval_point_path(out, &e.key).exists());
    if !any_point && dir.join("table.md").exists() {
        return Err(format!(
            "fig {}: none of its {} points is in {}; the figure already in {} is kept \
             (wrong --out or size flags?)",
            fig.id,
            fig.trains.len() + fig.evals.len(),
            out.join("points").display(),
            dir.display()
        ));
    }
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut cx = Ctx {
        out,
        sum: MergeSummary {
            points: fig.trains.len() + fig.evals.len(),
            ..MergeSummary::default()
        },
        seen: BTreeSet::new(),
        fig: fig.id.clone(),
        episodes: evidence::EPISODE_FIGURES
            .contains(&fig.id.as_str())
            .then(Vec::new),
        tested: BTreeSet::new(),
    };
    match &fig.draw {
        Draw::Curves {
            metrics,
            series,
            refs,
            tests,
        } => curves(&mut cx, &dir, fig, metrics, series, (refs, tests), scale)?,
        Draw::Sweep {
            x_label,
            metrics,
            series,
        } => sweeps(&mut cx, &dir, fig, x_label, metrics, series, scale)?,
        Draw::Tradeoff { series } => tradeoff(&mut cx, &dir, fig, series, scale)?,
        Draw::Trajectories { eval } => trajectories(&mut cx, &dir, fig, eval, scale)?,
        Draw::Coverage { eval } => coverage(&mut cx, &dir, fig, eval, scale)?,
    }
    fill_normalized(&mut cx.sum.rows);
    let tested = |s: &str| cx.tested.contains(s);
    let episodes = cx.episodes.as_deref().unwrap_or(&[]);
    cx.sum.paired = evidence::paired_rows(&cx.sum.scores, &tested, episodes);
    cx.sum.improvement = evidence::improvement_rows(&cx.sum.scores, &tested);
    let p = dir.join("scores.csv");
    write_csv(&p, &scores_table(&cx.sum.scores))?;
    cx.sum.files.push(p);
    if let Some(eps) = &cx.episodes {
        let p = dir.join("episodes.csv");
        write_csv(&p, &evidence::episodes_table(&fig.id, eps))?;
        cx.sum.files.push(p);
    }
    let p = dir.join("paired.csv");
    write_csv(&p, &evidence::paired_table(&cx.sum.paired))?;
    cx.sum.files.push(p);
    let p = dir.join("improvement.csv");
    write_csv(&p, &evidence::improvement_table(&cx.sum.improvement))?;
    cx.sum.files.push(p);
    let rows: Vec<Vec<String>> = cx.sum.rows.iter().map(TableRow::fields).collect();
    let p = dir.join("table.csv");
    write_table(&p, &TABLE_COLUMNS, rows)?;
    cx.sum.files.push(p);
    let p = dir.join("table.md");
    atomic_write(&p, table_md(fig, scale, &cx.sum).as_bytes())
        .map_err(|e| format!("{}: {e}", p.display()))?;
    cx.sum.files.push(p);
    Ok(cx.sum)
}

fn svg_name(m: &Metric) -> String {
    format!("{}.svg", m.column)
}

fn figure_err(p: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", p.display())
}

/// Title of panel `k` of `panels` of `fig` (distinct when a figure has
/// several), marked when the run was quick.
fn panel_title(fig: &Figure, scale: &Scale, k: usize, panels: &[&str]) -> String {
    let mut t = fig.title.clone();
    if panels.len() > 1 {
        let letter = (b'a' + k as u8) as char;
        t.push_str(&format!(" — ({letter}) {}", panels[k]));
    }
    if scale.quick {
        t.push_str(" — quick (not trained to size)");
    }
    t
}

/// "5 seeds" or "3–5 seeds".
fn seeds_text(ns: impl Iterator<Item = usize>) -> String {
    let (lo, hi) = ns.fold((usize::MAX, 0), |(a, b), n| (a.min(n), b.max(n)));
    match (lo, hi) {
        (usize::MAX, _) => "0 seeds".into(),
        (a, b) if a == b => format!("{a} seed{}", if a == 1 { "" } else { "s" }),
        (a, b) => format!("{a}–{b} seeds"),
    }
}

/// One learning curve: the mean over `n` seeds of the trailing mean, and its
/// std over seeds, per episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Metric column.
    pub metric: String,
    /// Series label.
    pub label: String,
    /// Mean over seeds `[episodes]`.
    pub mean: Vec<f64>,
    /// Std over seeds `[episodes]`.
    pub std: Vec<f64>,
    /// Seeds.
    pub n: usize,
}

/// `(label, eval keys per seed)` of a curve figure's evaluated series.
type Evals = [(String, Vec<String>)];

/// Merges a learning-curve figure; `evals` = (heuristic references, the
/// learners' test evaluations), tabulated in that order after the curves.
fn curves(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    metrics: &[Metric],
    series: &[CurveSeries],
    evals: (&Evals, &Evals),
    scale: &Scale,
) -> Result<(), String> {
    let (refs, tests) = evals;
    let mut rows = Vec::new();
    let mut drawn = Vec::new();
    let mut marl: Vec<(String, Vec<MarlRun>)> = Vec::new();
    for m in metrics {
        for s in series {
            let seeded: Vec<(u64, Vec<f64>)> = s
                .runs
                .iter()
                .filter_map(|k| cx.curve(k, m.column))
                .collect();
            let raw: Vec<Vec<f64>> = seeded.iter().map(|c| c.1.clone()).collect();
            let smooth: Vec<Vec<f64>> = raw
                .iter()
                .map(|c| moving_average(c, scale.window))
                .collect();
            let (mu, sd) = mean_std_across(&smooth);
            for (e, (a, b)) in mu.iter().zip(&sd).enumerate() {
                rows.push(vec![
                    m.column.to_string(),
                    s.label.clone(),
                    e.to_string(),
                    fstr(*a),
                    fstr(*b),
                    smooth.len().to_string(),
                ]);
            }
            let finals: Vec<f64> = raw
                .iter()
                .map(|c| mean(&c[c.len().saturating_sub(scale.window)..]))
                .collect();
            for ((seed, _), v) in seeded.iter().zip(&finals) {
                cx.score(&s.label, f64::NAN, *seed, m.column, *v);
            }
            if fig.id == "7" && m.column == PROCESSED.column {
                marl.push((
                    s.label.clone(),
                    seeded
                        .iter()
                        .map(|(sd, c)| (*sd, c.clone(), Vec::new()))
                        .collect(),
                ));
            }
            cx.sum
                .rows
                .push(TableRow::of(m.column, &s.label, f64::NAN, &finals));
            drawn.push(Curve {
                metric: m.column.to_string(),
                label: s.label.clone(),
                mean: mu,
                std: sd,
                n: smooth.len(),
            });
        }
        let tested = tests.iter().map(|(l, k)| (format!("{l}{TEST_SUFFIX}"), k));
        for (label, keys) in refs.iter().map(|(l, k)| (l.clone(), k)).chain(tested) {
            let scores = cx.eval_scores(&label, f64::NAN, keys, m.column);
            cx.sum
                .rows
                .push(TableRow::of(m.column, &label, f64::NAN, &scores));
        }
    }
    if !marl.is_empty() {
        // The test episodes of each run: its `(test)` row's, same seed.
        let eps = cx.episodes.as_deref().unwrap_or(&[]);
        for (label, runs) in &mut marl {
            let name = format!("{label}{TEST_SUFFIX}");
            for (seed, _, test) in runs.iter_mut() {
                if let Some(e) = eps
                    .iter()
                    .find(|e| e.series == name && e.seed == *seed && e.metric == PROCESSED.column)
                {
                    *test = e.values.clone();
                }
            }
        }
        let task = format!("table2-M{}", fleet_of_defaults());
        let j = evidence::marl_eval_json(&task, PROCESSED.column, scale.window, &marl);
        let p = dir.join("marl_eval.json");
        let text = serde_json::to_string(&j).map_err(|e| e.to_string())?;
        atomic_write(&p, text.as_bytes()).map_err(|e| figure_err(&p, e))?;
        cx.sum.files.push(p);
    }
    let files = draw_curves(dir, fig, metrics, &drawn, &cx.sum.rows, scale)?;
    cx.sum.files.extend(files);
    let p = dir.join("curves.csv");
    write_table(&p, &CURVE_COLUMNS, rows)?;
    cx.sum.files.push(p);
    Ok(())
}

/// Draws a learning-curve figure: `curves` (one per learner and metric) and,
/// as flat dashed lines, the test mean of every `rows` entry of the metric
/// that is not a curve (the heuristics).
fn draw_curves(
    dir: &Path,
    fig: &Figure,
    metrics: &[Metric],
    curves: &[Curve],
    rows: &[TableRow],
    scale: &Scale,
) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    let labels: Vec<&str> = metrics.iter().map(|m| m.label).collect();
    for (k, m) in metrics.iter().enumerate() {
        let mine: Vec<&Curve> = curves
            .iter()
            .filter(|c| c.metric == m.column && !c.mean.is_empty())
            .collect();
        let mut chart = Chart::new(
            panel_title(fig, scale, k, &labels),
            "training episode",
            m.label,
        )
        .with_bounds(m.bounds.0, m.bounds.1);
        let max_ep = mine.iter().map(|c| c.mean.len()).max().unwrap_or(0);
        for c in &mine {
            let x: Vec<f64> = (0..c.mean.len()).map(|i| i as f64).collect();
            chart = chart.with_series(Series::new(&c.label, x, c.mean.clone()).with_spread(&c.std));
        }
        let mut refs = Vec::new();
        for r in rows.iter().filter(|r| r.metric == m.column) {
            let curve = mine.iter().any(|c| c.label == r.series);
            if curve || r.series.ends_with(TEST_SUFFIX) || !r.mean.is_finite() || max_ep == 0 {
                continue;
            }
            let x = vec![0.0, (max_ep - 1) as f64];
            chart = chart.with_series(Series::new(
                format!("{} (test mean)", r.series),
                x,
                vec![r.mean; 2],
            ));
            refs.push(r.n);
        }
        chart = chart
            .with_caption(format!(
                "lines: mean over seeds of the {}-episode trailing mean",
                scale.window
            ))
            .with_caption(format!(
                "band: ± 1 sd over {} (clipped to the axis range)",
                seeds_text(mine.iter().map(|c| c.n))
            ));
        if !refs.is_empty() {
            chart = chart.with_caption(format!(
                "dashed: heuristics' mean over {} × {} test episodes (no smoothing)",
                seeds_text(refs.into_iter()),
                scale.eval_episodes
            ));
        }
        let p = dir.join(svg_name(m));
        line_chart(&p, &chart).map_err(|e| figure_err(&p, e))?;
        files.push(p);
    }
    Ok(files)
}

/// M of the default config (the task name of Fig. 7's marl-eval JSON).
fn fleet_of_defaults() -> usize {
    crate::algo::config::RunConfig::resolve(None, None).map_or(0, |c| c.env.num_uavs)
}

fn fstr(v: f64) -> String {
    let mut s = String::new();
    format_f64(v, &mut s);
    s
}

fn sweeps(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    x_label: &str,
    metrics: &[Metric],
    series: &[SweepSeries],
    scale: &Scale,
) -> Result<(), String> {
    for m in metrics {
        for s in series {
            for (x, keys) in &s.points {
                let scores = cx.eval_scores(&s.label, *x, keys, m.column);
                cx.sum
                    .rows
                    .push(TableRow::of(m.column, &s.label, *x, &scores));
            }
        }
    }
    let files = draw_sweeps(dir, fig, x_label, metrics, &cx.sum.rows, scale)?;
    cx.sum.files.extend(files);
    Ok(())
}

/// Series of `rows` of `metric`, in order of first appearance.
fn series_of<'a>(rows: &'a [TableRow], metric: &str) -> Vec<(&'a str, Vec<&'a TableRow>)> {
    let mut out: Vec<(&str, Vec<&TableRow>)> = Vec::new();
    for r in rows.iter().filter(|r| r.metric == metric) {
        match out.iter_mut().find(|(l, _)| *l == r.series) {
            Some((_, v)) => v.push(r),
            None => out.push((&r.series, vec![r])),
        }
    }
    out
}

/// Draws a sweep figure from its table rows: mean over seeds at every x,
/// marked, ± 1 sd shaded. Fig. 15 also gets the energy per UAV (total / M),
/// where the lines that coincide in total energy come apart.
fn draw_sweeps(
    dir: &Path,
    fig: &Figure,
    x_label: &str,
    metrics: &[Metric],
    rows: &[TableRow],
    scale: &Scale,
) -> Result<Vec<PathBuf>, String> {
    let per_uav = fig.id == "15";
    let mut panels: Vec<&str> = metrics.iter().map(|m| m.label).collect();
    if per_uav {
        panels.push("per UAV");
    }
    let mut files = Vec::new();
    for (k, (m, divide)) in metrics
        .iter()
        .map(|m| (m, false))
        .chain(per_uav.then(|| (&metrics[0], true)))
        .enumerate()
    {
        let y_label = if divide {
            "total energy per UAV per episode (J)"
        } else {
            m.label
        };
        let mut chart = Chart::new(panel_title(fig, scale, k, &panels), x_label, y_label)
            .with_bounds(m.bounds.0, m.bounds.1);
        let mut ns = Vec::new();
        for (label, pts) in series_of(rows, m.column) {
            let d = |r: &TableRow| if divide { r.x } else { 1.0 };
            let xs = pts.iter().map(|r| r.x).collect();
            let mu = pts.iter().map(|r| r.mean / d(r)).collect();
            let sd: Vec<f64> = pts
                .iter()
                .map(|r| if r.std.is_finite() { r.std / d(r) } else { 0.0 })
                .collect();
            ns.extend(pts.iter().map(|r| r.n));
            chart = chart.with_series(Series::new(label, xs, mu).with_spread(&sd).with_markers());
        }
        chart = chart
            .with_caption(format!(
                "markers: mean over {} of the mean over {} test episodes; no smoothing",
                seeds_text(ns.into_iter()),
                scale.eval_episodes
            ))
            .with_caption("band: ± 1 sd over seeds (clipped to the axis range)");
        if per_uav {
            // Most heuristics fly the whole episode: their energies coincide.
            chart.dodge = 0.1;
            chart = chart.with_caption(
                "series drawn 0.1 apart on x (centred on each M) so that coinciding points show",
            );
        }
        let name = if divide {
            "energy_per_uav.svg".to_string()
        } else {
            svg_name(m)
        };
        let p = dir.join(name);
        line_chart(&p, &chart).map_err(|e| figure_err(&p, e))?;
        files.push(p);
    }
    Ok(files)
}

fn tradeoff(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    series: &[SweepSeries],
    scale: &Scale,
) -> Result<(), String> {
    for s in series {
        for (x, keys) in &s.points {
            let p = cx.eval_scores(&s.label, *x, keys, "processed_pct");
            let e = cx.eval_scores(&s.label, *x, keys, "energy_per_task_j");
            cx.sum
                .rows
                .push(TableRow::of("processed_pct", &s.label, *x, &p));
            cx.sum
                .rows
                .push(TableRow::of("energy_per_task_j", &s.label, *x, &e));
        }
    }
    let files = draw_tradeoff(dir, fig, &cx.sum.rows, scale)?;
    cx.sum.files.extend(files);
    Ok(())
}

/// Draws the trade-off from its table rows: (a) per series the (processed %,
/// energy per task) means over seeds, joined in w1 order; then one zoomed
/// panel per learner (a series with several w1) with each point labelled
/// with its w1. Returns the files written.
fn draw_tradeoff(
    dir: &Path,
    fig: &Figure,
    rows: &[TableRow],
    scale: &Scale,
) -> Result<Vec<PathBuf>, String> {
    let energy = series_of(rows, "energy_per_task_j");
    let mut sets = Vec::new();
    for (label, proc) in series_of(rows, "processed_pct") {
        let Some((_, en)) = energy.iter().find(|(l, _)| *l == label) else {
            continue;
        };
        let (mut pts, mut w1, mut ns) = (Vec::new(), Vec::new(), Vec::new());
        for (rp, re) in proc.iter().zip(en) {
            if rp.mean.is_finite() && re.mean.is_finite() {
                pts.push([rp.mean, re.mean]);
                w1.push(rp.x);
                ns.push(rp.n);
            }
        }
        sets.push((label, pts, w1, ns));
    }
    let learners: Vec<&str> = sets.iter().filter(|s| s.1.len() > 1).map(|s| s.0).collect();
    let mut panels = vec!["all players"];
    panels.extend(learners.iter().copied());
    let chart = |k: usize, only: Option<&str>| {
        let mut c = ScatterChart::new(
            panel_title(fig, scale, k, &panels),
            PROCESSED.label,
            "energy per processed task (J)",
        );
        c.equal_aspect = false;
        let mut ns = Vec::new();
        for (label, pts, w1, n) in sets.iter().filter(|s| only.is_none_or(|o| o == s.0)) {
            ns.extend(n.iter().copied());
            if pts.len() > 1 {
                c.lines.push(Polyline {
                    name: String::new(),
                    points: pts.clone(),
                    colour: lookup(label).map(|s| s.colour),
                });
            }
            let labels = match only {
                Some(_) => w1.iter().map(|w| format!("w1={w}")).collect(),
                None => Vec::new(),
            };
            c.points.push(PointSet {
                name: label.to_string(),
                points: pts.clone(),
                radius: None,
                colour: None,
                labels,
            });
        }
        c.caption = vec![
            format!(
                "points: mean over {} of the mean over {} test episodes; no band",
                seeds_text(ns.into_iter()),
                scale.eval_episodes
            ),
            match only {
                None => "learners joined in w1 order (w2 = 1 − w1; labels in the zoomed panels); \
                         heuristics ignore the weights: one point each"
                    .into(),
                Some(_) => {
                    "each point labelled with its w1 (w2 = 1 − w1), joined in w1 order".into()
                }
            },
        ];
        c
    };
    let mut files = Vec::new();
    let p = dir.join("tradeoff.svg");
    scatter_chart(&p, &chart(0, None)).map_err(|e| figure_err(&p, e))?;
    files.push(p);
    for (k, l) in learners.iter().enumerate() {
        let p = dir.join(format!("tradeoff_{}.svg", l.to_lowercase()));
        scatter_chart(&p, &chart(k + 1, Some(l))).map_err(|e| figure_err(&p, e))?;
        files.push(p);
    }
    Ok(files)
}

/// Series of Fig. 9–10's one traced episode.
const TRACE_SERIES: &str = "GAT-EPS-PPO (1 test episode)";

fn trace_of(cx: &mut Ctx<'_>, key: &str) -> Option<EvalPoint> {
    cx.eval(key).filter(|p| p.trace.is_some())
}

/// What Fig. 9 draws: paths `[id][slot][x, y]` of UAVs and users.
pub struct Paths {
    /// UAV paths.
    pub uavs: Vec<Vec<[f64; 2]>>,
    /// User paths.
    pub users: Vec<Vec<[f64; 2]>>,
    /// Side L of the area, m.
    pub area_m: f64,
    /// R_cov, m.
    pub r_cov_m: f64,
}

fn trajectories(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    key: &str,
    scale: &Scale,
) -> Result<(), String> {
    let Some(p) = trace_of(cx, key) else {
        return Ok(());
    };
    let tr = p.trace.as_ref().expect("filtered");
    for (k, r) in p.mean.iter() {
        if let Some(v) = r {
            cx.score(TRACE_SERIES, f64::NAN, test_seed(&p), k, *v);
        }
        cx.sum.rows.push(TableRow::of(
            k,
            TRACE_SERIES,
            f64::NAN,
            &r.iter().copied().collect::<Vec<_>>(),
        ));
    }
    let mut rows = Vec::new();
    for (kind, paths) in [("uav", &tr.uavs), ("user", &tr.users)] {
        for (id, path) in paths.iter().enumerate() {
            for (t, q) in path.iter().enumerate() {
                rows.push(vec![
                    kind.to_string(),
                    id.to_string(),
                    t.to_string(),
                    fstr(q[0]),
                    fstr(q[1]),
                ]);
            }
        }
    }
    let pcsv = dir.join("trajectories.csv");
    write_table(&pcsv, &["kind", "id", "slot", "x_m", "y_m"], rows)?;
    cx.sum.files.push(pcsv);
    let paths = Paths {
        uavs: tr.uavs.clone(),
        users: tr.users.clone(),
        area_m: tr.area_m,
        r_cov_m: tr.r_cov_m,
    };
    let files = draw_trajectories(dir, fig, &paths, scale)?;
    cx.sum.files.extend(files);
    Ok(())
}

/// Colours of Fig. 9–10's UAVs and users.
const UAV_COLOUR: &str = "#1f77b4";
const USER_COLOUR: &str = "#ff7f0e";

/// Draws Fig. 9: (a) start positions, (b) trajectories and end positions.
fn draw_trajectories(
    dir: &Path,
    fig: &Figure,
    tr: &Paths,
    scale: &Scale,
) -> Result<Vec<PathBuf>, String> {
    let range = Some((0.0, tr.area_m));
    let pick = |paths: &Vec<Vec<[f64; 2]>>, last: bool| {
        paths
            .iter()
            .filter_map(|p| if last { p.last() } else { p.first() }.copied())
            .collect::<Vec<_>>()
    };
    let panels = ["start", "trajectories"];
    let set = |name: &str, points, radius, colour: &str| PointSet {
        name: name.into(),
        points,
        radius,
        colour: Some(colour.into()),
        labels: Vec::new(),
    };
    let caption = vec![format!(
        "one test episode ({} slots) of the first seed's model; dashed circles: R_cov = {} m",
        tr.uavs.first().map_or(0, |p| p.len().saturating_sub(1)),
        tr.r_cov_m
    )];
    let mut a = ScatterChart::new(panel_title(fig, scale, 0, &panels), "x (m)", "y (m)");
    a.x_range = range;
    a.y_range = range;
    a.caption = caption.clone();
    a.points
        .push(set("users", pick(&tr.users, false), None, USER_COLOUR));
    a.points.push(set(
        "UAVs (R_cov circles)",
        pick(&tr.uavs, false),
        Some(tr.r_cov_m),
        UAV_COLOUR,
    ));
    let pa = dir.join("start.svg");
    scatter_chart(&pa, &a).map_err(|e| figure_err(&pa, e))?;
    let mut b = ScatterChart::new(panel_title(fig, scale, 1, &panels), "x (m)", "y (m)");
    b.x_range = range;
    b.y_range = range;
    b.caption = caption;
    for (m, path) in tr.uavs.iter().enumerate() {
        b.lines.push(Polyline {
            name: if m == 0 {
                "UAV paths".into()
            } else {
                String::new()
            },
            points: path.clone(),
            colour: Some(UAV_COLOUR.into()),
        });
    }
    b.points.push(set(
        "users at the end",
        pick(&tr.users, true),
        None,
        USER_COLOUR,
    ));
    b.points.push(set(
        "UAVs at the end",
        pick(&tr.uavs, true),
        Some(tr.r_cov_m),
        UAV_COLOUR,
    ));
    let pb = dir.join("trajectories.svg");
    scatter_chart(&pb, &b).map_err(|e| figure_err(&pb, e))?;
    Ok(vec![pa, pb])
}

fn coverage(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    key: &str,
    scale: &Scale,
) -> Result<(), String> {
    let Some(p) = trace_of(cx, key) else {
        return Ok(());
    };
    let tr = p.trace.as_ref().expect("filtered");
    let rows_n = tr.coverage.len();
    let cols_n = tr.coverage.first().map_or(0, Vec::len);
    let mut values = Array2::<f64>::zeros((rows_n, cols_n));
    let mut rows = Vec::new();
    let mut all = Vec::new();
    for (iy, r) in tr.coverage.iter().enumerate() {
        for (ix, &v) in r.iter().enumerate() {
            values[[iy, ix]] = v;
            all.push((v > 0.0) as u8 as f64 * 100.0);
            rows.push(vec![
                ix.to_string(),
                iy.to_string(),
                fstr((ix as f64 + 0.5) * tr.cell_m),
                fstr((iy as f64 + 0.5) * tr.cell_m),
                fstr(v),
            ]);
        }
    }
    let area = "area_ever_covered_pct";
    cx.score(TRACE_SERIES, f64::NAN, test_seed(&p), area, mean(&all));
    cx.sum
        .rows
        .push(TableRow::of(area, TRACE_SERIES, f64::NAN, &[mean(&all)]));
    let pcsv = dir.join("coverage.csv");
    write_table(&pcsv, &["ix", "iy", "x_m", "y_m", "covered_frac"], rows)?;
    let psvg = draw_coverage(dir, fig, values, tr.area_m, scale)?;
    cx.sum.files.push(pcsv);
    cx.sum.files.push(psvg);
    Ok(())
}

/// Draws Fig. 10: the fraction of slots each cell was covered, `values`
/// `[y cells, x cells]` over the `area_m` square.
fn draw_coverage(
    dir: &Path,
    fig: &Figure,
    values: Array2<f64>,
    area_m: f64,
    scale: &Scale,
) -> Result<PathBuf, String> {
    let mut h = HeatMap::new(
        panel_title(fig, scale, 0, &[]),
        values,
        (0.0, area_m),
        (0.0, area_m),
    );
    h.x_label = "x (m)".into();
    h.y_label = "y (m)".into();
    h.value_label = "fraction of slots covered".into();
    h.value_range = Some((0.0, 1.0));
    h.caption = vec!["one test episode of the first seed's model; no smoothing".into()];
    let psvg = dir.join("coverage.svg");
    heat_map(&psvg, &h).map_err(|e| figure_err(&psvg, e))?;
    Ok(psvg)
}

/// Redraws figure `fig` in `out/fig<id>/` from the CSVs a merge wrote there
/// (`table.csv`, and `curves.csv`, `trajectories.csv` or `coverage.csv`):
/// the SVGs and PNGs are rewritten, the CSVs and `table.md` are only read, and
/// no point file is needed. Fig. 9's R_cov is the default config's, as in
/// the run it drew. Returns the files written.
pub fn redraw_figure(out: &Path, fig: &Figure, scale: &Scale) -> Result<Vec<PathBuf>, String> {
    let dir = figure_dir(out, &fig.id);
    let read = |name: &str| {
        let p = dir.join(name);
        CsvTable::read(&p).map_err(|e| figure_err(&p, e))
    };
    let rows = table_rows(&read("table.csv")?)?;
    match &fig.draw {
        Draw::Curves { metrics, .. } => {
            let curves = curves_of(&read("curves.csv")?)?;
            draw_curves(&dir, fig, metrics, &curves, &rows, scale)
        }
        Draw::Sweep {
            x_label, metrics, ..
        } => draw_sweeps(&dir, fig, x_label, metrics, &rows, scale),
        Draw::Tradeoff { .. } => draw_tradeoff(&dir, fig, &rows, scale),
        Draw::Trajectories { .. } => {
            let t = read("trajectories.csv")?;
            let cfg = crate::algo::config::RunConfig::resolve(None, None)
                .map_err(|e| format!("default config: {e}"))?;
            let mut paths = Paths {
                uavs: Vec::new(),
                users: Vec::new(),
                area_m: cfg.env.area_m,
                r_cov_m: cfg.env.r_cov_m,
            };
            let (x, y) = (t.column_f64("x_m"), t.column_f64("y_m"));
            let (x, y) = (x.map_err(|e| e.to_string())?, y.map_err(|e| e.to_string())?);
            let (kind, id) = (col(&t, "kind")?, col(&t, "id")?);
            for (i, r) in t.rows.iter().enumerate() {
                let list = if r[kind] == "uav" {
                    &mut paths.uavs
                } else {
                    &mut paths.users
                };
                let id: usize = r[id]
                    .parse()
                    .map_err(|_| format!("trajectories.csv row {i}: id"))?;
                if list.len() <= id {
                    list.resize(id + 1, Vec::new());
                }
                list[id].push([x[i], y[i]]);
            }
            draw_trajectories(&dir, fig, &paths, scale)
        }
        Draw::Coverage { .. } => {
            let t = read("coverage.csv")?;
            let f = |c: &str| t.column_f64(c).map_err(|e| e.to_string());
            let (ix, iy, xm, v) = (f("ix")?, f("iy")?, f("x_m")?, f("covered_frac")?);
            let cols = ix.iter().fold(0.0f64, |a, &b| a.max(b + 1.0)) as usize;
            let rows_n = iy.iter().fold(0.0f64, |a, &b| a.max(b + 1.0)) as usize;
            let mut values = Array2::<f64>::from_elem((rows_n, cols), f64::NAN);
            for i in 0..v.len() {
                values[[iy[i] as usize, ix[i] as usize]] = v[i];
            }
            // Cell centres are at (ix + 0.5) · cell.
            let cell = xm.first().map_or(0.0, |x0| 2.0 * x0);
            Ok(vec![draw_coverage(
                &dir,
                fig,
                values,
                cell * cols as f64,
                scale,
            )?])
        }
    }
}

fn col(t: &CsvTable, name: &str) -> Result<usize, String> {
    t.column_index(name)
        .ok_or_else(|| format!("no column `{name}`"))
}

/// Kind of the intervals of a `table.csv` written before the kinds were recorded.
pub const OLDER_KIND: &str = "bootstrap (2 000, older table)";

/// The rows of a `table.csv` ([`TABLE_COLUMNS`]; a table written before
/// `mean_ci_kind`, `iqm_ci_kind` and `normalized` existed gets [`OLDER_KIND`]
/// and NaN, so committed figures still redraw).
pub fn table_rows(t: &CsvTable) -> Result<Vec<TableRow>, String> {
    let added = ["mean_ci_kind", "iqm_ci_kind", "normalized"];
    let idx: Vec<Option<usize>> = TABLE_COLUMNS
        .iter()
        .map(|c| match t.column_index(c) {
            None if added.contains(c) => Ok(None),
            _ => col(t, c).map(Some),
        })
        .collect::<Result<_, _>>()?;
    let text = |r: &[String], k: usize| idx[k].map_or(OLDER_KIND.to_string(), |i| r[i].clone());
    let num = |r: &[String], k: usize| -> Result<f64, String> {
        let Some(i) = idx[k] else {
            return Ok(f64::NAN);
        };
        r[i].parse::<f64>()
            .map_err(|_| format!("table.csv: `{}` is not a number", r[i]))
    };
    t.rows
        .iter()
        .map(|r| {
            Ok(TableRow {
                metric: text(r, 0),
                series: text(r, 1),
                x: num(r, 2)?,
                n: num(r, 3)? as usize,
                mean: num(r, 4)?,
                std: num(r, 5)?,
                iqm: num(r, 6)?,
                mean_ci: (num(r, 7)?, num(r, 8)?),
                mean_ci_kind: text(r, 9),
                iqm_ci: (num(r, 10)?, num(r, 11)?),
                iqm_ci_kind: text(r, 12),
                normalized: num(r, 13)?,
            })
        })
        .collect()
}

/// The curves of a `curves.csv` ([`CURVE_COLUMNS`]), in order of first appearance.
pub fn curves_of(t: &CsvTable) -> Result<Vec<Curve>, String> {
    let idx: Vec<usize> = CURVE_COLUMNS
        .iter()
        .map(|c| col(t, c))
        .collect::<Result<_, _>>()?;
    let mut out: Vec<Curve> = Vec::new();
    for r in &t.rows {
        let num = |k: usize| {
            r[idx[k]]
                .parse::<f64>()
                .map_err(|_| format!("curves.csv: `{}` is not a number", r[idx[k]]))
        };
        let (metric, label) = (&r[idx[0]], &r[idx[1]]);
        let pos = match out
            .iter()
            .position(|c| &c.metric == metric && &c.label == label)
        {
            Some(p) => p,
            None => {
                out.push(Curve {
                    metric: metric.clone(),
                    label: label.clone(),
                    mean: Vec::new(),
                    std: Vec::new(),
                    n: num(5)? as usize,
                });
                out.len() - 1
            }
        };
        out[pos].mean.push(num(3)?);
        out[pos].std.push(num(4)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_row_statistics() {
        let r = TableRow::of(
            "processed_pct",
            "x",
            1.0,
            &[1.0, 2.0, 3.0, 4.0, 100.0, f64::NAN],
        );
        assert_eq!(r.n, 5, "NaN dropped");
        assert!((r.mean - 22.0).abs() < 1e-12);
        // IQM of 5 drops one from each end: mean(2, 3, 4).
        assert!((r.iqm - 3.0).abs() < 1e-12);
        assert!(r.mean_ci.0 <= r.mean && r.mean <= r.mean_ci.1);
        // n = 5: Student's t for the mean, the range for the IQM.
        let t = crate::report::stats::t_interval(&[1.0, 2.0, 3.0, 4.0, 100.0], 0.95);
        assert_eq!((r.mean_ci, r.mean_ci_kind.as_str()), ((t.lo, t.hi), "t"));
        assert_eq!((r.iqm_ci, r.iqm_ci_kind.as_str()), ((1.0, 100.0), RANGE));
        // n = 6: bootstraps of 50 000 resamples for both.
        let six = TableRow::of("m", "s", 0.0, &[1.0, 2.0, 3.0, 4.0, 5.0, 9.0]);
        assert_eq!(
            (six.mean_ci_kind.as_str(), six.iqm_ci_kind.as_str()),
            ("bootstrap", "bootstrap")
        );
        assert!(six.iqm_ci.0 <= six.iqm && six.iqm <= six.iqm_ci.1 && six.iqm_ci.1 < 9.0);
        // Deterministic (the bootstrap has seed 0); `normalized` is NaN, so compare fields.
        assert_eq!(
            r.fields(),
            TableRow::of("processed_pct", "x", 1.0, &[1.0, 2.0, 3.0, 4.0, 100.0]).fields()
        );
        let again = TableRow::of("m", "s", 0.0, &[1.0, 2.0, 3.0, 4.0, 5.0, 9.0]);
        assert_eq!(six.fields(), again.fields());
        let e = TableRow::of("m", "s", 0.0, &[]);
        assert_eq!(e.n, 0);
        assert!(e.mean.is_nan());
        assert_eq!(e.fields().len(), TABLE_COLUMNS.len());
    }
}
