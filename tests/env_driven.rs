//! An env driven from outside (the Python binding's path) writes the same trace as
//! `run_episode`, through the same [`Tracer`] calls.

use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::{episode_seed, policy_seed, run_episode};
use uavmec::env::trace::{TraceMeta, TraceSource, Tracer};
use uavmec::env::{Action, Env, EnvConfig};

#[test]
fn tracer_driven_from_outside_matches_run_episode_byte_for_byte() {
    let mut cfg = EnvConfig::default();
    cfg.faults.link_drop_prob = 0.2;
    cfg.faults.ground_rate = 0.002;
    for kind in [Heuristic::Random, Heuristic::Greedy] {
        let seeds: Vec<u64> = (0..2).map(|k| episode_seed(7, k)).collect();
        let meta = TraceMeta {
            source: TraceSource::heuristic(kind.name()),
            base_seed: Some(7),
            episode_seeds: seeds.clone(),
        };
        let mut env = Env::new(cfg.clone()).unwrap();
        let mut p = kind.build();
        let mut want = Tracer::new(Vec::new(), &env, &meta);
        for (k, &s) in seeds.iter().enumerate() {
            let t: &mut Tracer<dyn std::io::Write> = &mut want;
            run_episode(&mut env, p.as_mut(), s, k, Some(t));
        }
        let want = want.finish().unwrap();

        let mut env = Env::new(cfg.clone()).unwrap();
        let mut p = kind.build();
        let mut got = Tracer::new(Vec::new(), &env, &meta);
        let mut actions = vec![Action::default(); env.num_uavs()];
        for (k, &s) in seeds.iter().enumerate() {
            env.reset(s);
            got.begin_episode(&env, k, s);
            p.reset(policy_seed(s));
            loop {
                p.act(&env, &mut actions);
                got.before_step(&env, &actions);
                let out = env.step(&actions);
                got.after_step(&env);
                if out.done() {
                    break;
                }
            }
            got.end_episode(&env, &env.metrics());
        }
        let got = got.finish().unwrap();
        assert!(want.len() > 10_000, "{} bytes", want.len());
        assert_eq!(
            String::from_utf8(got).unwrap(),
            String::from_utf8(want).unwrap()
        );
    }
}
