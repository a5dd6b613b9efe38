//! The evidence beside a figure's table (`reproduce::evidence`, docs/REPRODUCTION.md
//! "Statistics"): per-seed scores, per-episode values, paired differences,
//! probability of improvement, the normalised score and Fig. 7's marl-eval
//! JSON, each checked against a computation of its own (by hand, by
//! enumeration, or from the point files directly).

use serde_json::Value;
use std::fs;
use std::path::Path;
use uavmec::experiments::reproduce::evidence::{
    improvement_rows, marl_eval_json, paired_rows, EpisodeValues, EPISODE_COLUMNS,
    IMPROVEMENT_COLUMNS, PAIRED_COLUMNS,
};
use uavmec::report::claims::{parse_scores, Score, SCORE_COLUMNS};
use uavmec::report::csv::CsvTable;
use uavmec::report::stats::{mean, t_interval, IntervalKind};

mod common;
use common::{reproduce_tiny, scratch};

fn score(series: &str, seed: u64, metric: &str, value: f64) -> Score {
    Score {
        figure: "7".into(),
        series: series.into(),
        x: f64::NAN,
        seed,
        metric: metric.into(),
        value,
    }
}

/// P(X > Y) by enumeration of every pair, ties ½.
fn poi_by_hand(x: &[f64], y: &[f64]) -> f64 {
    let pairs = x.iter().flat_map(|a| y.iter().map(move |b| (a, b)));
    let wins: f64 = pairs
        .map(|(a, b)| f64::from(u8::from(a > b)) + 0.5 * f64::from(u8::from(a == b)))
        .sum();
    wins / (x.len() * y.len()) as f64
}

#[test]
fn paired_differences_and_improvement_against_hand_computations() {
    let gat = [91.0, 90.0, 92.5, 89.0, 93.0, 90.5];
    let greedy = [89.0, 90.5, 90.0, 88.0, 91.0, 89.5];
    let vor = [91.5, 91.0, 92.0, 90.0, 92.0, 91.0];
    let mappo = [90.0, 90.0, 93.0, 88.5, 89.0, 91.0];
    let mut sc = Vec::new();
    for i in 0..6 {
        let seed = 10 * i as u64;
        sc.push(score("GAT-EPS-PPO (test)", seed, "processed_pct", gat[i]));
        sc.push(score("MAPPO (test)", seed, "processed_pct", mappo[i]));
        sc.push(score("voronoi-greedy", seed, "processed_pct", vor[i]));
        // greedy lacks seed 50: only five pairs.
        if i < 5 {
            sc.push(score("greedy", seed, "processed_pct", greedy[i]));
        }
        // Training scores and a lower-is-better metric.
        sc.push(score("GAT-EPS-PPO", seed, "collisions", i as f64));
        sc.push(score("MAPPO", seed, "collisions", 2.0));
    }
    let tested = |s: &str| s.ends_with(" (test)") || !s.contains("PPO");
    let eps: Vec<EpisodeValues> = (0..6)
        .flat_map(|i| {
            let seed = 10 * i as u64;
            [("GAT-EPS-PPO (test)", 1.0), ("voronoi-greedy", 0.0)].map(|(name, shift)| {
                EpisodeValues {
                    series: name.into(),
                    x: f64::NAN,
                    seed,
                    metric: "processed_pct".into(),
                    values: vec![i as f64 + shift, 2.0 * shift],
                }
            })
        })
        .collect();
    let rows = paired_rows(&sc, &tested, &eps);
    let find = |series: &str, base: &str| {
        rows.iter()
            .find(|r| r.series == series && r.baseline == base)
            .unwrap_or_else(|| panic!("{series} − {base}"))
    };
    // Against greedy: 5 seeds in common → Student's t of the 5 differences.
    let g = find("GAT-EPS-PPO (test)", "greedy");
    let d: Vec<f64> = (0..5).map(|i| gat[i] - greedy[i]).collect();
    let t = t_interval(&d, 0.95);
    assert_eq!(g.n_seeds, 5);
    assert!((g.mean_diff - mean(&d)).abs() < 1e-12);
    assert_eq!((g.ci_kind, g.ci), (IntervalKind::StudentT, (t.lo, t.hi)));
    assert_eq!(g.n_episodes, 0, "no episodes kept for greedy");
    // Against voronoi-greedy: 6 seeds → bootstrap; pooled episodes 12, each differing by 1 or 2.
    let v = find("GAT-EPS-PPO (test)", "voronoi-greedy");
    let d: Vec<f64> = (0..6).map(|i| gat[i] - vor[i]).collect();
    assert_eq!((v.n_seeds, v.ci_kind), (6, IntervalKind::Bootstrap));
    assert!((v.mean_diff - mean(&d)).abs() < 1e-12);
    assert!(v.ci.0 < v.mean_diff && v.mean_diff < v.ci.1);
    let lo = d.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        lo <= v.ci.0 && v.ci.1 <= hi,
        "a bootstrap of the mean stays in the range"
    );
    assert_eq!(v.n_episodes, 12);
    assert!((v.episode_mean_diff - 1.5).abs() < 1e-12);
    let pooled: Vec<f64> = (0..6).flat_map(|_| [1.0, 2.0]).collect();
    let pt = t_interval(&pooled, 0.95);
    assert_eq!(v.episode_ci, (pt.lo, pt.hi));
    // Heuristics and training rows are not paired.
    assert!(rows
        .iter()
        .all(|r| r.series != "voronoi-greedy" && r.series != "GAT-EPS-PPO"));

    let imp = improvement_rows(&sc, &tested);
    let find = |series: &str, base: &str| {
        imp.iter()
            .find(|r| r.series == series && r.baseline == base)
            .unwrap_or_else(|| panic!("{series} vs {base}"))
    };
    let m = find("GAT-EPS-PPO (test)", "MAPPO (test)");
    assert!((m.poi - poi_by_hand(&gat, &mappo)).abs() < 1e-12);
    assert!(
        m.ci.0 <= m.poi && m.poi <= m.ci.1,
        "6 seeds each: a bootstrap CI"
    );
    let g = find("GAT-EPS-PPO (test)", "greedy");
    assert!((g.poi - poi_by_hand(&gat, &greedy[..5])).abs() < 1e-12);
    assert!(
        g.ci.0.is_nan() && g.ci.1.is_nan(),
        "5 greedy seeds: no 95 % CI claimed"
    );
    // Collisions: fewer is better, P(X < Y): seeds 0, 1 beat 2, seed 2 ties.
    let c = find("GAT-EPS-PPO", "MAPPO");
    assert!((c.poi - 2.5 / 6.0).abs() < 1e-12, "{}", c.poi);
    // Training rows are never compared with test rows.
    assert!(imp
        .iter()
        .all(|r| !(r.series == "GAT-EPS-PPO" && r.baseline.contains("test"))));
    assert!(imp.iter().all(|r| r.series.starts_with("GAT-EPS-PPO")));

    // marl-eval layout: env → task → algo → run → step_k / absolute_metrics.
    let j = marl_eval_json(
        "t",
        "processed_pct",
        2,
        &[("A".into(), vec![(7, vec![1.0, 2.0, 3.0], vec![9.0, 8.0])])],
    );
    let run = &j["uavmec"]["t"]["A"]["run_0"];
    assert_eq!(run["step_0"]["step_count"], 2);
    assert_eq!(run["step_1"]["step_count"], 3);
    assert_eq!(run["step_1"]["processed_pct"], serde_json::json!([3.0]));
    assert_eq!(
        run["absolute_metrics"]["processed_pct"],
        serde_json::json!([9.0, 8.0])
    );
}

fn read(p: &Path) -> CsvTable {
    CsvTable::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn point(out: &Path, key: &str) -> Value {
    let p = out.join(format!("points/eval/{key}.json"));
    serde_json::from_slice(&fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap()
}

fn header(t: &CsvTable) -> Vec<&str> {
    t.header.iter().map(String::as_str).collect()
}

/// `reproduce --fig 7,gat2x2` at tiny sizes: every file of the evidence is
/// recomputed from the point files themselves.
#[test]
fn quick_figures_write_scores_episodes_pairs_and_marl_eval_json() {
    let out = scratch("evidence", "quick");
    reproduce_tiny("7,gat2x2", &out);
    let d7 = out.join("fig7");
    let scores = read(&d7.join("scores.csv"));
    assert_eq!(header(&scores), SCORE_COLUMNS);
    let sc = parse_scores(&scores).unwrap();
    // processed %: 5 learners' training finals + their 5 test rows + 4 heuristics, 2 seeds each.
    assert_eq!(sc.len(), (5 + 5 + 4) * 2);
    let test_key = |algo: &str, seed: u64| format!("{algo}__default__s{seed}__e1__default__k1");
    let heur_key = |h: &str, seed: u64| format!("{h}__s{seed}__default__k1");
    let mean_of = |p: &Value| p["mean"]["processed_pct"].as_f64().unwrap();
    let mut diffs = Vec::new();
    let mut pooled = Vec::new();
    for seed in [0, 10000] {
        let gat = point(&out, &test_key("gat-eps-ppo", seed));
        let greedy = point(&out, &heur_key("greedy", seed));
        let row = |series: &str| {
            sc.iter()
                .find(|r| r.series == series && r.seed == seed)
                .unwrap_or_else(|| panic!("{series} {seed}"))
                .value
        };
        assert_eq!(row("GAT-EPS-PPO (test)"), mean_of(&gat));
        assert_eq!(row("greedy"), mean_of(&greedy));
        diffs.push(mean_of(&gat) - mean_of(&greedy));
        let e = |p: &Value| -> Vec<f64> {
            p["episodes"]["processed_pct"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        pooled.extend(e(&gat).iter().zip(e(&greedy)).map(|(a, b)| a - b));
        // Training final = the mean of metrics.csv's last window (3 > 1 episode: the one episode).
        let m = read(&out.join(format!(
            "runs/gat-eps-ppo__default__s{seed}__e1/metrics.csv"
        )));
        assert_eq!(
            row("GAT-EPS-PPO"),
            m.column_f64("processed_pct").unwrap()[0]
        );
    }
    let eps = read(&d7.join("episodes.csv"));
    assert_eq!(header(&eps), EPISODE_COLUMNS);
    assert_eq!(
        eps.rows.len(),
        (5 + 4) * 2,
        "tested series × seeds × 1 episode"
    );
    let paired = read(&d7.join("paired.csv"));
    assert_eq!(header(&paired), PAIRED_COLUMNS);
    let col = |t: &CsvTable, c: &str| t.column_index(c).unwrap();
    let r = paired
        .rows
        .iter()
        .find(|r| {
            r[col(&paired, "series")] == "GAT-EPS-PPO (test)"
                && r[col(&paired, "baseline")] == "greedy"
        })
        .expect("a paired row");
    let num = |r: &[String], t: &CsvTable, c: &str| r[col(t, c)].parse::<f64>().unwrap();
    assert!((num(r, &paired, "mean_diff") - mean(&diffs)).abs() < 1e-9);
    assert_eq!(r[col(&paired, "ci_kind")], "t");
    assert_eq!(num(r, &paired, "n_episodes"), 2.0);
    assert!((num(r, &paired, "episode_mean_diff") - mean(&pooled)).abs() < 1e-9);
    // table.csv: t interval and range at 2 seeds, the normalised score from greedy and oracle.
    let t = read(&d7.join("table.csv"));
    let row = |series: &str| {
        t.rows
            .iter()
            .find(|r| r[col(&t, "series")] == series && r[col(&t, "metric")] == "processed_pct")
            .unwrap()
            .clone()
    };
    let g = row("GAT-EPS-PPO (test)");
    let (gm, grm, om) = (
        num(&g, &t, "mean"),
        num(&row("greedy"), &t, "mean"),
        num(&row("oracle"), &t, "mean"),
    );
    assert!((num(&g, &t, "normalized") - (gm - grm) / (om - grm)).abs() < 1e-9);
    assert_eq!(g[col(&t, "mean_ci_kind")], "t");
    assert_eq!(g[col(&t, "iqm_ci_kind")], "range");
    let v: Vec<f64> = sc
        .iter()
        .filter(|r| r.series == "GAT-EPS-PPO (test)")
        .map(|r| r.value)
        .collect();
    assert_eq!(num(&g, &t, "iqm_ci_lo"), v[0].min(v[1]));
    assert_eq!(num(&g, &t, "iqm_ci_hi"), v[0].max(v[1]));
    let md = fs::read_to_string(d7.join("table.md")).unwrap();
    for w in [
        "95 % t",
        "range",
        "Paired differences",
        "Probability of improvement",
    ] {
        assert!(md.contains(w), "table.md lacks {w}");
    }
    // Fig. 7 as marl-eval JSON, parsed back.
    let j: Value = serde_json::from_slice(&fs::read(d7.join("marl_eval.json")).unwrap()).unwrap();
    let algos = j["uavmec"]["table2-M10"].as_object().unwrap();
    assert_eq!(algos.len(), 5);
    let run = &algos["GAT-EPS-PPO"]["run_1"];
    let m = read(&out.join("runs/gat-eps-ppo__default__s10000__e1/metrics.csv"));
    assert_eq!(run["step_0"]["step_count"], 1);
    assert_eq!(
        run["step_0"]["processed_pct"][0].as_f64(),
        Some(m.column_f64("processed_pct").unwrap()[0])
    );
    let gat = point(&out, &test_key("gat-eps-ppo", 10000));
    assert_eq!(
        run["absolute_metrics"]["processed_pct"],
        gat["episodes"]["processed_pct"]
    );
    // The 2×2: GAT vs no GAT at nav off and on, from scores.csv by enumeration.
    let d = out.join("figgat2x2");
    let sc = parse_scores(&read(&d.join("scores.csv"))).unwrap();
    let imp = read(&d.join("improvement.csv"));
    assert_eq!(header(&imp), IMPROVEMENT_COLUMNS);
    for x in [0.0, 1.0] {
        let vals = |series: &str| -> Vec<f64> {
            sc.iter()
                .filter(|r| r.series == series && r.x == x && r.metric == "processed_pct")
                .map(|r| r.value)
                .collect()
        };
        let r = imp
            .rows
            .iter()
            .find(|r| {
                r[col(&imp, "baseline")] == "EPS-PPO"
                    && r[col(&imp, "metric")] == "processed_pct"
                    && r[col(&imp, "x")].parse::<f64>().unwrap() == x
            })
            .expect("GAT vs no GAT");
        assert_eq!(r[col(&imp, "series")], "GAT-EPS-PPO");
        let want = poi_by_hand(&vals("GAT-EPS-PPO"), &vals("EPS-PPO"));
        assert!((num(r, &imp, "poi") - want).abs() < 1e-12);
    }
    assert!(d.join("episodes.csv").is_file());
    let _ = fs::remove_dir_all(&out);
}
