//! `algo.eps.move_dist` / `algo.mappo.move_dist` (docs/ALGORITHMS.md): with
//! `tanh` the env gets `tanh(u)` of the Gaussian sample `u` the clipped learner
//! would send, the buffer keeps `u` itself, and the mean action is `tanh(μ)`.
//! Everything else (serve choice, weights, random streams) is unchanged.

use uavmec::algo::config::{AlgoConfig, AlgoName, MoveDist, NetConfig, RunConfig};
use uavmec::algo::eps_ppo::EpsPpo;
use uavmec::algo::learner::Learner;
use uavmec::algo::mappo::{Mappo, MappoConfig};
use uavmec::env::{Action, Env, EnvConfig};

fn env_cfg() -> EnvConfig {
    EnvConfig {
        num_uavs: 4,
        num_users: 10,
        num_slots: 8,
        area_m: 100.0,
        ..EnvConfig::default()
    }
}

fn eps(dist: MoveDist) -> EpsPpo {
    let mut a = AlgoConfig::preset(AlgoName::GatEpsPpo);
    a.eps.net = NetConfig {
        conv1: 2,
        conv2: 2,
        cnn_out: 6,
        mlp: 6,
        gat_heads: 2,
        gat_width: 6,
        hidden: 6,
    };
    a.eps.move_dist = dist;
    EpsPpo::new(a.name, &env_cfg(), &a.eps, &a.ppo, 1).unwrap()
}

fn mappo(dist: MoveDist) -> Mappo {
    let c = MappoConfig {
        hidden: 6,
        conv1: 2,
        conv2: 2,
        cnn_out: 6,
        mlp: 6,
        move_dist: dist,
        ..MappoConfig::default()
    };
    Mappo::new(&env_cfg(), &c, 3).unwrap()
}

/// One slot of both learners on the same env state and act seed.
fn one_slot(l: &mut dyn Learner, env: &Env, explore: bool) -> Vec<Action> {
    l.begin_episode(9);
    let mut a = vec![Action::default(); env.num_uavs()];
    l.act(env, &mut a, explore);
    a
}

/// `squashed` is `tanh` of `clipped` component-wise, with the same serve choices;
/// returns how many components lay outside [−1, 1] before squashing.
fn assert_squashed(clipped: &[Action], squashed: &[Action]) -> usize {
    let mut outside = 0;
    for (c, s) in clipped.iter().zip(squashed) {
        assert_eq!(
            c.serve, s.serve,
            "the serve choice does not depend on the move"
        );
        for d in 0..2 {
            assert_eq!(s.mv[d], c.mv[d].tanh());
            assert!(s.mv[d].abs() < 1.0);
            outside += usize::from(c.mv[d].abs() > 1.0);
        }
    }
    outside
}

#[test]
fn tanh_move_is_the_squashed_gaussian_sample_and_the_buffer_keeps_u() {
    let mut env = Env::new(env_cfg()).unwrap();
    env.reset(5);
    let mut outside = 0;
    for explore in [true, false] {
        let (mut lc, mut lt) = (eps(MoveDist::Clipped), eps(MoveDist::Tanh));
        let ac = one_slot(&mut lc, &env, explore);
        let at = one_slot(&mut lt, &env, explore);
        outside += assert_squashed(&ac, &at);
        if explore {
            for (m, c) in ac.iter().enumerate() {
                let s = lt.trajectory(m).samples.get(0);
                assert_eq!(
                    s.a_move,
                    &c.mv[..],
                    "UAV {m}: the buffer holds u, not tanh(u)"
                );
            }
        } else {
            assert_eq!(lt.trajectory(0).len(), 0);
        }
    }
    // σ = 1 at the start: some samples leave [−1, 1], where clip and tanh differ most.
    assert!(outside > 0);
}

#[test]
fn mappo_tanh_move_is_the_squashed_gaussian_sample() {
    let mut env = Env::new(env_cfg()).unwrap();
    env.reset(5);
    let mut outside = 0;
    for explore in [true, false] {
        let (mut lc, mut lt) = (mappo(MoveDist::Clipped), mappo(MoveDist::Tanh));
        let ac = one_slot(&mut lc, &env, explore);
        let at = one_slot(&mut lt, &env, explore);
        outside += assert_squashed(&ac, &at);
    }
    assert!(outside > 0);
}

#[test]
fn tanh_move_trains_deterministically_and_rejects_a_teacher() {
    let run = || {
        let mut l = eps(MoveDist::Tanh);
        let mut env = Env::new(env_cfg()).unwrap();
        for k in 0..2 {
            let mut p = uavmec::algo::evaluate::Player::Learner {
                learner: &mut l,
                explore: true,
                record: true,
            };
            uavmec::algo::evaluate::play_episode(&mut env, &mut p, 40 + k);
            l.end_episode().unwrap();
        }
        l.store(0).clone()
    };
    let (a, b) = (run(), run());
    assert!(a.iter().zip(b.iter()).all(|((_, x), (_, y))| x == y));
    assert!(a
        .iter()
        .zip(eps(MoveDist::Tanh).store(0).iter())
        .any(|((_, x), (_, y))| x != y));

    let mut cfg = RunConfig::default();
    cfg.algo.eps.move_dist = MoveDist::Tanh;
    cfg.validate().unwrap();
    cfg.algo.eps.warm_start_episodes = 5;
    assert_eq!(cfg.validate().unwrap_err().field, "algo.eps.move_dist");
}
