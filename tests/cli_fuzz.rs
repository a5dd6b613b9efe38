//! Seeded config fuzzing (issue 23): mutated copies of `configs/default.json`
//! (random fields set to random, extreme, wrong-typed and non-finite values,
//! unknown fields, sections replaced by scalars) must be accepted or refused
//! with a short message naming a field, never panic. 1 200 go through the
//! library path of `uavmec config` + `uavmec simulate` in this process
//! (parse, validate, resource check, `Env::new`, one slot of the greedy
//! heuristic); 120 more through the binary (`config`, then a 1-slot
//! `simulate`), which must exit 0 or 2 with no panic message.
//!
//! No test here is timed: the slowest case is printed (`--nocapture`) for the
//! record, and a binary case is only killed as hung after 60 s.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use serde_json::Value;
use std::fs;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uavmec::algo::config::RunConfig;
use uavmec::env::config::available_memory_bytes;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::{Action, Env};

fn default_config() -> Value {
    let text = fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.json"))
        .expect("configs/default.json ships in the repo");
    serde_json::from_str(&text).unwrap()
}

/// Dotted paths of every leaf (empty arrays and `null`s count as leaves).
fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(o) if !o.is_empty() => {
            for (k, c) in o {
                path.push(k.clone());
                leaves(c, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

/// Raw JSON tokens a `Value` cannot hold: non-finite and overflowing numbers.
const RAW: [&str; 6] = ["NaN", "Infinity", "-Infinity", "1e400", "-1e400", "nan"];

/// A mutated value for a leaf holding `old`; `Err(i)` = the raw token `RAW[i]`.
fn mutate(old: &Value, rng: &mut SmallRng) -> Result<Value, usize> {
    let x = old.as_f64().unwrap_or(1.0);
    if rng.random_bool(0.5) {
        // plausible: near the old value, same type (mostly accepted)
        return Ok(match old {
            Value::Bool(b) => Value::Bool(!b),
            Value::Number(n) if n.is_u64() => {
                Value::from((x * rng.random_range(0.25..4.0)).round() as u64)
            }
            Value::Number(_) => serde_json::Number::from_f64(x * rng.random_range(0.25..4.0))
                .map_or(Value::Null, Value::Number),
            Value::Null => Value::from(rng.random_range(1..100u64)),
            other => other.clone(),
        });
    }
    Ok(match rng.random_range(0..14) {
        0 => Value::from(0),
        1 => Value::from(-1),
        2 => Value::from([1e308, -1e308, 1e-300, 5e-324, 1e20, -1e20][rng.random_range(0..6)]),
        3 => Value::from(u64::MAX),
        4 => Value::from(i64::MIN),
        5 => Value::from(rng.random_range(0..2_000_000u64)),
        6 => {
            let mag = 10f64.powf(rng.random_range(-6.0..9.0));
            Value::from(if rng.random_bool(0.3) { -mag } else { mag })
        }
        7 => {
            let f = [0.0, 0.5, 2.0, 10.0, 1000.0, -1.0, 1e6][rng.random_range(0..7)];
            serde_json::Number::from_f64(x * f).map_or(Value::Null, Value::Number)
        }
        8 => Value::from(["x", "", "1", "none", "ego"][rng.random_range(0..5)]),
        9 => Value::Bool(rng.random_bool(0.5)),
        10 => Value::Null,
        11 => serde_json::json!([1, 2, {"uav": 0, "slot": 0}]),
        12 => serde_json::json!({"nested": 1}),
        _ => return Err(rng.random_range(0..RAW.len())),
    })
}

/// One mutated config file's text: 1–2 leaves changed, sometimes an unknown
/// field or a section replaced by a scalar.
fn mutated_config(base: &Value, paths: &[Vec<String>], rng: &mut SmallRng) -> String {
    let mut v = base.clone();
    let mut raw = Vec::new();
    for _ in 0..rng.random_range(1..=2) {
        let p = &paths[rng.random_range(0..paths.len())];
        let mut slot = &mut v;
        for k in p {
            slot = slot.get_mut(k.as_str()).unwrap();
        }
        *slot = match mutate(slot, rng) {
            Ok(new) => new,
            Err(i) => {
                raw.push(RAW[i]);
                Value::from(format!("@RAW{}@", raw.len() - 1))
            }
        };
    }
    match rng.random_range(0..20) {
        0 => v["env"]["bogus_field"] = Value::from(1),
        1 => v["algo"] = Value::from(3),
        2 => v = Value::from(vec![1, 2]),
        _ => {}
    }
    let mut text = v.to_string();
    for (i, r) in raw.iter().enumerate() {
        text = text.replace(&format!("\"@RAW{i}@\""), r);
    }
    text
}

/// A refusal's message: names a field or a file/JSON problem, short numbers.
fn check_message(text: &str, msg: &str) {
    assert!(msg.len() < 400, "long message for {text}:\n{msg}");
    let longest_digits = msg
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(
        longest_digits <= 20,
        "a number in long form for {text}:\n{msg}"
    );
}

/// What `uavmec config` + a 1-slot `uavmec simulate` do with `text`, in this
/// process: true if accepted (and one slot simulated), false if refused.
fn run_in_process(text: &str, seed: u64) -> bool {
    let cfg = match RunConfig::from_json_str(text) {
        Ok(c) => c,
        Err(e) => {
            check_message(text, &e.to_string());
            return false;
        }
    };
    let est = cfg.env.memory_estimate();
    if let Err(e) = est.check(available_memory_bytes()) {
        check_message(text, &e.to_string());
        return false;
    }
    // the training estimate is computed for every accepted config too (`uavmec config`)
    let total = cfg.memory_estimate(true).total();
    assert!(total.is_finite() && total > 0.0, "{text}: {total}");
    let mut env = Env::new(cfg.env.clone())
        .unwrap_or_else(|e| panic!("validated config refused by Env::new: {e}\n{text}"));
    env.reset(seed);
    let mut policy = Heuristic::Greedy.build();
    policy.reset(seed);
    let mut actions = vec![Action::default(); env.num_uavs()];
    policy.act(&env, &mut actions);
    env.step(&actions);
    assert!(
        env.rewards().iter().all(|r| r.is_finite()),
        "non-finite reward after one slot of {text}"
    );
    true
}

#[test]
fn mutated_configs_are_accepted_or_refused_in_process() {
    let base = default_config();
    let mut paths = Vec::new();
    leaves(&base, &mut Vec::new(), &mut paths);
    assert!(paths.len() > 100, "{} leaves", paths.len());
    let mut rng = SmallRng::seed_from_u64(23);
    let (mut accepted, mut slowest) = (0, 0.0f64);
    for case in 0..1200u64 {
        let text = mutated_config(&base, &paths, &mut rng);
        let t0 = Instant::now();
        if run_in_process(&text, case) {
            accepted += 1;
        }
        slowest = slowest.max(t0.elapsed().as_secs_f64());
    }
    println!("1200 in-process cases: {accepted} accepted; slowest {slowest:.3} s");
    // both outcomes are exercised
    assert!(accepted > 100 && accepted < 1100, "{accepted} accepted");
}

fn run_binary(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavmec"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            let out = child.wait_with_output().unwrap();
            return (
                out.status.code(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if t0.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("hung: uavmec {}", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn mutated_configs_through_the_binary_exit_0_or_2() {
    let mut base = default_config();
    let mut paths = Vec::new();
    leaves(&base, &mut Vec::new(), &mut paths);
    // a 1-slot simulate: num_slots stays 1 (the in-process test mutates it)
    base["env"]["num_slots"] = Value::from(1);
    paths.retain(|p| p != &["env", "num_slots"]);
    let dir = std::env::temp_dir().join(format!("uavmec-fuzz-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let file = dir.join("c.json");
    let mut rng = SmallRng::seed_from_u64(2323);
    let (mut accepted, mut slowest) = (0, 0.0f64);
    for _ in 0..120 {
        let text = mutated_config(&base, &paths, &mut rng);
        fs::write(&file, &text).unwrap();
        let t0 = Instant::now();
        let (c, err) = run_binary(&["config", "--config", file.to_str().unwrap()]);
        assert!(
            c == Some(0) || c == Some(2),
            "config: {c:?} for {text}\n{err}"
        );
        assert!(!err.contains("panicked"), "{text}\n{err}");
        if c == Some(2) {
            assert!(err.starts_with("error: "), "{err}");
            check_message(&text, &err);
        }
        let (s, err) = run_binary(&["simulate", "--config", file.to_str().unwrap()]);
        assert_eq!(s, c, "simulate and config disagree on {text}\n{err}");
        assert!(!err.contains("panicked"), "{text}\n{err}");
        slowest = slowest.max(t0.elapsed().as_secs_f64());
        if c == Some(0) {
            accepted += 1;
        }
    }
    println!("120 binary cases: {accepted} accepted; slowest config + simulate {slowest:.3} s");
    assert!(accepted > 10 && accepted < 110, "{accepted} accepted");
    let _ = fs::remove_dir_all(&dir);
}
