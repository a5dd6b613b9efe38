//! The output rule and exit codes of every command that writes (docs/RUNS.md):
//! an existing output is refused before any work unless `--force`, parents are
//! created, I/O errors name the path and exit 1, bad input exits 2, a closed
//! stdout ends quietly, a config too big for the machine is refused before
//! anything is allocated.

use std::fs;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

mod common;
use common::{s, uavmec};

fn tmp(name: &str) -> PathBuf {
    common::scratch("out", name)
}

const TINY: &str = r#"{"env": {"num_uavs": 3, "num_users": 8, "num_slots": 8, "area_m": 120},
    "algo": {"eps": {"net": {"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
        "gat_heads": 2, "gat_width": 6, "hidden": 6}}},
    "train": {"threads": 1, "checkpoint_every": 1}}"#;

#[test]
fn simulate_trace_follows_the_output_rule() {
    let d = tmp("trace");
    let trace = d.join("new/dir/t.jsonl");
    // parents created, as `train --out` does
    let (c, _, err) = uavmec(&["simulate", "--trace", s(&trace)]);
    assert_eq!(c, 0, "{err}");
    let first = fs::read_to_string(&trace).unwrap();
    assert!(first.lines().count() > 2);
    // an existing file is refused before any work, and left as it was
    fs::write(&trace, "keep me\n").unwrap();
    let (c, out, err) = uavmec(&["simulate", "--trace", s(&trace)]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("--force") && err.contains(s(&trace)), "{err}");
    assert!(out.is_empty(), "refused before the first episode: {out}");
    assert_eq!(fs::read_to_string(&trace).unwrap(), "keep me\n");
    // --force replaces it
    let (c, _, err) = uavmec(&["simulate", "--trace", s(&trace), "--force"]);
    assert_eq!(c, 0, "{err}");
    assert_eq!(fs::read_to_string(&trace).unwrap(), first);
    // a directory is never a trace file, even with --force
    let (c, _, err) = uavmec(&["simulate", "--trace", s(&d), "--force"]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("is a directory"), "{err}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn eval_and_cartpole_refuse_an_existing_output_before_any_work() {
    let d = tmp("early");
    let full = d.join("full");
    fs::create_dir_all(&full).unwrap();
    fs::write(full.join("notes.txt"), "mine").unwrap();
    // eval: 400 test episodes would take a while; the refusal comes first
    let (c, out, err) = uavmec(&["eval", "--policy", "greedy", "--out", s(&full)]);
    assert_eq!(c, 2, "{err}");
    assert!(out.is_empty(), "nothing evaluated: {out}");
    assert!(err.contains("--force"), "{err}");
    assert!(!err.contains("(or --resume"), "eval has no --resume: {err}");
    // with --force, a directory that is not a run is still refused
    let (c, _, err) = uavmec(&["eval", "--policy", "greedy", "--out", s(&full), "--force"]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("not a run directory"), "{err}");
    // cartpole: same rule, nothing mixed into the directory
    let (c, out, err) = uavmec(&["cartpole", "--seeds", "1", "--out", s(&full)]);
    assert_eq!(c, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    assert_eq!(fs::read_dir(&full).unwrap().count(), 1);
    // the default output is not the committed results/cartpole
    let (_, help, _) = uavmec(&["cartpole", "--help"]);
    assert!(help.contains("[default: runs/cartpole]"), "{help}");
    // an evaluation output is a run directory: --force replaces it
    let ev = d.join("ev");
    let args = [
        "eval",
        "--policy",
        "hover",
        "--episodes",
        "1",
        "--out",
        s(&ev),
    ];
    assert_eq!(uavmec(&args).0, 0);
    assert_eq!(uavmec(&args).0, 2);
    let mut forced = args.to_vec();
    forced.push("--force");
    let (c, _, err) = uavmec(&forced);
    assert_eq!(c, 0, "{err}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn io_errors_name_the_path_and_exit_1() {
    // /proc takes no new entries, not even from root
    let (c, _, err) = uavmec(&["simulate", "--trace", "/proc/uavmec-no/t.jsonl"]);
    assert_eq!(c, 1, "{err}");
    assert!(
        err.contains("cannot create directory /proc/uavmec-no"),
        "{err}"
    );
    let d = tmp("io");
    let cfg = d.join("tiny.json");
    fs::write(&cfg, TINY).unwrap();
    let (c, _, err) = uavmec(&[
        "train",
        "--config",
        s(&cfg),
        "--episodes",
        "1",
        "--out",
        "/proc/uavmec-no/run",
    ]);
    assert_eq!(c, 1, "{err}");
    assert!(err.contains("/proc/uavmec-no/run"), "{err}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn resume_with_fewer_episodes_is_refused_and_an_equal_count_says_so() {
    let d = tmp("resume");
    let cfg = d.join("tiny.json");
    fs::write(&cfg, TINY).unwrap();
    let run = d.join("run");
    let (c, _, err) = uavmec(&[
        "train",
        "--config",
        s(&cfg),
        "--episodes",
        "3",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_eq!(c, 0, "{err}");
    let metrics = fs::read_to_string(run.join("metrics.csv")).unwrap();
    let (c, _, err) = uavmec(&["train", "--resume", s(&run), "--episodes", "2"]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("fewer than the 3 episodes"), "{err}");
    let (c, _, err) = uavmec(&["train", "--resume", s(&run), "--quiet"]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("nothing to do"), "{err}");
    assert_eq!(
        fs::read_to_string(run.join("metrics.csv")).unwrap(),
        metrics
    );
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_config_too_big_for_the_machine_is_refused_before_allocating() {
    let d = tmp("mem");
    let cfg = d.join("big.json");
    // ≈ 100 GB of per-UAV tapes and buffers: more than any machine this runs on
    fs::write(
        &cfg,
        r#"{"env": {"num_uavs": 1000, "d_min_m": 1, "obs": {"grid_size": 256}}}"#,
    )
    .unwrap();
    let run = d.join("run");
    let (c, _, err) = uavmec(&["train", "--config", s(&cfg), "--out", s(&run)]);
    assert_eq!(c, 2, "{err}");
    assert!(err.contains("needs an estimated"), "{err}");
    assert!(err.contains("GB available"), "both numbers: {err}");
    assert!(!run.exists(), "refused before the run directory");
    // `config` says so too, and still exits 0 (the config itself is valid)
    let (c, _, err) = uavmec(&["config", "--config", s(&cfg)]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("train would refuse it"), "{err}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn messages_show_numbers_in_short_form() {
    let d = tmp("short");
    for (text, want) in [
        (r#"{"algo": {"ppo": {"lr": 1e308}}}"#, "got 1e308"),
        (r#"{"env": {"dt_s": 1e-300}}"#, "got 1e-300"),
        (
            r#"{"env": {"num_uavs": 1000, "d_min_m": 20}}"#,
            "in an area of 250 m × 250 m",
        ),
        (
            r#"{"env": {"area_m": 123456789012345678901234567890}}"#,
            "got 1.23456789e29",
        ),
    ] {
        let f = d.join("c.json");
        fs::write(&f, text).unwrap();
        let (c, _, err) = uavmec(&["config", "--config", s(&f)]);
        assert_eq!(c, 2, "{text}: {err}");
        assert!(err.contains(want), "{text}: {err}");
        assert!(err.len() < 300, "{err}");
    }
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_closed_stdout_ends_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavmec"))
        .args(["simulate", "--policy", "hover", "--episodes", "5000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("episode   0"), "{first}");
    // the reader is dropped here, as `| head -1` does
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked") && !err.contains("error"), "{err}");
}
