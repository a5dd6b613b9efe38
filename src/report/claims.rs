//! Per-seed score files (`scores.csv`) and the claims checker: every number
//! a document states is listed in a claims file (`docs/claims.json`) with the
//! figure, series, x, metric and statistic it comes from, and is recomputed
//! here from the committed `scores.csv` files, rounded as written.
//!
//! `scores.csv`: `figure,series,x,seed,metric,value`, one row per seed of
//! every series (and x) of a figure; `x` is `NaN` for a learning curve's final
//! score and a heuristic reference (as in `table.csv`); `seed` is the base seed
//! (`train.seed`) whose test episodes an evaluation played, so two evaluated
//! series with the same seed played the same test episodes.

use super::csv::{format_f64, CsvTable};
use super::stats::{
    higher_is_better, interval_of_mean, iqm, iqm_interval, mean, median, normalized_score,
    poi_interval, probability_of_improvement, std, BOOTSTRAP_RESAMPLES, T_INTERVAL_MAX_N,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Columns of `scores.csv`.
pub const SCORE_COLUMNS: [&str; 6] = ["figure", "series", "x", "seed", "metric", "value"];

/// One per-seed score of a figure (a row of `scores.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// Figure id (`7`, `gat2x2`, …).
    pub figure: String,
    /// Series label as in `table.csv`.
    pub series: String,
    /// Sweep x (NaN: a curve's final score or a reference).
    pub x: f64,
    /// Base seed (`train.seed`).
    pub seed: u64,
    /// Metric column.
    pub metric: String,
    /// The seed's score.
    pub value: f64,
}

fn f(v: f64) -> String {
    let mut s = String::new();
    format_f64(v, &mut s);
    s
}

/// `scores` as a `scores.csv` table ([`SCORE_COLUMNS`]).
pub fn scores_table(scores: &[Score]) -> CsvTable {
    CsvTable {
        header: SCORE_COLUMNS.iter().map(|s| s.to_string()).collect(),
        rows: scores
            .iter()
            .map(|s| {
                vec![
                    s.figure.clone(),
                    s.series.clone(),
                    f(s.x),
                    s.seed.to_string(),
                    s.metric.clone(),
                    f(s.value),
                ]
            })
            .collect(),
    }
}

/// The rows of a `scores.csv` table.
pub fn parse_scores(t: &CsvTable) -> Result<Vec<Score>, String> {
    let idx: Vec<usize> = SCORE_COLUMNS
        .iter()
        .map(|c| {
            t.column_index(c)
                .ok_or_else(|| format!("scores.csv: no column `{c}`"))
        })
        .collect::<Result<_, _>>()?;
    t.rows
        .iter()
        .map(|r| {
            let num = |k: usize| {
                r[idx[k]]
                    .parse::<f64>()
                    .map_err(|_| format!("scores.csv: `{}` is not a number", r[idx[k]]))
            };
            Ok(Score {
                figure: r[idx[0]].clone(),
                series: r[idx[1]].clone(),
                x: num(2)?,
                seed: r[idx[3]]
                    .parse()
                    .map_err(|_| format!("scores.csv: seed `{}`", r[idx[3]]))?,
                metric: r[idx[4]].clone(),
                value: num(5)?,
            })
        })
        .collect()
}

/// Same sweep x: equal, or both NaN.
pub fn same_x(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

/// The `(seed, value)` scores of `series` at `x` for `metric`, by seed.
pub fn select(scores: &[Score], series: &str, x: f64, metric: &str) -> Vec<(u64, f64)> {
    let mut v: Vec<(u64, f64)> = scores
        .iter()
        .filter(|s| s.series == series && s.metric == metric && same_x(s.x, x))
        .map(|s| (s.seed, s.value))
        .collect();
    v.sort_by_key(|p| p.0);
    v
}

/// Differences `a − b` `[pairs]` over the seeds both have, in seed order
/// (the same seed's test episodes: a paired difference).
pub fn paired_by_seed(a: &[(u64, f64)], b: &[(u64, f64)]) -> Vec<f64> {
    a.iter()
        .filter_map(|(s, x)| b.iter().find(|(t, _)| t == s).map(|(_, y)| x - y))
        .collect()
}

/// One number a document states, and where it comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The document (relative to the repository root) that states it.
    pub doc: String,
    /// The words around the number, verbatim from `doc` (they must contain `value`).
    pub text: String,
    /// Figure id: its scores are `<root>/fig<figure>/scores.csv`.
    pub figure: String,
    /// Series label.
    pub series: String,
    /// Sweep x; absent for a curve's final score or a reference (NaN).
    #[serde(default)]
    pub x: Option<f64>,
    /// Metric column.
    pub metric: String,
    /// `mean`, `iqm`, `std`, `median`, `min`, `max`, `n`, `mean_ci_lo`,
    /// `mean_ci_hi` (the tables' interval of the mean), `iqm_ci_lo`,
    /// `iqm_ci_hi` (the tables' IQM bootstrap, n > 5 only), `normalized` (mean
    /// with local greedy = 0, oracle = 1 at the same x), `paired_mean:<series>`
    /// (the mean over seeds of the seed-paired difference to `<series>`),
    /// `paired_ci_lo:<series>`, `paired_ci_hi:<series>` (its interval, as in
    /// `paired.csv`), `poi:<series>` (probability that this series is better
    /// than `<series>`: larger for processed % and returns, smaller for counts
    /// and energies, as `improvement.csv`) or `poi_ci_lo:<series>`,
    /// `poi_ci_hi:<series>` (its bootstrap CI, both series with n > 5); or
    /// `curve:<episode>`, a learning curve's mean over seeds at that 0-based
    /// episode of `curves.csv` (the trailing window ending there; no `x`).
    pub statistic: String,
    /// Decimals the number is written with.
    pub decimals: usize,
    /// The number as written.
    pub value: String,
}

/// A claims file: the score files' root (relative to the repository root) and the claims.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClaimsFile {
    /// Directory holding `fig<id>/scores.csv` (e.g. `results/full`).
    pub root: String,
    /// The claims.
    pub claims: Vec<Claim>,
}

/// The statistic of `claim` recomputed from `scores` (the figure's rows), by
/// the same functions and bootstrap seed (0) as the figure's tables.
pub fn compute(scores: &[Score], claim: &Claim) -> Result<f64, String> {
    let x = claim.x.unwrap_or(f64::NAN);
    let pick = |series: &str| select(scores, series, x, &claim.metric);
    let own = pick(&claim.series);
    if own.is_empty() {
        return Err(format!(
            "fig {}: no scores of `{}` / {} at x = {x}",
            claim.figure, claim.series, claim.metric
        ));
    }
    // Non-finite scores dropped, as the tables do (`TableRow::of`).
    let finite = |o: &[(u64, f64)]| -> Vec<f64> {
        o.iter().map(|p| p.1).filter(|x| x.is_finite()).collect()
    };
    let v = finite(&own);
    if v.is_empty() {
        return Err(format!(
            "fig {}: no finite score of `{}` / {}",
            claim.figure, claim.series, claim.metric
        ));
    }
    let other = |name: &str| {
        let o = pick(name);
        if o.is_empty() {
            Err(format!("fig {}: no scores of `{name}`", claim.figure))
        } else {
            Ok(o)
        }
    };
    // The seed-paired differences to `base`, as `paired.csv` (finite only).
    let paired = |base: &str| -> Result<Vec<f64>, String> {
        let d: Vec<f64> = paired_by_seed(&own, &other(base)?)
            .into_iter()
            .filter(|d| d.is_finite())
            .collect();
        if d.is_empty() {
            return Err(format!("`{}` and `{base}` share no seed", claim.series));
        }
        Ok(d)
    };
    // Both series signed so that larger is better, as `improvement.csv`.
    let sign = if higher_is_better(&claim.metric) {
        1.0
    } else {
        -1.0
    };
    let signed = |o: &[(u64, f64)]| -> Vec<f64> {
        o.iter()
            .map(|p| sign * p.1)
            .filter(|v| v.is_finite())
            .collect()
    };
    let stat = claim.statistic.as_str();
    let (name, base) = match stat.split_once(':') {
        Some((n, b)) => (n, Some(b)),
        None => (stat, None),
    };
    let needs_base = || base.ok_or_else(|| format!("`{stat}` needs `:<series>`"));
    Ok(match name {
        "mean" => mean(&v),
        "iqm" => iqm(&v),
        "std" => std(&v),
        "median" => median(&v),
        "min" => v.iter().copied().fold(f64::INFINITY, f64::min),
        "max" => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        "n" => v.len() as f64,
        "mean_ci_lo" | "mean_ci_hi" => {
            let (ci, _) = interval_of_mean(&v, BOOTSTRAP_RESAMPLES, 0.95, 0);
            if name == "mean_ci_lo" {
                ci.lo
            } else {
                ci.hi
            }
        }
        "iqm_ci_lo" | "iqm_ci_hi" => {
            let ci = iqm_interval(&v).ok_or_else(|| {
                format!(
                    "`{stat}`: {} seeds; the IQM has a bootstrap CI above {T_INTERVAL_MAX_N} only",
                    v.len()
                )
            })?;
            if name == "iqm_ci_lo" {
                ci.lo
            } else {
                ci.hi
            }
        }
        "normalized" => {
            let m = |name: &str| other(name).map(|o| mean(&finite(&o)));
            normalized_score(mean(&v), m("greedy")?, m("oracle")?)
        }
        "paired_mean" => mean(&paired(needs_base()?)?),
        "paired_ci_lo" | "paired_ci_hi" => {
            let (ci, _) = interval_of_mean(&paired(needs_base()?)?, BOOTSTRAP_RESAMPLES, 0.95, 0);
            if name == "paired_ci_lo" {
                ci.lo
            } else {
                ci.hi
            }
        }
        "poi" | "poi_ci_lo" | "poi_ci_hi" => {
            let (xs, ys) = (signed(&own), signed(&other(needs_base()?)?));
            if xs.is_empty() || ys.is_empty() {
                return Err(format!("`{stat}`: no finite scores"));
            }
            if name == "poi" {
                probability_of_improvement(&[xs], &[ys])
            } else {
                let ci = poi_interval(&xs, &ys).ok_or_else(|| {
                    let n = xs.len().min(ys.len());
                    format!(
                        "`{stat}`: {n} seeds; the CI is bootstrapped above {T_INTERVAL_MAX_N} only"
                    )
                })?;
                if name == "poi_ci_lo" {
                    ci.lo
                } else {
                    ci.hi
                }
            }
        }
        _ => return Err(format!("unknown statistic `{stat}`")),
    })
}

/// A `curve:<episode>` claim read from a figure's `curves.csv`
/// (`metric,series,episode,mean,std,n_seeds`): the row's `mean`.
pub fn compute_curve(curves: &CsvTable, claim: &Claim) -> Result<f64, String> {
    let episode: u64 = claim
        .statistic
        .strip_prefix("curve:")
        .and_then(|e| e.parse().ok())
        .ok_or_else(|| format!("`{}`: want curve:<episode>", claim.statistic))?;
    if claim.x.is_some() {
        return Err("a curve has no x".into());
    }
    let col = |name: &str| {
        curves
            .column_index(name)
            .ok_or_else(|| format!("curves.csv: no column `{name}`"))
    };
    let (m, s, e, v) = (
        col("metric")?,
        col("series")?,
        col("episode")?,
        col("mean")?,
    );
    curves
        .rows
        .iter()
        .find(|r| r[m] == claim.metric && r[s] == claim.series && r[e].parse() == Ok(episode))
        .ok_or_else(|| {
            format!(
                "fig {}: no curve `{}` / {} at episode {episode}",
                claim.figure, claim.series, claim.metric
            )
        })?[v]
        .parse()
        .map_err(|_| "curves.csv: mean is not a number".into())
}

/// The outcome of checking one claim.
#[derive(Clone, Debug, PartialEq)]
pub struct ClaimCheck {
    /// The claim.
    pub claim: Claim,
    /// The recomputed number rounded to the claim's decimals, or why it could not be.
    pub computed: Result<String, String>,
    /// Whether the doc holds the text, the text the value, and the value is the recomputed one.
    pub ok: bool,
}

/// Checks every claim of `file` against `<repo>/<root>/fig<id>/scores.csv` and
/// `<repo>/<doc>` (the doc must contain the claim's text verbatim).
pub fn check_claims(repo: &Path, file: &ClaimsFile) -> Vec<ClaimCheck> {
    file.claims
        .iter()
        .map(|c| {
            let dir = repo.join(&file.root).join(format!("fig{}", c.figure));
            let read = |name: &str| {
                let path = dir.join(name);
                CsvTable::read(&path).map_err(|e| format!("{}: {e}", path.display()))
            };
            let computed = if c.statistic.starts_with("curve:") {
                read("curves.csv").and_then(|t| compute_curve(&t, c))
            } else {
                read("scores.csv")
                    .and_then(|t| parse_scores(&t))
                    .and_then(|s| compute(&s, c))
            }
            .map(|v| format!("{v:.*}", c.decimals));
            let in_doc = std::fs::read_to_string(repo.join(&c.doc))
                .map(|d| d.contains(&c.text))
                .unwrap_or(false);
            let ok = in_doc && c.text.contains(&c.value) && computed.as_deref() == Ok(&c.value);
            ClaimCheck {
                claim: c.clone(),
                computed,
                ok,
            }
        })
        .collect()
}
