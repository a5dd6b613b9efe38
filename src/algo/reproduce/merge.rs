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
use super::plan::{CurveSeries, Draw, Figure, Metric, SweepSeries, PROCESSED};
use super::{PlayerSpec, Scale};
use crate::report::csv::{format_f64, CsvTable};
use crate::report::files::atomic_write;
use crate::report::stats::{
    iqm, iqm_in_place, mean, mean_std_across, moving_average, std, stratified_bootstrap_ci,
};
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
        } => curves(&mut cx, &dir, fig, metrics, series, refs, scale)?,
        Draw::Sweep {
            x_label,
            metrics,
            series,
        } => sweeps(&mut cx, &dir, fig, x_label, metrics, series)?,
        Draw::Tradeoff { series } => tradeoff(&mut cx, &dir, fig, series)?,
        Draw::Trajectories { eval } => trajectories(&mut cx, &dir, fig, eval)?,
        Draw::Coverage { eval } => coverage(&mut cx, &dir, fig, eval)?,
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

fn curves(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    metrics: &[Metric],
    series: &[CurveSeries],
    refs: &[(String, Vec<String>)],
    scale: &Scale,
) -> Result<(), String> {
    let mut rows = Vec::new();
    for m in metrics {
        let mut chart = Chart::new(fig.title.clone(), "training episode", m.label);
        let mut max_ep = 0usize;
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
            max_ep = max_ep.max(mu.len());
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
            if !mu.is_empty() {
                let x: Vec<f64> = (0..mu.len()).map(|i| i as f64).collect();
                chart = chart.with_series(Series::new(s.label.clone(), x, mu).with_spread(&sd));
            }
        }
        for (label, keys) in refs {
            let scores: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, m.column))
                .collect();
            let r = TableRow::of(m.column, label, f64::NAN, &scores);
            if r.mean.is_finite() && max_ep > 0 {
                let x = vec![0.0, (max_ep - 1) as f64];
                chart = chart.with_series(Series::new(
                    format!("{label} (test mean)"),
                    x,
                    vec![r.mean; 2],
                ));
            }
            cx.sum.rows.push(r);
        }
        let p = dir.join(svg_name(m));
        line_chart(&p, &chart).map_err(|e| format!("{}: {e}", p.display()))?;
        cx.sum.files.push(p);
    }
    let p = dir.join("curves.csv");
    write_table(&p, &CURVE_COLUMNS, rows)?;
    cx.sum.files.push(p);
    Ok(())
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
) -> Result<(), String> {
    for m in metrics {
        let mut chart = Chart::new(fig.title.clone(), x_label, m.label);
        for s in series {
            let (mut xs, mut mu, mut sd) = (Vec::new(), Vec::new(), Vec::new());
            for (x, keys) in &s.points {
                let scores: Vec<f64> = keys
                    .iter()
                    .filter_map(|k| cx.eval_score(k, m.column))
                    .collect();
                let r = TableRow::of(m.column, &s.label, *x, &scores);
                xs.push(*x);
                mu.push(r.mean);
                sd.push(if r.std.is_finite() { r.std } else { 0.0 });
                cx.sum.rows.push(r);
            }
            chart = chart.with_series(Series::new(s.label.clone(), xs, mu).with_spread(&sd));
        }
        let p = dir.join(svg_name(m));
        line_chart(&p, &chart).map_err(|e| format!("{}: {e}", p.display()))?;
        cx.sum.files.push(p);
    }
    Ok(())
}

fn tradeoff(
    cx: &mut Ctx<'_>,
    dir: &Path,
    fig: &Figure,
    series: &[SweepSeries],
) -> Result<(), String> {
    let mut chart = ScatterChart::new(
        fig.title.clone(),
        PROCESSED.label,
        "energy per processed task (J)",
    );
    chart.equal_aspect = false;
    for (i, s) in series.iter().enumerate() {
        let mut pts = Vec::new();
        for (x, keys) in &s.points {
            let p: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, "processed_pct"))
                .collect();
            let e: Vec<f64> = keys
                .iter()
                .filter_map(|k| cx.eval_score(k, "energy_per_task_j"))
                .collect();
            let rp = TableRow::of("processed_pct", &s.label, *x, &p);
            let re = TableRow::of("energy_per_task_j", &s.label, *x, &e);
            if rp.mean.is_finite() && re.mean.is_finite() {
                pts.push([rp.mean, re.mean]);
            }
            cx.sum.rows.push(rp);
            cx.sum.rows.push(re);
        }
        if pts.len() > 1 {
            chart.lines.push(Polyline {
                name: String::new(),
                points: pts.clone(),
                colour: Some(i),
            });
        }
        chart.points.push(PointSet {
            name: s.label.clone(),
            points: pts,
            radius: None,
            colour: Some(i),
        });
    }
    let p = dir.join("tradeoff.svg");
    scatter_chart(&p, &chart).map_err(|e| format!("{}: {e}", p.display()))?;
    cx.sum.files.push(p);
    Ok(())
}

fn trace_of(cx: &mut Ctx<'_>, key: &str) -> Option<EvalPoint> {
    cx.eval(key).filter(|p| p.trace.is_some())
}

fn trajectories(cx: &mut Ctx<'_>, dir: &Path, fig: &Figure, key: &str) -> Result<(), String> {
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
    let range = Some((0.0, tr.area_m));
    let starts = |paths: &Vec<Vec<[f64; 2]>>| {
        paths
            .iter()
            .filter_map(|p| p.first().copied())
            .collect::<Vec<_>>()
    };
    let mut a = ScatterChart::new(format!("{}: (a) start", fig.title), "x (m)", "y (m)");
    a.x_range = range;
    a.y_range = range;
    a.points.push(PointSet {
        name: "users".into(),
        points: starts(&tr.users),
        radius: None,
        colour: Some(1),
    });
    a.points.push(PointSet {
        name: "UAVs (R_cov circles)".into(),
        points: starts(&tr.uavs),
        radius: Some(tr.r_cov_m),
        colour: Some(0),
    });
    let pa = dir.join("start.svg");
    scatter_chart(&pa, &a).map_err(|e| format!("{}: {e}", pa.display()))?;
    let mut b = ScatterChart::new(format!("{}: (b) trajectories", fig.title), "x (m)", "y (m)");
    b.x_range = range;
    b.y_range = range;
    for (m, path) in tr.uavs.iter().enumerate() {
        b.lines.push(Polyline {
            name: if m == 0 {
                "UAV paths".into()
            } else {
                String::new()
            },
            points: path.clone(),
            colour: Some(0),
        });
    }
    let ends = |paths: &Vec<Vec<[f64; 2]>>| {
        paths
            .iter()
            .filter_map(|p| p.last().copied())
            .collect::<Vec<_>>()
    };
    b.points.push(PointSet {
        name: "users at the end".into(),
        points: ends(&tr.users),
        radius: None,
        colour: Some(1),
    });
    b.points.push(PointSet {
        name: "UAVs at the end".into(),
        points: ends(&tr.uavs),
        radius: Some(tr.r_cov_m),
        colour: Some(0),
    });
    let pb = dir.join("trajectories.svg");
    scatter_chart(&pb, &b).map_err(|e| format!("{}: {e}", pb.display()))?;
    cx.sum.files.push(pa);
    cx.sum.files.push(pb);
    Ok(())
}

fn coverage(cx: &mut Ctx<'_>, dir: &Path, fig: &Figure, key: &str) -> Result<(), String> {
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
    let mut h = HeatMap::new(
        fig.title.clone(),
        values,
        (0.0, tr.area_m),
        (0.0, tr.area_m),
    );
    h.x_label = "x (m)".into();
    h.y_label = "y (m)".into();
    h.value_label = "fraction of slots covered".into();
    h.value_range = Some((0.0, 1.0));
    let psvg = dir.join("coverage.svg");
    heat_map(&psvg, &h).map_err(|e| format!("{}: {e}", psvg.display()))?;
    cx.sum.files.push(pcsv);
    cx.sum.files.push(psvg);
    Ok(())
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
