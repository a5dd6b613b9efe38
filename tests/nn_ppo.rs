//! PPO update: determinism, thread-count independence, clipping, learning.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::algo::bench::{synthetic_buffer, update_all, AgentLearner};
use uavmec::algo::ppo::{ppo_loss_tape, ppo_update, PpoBuffer, PpoConfig, SampleRef};
use uavmec::nn::{ActorCritic, ActorCriticConfig, Adam};
use uavmec::tensor::Tape;

fn small() -> ActorCriticConfig {
    ActorCriticConfig {
        grid: 8,
        conv1: 4,
        conv2: 4,
        cnn_out: 16,
        n_feat: 10,
        mlp: 16,
        gat_width: 16,
        hidden: 16,
        ..Default::default()
    }
}

fn agent(net: &ActorCritic, cfg: &PpoConfig, seed: u64, n: usize) -> AgentLearner {
    let (_, store) = ActorCritic::new::<f32>(net.cfg.clone(), 1); // same init for every agent (SPEC §4)
    let mut rng = SmallRng::seed_from_u64(seed);
    let buf = synthetic_buffer(net, &store, n, &mut rng);
    let adam = Adam::new(cfg.adam(), &store);
    AgentLearner {
        store,
        adam,
        buf,
        rng,
        tape: Tape::new(),
    }
}

#[test]
fn update_is_deterministic_and_independent_of_thread_count() {
    let cfg = PpoConfig::default();
    let net = ActorCritic::layout(small());
    let mk = || {
        (0..5)
            .map(|i| agent(&net, &cfg, 10 + i, 40))
            .collect::<Vec<_>>()
    };
    let mut one = mk();
    let mut two = mk();
    update_all(&net, &cfg, &mut one, 1);
    update_all(&net, &cfg, &mut two, 2);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.store.max_abs_diff(&b.store), 0.0);
    }
    let init = ActorCritic::new::<f32>(small(), 1).1;
    assert!(
        one[0].store.max_abs_diff(&init) > 0.0,
        "the update changed nothing"
    );
    assert!(
        one[0].store.max_abs_diff(&one[1].store) > 0.0,
        "different buffers, same result"
    );
}

#[test]
fn fully_clipped_positive_advantages_give_zero_gradient() {
    // ratio > 1 + ε on every sample with A > 0: min(r A, clip(r) A) = (1+ε) A is flat,
    // so with no entropy or value terms nothing moves.
    let net = ActorCritic::layout(small());
    let (_, store) = ActorCritic::new::<f32>(small(), 2);
    let mut rng = SmallRng::seed_from_u64(3);
    let src = synthetic_buffer(&net, &store, 16, &mut rng);
    let mut buf = PpoBuffer::new(&net.cfg);
    let c = small();
    let all: Vec<usize> = (0..16).collect();
    let mb = src.minibatch(&all, false);
    for i in 0..16 {
        let row = |a: &ndarray::ArrayD<f32>| {
            a.index_axis(ndarray::Axis(0), i)
                .iter()
                .copied()
                .collect::<Vec<f32>>()
        };
        let rowb = |a: &ndarray::ArrayD<bool>| {
            a.index_axis(ndarray::Axis(0), i)
                .iter()
                .copied()
                .collect::<Vec<bool>>()
        };
        let (map, feats, m1, m2, mv) = (
            row(&mb.inputs.maps),
            row(&mb.inputs.feats),
            row(&mb.inputs.msg1),
            row(&mb.inputs.msg2),
            row(&mb.a_move),
        );
        let (cat, nbm) = (rowb(&mb.cat_mask), rowb(&mb.inputs.nb_mask));
        buf.push(&SampleRef {
            map: &map,
            feats: &feats,
            cat_mask: &cat,
            msg1: &m1,
            msg2: &m2,
            nb_mask: &nbm,
            a_move: &mv,
            a_cat: mb.a_cat[i],
            logp_old: mb.logp_old[[i]] - 1.0, // ratio = e
            adv: 0.5 + i as f32 * 0.1,
            ret: 0.0,
        });
    }
    assert_eq!(c.n_cat, 9);
    let cfg = PpoConfig {
        ent_coef: 0.0,
        vf_coef: 0.0,
        norm_adv: false,
        epochs: 2,
        ..PpoConfig::default()
    };
    let mut s = store.clone();
    let mut adam = Adam::new(cfg.adam(), &s);
    let stats = ppo_update(
        &net,
        &mut s,
        &mut adam,
        &buf,
        &cfg,
        &mut rng,
        &mut Tape::new(),
    );
    assert_eq!(stats.clip_frac, 1.0);
    assert_eq!(stats.grad_norm, 0.0);
    assert_eq!(s.max_abs_diff(&store), 0.0);
}

#[test]
fn repeated_updates_reduce_the_loss_on_a_fixed_buffer() {
    let cfg = PpoConfig {
        lr: 1e-3,
        ..PpoConfig::default()
    };
    let net = ActorCritic::layout(small());
    let mut a = agent(&net, &cfg, 4, 64);
    let all: Vec<usize> = (0..64).collect();
    let loss_now = |a: &AgentLearner| {
        let mut t = Tape::new();
        let v = a.store.to_tape(&mut t);
        ppo_loss_tape(&mut t, &net, &v, a.buf.minibatch(&all, true), &cfg).1
    };
    let before = loss_now(&a);
    for _ in 0..5 {
        ppo_update(
            &net,
            &mut a.store,
            &mut a.adam,
            &a.buf,
            &cfg,
            &mut a.rng,
            &mut a.tape,
        );
    }
    let after = loss_now(&a);
    assert!(
        after.loss < before.loss - 0.05,
        "loss {} -> {}",
        before.loss,
        after.loss
    );
    assert!(after.value_loss < before.value_loss);
    assert_eq!(a.adam.steps(), 5 * 4 * 4);
}
