//! CartPole-v1 PPO experiment (docs/CARTPOLE.md): runs several seeds with
//! CleanRL's defaults, prints per-seed results and writes
//! `<out>/curves.csv`, `<out>/summary.json` and `<out>/learning_curve.svg`.
//!
//! `cargo run --release --example cartpole_ppo -- [--seeds 1,2,3] [--steps N] [--out results/cartpole]`

use std::path::PathBuf;
use std::time::Instant;
use uavmec::algo::cartpole_ppo::{evaluate_greedy, run_cartpole_ppo, CartPoleConfig};
use uavmec::report::stats::{mean, mean_std_across, std};
use uavmec::report::svg::{line_chart, Chart, Series};

fn main() {
    let mut seeds: Vec<u64> = vec![1, 2, 3];
    let mut cfg = CartPoleConfig::default();
    let mut out = PathBuf::from("results/cartpole");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let val = args.get(i + 1).expect("flag needs a value");
        match args[i].as_str() {
            "--seeds" => seeds = val.split(',').map(|s| s.parse().expect("seed")).collect(),
            "--steps" => cfg.total_timesteps = val.parse().expect("steps"),
            "--out" => out = PathBuf::from(val),
            f => panic!("unknown flag {f}"),
        }
        i += 2;
    }
    std::fs::create_dir_all(&out).expect("create out dir");

    let mut curves = Vec::new();
    let mut steps_axis = Vec::new();
    let mut summary = Vec::new();
    println!("| seed | final mean of last 20 | steps to first reach 475 | greedy eval (10 ep) | wall s |");
    println!("|---|---|---|---|---|");
    for &seed in &seeds {
        let t0 = Instant::now();
        let r = run_cartpole_ppo(&cfg, seed, |_| {});
        let wall = t0.elapsed().as_secs_f64();
        let greedy = evaluate_greedy(&r.agent, &r.params, 10, seed);
        let g = mean(&greedy);
        let to = r
            .steps_to_target
            .map_or("not reached".to_string(), |s| s.to_string());
        println!(
            "| {seed} | {:.1} | {to} | {g:.1} | {wall:.1} |",
            r.final_mean_return
        );
        steps_axis = r.curve.iter().map(|p| p.global_step as f64).collect();
        curves.push(r.curve.iter().map(|p| p.mean_return).collect::<Vec<f64>>());
        summary.push(serde_json::json!({
            "seed": seed,
            "final_mean_return_last20": r.final_mean_return,
            "steps_to_475": r.steps_to_target,
            "episodes": r.episodes.len(),
            "total_steps": r.total_steps,
            "greedy_eval_mean_10": g,
            "wall_seconds": wall,
        }));
    }
    let finals: Vec<f64> = curves.iter().map(|c| *c.last().unwrap()).collect();
    println!(
        "mean ± std over seeds of final mean-of-last-20: {:.1} ± {:.1}",
        mean(&finals),
        std(&finals)
    );

    // curves.csv: one row per update, one column per seed
    let mut csv = String::from("global_step");
    for s in &seeds {
        csv.push_str(&format!(",seed{s}"));
    }
    csv.push('\n');
    for (k, x) in steps_axis.iter().enumerate() {
        csv.push_str(&format!("{x}"));
        for c in &curves {
            csv.push_str(&format!(",{}", c[k]));
        }
        csv.push('\n');
    }
    std::fs::write(out.join("curves.csv"), csv).expect("write csv");
    let js = serde_json::json!({ "config": cfg, "seeds": summary });
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&js).unwrap(),
    )
    .expect("write summary");

    let (m, sd) = mean_std_across(&curves);
    let target = vec![cfg.target_return; steps_axis.len()];
    let chart = Chart::new(
        format!(
            "PPO on CartPole-v1 ({} seeds, CleanRL defaults)",
            seeds.len()
        ),
        "environment steps",
        "mean return of last 20 episodes",
    )
    .with_series(Series::new("mean ± std over seeds", steps_axis.clone(), m).with_spread(&sd))
    .with_series(Series::new("target 475", steps_axis, target));
    line_chart(&out.join("learning_curve.svg"), &chart).expect("write svg");
    println!("wrote {}", out.display());
}
