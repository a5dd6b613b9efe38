//! Learning regression (docs/TUNING.md "CI check"): a short fixed-seed GAT-EPS-PPO
//! run with the default algorithm settings in a small world (M = 4, N = 20,
//! T = 40 slots, L = 160 m, everything else default) must process clearly more
//! tasks than hovering in the same world, measured by `algo::evaluate` on the
//! same test episodes. Takes well under a minute on one core in release.

use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::{evaluate, Player};
use uavmec::algo::train::build_learner;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::episode_seed;
use uavmec::env::Env;

/// Training episodes of the check.
const EPISODES: usize = 150;
/// Test episodes for learner and hover.
const TEST_EPISODES: usize = 50;
/// Required lead over hover, percentage points (see docs/TUNING.md for how it was chosen).
const MARGIN_PCT: f64 = 15.0;

fn small_world() -> RunConfig {
    let mut cfg = RunConfig::default();
    cfg.env.num_uavs = 4;
    cfg.env.num_users = 20;
    cfg.env.num_slots = 40;
    cfg.env.area_m = 160.0;
    cfg.train.seed = 0;
    cfg.train.episodes = EPISODES;
    cfg.train.threads = 1;
    cfg.validate().unwrap();
    cfg
}

#[test]
fn short_training_beats_hover_clearly() {
    let cfg = small_world();
    let mut learner = build_learner(&cfg, 1).unwrap();
    let mut env = Env::new(cfg.env.clone()).unwrap();
    for k in 0..EPISODES {
        let mut p = Player::Learner {
            learner: learner.as_mut(),
            explore: true,
            record: true,
        };
        uavmec::algo::evaluate::play_episode(
            &mut env,
            &mut p,
            episode_seed(cfg.train.seed, k as u64),
        );
        learner.end_episode().unwrap();
    }
    let base = 1_000_000;
    let mut p = Player::Learner {
        learner: learner.as_mut(),
        explore: false,
        record: false,
    };
    let learned = evaluate(&mut env, &mut p, TEST_EPISODES, base, &mut |_, _| {});
    let mut hover = Heuristic::Hover.build();
    let mut p = Player::Policy(hover.as_mut());
    let hovered = evaluate(&mut env, &mut p, TEST_EPISODES, base, &mut |_, _| {});
    let (l, h) = (learned.mean.processed_pct, hovered.mean.processed_pct);
    eprintln!("learned {l:.1} % vs hover {h:.1} %");
    assert!(
        l >= h + MARGIN_PCT,
        "GAT-EPS-PPO after {EPISODES} episodes processed {l:.1} % of the tasks, hover {h:.1} %: \
         less than {MARGIN_PCT} points ahead — learning regressed"
    );
}
