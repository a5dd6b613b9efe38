//! `algo.eps.move_dist` / `algo.mappo.move_dist` (docs/ALGORITHMS.md): with
//! `tanh` the env gets `tanh(u)` of the Gaussian sample `u` the clipped learner
//! would send, the buffer keeps `u` itself, and the mean action is `tanh(μ)`.
//! Everything else (serve choice, weights, random streams) is unchanged.

mod common;
use common::{small_net, small_world};
use uavmec::algo::config::{AlgoConfig, AlgoName, MoveDist, RunConfig};
use uavmec::algo::eps_ppo::EpsPpo;
use uavmec::algo::learner::Learner;
use uavmec::algo::mappo::{Mappo, MappoConfig};
use uavmec::env::{Action, Env};

fn eps(dist: MoveDist) -> EpsPpo {
    let mut a = AlgoConfig::preset(AlgoName::GatEpsPpo);
    a.eps.net = small_net();
    a.eps.move_dist = dist;
    EpsPpo::new(a.name, &small_world(), &a.eps, &a.ppo, 1).unwrap()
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
    Mappo::new(&small_world(), &c, 3).unwrap()
}

/// One slot of a fresh episode (act seed 9) on `env`'s current state.
fn one_slot(l: &mut dyn Learner, env: &Env, explore: bool) -> Vec<Action> {
    l.begin_episode(9);
    let mut a = vec![Action::default(); env.num_uavs()];
    l.act(env, &mut a, explore);
    a
}

/// For a sampled and a mean-action slot, a clipped and a tanh learner built with
/// the same weights act on one env state: the tanh actions are `tanh` of the
/// clipped ones component-wise, with the same serve choices. `check(tanh learner,
/// clipped actions, explore)` then looks at what the tanh learner kept.
fn assert_tanh_squashes<L: Learner>(
    make: impl Fn(MoveDist) -> L,
    check: impl Fn(&L, &[Action], bool),
) {
    let mut env = Env::new(small_world()).unwrap();
    env.reset(5);
    let mut outside = 0;
    for explore in [true, false] {
        let (mut lc, mut lt) = (make(MoveDist::Clipped), make(MoveDist::Tanh));
        let clipped = one_slot(&mut lc, &env, explore);
        let squashed = one_slot(&mut lt, &env, explore);
        for (c, s) in clipped.iter().zip(&squashed) {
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
        check(&lt, &clipped, explore);
    }
    // σ = 1 at the start: some samples leave [−1, 1], where clip and tanh differ most.
    assert!(outside > 0);
}

#[test]
fn tanh_move_is_the_squashed_gaussian_sample_and_the_buffer_keeps_u() {
    assert_tanh_squashes(eps, |lt, clipped, explore| {
        if explore {
            for (m, c) in clipped.iter().enumerate() {
                let s = lt.trajectory(m).samples.get(0);
                assert_eq!(
                    s.a_move,
                    &c.mv[..],
                    "UAV {m}: the buffer holds u, not tanh(u)"
                );
            }
        } else {
            assert_eq!(lt.trajectory(0).len(), 0, "the mean action stores nothing");
        }
    });
}

#[test]
fn mappo_tanh_move_is_the_squashed_gaussian_sample() {
    assert_tanh_squashes(mappo, |_, _, _| {});
}

#[test]
fn tanh_move_trains_deterministically_and_rejects_a_teacher() {
    let run = || {
        let mut l = eps(MoveDist::Tanh);
        let mut env = Env::new(small_world()).unwrap();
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
    let init = eps(MoveDist::Tanh);
    assert!(a
        .iter()
        .zip(init.store(0).iter())
        .any(|((_, x), (_, y))| x != y));

    let mut cfg = RunConfig::default();
    cfg.algo.eps.move_dist = MoveDist::Tanh;
    cfg.validate().unwrap();
    cfg.algo.eps.warm_start_episodes = 5;
    assert_eq!(cfg.validate().unwrap_err().field, "algo.eps.move_dist");
}
