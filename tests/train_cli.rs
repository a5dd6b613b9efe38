//! `uavmec train` / `uavmec eval` from the command line: exit codes, messages,
//! overrides printed, a heuristic through the same evaluation path.

use std::fs;

mod common;
use common::uavmec;

/// A fresh scratch directory `uavmec-cli-<tag>-<pid>` holding `tiny.json` =
/// 3 UAVs, 8 users, 8 slots and one thread, plus the fields `extra` adds.
fn scratch(tag: &str, extra: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let base = std::env::temp_dir().join(format!("uavmec-cli-{tag}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&base);
    fs::create_dir_all(&base).unwrap();
    let cfg = base.join("tiny.json");
    let config = format!(
        r#"{{"env": {{"num_uavs": 3, "num_users": 8, "num_slots": 8, "area_m": 120}},
            {extra}"train": {{"threads": 1}}}}"#
    );
    fs::write(&cfg, config).unwrap();
    (base, cfg)
}

#[test]
fn train_then_eval_with_overrides() {
    let (base, cfg) = scratch(
        "eval",
        r#""algo": {"eps": {"net": {"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
                "gat_heads": 2, "gat_width": 6, "hidden": 6}}},"#,
    );
    let run = base.join("run");
    let (c, out, err) = uavmec(&[
        "train",
        "--algo",
        "gat-eps-ppo",
        "--config",
        cfg.to_str().unwrap(),
        "--episodes",
        "3",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{out}{err}");
    assert!(
        err.contains("episode 3/3"),
        "plain progress lines off a terminal: {err}"
    );
    assert!(out.contains("last 20 episodes"), "{out}");
    // again without --force: refused with exit 2
    let (c, _, err) = uavmec(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("--force"), "{err}");
    // resume with another seed: exit 2 naming the field
    let (c, _, err) = uavmec(&["train", "--resume", run.to_str().unwrap(), "--seed", "9"]);
    assert_eq!(c, 2);
    assert!(err.contains("train.seed: 0 -> 9"), "{err}");
    // eval on more UAVs and another coverage radius: overrides printed
    let over = base.join("over.json");
    fs::write(&over, r#"{"env": {"num_uavs": 5, "r_cov_m": 40}}"#).unwrap();
    let (c, out, err) = uavmec(&[
        "eval",
        "--checkpoint",
        run.to_str().unwrap(),
        "--episodes",
        "2",
        "--config",
        over.to_str().unwrap(),
        "--out",
        base.join("ev").to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(out.contains("override: env.num_uavs: 3 -> 5"), "{out}");
    assert!(out.contains("override: env.r_cov_m: 25.0 -> 40.0"), "{out}");
    let rows = fs::read_to_string(base.join("ev/eval.csv")).unwrap();
    assert_eq!(rows.lines().count(), 3);
    // a checkpoint older than a config field: it still evaluates, with a warning naming the
    // field and the default it gets
    let st_path = run.join("checkpoint/train_state.json");
    let mut st: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&st_path).unwrap()).unwrap();
    st["config"]["env"]["obs"]
        .as_object_mut()
        .unwrap()
        .remove("unvisited_target")
        .unwrap();
    // a field of a section this learner reads, and one of another learner's
    for section in ["ppo", "mappo"] {
        st["config"]["algo"][section]
            .as_object_mut()
            .unwrap()
            .remove("reward_scale")
            .unwrap();
    }
    fs::write(&st_path, st.to_string()).unwrap();
    let (c, _, err) = uavmec(&[
        "eval",
        "--checkpoint",
        run.to_str().unwrap(),
        "--episodes",
        "1",
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(
        err.contains("predates `env.obs.unvisited_target = \"voronoi\"`"),
        "{err}"
    );
    assert!(
        err.contains("predates `algo.ppo.reward_scale = 0.1`"),
        "{err}"
    );
    assert!(
        !err.contains("algo.mappo"),
        "MAPPO's fields are not this run's: {err}"
    );
    // a heuristic through the same loop
    let (c, out, _) = uavmec(&[
        "eval",
        "--policy",
        "greedy",
        "--config",
        cfg.to_str().unwrap(),
        "--episodes",
        "2",
    ]);
    assert_eq!(c, 0);
    assert!(out.starts_with("greedy: 2 episodes"), "{out}");
    // a missing checkpoint and an unknown algorithm
    let (c, _, err) = uavmec(&["eval", "--checkpoint", base.join("nope").to_str().unwrap()]);
    assert_eq!(c, 2);
    assert!(err.contains("no checkpoint"), "{err}");
    let (c, _, err) = uavmec(&[
        "train",
        "--algo",
        "dqn",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        base.join("m").to_str().unwrap(),
    ]);
    assert_eq!(c, 2);
    assert!(err.contains("unknown algorithm `dqn`"), "{err}");
    assert!(!base.join("m").exists(), "a refused run writes nothing");
    let _ = fs::remove_dir_all(&base);
}

/// `--compute-bound`: the run's counted FLOPs, the peak probe and the ratio of
/// the wall to their quotient, all printed and consistent with each other.
#[test]
fn train_prints_its_counted_flops_and_compute_bound() {
    let (base, cfg) = scratch("bound", "");
    let run = base.join("run");
    let (c, out, err) = uavmec(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--episodes",
        "2",
        "--compute-bound",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{out}{err}");
    let num = |line: &str, after: &str| -> f64 {
        let rest = &line[line
            .find(after)
            .unwrap_or_else(|| panic!("{after} in {line}"))
            + after.len()..];
        let end = rest
            .find(|ch: char| !(ch.is_ascii_digit() || ch == '.'))
            .unwrap_or(rest.len());
        rest[..end]
            .parse()
            .unwrap_or_else(|e| panic!("{e}: {line}"))
    };
    let products = out
        .lines()
        .find(|l| l.starts_with("products: "))
        .expect(&out);
    let counted = num(products, "products: ");
    // 2 episodes × 8 slots × 3 UAVs of rollout plus the updates: well above 0.1 GFLOP.
    assert!(counted > 0.1, "{products}");
    let bound = out
        .lines()
        .find(|l| l.starts_with("compute bound: "))
        .expect(&out);
    assert_eq!(num(bound, "compute bound: "), counted, "{bound}");
    let (peak, secs) = (num(bound, "counted / "), num(bound, "threads) = "));
    let (wall, ratio) = (num(bound, "; wall "), num(bound, " s = "));
    assert!(peak > 0.0 && secs > 1e-3, "{bound}");
    // Each printed number is off by at most half its last digit (peak: 0.05,
    // seconds 5e-5, wall 5e-4, ratio 0.005, counted 5e-4 GFLOP).
    let (lo, hi) = (
        (counted - 5e-4) / (peak + 0.05),
        (counted + 5e-4) / (peak - 0.05),
    );
    assert!(secs >= lo - 5e-5 && secs <= hi + 5e-5, "{bound}");
    let (lo, hi) = ((wall - 5e-4) / (secs + 5e-5), (wall + 5e-4) / (secs - 5e-5));
    assert!(ratio >= lo - 0.005 && ratio <= hi + 0.005, "{bound}");
    assert!(ratio >= 1.0, "no run beats its own bound: {bound}");
    let _ = fs::remove_dir_all(&base);
}
