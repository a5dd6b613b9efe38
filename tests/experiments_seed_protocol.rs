//! The seed protocol: tuning seeds choose defaults, evaluation seeds report
//! them. Every seed that a committed tuning run or config names must stay
//! clear of the evaluation seeds (and of the test episodes derived from them).

use std::fs;
use std::path::Path;
use uavmec::algo::config::EvalConfig;
use uavmec::experiments::reproduce::plan::{self, FIGURES};
use uavmec::experiments::reproduce::seeds::{
    evaluation_seed, touches_evaluation, SeedSet, NUM_EVAL_SEEDS, TUNING_SEEDS,
};
use uavmec::experiments::reproduce::Scale;

#[test]
fn the_two_sets_are_disjoint_including_their_test_bases() {
    let offset = EvalConfig::default().seed_offset;
    let evals: Vec<u64> = (0..NUM_EVAL_SEEDS).map(evaluation_seed).collect();
    for &t in &TUNING_SEEDS {
        assert!(!touches_evaluation(t), "tuning seed {t}");
        assert!(
            !touches_evaluation(t + offset),
            "test base of tuning seed {t}"
        );
        for &e in &evals {
            for (a, b) in [
                (t, e),
                (t + offset, e),
                (t, e + offset),
                (t + offset, e + offset),
            ] {
                assert_ne!(a, b, "tuning {t} and evaluation {e} share a base seed");
            }
        }
    }
    for &e in &evals {
        assert!(touches_evaluation(e) && touches_evaluation(e + offset));
    }
    let mut sorted = evals.clone();
    sorted.dedup();
    assert_eq!(sorted.len(), evals.len(), "distinct evaluation seeds");
    // the tuning set's seed indices are the tuning seeds
    for i in 0..5 {
        assert_eq!(SeedSet::Tuning.seed(i), TUNING_SEEDS[i as usize]);
        assert_eq!(SeedSet::Evaluation.seed(i), evaluation_seed(i));
    }
}

/// Every integer under a key containing "seed" in a JSON value.
fn seeds_in(v: &serde_json::Value, out: &mut Vec<(String, u64)>, path: &str) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let p = format!("{path}.{k}");
                if k.contains("seed") {
                    if let Some(n) = x.as_u64() {
                        out.push((p.clone(), n));
                    }
                }
                seeds_in(x, out, &p);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| seeds_in(x, out, path)),
        _ => {}
    }
}

fn walk(dir: &Path, files: &mut Vec<std::path::PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, files);
        } else {
            files.push(p);
        }
    }
}

#[test]
fn no_committed_tuning_run_or_config_names_an_evaluation_seed() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/tuning");
    let mut files = Vec::new();
    walk(&root, &mut files);
    let mut checked = 0;
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        if name.ends_with(".json") {
            let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(f).unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let mut seeds = Vec::new();
            seeds_in(&v, &mut seeds, "");
            for (p, s) in seeds {
                assert!(
                    !touches_evaluation(s),
                    "{} names evaluation seed {s} at {p}",
                    f.display()
                );
                checked += 1;
            }
        }
        // run directories are named <name>-s<seed>
        let dir = f.parent().unwrap().file_name().unwrap().to_string_lossy();
        if let Some((_, s)) = dir.rsplit_once("-s") {
            if let Ok(s) = s.parse::<u64>() {
                assert!(!touches_evaluation(s), "run {dir} uses evaluation seed {s}");
                checked += 1;
            }
        }
    }
    // `run.sh NAME SEED …` lines in the docs and scripts
    let run_sh = fs::read_to_string(root.join("run.sh")).unwrap();
    assert!(run_sh.contains("--seed"), "run.sh passes the seed");
    assert!(
        checked > 100,
        "only {checked} seeds found: is results/tuning there?"
    );
}

#[test]
fn a_plan_on_the_evaluation_set_trains_and_tests_only_on_evaluation_seeds() {
    for set in [SeedSet::Tuning, SeedSet::Evaluation] {
        let mut s = Scale::quick();
        s.seed_set = set;
        for id in FIGURES {
            let fig = plan::figure(id, &s).unwrap();
            for t in &fig.trains {
                assert_eq!(
                    touches_evaluation(t.seed),
                    set == SeedSet::Evaluation,
                    "{id}: {} on {set:?}",
                    t.key
                );
            }
        }
    }
}
