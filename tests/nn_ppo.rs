//! PPO update: determinism, thread-count independence, clipping, learning.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::algo::ppo::{ppo_loss_tape, ppo_update, PpoBuffer, PpoConfig, SampleRef};
use uavmec::experiments::bench::{synthetic_buffer, update_all, AgentLearner};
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
    AgentLearner::with_synthetic_buffer(net, cfg, store, SmallRng::seed_from_u64(seed), n)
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
    assert_eq!(stats.parts.clip_frac, 1.0);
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

/// The clipped surrogate against values written out by hand (ε = 0.2): each
/// sample's `min(r·Â, clip(r, 0.8, 1.2)·Â)` and its derivative in log π, for
/// positive and negative advantages inside, above and below the clip range.
#[test]
fn clipped_surrogate_matches_hand_values_for_both_signs_of_advantage() {
    use uavmec::algo::ppo::clipped_surrogate;
    use uavmec::tensor::Array;
    // (ratio r, advantage Â, min(r·Â, clip(r)·Â), d/d log π = r·Â if unclipped else 0)
    let rows: [(f64, f64, f64, f64); 8] = [
        (1.1, 1.0, 1.1, 1.1),    // inside, Â > 0
        (1.5, 1.0, 1.2, 0.0),    // above 1 + ε, Â > 0: clipped
        (0.5, 1.0, 0.5, 0.5),    // below 1 − ε, Â > 0: r·Â is the smaller
        (0.7, 2.0, 1.4, 1.4),    // below, Â > 0
        (1.1, -1.0, -1.1, -1.1), // inside, Â < 0
        (1.5, -1.0, -1.5, -1.5), // above, Â < 0: r·Â is the smaller
        (0.5, -1.0, -0.8, 0.0),  // below, Â < 0: clipped at 1 − ε (the lower clip)
        (0.9, -2.0, -1.8, -1.8), // inside, Â < 0
    ];
    let n = rows.len();
    let logp_old = Array::from_shape_fn(ndarray::IxDyn(&[n]), |i| -1.0 - 0.1 * i[0] as f64);
    let logp = Array::from_shape_fn(ndarray::IxDyn(&[n]), |i| {
        logp_old[[i[0]]] + rows[i[0]].0.ln()
    });
    let adv = Array::from_shape_fn(ndarray::IxDyn(&[n]), |i| rows[i[0]].1);
    let mut t = Tape::<f64>::new();
    let lp = t.leaf(logp);
    let old = t.constant(logp_old);
    let a = t.constant(adv);
    let (pg, log_ratio) = clipped_surrogate(&mut t, lp, old, a, 0.2);
    let want = -rows.iter().map(|r| r.2).sum::<f64>() / n as f64;
    assert!(
        (t.scalar(pg) - want).abs() < 1e-12,
        "L_pg {} vs {want}",
        t.scalar(pg)
    );
    for (i, r) in rows.iter().enumerate() {
        assert!((t.value(log_ratio)[[i]] - r.0.ln()).abs() < 1e-12);
    }
    let g = t.backward(pg);
    let g = g.get(lp).unwrap();
    for (i, r) in rows.iter().enumerate() {
        let want = -r.3 / n as f64;
        assert!(
            (g[[i]] - want).abs() < 1e-12,
            "row {i} (r {}, Â {}): ∂L/∂log π {} vs {want}",
            r.0,
            r.1,
            g[[i]]
        );
    }
}

/// The whole PPO objective (value loss, both entropies, both coefficients)
/// against an independent computation from the closed forms: Gaussian
/// log-density `−(a−μ)²/(2σ²) − ln(σ√(2π))`, entropy `½ ln(2πe σ²)`, softmax
/// over the allowed users, `H = −Σ p ln p`, `½ mean((V − R)²)`.
#[test]
fn ppo_objective_matches_an_independent_formula() {
    use uavmec::algo::ppo::{clipped_ppo_objective, PpoCoefs};
    use uavmec::tensor::Array;
    let (b, nc) = (3usize, 4usize);
    let arr =
        |shape: &[usize], v: Vec<f64>| Array::from_shape_vec(ndarray::IxDyn(shape), v).unwrap();
    let mu = arr(&[b, 2], vec![0.1, -0.4, 0.7, 0.2, -0.3, 0.5]);
    let log_std = arr(&[2], vec![-0.5, 0.2]);
    let logits = arr(
        &[b, nc],
        vec![
            0.3, 1.2, -0.7, 0.0, 2.0, -1.0, 0.5, 0.1, -0.2, 0.4, 0.9, -1.5,
        ],
    );
    let value = arr(&[b], vec![0.5, -0.2, 1.1]);
    let a_move = arr(&[b, 2], vec![0.3, -0.1, 0.2, 0.9, -1.0, 0.4]);
    let a_cat = [1usize, 0, 3];
    let mask = ndarray::ArrayD::from_shape_vec(
        ndarray::IxDyn(&[b, nc]),
        vec![
            true, true, false, true, true, true, true, true, true, false, true, true,
        ],
    )
    .unwrap();
    let logp_old = arr(&[b], vec![-3.0, -4.5, -2.2]);
    let adv = arr(&[b], vec![1.3, -0.8, -1.6]);
    let ret = arr(&[b], vec![0.2, 0.4, 0.0]);
    let (clip, c_e, c_v) = (0.2, 0.01, 0.5);

    // independent formula
    let sig = [(-0.5f64).exp(), 0.2f64.exp()];
    let two_pi = 2.0 * std::f64::consts::PI;
    let (mut surr, mut h_user, mut vl) = (0.0, 0.0, 0.0);
    for i in 0..b {
        let mut lp = 0.0;
        for d in 0..2 {
            let z = a_move[[i, d]] - mu[[i, d]];
            lp += -z * z / (2.0 * sig[d] * sig[d]) - (sig[d] * two_pi.sqrt()).ln();
        }
        let z: f64 = (0..nc)
            .filter(|&k| mask[[i, k]])
            .map(|k| logits[[i, k]].exp())
            .sum();
        lp += (logits[[i, a_cat[i]]].exp() / z).ln();
        for k in (0..nc).filter(|&k| mask[[i, k]]) {
            let p = logits[[i, k]].exp() / z;
            h_user -= p * p.ln() / b as f64;
        }
        let r = (lp - logp_old[[i]]).exp();
        let rc = r.clamp(1.0 - clip, 1.0 + clip);
        surr += (r * adv[[i]]).min(rc * adv[[i]]) / b as f64;
        vl += 0.5 * (value[[i]] - ret[[i]]).powi(2) / b as f64;
    }
    let h_move: f64 = sig
        .iter()
        .map(|s| 0.5 * (two_pi * std::f64::consts::E * s * s).ln())
        .sum();

    for c_m in [c_e, 0.0, 0.3] {
        let mut t = Tape::<f64>::new();
        let v = [mu.clone(), log_std.clone(), logits.clone(), value.clone()].map(|x| t.leaf(x));
        let am = t.constant(a_move.clone());
        let lo = t.constant(logp_old.clone());
        let ad = t.constant(adv.clone());
        let re = t.constant(ret.clone());
        let coefs = PpoCoefs {
            clip,
            ent_coef: c_e,
            ent_coef_move: c_m,
            vf_coef: c_v,
        };
        let (loss, parts) = clipped_ppo_objective(
            &mut t,
            (v[0], v[1], v[2], v[3]),
            &mask,
            am,
            &a_cat,
            lo,
            ad,
            re,
            coefs,
        );
        let want = -surr - c_m * h_move - c_e * h_user + c_v * vl;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(
            close(parts.policy_loss, -surr),
            "{} vs {}",
            parts.policy_loss,
            -surr
        );
        assert!(close(parts.value_loss, vl), "{} vs {vl}", parts.value_loss);
        assert!(
            close(parts.entropy, h_move + h_user),
            "{} vs {}",
            parts.entropy,
            h_move + h_user
        );
        assert!(
            close(t.scalar(loss), want),
            "c_m {c_m}: {} vs {want}",
            t.scalar(loss)
        );
        assert!(close(parts.loss, want));
    }
}

/// `PpoConfig::adam` passes the PPO step size and ε on: values unlike Adam's
/// defaults (a deleted field would silently fall back to them; cargo-mutants).
#[test]
fn adam_settings_come_from_the_ppo_config() {
    let cfg = PpoConfig {
        lr: 1.25e-3,
        adam_eps: 3.5e-7,
        ..PpoConfig::default()
    };
    let a = cfg.adam();
    assert_eq!(a.lr, 1.25e-3);
    assert_eq!(a.eps, 3.5e-7);
    let d = uavmec::nn::AdamConfig::default();
    assert_ne!(d.lr, a.lr);
    assert_ne!(d.eps, a.eps);
    assert_eq!((a.beta1, a.beta2), (d.beta1, d.beta2));
}
