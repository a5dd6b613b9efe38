//! The evidence statistics (`report::stats`), each against an independent
//! computation: t quantiles from published tables, the exact bootstrap
//! distribution by enumeration, probability of improvement from rank sums,
//! and the coverage that justifies a t interval for few seeds.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::report::stats::*;

#[test]
fn t_quantiles_match_the_published_table() {
    // Two-sided 95 % critical values t_{0.975, df} (e.g. NIST/SEMATECH e-Handbook, Table 1.3.6.7.2).
    for (df, t) in [
        (1.0, 12.706204736174698),
        (2.0, 4.302652729911275),
        (4.0, 2.7764451051977987),
        (9.0, 2.2621571627409915),
        (29.0, 2.045229642132703),
    ] {
        let got = student_t_quantile(0.975, df);
        assert!((got - t).abs() < 1e-9, "df {df}: {got} vs {t}");
    }
    for (df, t) in [(100.0, 1.9839715185235556), (1000.0, 1.9623390808264078)] {
        let got = student_t_quantile(0.975, df);
        assert!((got - t).abs() < 1e-7, "df {df}: {got} vs {t}");
    }
}

#[test]
fn t_interval_is_mean_plus_minus_t_s_over_root_n() {
    let ci = t_interval(&[1.0, 2.0, 3.0], 0.95);
    let half = 4.302652729911275 / 3f64.sqrt(); // s = 1
    assert!((ci.point - 2.0).abs() < 1e-15);
    assert!((ci.lo - (2.0 - half)).abs() < 1e-9 && (ci.hi - (2.0 + half)).abs() < 1e-9);
    let one = t_interval(&[4.0], 0.95);
    assert_eq!(one.point, 4.0);
    assert!(
        one.lo.is_nan() && one.hi.is_nan(),
        "no interval from one run"
    );
    // the rule: t up to 5 runs, bootstrap above
    let five = [1.0, 2.0, 3.0, 4.0, 6.0];
    assert_eq!(
        interval_of_mean(&five, 1000, 0.95, 0).1,
        IntervalKind::StudentT
    );
    assert_eq!(
        interval_of_mean(&five, 1000, 0.95, 0).0,
        t_interval(&five, 0.95)
    );
    let six = [1.0, 2.0, 3.0, 4.0, 6.0, 7.0];
    assert_eq!(
        interval_of_mean(&six, 1000, 0.95, 0).1,
        IntervalKind::Bootstrap
    );
}

fn normal(rng: &mut SmallRng) -> f64 {
    // Box–Muller
    let (u1, u2): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Why n ≤ 5 gets a t interval: on normal data with 3 runs the t interval
/// covers the true mean ≈ 95 % of the time, the percentile bootstrap's "95 %"
/// interval ≈ 75 %.
#[test]
fn with_three_runs_the_t_interval_covers_and_the_bootstrap_does_not() {
    let mut rng = SmallRng::seed_from_u64(7);
    let sims = 4000;
    let mut t_hits = 0;
    let mut boot_hits = 0;
    for k in 0..sims {
        let xs: Vec<f64> = (0..3).map(|_| normal(&mut rng)).collect();
        let t = t_interval(&xs, 0.95);
        t_hits += usize::from(t.lo <= 0.0 && 0.0 <= t.hi);
        if k < 500 {
            let b = stratified_bootstrap_ci(
                std::slice::from_ref(&xs),
                |v| mean(v),
                1000,
                0.95,
                k as u64,
            );
            boot_hits += usize::from(b.lo <= 0.0 && 0.0 <= b.hi);
        }
    }
    let t_cov = t_hits as f64 / sims as f64;
    let b_cov = boot_hits as f64 / 500.0;
    // binomial sd at 0.95 with 4000 draws: 0.0034
    assert!((0.935..=0.965).contains(&t_cov), "t coverage {t_cov}");
    assert!(b_cov < 0.85, "bootstrap coverage {b_cov}");
}

/// The exact bootstrap distribution of the mean of 4 runs: all 4⁴ equally
/// likely resamples. With 50 000 resamples the Monte-Carlo percentiles land on
/// the exact quantiles (chosen away from any atom's CDF step).
#[test]
fn bootstrap_percentiles_match_the_enumerated_distribution() {
    let xs = [0.0, 1.0, 3.0, 7.0];
    let mut atoms: Vec<f64> = Vec::new();
    for a in 0..4 {
        for b in 0..4 {
            for c in 0..4 {
                for d in 0..4 {
                    atoms.push((xs[a] + xs[b] + xs[c] + xs[d]) / 4.0);
                }
            }
        }
    }
    atoms.sort_by(f64::total_cmp);
    let n = atoms.len() as f64;
    let exact_quantile = |q: f64| {
        // smallest atom whose CDF reaches q; assert the CDF jumps well past q
        let k = (q * n).ceil() as usize - 1;
        let v = atoms[k];
        let below = atoms.iter().filter(|&&a| a < v).count() as f64 / n;
        let upto = atoms.iter().filter(|&&a| a <= v).count() as f64 / n;
        assert!(
            below < q - 0.004 && upto > q + 0.004,
            "{q} sits near a CDF step"
        );
        v
    };
    let ci = stratified_bootstrap_ci(&[xs.to_vec()], |v| mean(v), BOOTSTRAP_RESAMPLES, 0.95, 3);
    assert_eq!(ci.point, 2.75);
    assert!((ci.lo - exact_quantile(0.025)).abs() < 1e-12, "{ci:?}");
    assert!((ci.hi - exact_quantile(0.975)).abs() < 1e-12, "{ci:?}");
}

/// P(X > Y) from rank sums (Mann–Whitney): U_x = R_x − n(n+1)/2 with midranks
/// for ties, PoI = U_x / (n·m) — a different route to the same number.
fn poi_by_ranks(x: &[f64], y: &[f64]) -> f64 {
    let mut all: Vec<(f64, bool)> = x.iter().map(|&v| (v, true)).collect();
    all.extend(y.iter().map(|&v| (v, false)));
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut rank_x = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j + 1 < all.len() && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j) as f64 / 2.0 + 1.0;
        rank_x += all[i..=j].iter().filter(|e| e.1).count() as f64 * mid;
        i = j + 1;
    }
    let (n, m) = (x.len() as f64, y.len() as f64);
    (rank_x - n * (n + 1.0) / 2.0) / (n * m)
}

#[test]
fn probability_of_improvement_by_hand_and_by_ranks() {
    // by hand: 1 < 2 (0), 2 = 2 (½), 3 > 2 (1) against each of three 2s
    assert_eq!(
        probability_of_improvement(&[vec![1.0, 2.0, 3.0]], &[vec![2.0, 2.0, 2.0]]),
        0.5
    );
    assert_eq!(
        probability_of_improvement(&[vec![3.0, 4.0]], &[vec![1.0, 2.0]]),
        1.0
    );
    // two tasks average: 1 and 0
    assert_eq!(
        probability_of_improvement(&[vec![3.0], vec![0.0]], &[vec![1.0], vec![5.0]]),
        0.5
    );
    let mut rng = SmallRng::seed_from_u64(11);
    for _ in 0..50 {
        // integers, so ties happen
        let x: Vec<f64> = (0..7).map(|_| rng.random_range(0..6) as f64).collect();
        let y: Vec<f64> = (0..5).map(|_| rng.random_range(0..6) as f64).collect();
        let p = probability_of_improvement(std::slice::from_ref(&x), std::slice::from_ref(&y));
        assert!((p - poi_by_ranks(&x, &y)).abs() < 1e-12);
        let q = probability_of_improvement(std::slice::from_ref(&y), std::slice::from_ref(&x));
        assert!((p + q - 1.0).abs() < 1e-12, "P(X>Y) + P(Y>X) = 1");
    }
}

#[test]
fn probability_of_improvement_interval() {
    let x = vec![vec![5.0, 6.0, 7.0, 8.0]];
    let y = vec![vec![1.0, 2.0, 3.0, 4.0]];
    let ci = probability_of_improvement_ci(&x, &y, 2000, 0.95, 1);
    assert_eq!(
        (ci.point, ci.lo, ci.hi),
        (1.0, 1.0, 1.0),
        "disjoint samples"
    );
    let mut rng = SmallRng::seed_from_u64(5);
    let a: Vec<f64> = (0..10).map(|_| normal(&mut rng)).collect();
    let b: Vec<f64> = (0..10).map(|_| normal(&mut rng)).collect();
    let ci = probability_of_improvement_ci(&[a], &[b], 5000, 0.95, 2);
    assert!(ci.lo < 0.5 && 0.5 < ci.hi, "same distribution: {ci:?}");
    assert!(ci.lo <= ci.point && ci.point <= ci.hi);
}

#[test]
fn paired_differences_and_the_normalised_score() {
    assert_eq!(
        paired_differences(&[3.0, 5.0, 4.0], &[1.0, 5.5, 4.0]),
        vec![2.0, -0.5, 0.0]
    );
    // greedy 89.2 → 0, oracle 98.8 → 1
    assert_eq!(normalized_score(89.2, 89.2, 98.8), 0.0);
    assert!((normalized_score(98.8, 89.2, 98.8) - 1.0).abs() < 1e-12);
    assert!((normalized_score(94.0, 89.2, 98.8) - 0.5).abs() < 1e-12);
}

/// `report::claims::compute` recomputes each statistic a claim may name,
/// checked against hand values on a small sample.
#[test]
fn claim_statistics_by_hand() {
    use uavmec::report::claims::{compute, paired_by_seed, select, Claim, Score};
    let row = |series: &str, seed: u64, value: f64| Score {
        figure: "7".into(),
        series: series.into(),
        x: f64::NAN,
        seed,
        metric: "processed_pct".into(),
        value,
    };
    let a = [90.0, 92.0, 91.0, 95.0];
    let mut sc: Vec<Score> = a
        .iter()
        .enumerate()
        .map(|(i, v)| row("A", i as u64, *v))
        .collect();
    // B lacks seed 3; greedy and oracle are the normalisation's ends.
    sc.extend(
        [89.0, 93.0, 90.0]
            .iter()
            .enumerate()
            .map(|(i, v)| row("B", i as u64, *v)),
    );
    sc.extend(
        [88.0, 88.0]
            .iter()
            .enumerate()
            .map(|(i, v)| row("greedy", i as u64, *v)),
    );
    sc.push(row("oracle", 0, 98.0));
    let claim = |statistic: &str| Claim {
        doc: String::new(),
        text: String::new(),
        figure: "7".into(),
        series: "A".into(),
        x: None,
        metric: "processed_pct".into(),
        statistic: statistic.into(),
        decimals: 2,
        value: String::new(),
    };
    let get = |s: &str| compute(&sc, &claim(s)).unwrap();
    assert_eq!(get("mean"), 92.0);
    assert_eq!(
        get("iqm"),
        91.5,
        "n = 4 drops one from each end: mean(91, 92)"
    );
    assert_eq!(
        (get("min"), get("max"), get("n"), get("median")),
        (90.0, 95.0, 4.0, 91.5)
    );
    // Sample std: deviations −2, 0, −1, 3 → √(14/3).
    assert!((get("std") - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
    // t interval, n = 4: 92 ± t(0.975, 3) · s / 2, t = 3.182446305284263.
    let half = 3.182446305284263 * (14.0f64 / 3.0).sqrt() / 2.0;
    assert!((get("mean_ci_lo") - (92.0 - half)).abs() < 1e-9);
    assert!((get("mean_ci_hi") - (92.0 + half)).abs() < 1e-9);
    // Paired by seed over seeds 0–2 only: (1 − 1 + 1) / 3.
    assert!((get("paired_mean:B") - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(
        paired_by_seed(
            &select(&sc, "A", f64::NAN, "processed_pct"),
            &select(&sc, "B", f64::NAN, "processed_pct")
        ),
        vec![1.0, -1.0, 1.0]
    );
    // P(A > B) over the 4 × 3 pairs, ties ½: 90 beats 89 and ties 90 (1.5);
    // 92 and 91 beat 89, 90 (2 each); 95 beats all 3 → 8.5 / 12.
    assert!((get("poi:B") - 8.5 / 12.0).abs() < 1e-12);
    // (92 − 88) / (98 − 88).
    assert!((get("normalized") - 0.4).abs() < 1e-12);
    assert!(compute(&sc, &claim("nope")).is_err());
    assert!(compute(&sc, &claim("paired_mean:C")).is_err());
}
