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
