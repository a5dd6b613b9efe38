//! The EPS-PPO family's switches do what they say: no GAT bypasses the GAT,
//! stored z freezes the encoder, experience sharing follows the graph, grounded
//! UAVs store nothing, evaluation stores nothing; f64 gradient checks of the
//! variants' PPO loss (the GAT variant's is in nn_gradcheck.rs).

#![allow(clippy::needless_range_loop)] // index loops over UAV ids read best

mod common;
use common::{
    offset_uniform, perturbed_tiny_ac, random_observation, small_net, small_world, tiny_ac,
    tiny_sample,
};
use uavmec::algo::config::{AlgoConfig, AlgoName, EpsConfig, StoreMode};
use uavmec::algo::eps_ppo::{forward_variant, EpsPpo};
use uavmec::algo::evaluate::{play_episode, Player};
use uavmec::algo::learner::Learner;
use uavmec::algo::ppo::{ppo_loss_with, PpoBuffer, PpoConfig};
use uavmec::env::{Action, Env, EnvConfig, Grounding};
use uavmec::nn::ParamStore;
use uavmec::tensor::gradcheck::check_full_gradients;

fn env_cfg() -> EnvConfig {
    small_world()
}

fn learner(name: AlgoName, f: impl FnOnce(&mut EpsConfig)) -> (EpsPpo, Env) {
    let mut a = AlgoConfig::preset(name);
    a.eps.net = small_net();
    f(&mut a.eps);
    let e = env_cfg();
    (
        EpsPpo::new(name, &e, &a.eps, &a.ppo, 1).unwrap(),
        Env::new(e).unwrap(),
    )
}

fn train_episodes(l: &mut EpsPpo, env: &mut Env, n: u64) {
    for k in 0..n {
        let mut p = Player::Learner {
            learner: l,
            explore: true,
            record: true,
        };
        play_episode(env, &mut p, 100 + k);
        l.end_episode().unwrap();
    }
}

fn changed(a: &ParamStore<f32>, b: &ParamStore<f32>, prefix: &str) -> Vec<bool> {
    a.iter()
        .zip(b.iter())
        .filter(|((n, _), _)| n.starts_with(prefix))
        .map(|((_, x), (_, y))| x != y)
        .collect()
}

#[test]
fn without_gat_the_gat_weights_never_change() {
    let (mut l, mut env) = learner(AlgoName::EpsPpo, |_| {});
    let init = l.store(0).clone();
    train_episodes(&mut l, &mut env, 2);
    let gat = changed(&init, l.store(0), "gat");
    assert!(
        !gat.is_empty() && gat.iter().all(|c| !c),
        "GAT weights moved"
    );
    assert!(changed(&init, l.store(0), "enc").iter().any(|&c| c));
    assert!(changed(&init, l.store(0), "actor").iter().any(|&c| c));
}

#[test]
fn stored_z_trains_only_the_heads() {
    let (mut l, mut env) = learner(AlgoName::GatEpsPpo, |e| e.store = StoreMode::Z);
    let init = l.store(1).clone();
    train_episodes(&mut l, &mut env, 2);
    for p in ["enc", "feat", "gat"] {
        assert!(
            changed(&init, l.store(1), p).iter().all(|c| !c),
            "{p} moved"
        );
    }
    assert!(changed(&init, l.store(1), "critic").iter().any(|&c| c));
}

#[test]
fn shared_experience_follows_the_graph_and_ippo_shares_nothing() {
    let (mut l, mut env) = learner(AlgoName::GatEpsPpo, |_| {});
    env.reset(5);
    l.begin_episode(5);
    let mut actions = vec![Action::default(); 4];
    let mut expect = [0usize; 4];
    for t in 0..3 {
        l.act(&env, &mut actions, true);
        let g = env.graph();
        for m in 0..4 {
            for s in 0..env.config().obs.num_neighbours {
                if g.mask[[m, s]] {
                    let j = g.neighbours[[m, s]];
                    assert!(
                        l.trajectory(j).receivers.contains(&(t, m)),
                        "slot {t}: {m} should receive {j}'s sample"
                    );
                    expect[m] += 1;
                }
            }
        }
        let out = env.step(&actions);
        l.record(&env, out);
    }
    let total_recv: usize = (0..4).map(|j| l.trajectory(j).receivers.len()).sum();
    assert_eq!(total_recv, expect.iter().sum::<usize>());
    assert!(total_recv > 0, "test needs some links");
    l.update().unwrap();
    for m in 0..4 {
        assert_eq!(l.buffer_len(m), 3 + expect[m], "D_{m} = own + shared");
    }
    let (mut i, mut env) = learner(AlgoName::Ippo, |_| {});
    train_episodes(&mut i, &mut env, 1);
    for m in 0..4 {
        assert_eq!(i.trajectory(m).receivers.len(), 0);
        assert!(i.buffer_len(m) <= 8, "IPPO buffer holds only its own slots");
    }
}

#[test]
fn grounded_uavs_and_evaluation_store_nothing() {
    let mut e = env_cfg();
    e.faults.grounded = vec![Grounding { uav: 2, slot: 0 }];
    let a = AlgoConfig {
        eps: EpsConfig {
            net: small_net(),
            ..EpsConfig::default()
        },
        ..AlgoConfig::default()
    };
    let mut l = EpsPpo::new(AlgoName::GatEpsPpo, &e, &a.eps, &a.ppo, 1).unwrap();
    let mut env = Env::new(e).unwrap();
    env.reset(3);
    l.begin_episode(3);
    let mut actions = vec![Action::default(); 4];
    l.act(&env, &mut actions, true);
    assert_eq!(l.trajectory(2).len(), 0);
    assert_eq!(actions[2], Action::default());
    assert_eq!(l.trajectory(0).len(), 1);
    // deterministic evaluation: same actions twice, nothing stored
    l.begin_episode(3);
    let mut a1 = vec![Action::default(); 4];
    let mut a2 = vec![Action::default(); 4];
    l.act(&env, &mut a1, false);
    l.act(&env, &mut a2, false);
    assert_eq!(a1, a2);
    assert!((0..4).all(|m| l.trajectory(m).is_empty()));
}

#[test]
fn update_every_n_slots_updates_inside_the_episode() {
    let (mut l, mut env) = learner(AlgoName::GatEpsPpo, |e| e.update_every_slots = Some(3));
    let init = l.store(0).clone();
    env.reset(1);
    l.begin_episode(1);
    let mut actions = vec![Action::default(); 4];
    for _ in 0..3 {
        l.act(&env, &mut actions, true);
        let out = env.step(&actions);
        l.record(&env, out);
    }
    assert!(
        l.trajectory(0).is_empty(),
        "segment of 3 slots was not consumed"
    );
    assert!(l.store(0).max_abs_diff(&init) > 0.0);
}

#[test]
fn variant_ppo_losses_pass_f64_gradient_checks() {
    let cfg = tiny_ac();
    let (net, store, mut r) = perturbed_tiny_ac(3, 4);
    let n = 5;
    let mut buf = PpoBuffer::new(&cfg);
    let mut zbuf = Vec::new();
    for _ in 0..n {
        let obs = random_observation(&mut r, &cfg);
        let mv = offset_uniform(&mut r, 2);
        zbuf.extend(offset_uniform(&mut r, cfg.d_z()));
        buf.push(&tiny_sample(&obs, &mv, 1, &mut r));
    }
    let idx: Vec<usize> = (0..n).collect();
    let ppo = PpoConfig::default();
    for (gat, store_mode) in [(false, StoreMode::Inputs), (true, StoreMode::Z)] {
        let eps = EpsConfig {
            gat,
            store: store_mode,
            ..EpsConfig::default()
        };
        check_full_gradients(
            |t, vars| {
                ppo_loss_with(t, vars, buf.minibatch(&idx, true), &ppo, |t, v, inp| {
                    forward_variant(&net, &eps, &ppo, t, v, &idx, inp, &zbuf)
                })
                .0
            },
            store.arrays(),
        )
        .unwrap_or_else(|e| panic!("gat={gat} store={store_mode:?}: {e}"));
    }
}
