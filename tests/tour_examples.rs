//! The guided tour (docs/TOUR.md): runs every `examples/tour_*` binary and checks the
//! value each one exists to show, so an example that rots fails the suite.
//!
//! The binaries are the ones `cargo test` builds beside this test
//! (`<target>/<profile>/examples/`). Running only this target
//! (`cargo test --release --test tour_examples`) does not rebuild them: run
//! `cargo build --release --examples` first, or the whole `cargo test --release`.

use std::path::PathBuf;
use std::process::{Command, Output};

/// `<target>/<profile>/examples/<name>`, from this test's own path (`<profile>/deps/`).
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("<profile>/deps/");
    let path = profile
        .join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.is_file(),
        "{} not found: `cargo test` builds the examples; when running this target alone, \
         run `cargo build --release --examples` first",
        path.display()
    );
    path
}

fn run_raw(name: &str, args: &[&str]) -> Output {
    Command::new(example(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {name}: {e}"))
}

/// Runs example `name` and returns its stdout (panics with its output if it fails).
fn run(name: &str, args: &[&str]) -> String {
    let out = run_raw(name, args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{name} failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The line of `out` starting with `prefix` (panics naming it if absent).
fn line<'a>(out: &'a str, prefix: &str) -> &'a str {
    out.lines()
        .find(|l| l.trim_start().starts_with(prefix))
        .unwrap_or_else(|| panic!("no line starting with `{prefix}` in:\n{out}"))
}

/// The numbers of the line starting with `prefix`, after the prefix.
fn numbers(out: &str, prefix: &str) -> Vec<f64> {
    line(out, prefix).trim_start()[prefix.len()..]
        .split(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
        .filter_map(|t| t.parse::<f64>().ok())
        .collect()
}

/// The first number after `prefix`.
fn number(out: &str, prefix: &str) -> f64 {
    numbers(out, prefix)[0]
}

#[test]
fn tour_01_tape_gradients_match_central_differences() {
    let out = run("tour_01_tape", &[]);
    // h = 1e-5 in f64: truncation and rounding errors of the quotient are ≈ 1e-11.
    let worst = number(&out, "max |analytic - finite difference| =");
    assert!(worst < 1e-8, "tape vs finite difference: {worst:e}\n{out}");
    assert_eq!(out.matches("df/d").count(), 3, "{out}");
}

#[test]
fn tour_02_layers_pass_the_gradient_check_and_infer_agrees() {
    let out = run("tour_02_layers", &[]);
    for layer in ["MLP", "Conv2d"] {
        line(&out, &format!("{layer} gradient check: ok"));
        let d = number(&out, &format!("{layer}: max |tape forward - infer| ="));
        assert!(d < 1e-12, "{layer}: tape vs infer {d:e}");
    }
    line(&out, "MLP: x [3, 5] -> y [3, 3]");
    line(&out, "Conv2d: x [2, 2, 6, 6] -> y [2, 4, 3, 3]");
}

#[test]
fn tour_03_gat_masked_neighbour_has_weight_exactly_zero() {
    let out = run("tour_03_gat", &[]);
    line(&out, "masked weight exactly 0: true");
    line(
        &out,
        "UAV 0's h1 unchanged with 1e6 in the masked slot: true",
    );
    let d = number(&out, "max |tape (direct form) - infer (factored form)| =");
    assert!(d < 1e-12, "direct vs factored {d:e}");
    // 8 present edges in the graph, one message over each in each of the two rounds.
    assert_eq!(out.matches("  g: UAV").count(), 8, "{out}");
    assert_eq!(out.matches("  h1: UAV").count(), 8, "{out}");
}

#[test]
fn tour_04_heads_never_sample_a_masked_slot() {
    let out = run("tour_04_heads", &[]);
    assert_eq!(
        numbers(&out, "masked slot: probability"),
        vec![0.0, 0.0, 0.0],
        "{out}"
    );
    // The Gaussian's log-prob and entropy: slice and tape versions agree (printed to 6 places).
    let lp = numbers(&out, "log π(a) = Σ_d −½((a−μ)/e^σ)² − σ − ½ln2π =");
    assert_eq!(lp.len(), 2, "{out}");
    assert!((lp[0] - lp[1]).abs() < 1e-6);
}

#[test]
fn tour_05_one_slot_by_hand_matches_the_simulator() {
    let out = run("tour_05_slot", &[]);
    let worst = number(&out, "max relative |by hand - simulator| =");
    assert!(worst < 1e-12, "by hand vs simulator: {worst:e}\n{out}");
    // UAV 0 served its user: one task processed in the slot.
    line(&out, "δ covered (3)");
    assert!(line(&out, "swarm:").contains("L_pt = 1 task"), "{out}");
}

#[test]
fn tour_06_gae_and_clipped_surrogate() {
    let out = run("tour_06_ppo", &[]);
    let d = number(&out, "GAE: max |explicit sum - library| =");
    assert!(d < 1e-12, "GAE {d:e}");
    let l = numbers(&out, "surrogate loss: tape");
    assert!((l[0] - l[1]).abs() < 1e-8, "{l:?}");
    let c = numbers(&out, "clipped samples:");
    assert!(c[0] >= 2.0, "the buffer must show clipping: {out}");
    assert_eq!(c[0], c[1], "a clipped sample with a gradient:\n{out}");
}

#[test]
fn tour_07_update_shares_trains_and_gossips_preserving_the_mean() {
    let out = run("tour_07_update", &[]);
    line(&out, "every |D_m| = own + received: true");
    assert!(number(&out, "received samples in total:") > 0.0, "{out}");
    let bound = number(&out, "f32 rounding bound on the mean:");
    let metro = number(&out, "Metropolis: max |mean after - mean before| =");
    let uniform = number(&out, "Uniform: max |mean after - mean before| =");
    assert!(
        metro <= bound,
        "Metropolis moved the mean by {metro:e} > {bound:e}"
    );
    assert!(
        uniform > 10.0 * bound,
        "uniform weights on an asymmetric graph: {uniform:e}\n{out}"
    );
    line(
        &out,
        "learner with built-in Metropolis gossip equals PPO + gossip by hand: true",
    );
}

#[test]
fn tour_08_short_training_beats_hovering_and_writes_its_figure() {
    let dir = std::env::temp_dir().join(format!("uavmec_tour08_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("utf-8 temp dir");
    let out = run("tour_08_train", &[d]);
    // The world, seeds and test episodes of tests/learn_short.rs, so its margin
    // (15 points, chosen in docs/TUNING.md "CI check") applies.
    let lead = number(&out, "lead over hover:");
    assert!(
        lead >= 15.0,
        "trained swarm only {lead:+.1} points ahead of hover:\n{out}"
    );
    let svg = std::fs::read_to_string(dir.join("tour_curve.svg")).expect("tour_curve.svg");
    assert!(svg.contains("<svg") && svg.contains("hover, test"));
    let png = std::fs::read(dir.join("tour_curve.png")).expect("tour_curve.png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A second run into the same directory is refused, and nothing written is lost.
    let again = run_raw("tour_08_train", &[d]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));
    assert_eq!(
        std::fs::read_to_string(dir.join("tour_curve.svg")).unwrap(),
        svg
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
