//! Aggregates a figure's point files into `out/fig<id>/`: `table.csv` and
//! `table.md` (mean, std, IQM and 95 % stratified-bootstrap CIs over seeds),
//! the figure's data CSV and its SVG(s). Missing points are counted and left
//! out (a partial figure says so in `table.md`).
//!
//! Per-seed score: a learning curve's mean over its last `window` episodes; an
//! evaluation's mean over its test episodes. Curves are drawn as the mean over
//! seeds of the trailing `window`-episode mean, ± the std over seeds shaded.

use super::exec::{
    eval_point_path, read_json, train_curve, train_point_path, EvalPoint, TrainPoint,
};
use super::plan::{CurveSeries, Draw, Figure, Metric, SweepSeries, PROCESSED, TEST_SUFFIX};
use super::{PlayerSpec, Scale};
use crate::report::csv::{format_f64, CsvTable};
use crate::report::files::atomic_write;
use crate::report::stats::{
    iqm, iqm_in_place, mean, mean_std_across, moving_average, std, stratified_bootstrap_ci,
};
use crate::report::style::lookup;
use crate::report::svg::{
    heat_map, line_chart, scatter_chart, Chart, HeatMap, PointSet, Polyline, ScatterChart, Series,
};
use ndarray::Array2;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Columns of every figure's `table.csv`.
pub const TABLE_COLUMNS: [&str; 11] = [
    "metric",
    "series",
    "x",
    "n_seeds",
    "mean",
    "std",
    "iqm",
    "mean_ci_lo",
    "mean_ci_hi",
    "iqm_ci_lo",
    "iqm_ci_hi",
];

/// Columns of a learning-curve figure's `curves.csv`.
pub const CURVE_COLUMNS: [&str; 6] = ["metric", "series", "episode", "mean", "std", "n_seeds"];

/// Bootstrap replicates of the CIs.
pub const BOOTSTRAP_REPS: usize = 2000;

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
    /// 95 % stratified-bootstrap CIs of the mean and of the IQM.
    pub mean_ci: (f64, f64),
    pub iqm_ci: (f64, f64),
}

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
                iqm_ci: (nan, nan),
            };
        }
        let strata = [v.clone()];
        let m = stratified_bootstrap_ci(&strata, |b| mean(b), BOOTSTRAP_REPS, 0.95, 0);
        let q = stratified_bootstrap_ci(&strata, iqm_in_place, BOOTSTRAP_REPS, 0.95, 0);
        TableRow {
            metric: metric.into(),
            series: series.into(),
            x,
            n: v.len(),
            mean: mean(&v),
            std: std(&v),
            iqm: iqm(&v),
            mean_ci: (m.lo, m.hi),
            iqm_ci: (q.lo, q.hi),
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
            f(self.iqm_ci.0),
            f(self.iqm_ci.1),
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

    fn eval_score(&mut self, key: &str, column: &str) -> Option<f64> {
        self.eval(key)
            .and_then(|p| p.mean.get(column).copied().flatten())
    }

    fn curve(&mut self, key: &str, column: &str) -> Option<Vec<f64>> {
        let p = read_json::<TrainPoint>(&train_point_path(self.out, key)).ok();
        let c = p
            .as_ref()
            .and_then(|_| train_curve(self.out, key, column).ok());
        self.count(key, c.as_ref().and(p.map(|p| p.wall_s)));
        c
    }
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
    s.push_str("| metric | series | x | n | mean ± std | IQM | 95 % CI (mean) | 95 % CI (IQM) |\n|---|---|---|---|---|---|---|---|\n");
    for r in &sum.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} ± {} | {} | [{}, {}] | [{}, {}] |\n",
            r.metric,
            r.series,
            if r.x.is_finite() {
                format!("{}", r.x)
            } else {
                "final".into()
            },
            r.n,
            num(r.mean),
            num(r.std),
            num(r.iqm),
            num(r.mean_ci.0),
            num(r.mean_ci.1),
            num(r.iqm_ci.0),
            num(r.iqm_ci.1)
        ));
    }
    s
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
    for m in metrics {
        for s in series {
            let raw: Vec<Vec<f64>> = s
                .runs
                .iter()
                .filter_map(|k| cx.curve(k, m.column))
                .collect();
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
            let scores: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, m.column))
                .collect();
            cx.sum
                .rows
                .push(TableRow::of(m.column, &label, f64::NAN, &scores));
        }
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
                let scores: Vec<f64> = keys
                    .iter()
                    .filter_map(|k| cx.eval_score(k, m.column))
                    .collect();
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
            let p: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, "processed_pct"))
                .collect();
            let e: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, "energy_per_task_j"))
                .collect();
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
        cx.sum.rows.push(TableRow::of(
            k,
            "GAT-EPS-PPO (1 test episode)",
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
        "one test episode ({} slots) of the seed-0 model; dashed circles: R_cov = {} m",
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
    cx.sum.rows.push(TableRow::of(
        "area_ever_covered_pct",
        "GAT-EPS-PPO (1 test episode)",
        f64::NAN,
        &[mean(&all)],
    ));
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
    h.caption = vec!["one test episode of the seed-0 model; no smoothing".into()];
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

/// The rows of a `table.csv` ([`TABLE_COLUMNS`]).
pub fn table_rows(t: &CsvTable) -> Result<Vec<TableRow>, String> {
    let idx: Vec<usize> = TABLE_COLUMNS
        .iter()
        .map(|c| col(t, c))
        .collect::<Result<_, _>>()?;
    let num = |r: &[String], k: usize| -> Result<f64, String> {
        r[idx[k]]
            .parse::<f64>()
            .map_err(|_| format!("table.csv: `{}` is not a number", r[idx[k]]))
    };
    t.rows
        .iter()
        .map(|r| {
            Ok(TableRow {
                metric: r[idx[0]].clone(),
                series: r[idx[1]].clone(),
                x: num(r, 2)?,
                n: num(r, 3)? as usize,
                mean: num(r, 4)?,
                std: num(r, 5)?,
                iqm: num(r, 6)?,
                mean_ci: (num(r, 7)?, num(r, 8)?),
                iqm_ci: (num(r, 9)?, num(r, 10)?),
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
        assert!(r.iqm_ci.0 <= r.iqm && r.iqm <= r.iqm_ci.1);
        // The bootstrap is deterministic (seed 0).
        assert_eq!(
            r,
            TableRow::of("processed_pct", "x", 1.0, &[1.0, 2.0, 3.0, 4.0, 100.0])
        );
        let e = TableRow::of("m", "s", 0.0, &[]);
        assert_eq!(e.n, 0);
        assert!(e.mean.is_nan());
        assert_eq!(e.fields().len(), TABLE_COLUMNS.len());
    }
}
