//! The training loop: bitwise-reproducible metrics.csv whatever the thread
//! count, resume ≡ uninterrupted, run-directory safety, checkpoint errors,
//! non-finite stop keeping the last good checkpoint.

use std::fs;
use std::path::{Path, PathBuf};
use uavmec::algo::config::{AlgoName, RunConfig};
use uavmec::algo::learner::TrainError;
use uavmec::algo::train::{train, RunError, Start};
use uavmec::nn::tensor_file::{read_safetensors, save_safetensors};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("uavmec-train-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&p);
    p
}

fn tiny(algo: AlgoName, episodes: usize, threads: usize) -> RunConfig {
    let text = format!(
        r#"{{"env": {{"num_uavs": 3, "num_users": 8, "num_slots": 10, "area_m": 120}},
        "algo": {{"name": "{}", "eps": {{"net": {{"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
            "gat_heads": 2, "gat_width": 6, "hidden": 6}}}}}},
        "train": {{"episodes": {episodes}, "threads": {threads}, "checkpoint_every": 2, "seed": 11}}}}"#,
        algo.as_str()
    );
    RunConfig::from_json_str(&text).unwrap()
}

/// metrics.csv without the wall_s column (the only non-reproducible one).
fn metrics(dir: &Path) -> String {
    let text = fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.ends_with(",wall_s"), "wall_s is the last column");
    text.lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

fn quiet() -> impl FnMut(&uavmec::algo::train::EpisodeReport<'_>) {
    |_| {}
}

/// Trains `tiny(algo, episodes, 1)` into `d` quietly.
fn run(
    algo: AlgoName,
    episodes: usize,
    d: &Path,
    start: Start,
) -> Result<uavmec::algo::train::TrainSummary, RunError> {
    train(&tiny(algo, episodes, 1), d, start, &mut quiet())
}

#[test]
fn same_seed_same_metrics_whatever_the_threads_and_resume_equals_uninterrupted() {
    for algo in [AlgoName::GatEpsPpo, AlgoName::Ippo] {
        let a = tmp(&format!("a-{}", algo.as_str()));
        let c = tmp(&format!("c-{}", algo.as_str()));
        train(
            &tiny(algo, 6, 1),
            &a,
            Start::Fresh { force: false },
            &mut quiet(),
        )
        .unwrap();
        // 2 threads; 3 threads for 3 UAVs (one UAV per rollout thread)
        for threads in [2, 3] {
            let b = tmp(&format!("b{threads}-{}", algo.as_str()));
            train(
                &tiny(algo, 6, threads),
                &b,
                Start::Fresh { force: false },
                &mut quiet(),
            )
            .unwrap();
            assert_eq!(metrics(&a), metrics(&b), "{algo:?}: 1 vs {threads} threads");
            let _ = fs::remove_dir_all(&b);
        }
        assert_eq!(metrics(&a).lines().count(), 7);
        // interrupted: the same 6-episode run (same lr schedule) crashes after its 5th
        // episode was logged but not checkpointed (checkpoints after 2 and 4), and a
        // 6th line was torn mid-write
        let crashed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            train(
                &tiny(algo, 6, 1),
                &c,
                Start::Fresh { force: false },
                &mut |r: &uavmec::algo::train::EpisodeReport<'_>| {
                    if r.episode == 4 {
                        panic!("simulated crash after episode 4 was logged");
                    }
                },
            )
        }));
        assert!(crashed.is_err(), "the simulated crash did not happen");
        let mut torn = fs::read_to_string(c.join("metrics.csv")).unwrap();
        assert_eq!(torn.lines().count(), 6, "header + episodes 0..=4 logged");
        torn.push_str("5,1,2");
        fs::write(c.join("metrics.csv"), torn).unwrap();
        train(&tiny(algo, 6, 2), &c, Start::Resume, &mut quiet()).unwrap();
        assert_eq!(metrics(&a), metrics(&c), "{algo:?}: resumed run differs");
        for f in [
            "manifest.json",
            "reward.svg",
            "processed.svg",
            "collisions.svg",
        ] {
            assert!(a.join(f).is_file(), "{f} missing");
        }
        let m: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(a.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(m["seed"], 11);
        assert_eq!(m["config"]["algo"]["name"], algo.as_str());
        assert_eq!(m["config"]["env"]["num_uavs"], 3);
        assert!(m["git_revision"].is_string() && m["threads"].as_u64().unwrap() >= 1);
        for d in [a, c] {
            let _ = fs::remove_dir_all(d);
        }
    }
}

#[test]
fn run_directories_are_not_overwritten_and_resume_checks_the_config() {
    let d = tmp("safety");
    run(AlgoName::GatEpsPpo, 2, &d, Start::Fresh { force: false }).unwrap();
    let e = run(AlgoName::GatEpsPpo, 2, &d, Start::Fresh { force: false }).unwrap_err();
    assert!(
        matches!(&e, RunError::Config(s) if s.contains("--force")),
        "{e}"
    );
    // resume with another seed / algorithm: refused, naming the fields
    let mut other = tiny(AlgoName::GatEpsPpo, 4, 1);
    other.train.seed = 12;
    other.algo.ppo.lr = 1e-3;
    let e = train(&other, &d, Start::Resume, &mut quiet())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("train.seed: 11 -> 12") && e.contains("algo.ppo.lr"),
        "{e}"
    );
    // corrupt checkpoint
    fs::write(d.join("checkpoint/agent_1.safetensors"), "{not json").unwrap();
    let e = run(AlgoName::GatEpsPpo, 4, &d, Start::Resume).unwrap_err();
    assert!(
        matches!(&e, RunError::Train(TrainError::Checkpoint(s)) if s.contains("agent_1.safetensors")),
        "{e}"
    );
    // missing checkpoint
    fs::remove_dir_all(d.join("checkpoint")).unwrap();
    let e = run(AlgoName::GatEpsPpo, 4, &d, Start::Resume).unwrap_err();
    assert!(e.to_string().contains("no checkpoint"), "{e}");
    // --force replaces the run
    run(AlgoName::Ippo, 2, &d, Start::Fresh { force: true }).unwrap();
    assert!(d.join("checkpoint/train_state.json").is_file());
    let _ = fs::remove_dir_all(d);
}

#[test]
fn non_finite_parameters_stop_training_and_keep_the_last_good_checkpoint() {
    let d = tmp("nan");
    run(AlgoName::GatEpsPpo, 2, &d, Start::Fresh { force: false }).unwrap();
    // the run's checkpoint with a blown-up value head (finite, so it loads; its
    // square overflows f32 in the first update), continued for 4 more episodes
    // (a step size large enough to blow up by itself is refused by the config bounds)
    for entry in fs::read_dir(d.join("checkpoint")).unwrap() {
        let p = entry.unwrap().path();
        if !p.to_string_lossy().ends_with(".safetensors") {
            continue;
        }
        let mut store = read_safetensors::<f32>(&p).unwrap();
        let id = store.id("critic.v.W").expect("the value head's weights");
        store.get_mut(id).fill(1e30);
        save_safetensors(&p, &[("", &store)]).unwrap();
    }
    let good = fs::read(d.join("checkpoint/agent_0.safetensors")).unwrap();
    let bad = tiny(AlgoName::GatEpsPpo, 6, 1);
    let e = train(&bad, &d, Start::Resume, &mut quiet()).unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(e, RunError::Train(TrainError::NonFinite(_))),
        "{s}"
    );
    assert!(s.contains("last good checkpoint: 2 episodes"), "{s}");
    assert_eq!(
        fs::read(d.join("checkpoint/agent_0.safetensors")).unwrap(),
        good,
        "the good checkpoint was replaced"
    );
    let _ = fs::remove_dir_all(d);
}

/// Drops `field` (dotted path) from a JSON file's `config` object.
fn drop_config_field(path: &Path, field: &str) {
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap();
    let mut o = v.get_mut("config").unwrap();
    let parts: Vec<&str> = field.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        o = o.get_mut(*p).unwrap();
    }
    assert!(o
        .as_object_mut()
        .unwrap()
        .remove(parts[parts.len() - 1])
        .is_some());
    fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn runs_older_than_a_config_field_are_not_resumed_and_old_metrics_gain_new_columns() {
    // A run made before `env.obs.unvisited_target` existed: resuming would
    // continue it under today's default for that field, so it is refused.
    let d = tmp("older-field");
    let cfg = tiny(AlgoName::GatEpsPpo, 2, 1);
    train(&cfg, &d, Start::Fresh { force: false }, &mut quiet()).unwrap();
    drop_config_field(&d.join("manifest.json"), "env.obs.unvisited_target");
    let e = run(AlgoName::GatEpsPpo, 4, &d, Start::Resume)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("predates") && e.contains("env.obs.unvisited_target = \"voronoi\""),
        "{e}"
    );
    let _ = fs::remove_dir_all(&d);

    // A metrics.csv written before the `unreached_tasks` column: resume adds
    // the column (NaN for the old rows) and the new rows carry values.
    let d = tmp("older-column");
    train(&cfg, &d, Start::Fresh { force: false }, &mut quiet()).unwrap();
    let strip = |p: &Path| {
        let t = uavmec::report::csv::CsvTable::read(p).unwrap();
        let keep: Vec<&str> = t
            .header
            .iter()
            .map(|s| s.as_str())
            .filter(|&h| h != "unreached_tasks")
            .collect();
        let mut out = keep.join(",") + "\n";
        for row in &t.rows {
            let f: Vec<&str> = t
                .header
                .iter()
                .zip(row)
                .filter(|(h, _)| *h != "unreached_tasks")
                .map(|(_, v)| v.as_str())
                .collect();
            out += &(f.join(",") + "\n");
        }
        fs::write(p, out).unwrap();
    };
    strip(&d.join("metrics.csv"));
    strip(&d.join("checkpoint/metrics.csv"));
    run(AlgoName::GatEpsPpo, 4, &d, Start::Resume).unwrap();
    let t = uavmec::report::csv::CsvTable::read(&d.join("metrics.csv")).unwrap();
    let col = t.column_f64("unreached_tasks").unwrap();
    assert_eq!(col.len(), 4);
    assert!(col[..2].iter().all(|v| v.is_nan()), "{col:?}");
    assert!(col[2..].iter().all(|v| v.is_finite()), "{col:?}");
    let _ = fs::remove_dir_all(d);
}
