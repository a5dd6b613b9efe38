//! The imitation warm start (`algo.eps.warm_start_episodes`, docs/TUNING.md): warm
//! episodes are flown exactly as the local greedy heuristic flies them, and the
//! behaviour-cloning update lowers the imitation loss; PPO takes over afterwards.

use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::{play_episode, Player};
use uavmec::algo::train::build_learner;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::episode_seed;
use uavmec::env::Env;

mod common;

fn small(warm: usize) -> RunConfig {
    let mut cfg = common::small_run(4, 20, 30, 160.0);
    cfg.algo.eps.warm_start_episodes = warm;
    cfg.validate().unwrap();
    cfg
}

#[test]
fn warm_episodes_fly_the_greedy_heuristic_and_cloning_learns() {
    let warm = 8;
    let cfg = small(warm);
    let mut learner = build_learner(&cfg, 1).unwrap();
    let mut env = Env::new(cfg.env.clone()).unwrap();
    let mut greedy = Heuristic::Greedy.build();
    let mut losses = Vec::new();
    for k in 0..warm + 2 {
        let seed = episode_seed(0, k as u64);
        let mut p = Player::Learner {
            learner: learner.as_mut(),
            explore: true,
            record: true,
        };
        let (got, _) = play_episode(&mut env, &mut p, seed);
        let st = learner.end_episode().unwrap();
        let (want, _) = play_episode(&mut env, &mut Player::Policy(greedy.as_mut()), seed);
        if k < warm {
            assert_eq!(got.processed, want.processed, "episode {k}");
            assert_eq!(got.collisions, want.collisions, "episode {k}");
            assert_eq!(got.energy_j, want.energy_j, "episode {k}");
            assert_eq!(got.border_violations, want.border_violations, "episode {k}");
            losses.push(st.policy_loss);
        }
    }
    let (first, last) = (losses[0], losses[warm - 1]);
    assert!(
        last < first,
        "behaviour cloning did not lower the imitation loss: {first} -> {last}"
    );
}
