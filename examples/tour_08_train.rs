//! Tour 8: a short GAT-EPS-PPO training run that beats hovering (`src/algo/train.rs`,
//! `src/algo/evaluate.rs`, `src/report/svg.rs`).
//!
//! The small world of `tests/learn_short.rs` (4 UAVs, 20 users, 40 slots, 160 m; every
//! other setting the default). [`train`] plays `EPISODES` exploring episodes, updating
//! after each (Algorithm 1), and writes a run directory (manifest, metrics.csv, curves,
//! checkpoint). The checkpoint is then loaded and tested deterministically (Gaussian
//! mean, argmax user) on 50 unseen episodes, next to the hover heuristic (stay put,
//! serve the best-rate covered user) on the same episodes. The figure `tour_curve.svg`
//! (and its PNG) shows the training curve with both test results as lines.
//!
//! Run: `cargo run --release --example tour_08_train -- OUT_DIR` (a new or empty
//! directory; default `runs/tour_08`). About 16 s of CPU on one core (measured:
//! 49 s wall on a 2-core machine shared with other builds).

use std::path::PathBuf;
use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::{eval_base_seed, evaluate, Player};
use uavmec::algo::train::{build_learner, find_checkpoint, train, Start, METRICS_FILE};
use uavmec::env::heuristics::Heuristic;
use uavmec::env::Env;
use uavmec::report::csv::CsvTable;
use uavmec::report::stats::moving_average;
use uavmec::report::svg::{line_chart, Chart, Series};

const EPISODES: usize = 150;
const TEST_EPISODES: usize = 50;

fn fail(msg: String) -> ! {
    eprintln!("tour_08_train: {msg}");
    std::process::exit(2);
}

fn main() {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "runs/tour_08".into()),
    );
    if out.read_dir().is_ok_and(|mut d| d.next().is_some()) {
        fail(format!(
            "{} is not empty; name a new or empty directory",
            out.display()
        ));
    }
    let mut cfg = RunConfig::default();
    (
        cfg.env.num_uavs,
        cfg.env.num_users,
        cfg.env.num_slots,
        cfg.env.area_m,
    ) = (4, 20, 40, 160.0);
    (cfg.train.seed, cfg.train.episodes, cfg.train.threads) = (0, EPISODES, 1);
    cfg.validate().unwrap_or_else(|e| fail(e.to_string()));

    println!(
        "training {EPISODES} episodes of GAT-EPS-PPO in {}",
        out.display()
    );
    let mut progress = |r: &uavmec::algo::train::EpisodeReport<'_>| {
        if (r.episode + 1).is_multiple_of(25) {
            println!(
                "  episode {:3}: processed {:5.1} %",
                r.episode + 1,
                r.metrics.processed_pct
            );
        }
    };
    train(&cfg, &out, Start::Fresh { force: false }, &mut progress)
        .unwrap_or_else(|e| fail(e.to_string()));

    // Test the trained swarm and hovering on the same unseen episodes.
    let mut learner = build_learner(&cfg, 1).unwrap_or_else(|e| fail(e.to_string()));
    let ckpt = find_checkpoint(&out).unwrap_or_else(|e| fail(e.to_string()));
    learner.load(&ckpt).unwrap_or_else(|e| fail(e.to_string()));
    let mut env = Env::new(cfg.env.clone()).unwrap_or_else(|e| fail(e.to_string()));
    let base = eval_base_seed(cfg.train.seed, cfg.eval.seed_offset);
    let mut p = Player::Learner {
        learner: learner.as_mut(),
        explore: false,
        record: false,
    };
    let learned = evaluate(&mut env, &mut p, TEST_EPISODES, base, &mut |_, _| {}).mean;
    let mut hover = Heuristic::Hover.build();
    let hovered = evaluate(
        &mut env,
        &mut Player::Policy(hover.as_mut()),
        TEST_EPISODES,
        base,
        &mut |_, _| {},
    )
    .mean;

    // The curve: processed % per training episode, its 20-episode mean, the two test results.
    let table = CsvTable::read(&out.join(METRICS_FILE)).unwrap_or_else(|e| fail(e.to_string()));
    let y = table
        .column_f64("processed_pct")
        .unwrap_or_else(|e| fail(e.to_string()));
    let x: Vec<f64> = (0..y.len()).map(|i| i as f64).collect();
    let flat = |v: f64| vec![v; x.len()];
    let chart = Chart::new(
        "GAT-EPS-PPO, small world (tour 8)",
        "training episode",
        "processed tasks, %",
    )
    .with_series(Series::new("training (sampled)", x.clone(), y.clone()))
    .with_series(Series::new(
        "20-episode mean",
        x.clone(),
        moving_average(&y, 20),
    ))
    .with_series(Series::new(
        "trained, test",
        x.clone(),
        flat(learned.processed_pct),
    ))
    .with_series(Series::new(
        "hover, test",
        x.clone(),
        flat(hovered.processed_pct),
    ));
    let fig = out.join("tour_curve.svg");
    line_chart(&fig, &chart).unwrap_or_else(|e| fail(format!("{}: {e}", fig.display())));
    println!("figure: {} (and .png)", fig.display());
    println!(
        "test ({TEST_EPISODES} episodes): trained {:.1} % processed, {:.2} collisions/episode; hover {:.1} %",
        learned.processed_pct, learned.collisions, hovered.processed_pct
    );
    println!(
        "lead over hover: {:+.1} points",
        learned.processed_pct - hovered.processed_pct
    );
}
