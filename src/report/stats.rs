//! Statistics over seeds: mean, standard deviation, interquartile mean and a
//! stratified-bootstrap confidence interval (Agarwal et al. 2021, "rliable").
//! Empty inputs give NaN.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// Arithmetic mean of `xs` `[n]`.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Sample standard deviation (divisor n − 1) of `xs` `[n]`; 0 for n = 1.
pub fn std(xs: &[f64]) -> f64 {
    match xs.len() {
        0 => f64::NAN,
        1 => 0.0,
        n => {
            let m = mean(xs);
            (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64).sqrt()
        }
    }
}

/// Percentile `q` ∈ [0, 100] of an ascending slice, linear interpolation
/// between order statistics (numpy's default).
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = (q / 100.0).clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    sorted[lo] + (sorted[hi] - sorted[lo]) * frac
}

/// Whether a larger value of `metric` is better (processed %, returns); a
/// smaller one is for counts and energies (probability of improvement's sign).
pub fn higher_is_better(metric: &str) -> bool {
    metric.starts_with("processed") || metric.starts_with("return")
}

/// Median of `xs` (copies and sorts).
pub fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    percentile_sorted(&v, 50.0)
}

/// Interquartile mean, sorting `xs` in place: the mean of the sorted values
/// after dropping ⌊n/4⌋ from each end (scipy `trim_mean(x, 0.25)`, as rliable).
pub fn iqm_in_place(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let cut = xs.len() / 4;
    mean(&xs[cut..xs.len() - cut])
}

/// Interquartile mean of `xs` (copies); see [`iqm_in_place`].
pub fn iqm(xs: &[f64]) -> f64 {
    iqm_in_place(&mut xs.to_vec())
}

/// A point estimate with a confidence interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfidenceInterval {
    /// The aggregate of the original scores.
    pub point: f64,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// Stratified percentile bootstrap CI of `aggregate` over `scores`
/// `[task][run]` (rliable's `StratifiedBootstrap`): each of `reps`
/// replicates resamples, within every task independently, that task's runs
/// with replacement, flattens them and applies `aggregate` (which may reorder
/// its buffer). `confidence` e.g. 0.95. Deterministic for a given `seed`.
pub fn stratified_bootstrap_ci<F: FnMut(&mut [f64]) -> f64>(
    scores: &[Vec<f64>],
    mut aggregate: F,
    reps: usize,
    confidence: f64,
    seed: u64,
) -> ConfidenceInterval {
    let mut buf: Vec<f64> = scores.iter().flatten().copied().collect();
    let point = aggregate(&mut buf);
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut stats = Vec::with_capacity(reps);
    for _ in 0..reps {
        buf.clear();
        for task in scores {
            let n = task.len();
            for _ in 0..n {
                buf.push(task[rng.random_range(0..n)]);
            }
        }
        stats.push(aggregate(&mut buf));
    }
    percentile_interval(point, stats, confidence)
}

/// The percentile interval of bootstrap replicates `stats` around `point`:
/// their (1 − c)/2 and (1 + c)/2 percentiles.
fn percentile_interval(point: f64, mut stats: Vec<f64>, confidence: f64) -> ConfidenceInterval {
    stats.sort_by(f64::total_cmp);
    let alpha = (1.0 - confidence) * 100.0;
    ConfidenceInterval {
        point,
        lo: percentile_sorted(&stats, alpha / 2.0),
        hi: percentile_sorted(&stats, 100.0 - alpha / 2.0),
    }
}

/// Per-index mean and sample std across curves `[seed][episode]` (e.g. one
/// learning curve per seed), up to the shortest curve: `([E], [E])`.
pub fn mean_std_across(curves: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    let mut col = Vec::with_capacity(curves.len());
    let mut means = Vec::with_capacity(len);
    let mut stds = Vec::with_capacity(len);
    for e in 0..len {
        col.clear();
        col.extend(curves.iter().map(|c| c[e]));
        means.push(mean(&col));
        stds.push(std(&col));
    }
    (means, stds)
}

/// Trailing moving average `[n]`: `out[i]` = mean of `xs[i+1−w ..= i]` (fewer at
/// the start). `window = 0` is treated as 1.
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    (0..xs.len())
        .map(|i| mean(&xs[(i + 1).saturating_sub(w)..=i]))
        .collect()
}

/// Bootstrap resamples for every interval we report (rliable's default).
pub const BOOTSTRAP_RESAMPLES: usize = 50_000;

/// Up to this many runs an interval of the mean is Student's t, not a
/// percentile bootstrap: with n ≤ 5 the bootstrap's "95 %" interval covers the
/// true mean far less often (≈ 75 % at n = 3; `tests/report_stats.rs`).
pub const T_INTERVAL_MAX_N: usize = 5;

/// Which interval [`interval_of_mean`] computed, for captions and tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntervalKind {
    /// Student's t interval of the mean (n ≤ [`T_INTERVAL_MAX_N`]).
    StudentT,
    /// Percentile bootstrap over runs ([`BOOTSTRAP_RESAMPLES`] resamples).
    Bootstrap,
}

impl IntervalKind {
    /// Short label, e.g. for a CSV column or a figure caption.
    pub fn label(self) -> &'static str {
        match self {
            IntervalKind::StudentT => "t",
            IntervalKind::Bootstrap => "bootstrap",
        }
    }
}

/// Two-sided Student's t interval of the mean of `xs` `[n]`:
/// x̄ ± t_{n−1, (1+c)/2} · s / √n. NaN bounds for n < 2.
pub fn t_interval(xs: &[f64], confidence: f64) -> ConfidenceInterval {
    let n = xs.len();
    let point = mean(xs);
    if n < 2 {
        return ConfidenceInterval {
            point,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let t = student_t_quantile(0.5 + confidence / 2.0, (n - 1) as f64);
    let half = t * std(xs) / (n as f64).sqrt();
    ConfidenceInterval {
        point,
        lo: point - half,
        hi: point + half,
    }
}

/// Quantile `p` of Student's t with `dof` degrees of freedom (statrs; within
/// 1e-7 of published tables for dof 1…1000, `tests/report_stats.rs`).
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, dof)
        .expect("dof > 0")
        .inverse_cdf(p)
}

/// The interval of the mean we report for runs `xs` `[n]`: Student's t for
/// n ≤ [`T_INTERVAL_MAX_N`], else a percentile bootstrap with `reps` resamples.
pub fn interval_of_mean(
    xs: &[f64],
    reps: usize,
    confidence: f64,
    seed: u64,
) -> (ConfidenceInterval, IntervalKind) {
    if xs.len() <= T_INTERVAL_MAX_N {
        (t_interval(xs, confidence), IntervalKind::StudentT)
    } else {
        let ci = stratified_bootstrap_ci(&[xs.to_vec()], |b| mean(b), reps, confidence, seed);
        (ci, IntervalKind::Bootstrap)
    }
}

/// Probability of improvement P(X > Y) of algorithm X over Y (rliable, Agarwal
/// et al. 2021 eq. 4), averaged over tasks: per task, the fraction of run pairs
/// (x_i, y_j) with x_i > y_j, ties counting ½ (the Mann–Whitney U statistic
/// divided by n·m). `x`, `y`: `[task][run]`, the same tasks in both.
pub fn probability_of_improvement(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    assert_eq!(x.len(), y.len(), "same tasks");
    let per_task: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(xs, ys)| {
            let mut s = 0.0;
            for &a in xs {
                for &b in ys {
                    s += if a > b {
                        1.0
                    } else if a == b {
                        0.5
                    } else {
                        0.0
                    };
                }
            }
            s / (xs.len() * ys.len()) as f64
        })
        .collect();
    mean(&per_task)
}

/// Stratified percentile bootstrap CI of [`probability_of_improvement`]: each
/// resample draws, within every task, X's runs and Y's runs independently with
/// replacement (rliable's two-sample stratified bootstrap).
pub fn probability_of_improvement_ci(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    reps: usize,
    confidence: f64,
    seed: u64,
) -> ConfidenceInterval {
    let point = probability_of_improvement(x, y);
    let mut rng = SmallRng::seed_from_u64(seed);
    let resample = |v: &[f64], rng: &mut SmallRng| -> Vec<f64> {
        (0..v.len())
            .map(|_| v[rng.random_range(0..v.len())])
            .collect()
    };
    let mut stats = Vec::with_capacity(reps);
    for _ in 0..reps {
        let xb: Vec<Vec<f64>> = x.iter().map(|t| resample(t, &mut rng)).collect();
        let yb: Vec<Vec<f64>> = y.iter().map(|t| resample(t, &mut rng)).collect();
        stats.push(probability_of_improvement(&xb, &yb));
    }
    percentile_interval(point, stats, confidence)
}

/// The IQM's 95 % percentile bootstrap CI of runs `xs` `[n]`
/// ([`BOOTSTRAP_RESAMPLES`] resamples, seed 0), as the figures' tables report
/// it: only for n > [`T_INTERVAL_MAX_N`] (fewer runs give no honest "95 %").
pub fn iqm_interval(xs: &[f64]) -> Option<ConfidenceInterval> {
    (xs.len() > T_INTERVAL_MAX_N).then(|| {
        stratified_bootstrap_ci(
            std::slice::from_ref(&xs.to_vec()),
            iqm_in_place,
            BOOTSTRAP_RESAMPLES,
            0.95,
            0,
        )
    })
}

/// The 95 % bootstrap CI of P(X > Y) for runs `xs` `[n]`, `ys` `[m]` of one
/// task ([`probability_of_improvement_ci`], [`BOOTSTRAP_RESAMPLES`], seed 0), as
/// `improvement.csv` reports it: only when both have more than
/// [`T_INTERVAL_MAX_N`] runs.
pub fn poi_interval(xs: &[f64], ys: &[f64]) -> Option<ConfidenceInterval> {
    (xs.len().min(ys.len()) > T_INTERVAL_MAX_N).then(|| {
        probability_of_improvement_ci(&[xs.to_vec()], &[ys.to_vec()], BOOTSTRAP_RESAMPLES, 0.95, 0)
    })
}

/// Paired differences `a[i] − b[i]` `[n]` (e.g. a learner and a heuristic on the
/// same test episodes, or their per-seed means on the same episode seeds).
pub fn paired_differences(a: &[f64], b: &[f64]) -> Vec<f64> {
    assert_eq!(a.len(), b.len(), "paired samples");
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// Score normalised so that `zero` (e.g. local greedy) maps to 0 and `one`
/// (e.g. the oracle) to 1: (x − zero) / (one − zero).
pub fn normalized_score(x: f64, zero: f64, one: f64) -> f64 {
    (x - zero) / (one - zero)
}
