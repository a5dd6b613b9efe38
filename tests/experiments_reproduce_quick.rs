//! `uavmec reproduce` / `uavmec merge` at tiny sizes: files written, columns as
//! documented (docs/REPRODUCTION.md), numbers finite, re-runs skip done points,
//! and `--shard` + `merge` gives byte-identical tables to one unsharded run.

use std::fs;
use std::path::{Path, PathBuf};
use uavmec::experiments::reproduce::merge::{CURVE_COLUMNS, TABLE_COLUMNS};
use uavmec::experiments::reproduce::plan::{self, EXTRA_FIGURES, FIGURES};
use uavmec::experiments::reproduce::seeds::SeedSet;
use uavmec::experiments::reproduce::{exec, Scale};
use uavmec::report::csv::CsvTable;

mod common;
use common::{uavmec, TINY};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uavmec-repro-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> String {
    let (c, out, err) = uavmec(args);
    assert_eq!(c, 0, "uavmec {args:?} failed:\n{out}\n{err}");
    out
}

fn header(t: &CsvTable) -> Vec<&str> {
    t.header.iter().map(String::as_str).collect()
}

fn check_table(dir: &Path) -> CsvTable {
    let t = CsvTable::read(&dir.join("table.csv")).unwrap();
    assert_eq!(header(&t), TABLE_COLUMNS);
    assert!(!t.rows.is_empty());
    for col in [
        "mean",
        "iqm",
        "mean_ci_lo",
        "mean_ci_hi",
        "iqm_ci_lo",
        "iqm_ci_hi",
    ] {
        for v in t.column_f64(col).unwrap() {
            assert!(v.is_finite(), "{}: {col} = {v}", dir.display());
        }
    }
    let (lo, hi, m) = (
        t.column_f64("mean_ci_lo").unwrap(),
        t.column_f64("mean_ci_hi").unwrap(),
        t.column_f64("mean").unwrap(),
    );
    for i in 0..m.len() {
        assert!(
            lo[i] <= m[i] + 1e-9 && m[i] <= hi[i] + 1e-9,
            "CI does not hold the mean"
        );
    }
    assert!(fs::read_to_string(dir.join("table.md"))
        .unwrap()
        .contains("QUICK"));
    t
}

fn svg(path: &Path) {
    let s = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        s.contains("<svg") && s.trim_end().ends_with("</svg>"),
        "{}",
        path.display()
    );
    assert!(
        !s.contains("NaN") && !s.contains("inf"),
        "{}",
        path.display()
    );
}

fn mean_of(t: &CsvTable, series: &str, metric: &str) -> Vec<f64> {
    let (s, m) = (
        t.column_index("series").unwrap(),
        t.column_index("metric").unwrap(),
    );
    let c = t.column_index("mean").unwrap();
    t.rows
        .iter()
        .filter(|r| r[s] == series && r[m] == metric)
        .map(|r| r[c].parse().unwrap())
        .collect()
}

#[test]
fn quick_figures_write_documented_files_and_shards_merge_to_the_same_table() {
    let out = tmp("all");
    let o = out.to_str().unwrap();
    let mut args = vec!["reproduce", "--fig", "7,9,10,11", "--out", o, "--jobs", "2"];
    args.extend(TINY);
    let first = run(&args);
    assert!(first.contains("0 failed"), "{first}");

    // Fig. 7: learning curves of the five learners + heuristic references,
    // and every learner's models on their seeds' test episodes.
    let d7 = out.join("fig7");
    let t7 = check_table(&d7);
    for s in [
        "GAT-EPS-PPO",
        "EPS-PPO",
        "GAT-EPS-PPO (test)",
        "MAPPO (test)",
        "MADDPG",
        "IPPO",
        "MAPPO",
        "hover",
        "greedy",
        "voronoi-greedy",
        "oracle",
    ] {
        let v = mean_of(&t7, s, "processed_pct");
        assert_eq!(v.len(), 1, "{s}");
        assert!((0.0..=100.0).contains(&v[0]), "{s}: {}", v[0]);
    }
    // The references are what SPEC §4 says about this world (hover ≪ greedy < oracle).
    let (h, g, or) = (
        mean_of(&t7, "hover", "processed_pct")[0],
        mean_of(&t7, "greedy", "processed_pct")[0],
        mean_of(&t7, "oracle", "processed_pct")[0],
    );
    assert!(
        h < 60.0 && g > 75.0 && or > g,
        "hover {h}, greedy {g}, oracle {or}"
    );
    let c7 = CsvTable::read(&d7.join("curves.csv")).unwrap();
    assert_eq!(header(&c7), CURVE_COLUMNS);
    assert_eq!(c7.rows.len(), 5, "5 learners × 1 episode");
    for v in c7.column_f64("mean").unwrap() {
        assert!(v.is_finite());
    }
    svg(&d7.join("processed_pct.svg"));

    // Fig. 9–10: one traced test episode.
    let d9 = out.join("fig9");
    let tr = CsvTable::read(&d9.join("trajectories.csv")).unwrap();
    assert_eq!(header(&tr), ["kind", "id", "slot", "x_m", "y_m"]);
    assert_eq!(tr.rows.len(), (10 + 50) * 81, "(M + N) × (T + 1) positions");
    for c in ["x_m", "y_m"] {
        assert!(tr
            .column_f64(c)
            .unwrap()
            .iter()
            .all(|v| (0.0..=250.0).contains(v)));
    }
    svg(&d9.join("start.svg"));
    // Its per-seed scores: the traced episode's metrics, of the seed-0 model.
    let s9 = CsvTable::read(&d9.join("scores.csv")).unwrap();
    let seed = s9.column_index("seed").unwrap();
    assert!(s9.rows.len() >= 7 && s9.rows.iter().all(|r| r[seed] == "0"));
    svg(&d9.join("trajectories.svg"));
    let d10 = out.join("fig10");
    let cov = CsvTable::read(&d10.join("coverage.csv")).unwrap();
    assert_eq!(header(&cov), ["ix", "iy", "x_m", "y_m", "covered_frac"]);
    assert_eq!(cov.rows.len(), 25 * 25, "10 m cells over 250 m");
    let f = cov.column_f64("covered_frac").unwrap();
    assert!(f.iter().all(|v| (0.0..=1.0).contains(v)) && f.iter().any(|&v| v > 0.0));
    svg(&d10.join("coverage.svg"));

    // Fig. 11: 10 radii for GAT-EPS-PPO and the four heuristics.
    let d11 = out.join("fig11");
    let t11 = check_table(&d11);
    assert_eq!(t11.rows.len(), 5 * 10);
    let greedy = mean_of(&t11, "greedy", "processed_pct");
    assert!(
        greedy[9] > greedy[0],
        "a 50 m radius serves more than 5 m: {greedy:?}"
    );
    svg(&d11.join("processed_pct.svg"));

    // `merge --redraw` draws every figure from its CSVs alone, byte for byte
    // as the merge did, and touches no CSV.
    let files = [
        "fig7/processed_pct.svg",
        "fig7/processed_pct.png",
        "fig9/start.svg",
        "fig9/trajectories.png",
        "fig10/coverage.svg",
        "fig11/processed_pct.svg",
        "fig11/processed_pct.png",
    ];
    let before: Vec<Vec<u8>> = files
        .iter()
        .map(|f| fs::read(out.join(f)).unwrap())
        .collect();
    let csv_before = fs::read(d11.join("table.csv")).unwrap();
    for f in files {
        fs::remove_file(out.join(f)).unwrap();
    }
    fs::rename(out.join("points"), out.join("points.away")).unwrap();
    let mut r = vec!["merge", "--redraw", "--fig", "7,9,10,11", "--out", o];
    r.extend(TINY);
    let redraw = run(&r);
    assert!(redraw.contains("fig 11: redrew 2 figure files"), "{redraw}");
    fs::rename(out.join("points.away"), out.join("points")).unwrap();
    for (f, b) in files.iter().zip(&before) {
        assert!(
            &fs::read(out.join(f)).unwrap() == b,
            "{f} redrawn differently"
        );
    }
    assert_eq!(fs::read(d11.join("table.csv")).unwrap(), csv_before);
    let s7 = fs::read_to_string(d7.join("processed_pct.svg")).unwrap();
    assert!(s7.contains("quick (not trained to size)") && s7.contains("band: ± 1 sd"));

    // A re-run finds every point done.
    let again = run(&args);
    assert!(again.starts_with("ran 0 points"), "{again}");

    // A point made with another config is stale and runs again, and so do the
    // evaluations of a model trained again; so does a file with no config.
    let model = "gat-eps-ppo__default__s0__e1";
    let tp = out.join(format!("points/train/{model}.json"));
    let mut p: serde_json::Value = serde_json::from_slice(&fs::read(&tp).unwrap()).unwrap();
    p["config"]["env"]["num_slots"] = 79.into();
    fs::write(&tp, p.to_string()).unwrap();
    let ep = out.join("points/eval/greedy__s0__default__k1.json");
    let mut e: serde_json::Value = serde_json::from_slice(&fs::read(&ep).unwrap()).unwrap();
    e.as_object_mut().unwrap().remove("config");
    fs::write(&ep, e.to_string()).unwrap();
    let model_evals: Vec<PathBuf> = fs::read_dir(out.join("points/eval"))
        .unwrap()
        .map(|f| f.unwrap().path())
        .filter(|f| f.to_str().unwrap().contains(&format!("{model}__")))
        .collect();
    assert!(!model_evals.is_empty());
    let third = run(&args);
    let want = 2 + model_evals.len();
    assert!(
        third.starts_with(&format!("ran {want} points"))
            && third.contains(&format!("({want} of them stale")),
        "{third}"
    );
    let p: serde_json::Value = serde_json::from_slice(&fs::read(&tp).unwrap()).unwrap();
    assert_eq!(p["config"]["env"]["num_slots"], 80);
    let e: serde_json::Value = serde_json::from_slice(&fs::read(&ep).unwrap()).unwrap();
    assert!(e["config"].is_object());
    assert!(run(&args).starts_with("ran 0 points"));

    // A field added since whose default keeps the old behaviour
    // (config::NEUTRAL_FIELDS) does not make older points stale.
    let other = out.join("points/train/gat-eps-ppo__default__s10000__e1.json");
    let mut p: serde_json::Value = serde_json::from_slice(&fs::read(&other).unwrap()).unwrap();
    let reward = p["config"]["env"]["reward"].as_object_mut().unwrap();
    assert!(reward.remove("abandon_penalty").is_some());
    // Nor does another learner's section: this GAT-EPS-PPO point does not
    // read `algo.maddpg` (AlgoName::sections).
    p["config"]["algo"]["maddpg"]["lr"] = 0.5.into();
    // Keep the file's time: a training point newer than its evaluations makes them stale.
    let mtime = fs::metadata(&other).unwrap().modified().unwrap();
    fs::write(&other, p.to_string()).unwrap();
    fs::File::options()
        .write(true)
        .open(&other)
        .unwrap()
        .set_modified(mtime)
        .unwrap();
    let fourth = run(&args);
    assert!(fourth.starts_with("ran 0 points"), "{fourth}");

    // A clone: git writes files in path order, so every training point is then
    // newer than its evaluations. The model's `wall_s` each evaluation records,
    // not the file times, keeps them current.
    for f in fs::read_dir(out.join("points/train")).unwrap() {
        let f = f.unwrap().path();
        let bytes = fs::read(&f).unwrap();
        fs::write(&f, bytes).unwrap();
    }
    let cloned = run(&args);
    assert!(cloned.starts_with("ran 0 points"), "{cloned}");
    // Nor are checkpoints committed: with every point done, none is missed.
    for d in fs::read_dir(out.join("runs")).unwrap() {
        let ckpt = d.unwrap().path().join("checkpoint");
        if ckpt.is_dir() {
            fs::remove_dir_all(ckpt).unwrap();
        }
    }
    assert!(run(&args).starts_with("ran 0 points"));
    // One evaluation to run and no checkpoint of its model: the model is trained
    // again (deterministic: the same curve), then every evaluation of it runs,
    // giving the same numbers.
    let columns = |f: &Path| -> Vec<Vec<f64>> {
        let t = CsvTable::read(f).unwrap();
        t.header
            .iter()
            .filter(|c| *c != "wall_s")
            .map(|c| t.column_f64(c).unwrap())
            .collect()
    };
    let metrics = out.join(format!("runs/{model}/metrics.csv"));
    let curve = columns(&metrics);
    let read =
        |f: &Path| -> serde_json::Value { serde_json::from_slice(&fs::read(f).unwrap()).unwrap() };
    let kept = read(&model_evals[0]);
    fs::remove_file(&model_evals[0]).unwrap();
    let fifth = run(&args);
    let want = 1 + model_evals.len();
    assert!(
        fifth.starts_with(&format!("ran {want} points"))
            && fifth.contains("1 models trained again"),
        "{fifth}"
    );
    assert_eq!(columns(&metrics), curve);
    let again = read(&model_evals[0]);
    assert_eq!(again["episodes"], kept["episodes"]);
    assert_ne!(again["model_wall_s"], kept["model_wall_s"]);
    assert!(run(&args).starts_with("ran 0 points"));

    // Two shards per stage, then merge: the same bytes as the unsharded run.
    let sh = tmp("shard");
    let s = sh.to_str().unwrap();
    for stage in ["train", "eval"] {
        for k in ["0/2", "1/2"] {
            let mut a = vec!["reproduce", "--fig", "11", "--out", s, "--jobs", "1"];
            a.extend(["--stage", stage, "--shard", k]);
            a.extend(TINY);
            run(&a);
        }
    }
    let mut m = vec!["merge", "--fig", "11", "--out", s];
    m.extend(TINY);
    run(&m);
    assert_eq!(
        fs::read(sh.join("fig11/table.csv")).unwrap(),
        fs::read(d11.join("table.csv")).unwrap()
    );
    // Fig. 11 only evaluates, yet its cost counts the training of the models
    // it evaluates: without one model's training point, one point is missing.
    let points = |t: &str| -> (usize, usize) {
        let after = t.split("Points: ").nth(1).expect("a Points: line");
        let mut w = after.split_whitespace();
        let done = w.next().unwrap().parse().unwrap();
        assert_eq!(w.next(), Some("of"));
        (done, w.next().unwrap().parse().unwrap())
    };
    let (done, all) = points(&fs::read_to_string(sh.join("fig11/table.md")).unwrap());
    assert_eq!(done, all);
    fs::remove_file(sh.join("points/train/gat-eps-ppo__default__s0__e1.json")).unwrap();
    run(&m);
    let table = fs::read_to_string(sh.join("fig11/table.md")).unwrap();
    assert_eq!(points(&table), (all - 1, all), "{table}");
    // Merging where no point of a figure exists (wrong --out) keeps the
    // figure already there and fails.
    fs::rename(sh.join("points"), sh.join("points.away")).unwrap();
    let mut m2 = vec!["merge", "--fig", "11", "--out", s];
    m2.extend(TINY);
    let (code, _, err) = uavmec(&m2);
    assert_ne!(code, 0);
    assert!(
        err.contains("fig 11: none of its") && err.contains("is kept"),
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(sh.join("fig11/table.md")).unwrap(),
        table
    );
    let _ = fs::remove_dir_all(&out);
    let _ = fs::remove_dir_all(&sh);
}

#[test]
fn plans_are_consistent_at_full_size() {
    // Today's full size is 10 headline and 5 other seeds of the evaluation set
    // (what `results/full` holds); --quick stays on the tuning seeds.
    let d = Scale::full();
    assert_eq!(
        (d.seeds, d.headline_seeds, d.seed_set),
        (5, 10, SeedSet::Evaluation)
    );
    assert_eq!(Scale::quick().seed_set, SeedSet::Tuning);
    // The checks below on readable keys (seed 0): the tuning set, 3 and 5 seeds.
    let s = Scale {
        seeds: 3,
        headline_seeds: 5,
        seed_set: SeedSet::Tuning,
        ..Scale::full()
    };
    let figs: Vec<_> = FIGURES
        .iter()
        .chain(EXTRA_FIGURES.iter())
        .map(|id| plan::figure(id, &s).unwrap())
        .collect();
    let by_id = |id: &str| figs.iter().find(|f| f.id == id).unwrap();
    assert_eq!(figs[1].trains.len(), 5 * 5, "Fig. 7: 5 learners × 5 seeds");
    assert_eq!(figs[7].trains.len(), 10 * 3, "Fig. 13: M = 1..10 × 3 seeds");
    let (ts, es) = plan::points_of(&figs);
    let keys: std::collections::BTreeSet<&str> = ts.iter().map(|t| t.key.as_str()).collect();
    // Training points come figure by figure, each once: Fig. 6's first, so a
    // long `--all` finishes the headline models before the sweeps.
    assert_eq!(keys.len(), ts.len());
    let fig6: std::collections::BTreeSet<&str> =
        figs[0].trains.iter().map(|t| t.key.as_str()).collect();
    let first: std::collections::BTreeSet<&str> =
        ts[..fig6.len()].iter().map(|t| t.key.as_str()).collect();
    assert_eq!(figs[0].id, "6");
    assert_eq!(first, fig6);
    // An overlay equal to the defaults is the shared `default` point: Fig. 13 at
    // M = 10 and the trade-off at w1 = 0.2 reuse the headline runs.
    let fig13: std::collections::BTreeSet<&str> =
        figs[7].trains.iter().map(|t| t.key.as_str()).collect();
    assert!(fig13.contains("gat-eps-ppo__default__s0__e900"));
    assert!(fig13.contains("gat-eps-ppo__M9__s0__e900"));
    assert!(!keys
        .iter()
        .any(|k| k.contains("__M10__") || k.contains("__w1-0p2__")));
    assert!(keys.contains("ippo__w1-0p35__s0__e900"));
    // No two keys train the same thing: the literal figure's w1 = w2 = 0.5 is the
    // trade-off's w1 = 0.5 point.
    let mut same: std::collections::BTreeMap<String, &str> = Default::default();
    for t in &ts {
        let what = format!("{:?} {} {} {}", t.algo, t.overlay, t.seed, t.episodes);
        if let Some(k) = same.insert(what, &t.key) {
            panic!("{k} and {} train the same config", t.key);
        }
    }
    let literal: std::collections::BTreeSet<&str> =
        figs[13].trains.iter().map(|t| t.key.as_str()).collect();
    assert!(
        literal.contains("gat-eps-ppo__w1-0p5__s0__e900"),
        "{literal:?}"
    );
    // The ablation removes literal's three choices with literal's own points,
    // and only `--fig ablation` plans it.
    let ablation: std::collections::BTreeSet<&str> = by_id("ablation")
        .trains
        .iter()
        .map(|t| t.key.as_str())
        .collect();
    assert_eq!(
        ablation.len(),
        12 * 3,
        "ablation: defaults + 11 removals × 3 seeds"
    );
    for k in &literal {
        assert!(k.contains("__literal__") || ablation.contains(k), "{k}");
    }
    assert!(
        !FIGURES.contains(&"ablation"),
        "--all leaves the ablation out"
    );
    for e in &es {
        if let Some(k) = e.needs() {
            assert!(keys.contains(k), "{} needs the unplanned {k}", e.key);
        }
        assert!(e.episodes == 400 || e.episodes == 1);
    }
    // Seeds of one series never share a training or test episode.
    let seeds: std::collections::BTreeSet<u64> = ts.iter().map(|t| t.seed).collect();
    let v: Vec<u64> = seeds.into_iter().collect();
    assert!(v.windows(2).all(|w| w[1] - w[0] >= 900 + 400));
    // Shards partition the points.
    let a = exec::shard(&es, 0, 3);
    let b = exec::shard(&es, 1, 3);
    let c = exec::shard(&es, 2, 3);
    assert_eq!(a.len() + b.len() + c.len(), es.len());
    assert!(plan::figure("nope", &s).is_none());
}

/// The test base (`train.seed`, `eval.seed_offset`) an evaluation point of
/// `figs` plays, from the config it resolves to.
/// The training run whose model the evaluation `key` of figure `f` tests.
fn run_of<'a>(f: &'a plan::Figure, key: &str) -> &'a str {
    f.evals
        .iter()
        .find(|e| e.key == key)
        .unwrap()
        .needs()
        .unwrap()
}

fn test_base(figs: &[plan::Figure], key: &str) -> (u64, u64) {
    let (ts, es) = plan::points_of(figs);
    let e = es.iter().find(|e| e.key == key).expect("planned");
    let model = e
        .needs()
        .map(|k| ts.iter().find(|t| t.key == k).expect("trained"));
    let c = exec::eval_fingerprint(e, model).unwrap();
    let u = |p: &str| c.pointer(p).and_then(serde_json::Value::as_u64).unwrap();
    (u("/train/seed"), u("/eval/seed_offset"))
}

/// Every model a figure trains or uses is tested (Fig. 11 and robustness: all
/// headline seeds, not the first `--seeds`), and every heuristic reference
/// plays the same seeds' test episodes as the learners beside it, so the
/// differences are paired; the GAT 2×2 reuses the headline and ablation points.
#[test]
fn every_model_is_tested_beside_heuristics_on_the_same_test_episodes() {
    use plan::Draw;
    for set in [SeedSet::Tuning, SeedSet::Evaluation] {
        let s = Scale {
            seeds: 5,
            headline_seeds: 10,
            seed_set: set,
            ..Scale::full()
        };
        let fig = |id: &str| plan::figure(id, &s).unwrap();
        let (f7, f11, fr, g, ab) = (
            fig("7"),
            fig("11"),
            fig("robust-links"),
            fig("gat2x2"),
            fig("ablation"),
        );
        let Draw::Curves {
            series,
            refs,
            tests,
            ..
        } = &f7.draw
        else {
            panic!("Fig. 7 draws curves")
        };
        let runs = |label: &str| -> Vec<String> {
            series
                .iter()
                .find(|c| c.label == label)
                .unwrap()
                .runs
                .clone()
        };
        assert_eq!(series.len(), 5, "GAT-EPS-PPO, EPS-PPO, MADDPG, IPPO, MAPPO");
        let figs = [f7.clone()];
        for (c, (label, keys)) in series.iter().zip(tests) {
            assert_eq!(&c.label, label);
            assert_eq!(keys.len(), 10, "{label}: every seed tested");
            for (i, (run, k)) in c.runs.iter().zip(keys).enumerate() {
                let e = f7.evals.iter().find(|e| &e.key == k).unwrap();
                assert_eq!(e.needs(), Some(run.as_str()));
                for (h, hk) in refs {
                    assert_eq!(hk.len(), 10, "{h}: as many seeds as the learners");
                    assert_eq!(
                        test_base(&figs, k),
                        test_base(&figs, &hk[i]),
                        "{label}/{h} {i}"
                    );
                }
            }
        }
        // Sweeps of the headline models evaluate all of them, heuristics alike.
        for (f, algos) in [
            (&f11, vec!["GAT-EPS-PPO"]),
            (&fr, vec!["GAT-EPS-PPO", "MADDPG", "IPPO"]),
        ] {
            let Draw::Sweep { series: sw, .. } = &f.draw else {
                panic!("a sweep")
            };
            for ss in sw {
                for (x, keys) in &ss.points {
                    assert_eq!(keys.len(), 10, "fig {} {} at {x}", f.id, ss.label);
                }
            }
            for a in algos {
                let ss = sw.iter().find(|ss| ss.label == a).unwrap();
                let used: Vec<&str> = ss.points[0].1.iter().map(|k| run_of(f, k)).collect();
                assert_eq!(used, runs(a), "fig {}: {a} = the headline models", f.id);
            }
        }
        // The 2×2: x = 0 nav off, 1 nav on; GAT on = GAT-EPS-PPO, off = EPS-PPO.
        assert!(FIGURES.contains(&"gat2x2"), "--all includes the 2×2");
        let Draw::Sweep { series: sw, .. } = &g.draw else {
            panic!("the 2×2 is a sweep over nav off/on")
        };
        let all = [g.clone()];
        let greedy = sw.iter().find(|ss| ss.label == "greedy").unwrap();
        let models = |label: &str, x: usize| -> Vec<String> {
            let ss = sw.iter().find(|ss| ss.label == label).unwrap();
            assert_eq!(ss.points[x].0, x as f64);
            ss.points[x]
                .1
                .iter()
                .enumerate()
                .map(|(i, k)| {
                    assert_eq!(test_base(&all, k), test_base(&all, &greedy.points[x].1[i]));
                    let e = g.evals.iter().find(|e| &e.key == k).unwrap();
                    e.needs().unwrap().to_string()
                })
                .collect()
        };
        assert_eq!(models("GAT-EPS-PPO", 1), runs("GAT-EPS-PPO"));
        assert_eq!(models("EPS-PPO", 1), runs("EPS-PPO"));
        let ablation: std::collections::BTreeSet<&str> =
            ab.trains.iter().map(|t| t.key.as_str()).collect();
        let nonav = models("GAT-EPS-PPO", 0);
        assert_eq!(nonav.len(), 10);
        assert!(nonav.iter().all(|k| k.contains("__nonav__")));
        assert!(nonav[..5].iter().all(|k| ablation.contains(k.as_str())));
        // Only the nav-off cells are the 2×2's own: trained by no other figure
        // (the ablation's GAT on + nav off has `--seeds` of the 10).
        let others: Vec<plan::Figure> = FIGURES
            .iter()
            .chain(EXTRA_FIGURES.iter())
            .filter(|id| **id != "gat2x2")
            .map(|id| fig(id))
            .collect();
        let (ts, _) = plan::points_of(&others);
        let own: Vec<&str> = g
            .trains
            .iter()
            .map(|t| t.key.as_str())
            .filter(|k| !ts.iter().any(|t| t.key == *k))
            .collect();
        // (the ablation has `--seeds` of the GAT-on, nav-off models)
        let mut want = models("EPS-PPO", 0);
        want.extend(nonav[5..].iter().cloned());
        want.sort();
        assert_eq!(own, want);
    }
}

/// The `sensing` figure (docs/TUNING.md, session 13): at x = 25 m (= R_cov, SPEC's
/// observation) its GAT-EPS-PPO and EPS-PPO models are the headline ones; at 40 m
/// they are trained with 4 sensed-user slots within 40 m, and only those are its
/// own; every model and heuristic of a seed is tested on that seed's episodes.
#[test]
fn sensing_figure_reuses_the_headline_models_and_trains_the_sensed_cell() {
    use uavmec::experiments::reproduce::plan::Draw;
    let s = Scale {
        seeds: 5,
        headline_seeds: 10,
        seed_set: SeedSet::Evaluation,
        ..Scale::full()
    };
    assert!(FIGURES.contains(&"sensing"), "--all includes it");
    let f = plan::figure("sensing", &s).unwrap();
    let f7 = plan::figure("7", &s).unwrap();
    let Draw::Sweep { series, .. } = &f.draw else {
        panic!("a sweep over the sensing radius")
    };
    let greedy = series.iter().find(|ss| ss.label == "greedy").unwrap();
    for label in ["GAT-EPS-PPO", "EPS-PPO"] {
        let ss = series.iter().find(|ss| ss.label == label).unwrap();
        let xs: Vec<f64> = ss.points.iter().map(|p| p.0).collect();
        assert_eq!(xs, vec![25.0, 40.0]);
        for (i, (x, keys)) in ss.points.iter().enumerate() {
            assert_eq!(keys.len(), 10, "{label} at {x}: every headline seed");
            for (j, k) in keys.iter().enumerate() {
                let run = run_of(&f, k);
                let t = f.trains.iter().find(|t| t.key == run).unwrap();
                let headline = f7.trains.iter().any(|t7| t7.key == run);
                assert_eq!(headline, *x == 25.0, "{label} at {x}: {run}");
                let sensed = t.overlay.pointer("/env/obs/sensed_users");
                let radius = t.overlay.pointer("/env/obs/sensing_radius_m");
                if *x == 25.0 {
                    assert_eq!((sensed, radius), (None, None));
                } else {
                    assert_eq!(sensed.and_then(|v| v.as_u64()), Some(4));
                    assert_eq!(radius.and_then(|v| v.as_f64()), Some(40.0));
                }
                // Paired with greedy on the same seed's test episodes.
                let all = [f.clone()];
                assert_eq!(
                    test_base(&all, k),
                    test_base(&all, &greedy.points[i].1[j]),
                    "{label} at {x}, seed index {j}"
                );
            }
        }
    }
}
