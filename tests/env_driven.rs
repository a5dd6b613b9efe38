//! An env driven from outside (the Python binding's path) writes the same trace as `run_episode`.

use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::{
    episode_seed, policy_seed, run_episode, write_header, write_summary, TraceRecorder,
};
use uavmec::env::{Action, Env, EnvConfig};

#[test]
fn recorder_driven_from_outside_matches_run_episode_byte_for_byte() {
    let mut cfg = EnvConfig::default();
    cfg.faults.link_drop_prob = 0.2;
    cfg.faults.ground_rate = 0.002;
    for kind in [Heuristic::Random, Heuristic::Greedy] {
        let mut env = Env::new(cfg.clone()).unwrap();
        let mut p = kind.build();
        let mut want = Vec::new();
        env.reset(episode_seed(7, 0));
        write_header(&mut want, &env).unwrap();
        for k in 0..2 {
            let s = episode_seed(7, k as u64);
            run_episode(&mut env, p.as_mut(), s, k, Some(&mut want)).unwrap();
        }

        let mut env = Env::new(cfg.clone()).unwrap();
        let mut p = kind.build();
        let mut got = Vec::new();
        let mut rec = TraceRecorder::default();
        let mut actions = vec![Action::default(); env.num_uavs()];
        for k in 0..2 {
            let s = episode_seed(7, k as u64);
            env.reset(s);
            if k == 0 {
                write_header(&mut got, &env).unwrap();
            }
            p.reset(policy_seed(s));
            loop {
                p.act(&env, &mut actions);
                if rec.step(&mut env, &actions, &mut got, k).unwrap().done() {
                    break;
                }
            }
            write_summary(&mut got, k, s, &env.metrics()).unwrap();
        }
        assert!(want.len() > 10_000, "{} bytes", want.len());
        assert_eq!(
            String::from_utf8(got).unwrap(),
            String::from_utf8(want).unwrap()
        );
    }
}
