//! The claims checker (`report::claims`, `uavmec claims`): every number of
//! `docs/claims.json` is recomputed from the committed `scores.csv` files and
//! must equal the number written in its document, rounded as written. The
//! checker itself is tested on quick figures made here: numbers computed
//! independently from the point files pass, a wrong one fails.

use serde_json::Value;
use std::fs;
use std::path::Path;
use uavmec::report::claims::{
    check_claims, compute, compute_curve, parse_scores, Claim, ClaimsFile,
};
use uavmec::report::csv::CsvTable;
use uavmec::report::stats::{mean, normalized_score, std};

mod common;
use common::{reproduce_tiny, s, scratch, uavmec};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_committed_claim_is_recomputed_from_committed_scores() {
    let text = fs::read_to_string(repo().join("docs/claims.json")).unwrap();
    let file: ClaimsFile = serde_json::from_str(&text).unwrap();
    assert_eq!(file.root, "results/full");
    let bad: Vec<String> = check_claims(repo(), &file)
        .into_iter()
        .filter(|c| !c.ok)
        .map(|c| {
            format!(
                "{:?}: written {}, computed {:?}",
                c.claim.text, c.claim.value, c.computed
            )
        })
        .collect();
    assert!(
        bad.is_empty(),
        "claims that do not hold:\n{}",
        bad.join("\n")
    );
}

fn point_mean(out: &Path, key: &str) -> f64 {
    let p = out.join(format!("points/eval/{key}.json"));
    let v: Value = serde_json::from_slice(&fs::read(&p).unwrap()).unwrap();
    v["mean"]["processed_pct"].as_f64().unwrap()
}

#[test]
fn the_checker_recomputes_quick_figures_and_catches_a_wrong_number() {
    let out = scratch("claims", "quick");
    reproduce_tiny("7", &out);
    // Independently, from the point files: GAT-EPS-PPO's test mean, its
    // paired difference to greedy, and the normalised score.
    let seeds = [0u64, 10000];
    let gat: Vec<f64> = seeds
        .iter()
        .map(|s| {
            point_mean(
                &out,
                &format!("gat-eps-ppo__default__s{s}__e1__default__k1"),
            )
        })
        .collect();
    let h = |name: &str| -> Vec<f64> {
        seeds
            .iter()
            .map(|s| point_mean(&out, &format!("{name}__s{s}__default__k1")))
            .collect()
    };
    let (greedy, oracle) = (h("greedy"), h("oracle"));
    let diff = mean(&[gat[0] - greedy[0], gat[1] - greedy[1]]);
    let norm = normalized_score(mean(&gat), mean(&greedy), mean(&oracle));
    let claim = |statistic: &str, v: f64, decimals: usize| {
        let value = format!("{v:.decimals$}");
        Claim {
            doc: "doc.md".into(),
            text: format!("{statistic} is {value} here"),
            figure: "7".into(),
            series: "GAT-EPS-PPO (test)".into(),
            x: None,
            metric: "processed_pct".into(),
            statistic: statistic.into(),
            decimals,
            value,
        }
    };
    // The paired interval at n = 2 is Student's t with 1 degree of freedom
    // (t_0.975 = 12.7062047361747, a table value).
    let d = [gat[0] - greedy[0], gat[1] - greedy[1]];
    let half = 12.706_204_736_174_7 * std(&d) / 2f64.sqrt();
    // The learning curve at episode 0 (1 episode, window 3): the seeds' mean
    // of their first episode in the runs' metrics.csv.
    let first: Vec<f64> = seeds
        .iter()
        .map(|s| {
            let m = CsvTable::read(
                &out.join(format!("runs/gat-eps-ppo__default__s{s}__e1/metrics.csv")),
            )
            .unwrap();
            m.column_f64("processed_pct").unwrap()[0]
        })
        .collect();
    let mut curve = claim("curve:0", mean(&first), 3);
    curve.series = "GAT-EPS-PPO".into();
    let claims = vec![
        curve,
        claim("mean", mean(&gat), 2),
        claim("paired_mean:greedy", diff, 3),
        claim("paired_ci_lo:greedy", diff - half, 3),
        claim("paired_ci_hi:greedy", diff + half, 3),
        claim("normalized", norm, 2),
        claim("n", 2.0, 0),
    ];
    let doc: String = claims.iter().map(|c| format!("{}\n", c.text)).collect();
    fs::write(out.join("doc.md"), &doc).unwrap();
    let file = ClaimsFile {
        root: ".".into(),
        claims,
    };
    let checks = check_claims(&out, &file);
    for c in &checks {
        assert!(c.ok, "{:?} computed {:?}", c.claim, c.computed);
    }
    // A number off by one unit of its last decimal fails, and so does a claim
    // whose text is not in its document.
    let mut wrong = file.clone();
    let v: f64 = wrong.claims[1].value.parse().unwrap();
    let bumped = format!("{:.2}", v + 0.01);
    wrong.claims[1].text = wrong.claims[1]
        .text
        .replace(&wrong.claims[1].value, &bumped);
    wrong.claims[1].value = bumped;
    fs::write(
        out.join("doc.md"),
        doc.replace(&file.claims[1].text, &wrong.claims[1].text),
    )
    .unwrap();
    let checks = check_claims(&out, &wrong);
    assert!(!checks[1].ok, "a wrong number passed: {:?}", checks[1]);
    assert!(checks.iter().enumerate().all(|(i, c)| i == 1 || c.ok));
    fs::write(out.join("doc.md"), "").unwrap();
    assert!(
        check_claims(&out, &file).iter().all(|c| !c.ok),
        "text not in its doc"
    );
    // The command: exit 0 when every claim holds, 1 otherwise.
    fs::write(out.join("doc.md"), &doc).unwrap();
    let cf = out.join("claims.json");
    fs::write(&cf, serde_json::to_string(&file).unwrap()).unwrap();
    let (c, so, se) = uavmec(&["claims", "--file", s(&cf), "--repo", s(&out)]);
    assert_eq!(c, 0, "{so}\n{se}");
    assert!(so.contains("7 of 7 claims hold"), "{so}");
    fs::write(&cf, serde_json::to_string(&wrong).unwrap()).unwrap();
    let (c, so, _) = uavmec(&["claims", "--file", s(&cf), "--repo", s(&out)]);
    assert_eq!(c, 1, "{so}");
    let _ = fs::remove_dir_all(&out);
}

/// The probability of improvement counted another way than the library's
/// double loop: for each x, the y strictly below it (a binary search in the
/// sorted y) plus half the y equal to it, over all pairs.
fn poi_by_enumeration(x: &[f64], y: &[f64]) -> f64 {
    let mut ys = y.to_vec();
    ys.sort_by(f64::total_cmp);
    let wins: f64 = x
        .iter()
        .map(|a| {
            let below = ys.partition_point(|b| b < a);
            let not_above = ys.partition_point(|b| b <= a);
            below as f64 + 0.5 * (not_above - below) as f64
        })
        .sum();
    wins / (x.len() * y.len()) as f64
}

fn synthetic(series: &str, metric: &str, values: &[f64]) -> Vec<uavmec::report::claims::Score> {
    values
        .iter()
        .enumerate()
        .map(|(i, v)| uavmec::report::claims::Score {
            figure: "7".into(),
            series: series.into(),
            x: f64::NAN,
            seed: 100 + i as u64,
            metric: metric.into(),
            value: *v,
        })
        .collect()
}

fn stat(
    scores: &[uavmec::report::claims::Score],
    series: &str,
    metric: &str,
    statistic: &str,
) -> Result<f64, String> {
    compute(
        scores,
        &Claim {
            doc: String::new(),
            text: String::new(),
            figure: "7".into(),
            series: series.into(),
            x: None,
            metric: metric.into(),
            statistic: statistic.into(),
            decimals: 2,
            value: String::new(),
        },
    )
}

#[test]
fn probability_of_improvement_is_signed_by_the_metric_and_its_ci_needs_six_seeds() {
    // Collisions: fewer is better, so A (fewer) improves on B.
    let a = [0.0, 1.0, 3.0, 2.0, 0.5, 1.0, 0.0];
    let b = [2.0, 1.0, 4.0, 3.0, 5.0, 0.0, 6.0];
    let mut sc = synthetic("A", "collisions", &a);
    sc.extend(synthetic("B", "collisions", &b));
    let neg = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
    let want = poi_by_enumeration(&neg(&a), &neg(&b));
    assert!(want > 0.5);
    assert_eq!(stat(&sc, "A", "collisions", "poi:B").unwrap(), want);
    // Processed %: larger is better, unsigned.
    let mut sp = synthetic("A", "processed_pct", &a);
    sp.extend(synthetic("B", "processed_pct", &b));
    assert_eq!(
        stat(&sp, "A", "processed_pct", "poi:B").unwrap(),
        poi_by_enumeration(&a, &b)
    );
    // The bootstrap CI holds the point, within [0, 1]; all of A better → [1, 1].
    let lo = stat(&sc, "A", "collisions", "poi_ci_lo:B").unwrap();
    let hi = stat(&sc, "A", "collisions", "poi_ci_hi:B").unwrap();
    assert!(
        0.0 <= lo && lo <= want && want <= hi && hi <= 1.0,
        "{lo} {want} {hi}"
    );
    assert!(hi - lo > 0.05, "an interval, not a point: {lo} {hi}");
    let mut all = synthetic("A", "processed_pct", &[9.0; 6]);
    all.extend(synthetic(
        "B",
        "processed_pct",
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    ));
    assert_eq!(
        stat(&all, "A", "processed_pct", "poi_ci_lo:B").unwrap(),
        1.0
    );
    // At five seeds there is no bootstrap CI of the PoI or of the IQM.
    let mut few = synthetic("A", "processed_pct", &a[..5]);
    few.extend(synthetic("B", "processed_pct", &b));
    assert!(stat(&few, "A", "processed_pct", "poi_ci_lo:B").is_err());
    assert!(stat(&few, "A", "processed_pct", "iqm_ci_lo").is_err());
    assert!(stat(&few, "A", "processed_pct", "poi:B").is_ok());
    // A constant series' IQM interval is that constant.
    assert_eq!(stat(&all, "A", "processed_pct", "iqm_ci_hi").unwrap(), 9.0);
    assert!(
        stat(&all, "A", "processed_pct", "paired_ci_lo").is_err(),
        "needs a series"
    );
    assert!(
        stat(&all, "A", "processed_pct", "poi:C").is_err(),
        "no such series"
    );
}

/// Every interval, normalised score, paired difference and probability of
/// improvement a figure's tables state, recomputed by the claims checker
/// from the figure's `scores.csv`: the checker and the tables agree.
fn tables_agree_with_the_checker(dir: &Path) -> usize {
    let scores = parse_scores(&CsvTable::read(&dir.join("scores.csv")).unwrap()).unwrap();
    let figure = dir
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .trim_start_matches("fig")
        .to_string();
    let mut checked = 0;
    let mut check = |series: &str, x: f64, metric: &str, statistic: &str, want: f64| {
        if !want.is_finite() {
            return;
        }
        let claim = Claim {
            doc: String::new(),
            text: String::new(),
            figure: figure.clone(),
            series: series.into(),
            x: if x.is_nan() { None } else { Some(x) },
            metric: metric.into(),
            statistic: statistic.into(),
            decimals: 0,
            value: String::new(),
        };
        let got = compute(&scores, &claim).unwrap_or_else(|e| panic!("{dir:?} {claim:?}: {e}"));
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{dir:?} {series} {metric} x={x} {statistic}: table {want}, checker {got}"
        );
        checked += 1;
    };
    let read = |name: &str| CsvTable::read(&dir.join(name)).unwrap();
    let t = read("table.csv");
    let col = |t: &CsvTable, r: &[String], c: &str| r[t.column_index(c).unwrap()].clone();
    let num = |t: &CsvTable, r: &[String], c: &str| col(t, r, c).parse::<f64>().unwrap();
    for r in &t.rows {
        let (m, sr, x) = (col(&t, r, "metric"), col(&t, r, "series"), num(&t, r, "x"));
        if num(&t, r, "n_seeds") == 0.0 {
            continue;
        }
        for (stat, c) in [
            ("mean", "mean"),
            ("std", "std"),
            ("iqm", "iqm"),
            ("mean_ci_lo", "mean_ci_lo"),
            ("mean_ci_hi", "mean_ci_hi"),
            ("normalized", "normalized"),
        ] {
            check(&sr, x, &m, stat, num(&t, r, c));
        }
        if col(&t, r, "iqm_ci_kind") == "bootstrap" {
            check(&sr, x, &m, "iqm_ci_lo", num(&t, r, "iqm_ci_lo"));
            check(&sr, x, &m, "iqm_ci_hi", num(&t, r, "iqm_ci_hi"));
        }
    }
    // A learning curve's last point is its series' final score.
    if dir.join("curves.csv").exists() {
        let c = read("curves.csv");
        let mut last: Vec<(String, String, u64, f64)> = Vec::new();
        for r in &c.rows {
            let key = (col(&c, r, "metric"), col(&c, r, "series"));
            let e: u64 = col(&c, r, "episode").parse().unwrap();
            match last.iter_mut().find(|l| (&l.0, &l.1) == (&key.0, &key.1)) {
                Some(l) if e > l.2 => *l = (key.0, key.1, e, num(&c, r, "mean")),
                Some(_) => {}
                None => last.push((key.0, key.1, e, num(&c, r, "mean"))),
            }
        }
        for (m, sr, e, v) in &last {
            check(sr, f64::NAN, m, "mean", *v);
            let claim = Claim {
                doc: String::new(),
                text: String::new(),
                figure: figure.clone(),
                series: sr.clone(),
                x: None,
                metric: m.clone(),
                statistic: format!("curve:{e}"),
                decimals: 0,
                value: String::new(),
            };
            assert_eq!(compute_curve(&c, &claim).unwrap(), *v);
        }
    }
    // Each row's (statistic prefix, column) pairs of paired.csv and improvement.csv.
    for (file, stats) in [
        (
            "paired.csv",
            [
                ("paired_mean", "mean_diff"),
                ("paired_ci_lo", "ci_lo"),
                ("paired_ci_hi", "ci_hi"),
            ],
        ),
        (
            "improvement.csv",
            [
                ("poi", "poi"),
                ("poi_ci_lo", "ci_lo"),
                ("poi_ci_hi", "ci_hi"),
            ],
        ),
    ] {
        let t = read(file);
        for r in &t.rows {
            let (m, sr, x, b) = (
                col(&t, r, "metric"),
                col(&t, r, "series"),
                num(&t, r, "x"),
                col(&t, r, "baseline"),
            );
            for (stat, c) in stats {
                check(&sr, x, &m, &format!("{stat}:{b}"), num(&t, r, c));
            }
        }
    }
    checked
}

#[test]
fn the_checker_recomputes_every_number_of_the_tables_of_a_quick_figure() {
    let out = scratch("claims", "tables");
    reproduce_tiny("7", &out);
    let n = tables_agree_with_the_checker(&out.join("fig7"));
    assert!(n > 50, "only {n} numbers checked");
    let _ = fs::remove_dir_all(&out);
}

/// The committed full-size figures (those merged with per-seed scores).
#[test]
fn the_checker_recomputes_every_number_of_the_committed_tables() {
    let root = repo().join("results/full");
    let Ok(dirs) = fs::read_dir(&root) else {
        return;
    };
    for d in dirs.flatten() {
        let dir = d.path();
        if dir.join("scores.csv").exists() {
            let n = tables_agree_with_the_checker(&dir);
            assert!(n > 0, "{dir:?}: nothing checked");
        }
    }
}

#[test]
fn non_finite_scores_are_dropped_as_the_tables_drop_them() {
    let mut sc = synthetic("A", "processed_pct", &[1.0, 2.0, f64::NAN]);
    sc.extend(synthetic("B", "processed_pct", &[0.5, f64::NAN, 4.0]));
    assert_eq!(stat(&sc, "A", "processed_pct", "mean").unwrap(), 1.5);
    assert_eq!(stat(&sc, "A", "processed_pct", "n").unwrap(), 2.0);
    // Paired over the seeds both have finite: only the first (1 − 0.5).
    assert_eq!(
        stat(&sc, "A", "processed_pct", "paired_mean:B").unwrap(),
        0.5
    );
    // PoI over finite values: A {1, 2} vs B {0.5, 4}: 2 of 4 pairs.
    assert_eq!(stat(&sc, "A", "processed_pct", "poi:B").unwrap(), 0.5);
    let none = synthetic("C", "processed_pct", &[f64::NAN]);
    assert!(stat(&none, "C", "processed_pct", "mean").is_err());
}
