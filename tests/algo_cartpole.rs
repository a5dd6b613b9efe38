//! PPO on CartPole-v1 (src/algo/cartpole_ppo.rs): the loss against hand
//! computation and finite differences, determinism, and a short learning run.

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::algo::cartpole_ppo::*;
use uavmec::nn::ParamStore;
use uavmec::tensor::gradcheck::check_full_gradients;
use uavmec::tensor::{Array, Tape};

fn arr(v: Vec<f64>, shape: &[usize]) -> Array<f64> {
    Array::from_shape_vec(IxDyn(shape), v).unwrap()
}

/// A small f64 agent and a random minibatch whose old log-probs / old values
/// are offset so that some ratios and some value changes are clipped.
fn setup(
    b: usize,
    hidden: usize,
    seed: u64,
) -> (
    CartPoleAgent,
    ParamStore<f64>,
    CartPoleMinibatch<f64>,
    CartPoleConfig,
) {
    let cfg = CartPoleConfig {
        hidden,
        // larger output gains so the logits and values are not ~0
        actor_out_gain: 1.0,
        ..CartPoleConfig::default()
    };
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut store = ParamStore::<f64>::new();
    let agent = CartPoleAgent::new(&mut store, &cfg, &mut rng);
    let mut ws = agent.workspace::<f64>();
    let (mut obs, mut actions, mut lp_old, mut adv, mut ret, mut v_old) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for i in 0..b {
        let o: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let v = agent.infer(&store, &o, &mut ws);
        let l = &ws.logits;
        let lse = (l[0].exp() + l[1].exp()).ln();
        let a = i % 2;
        // log π_old = log π + offset: ratio = exp(-offset) in [0.6, 1.5]
        lp_old.push(l[a] - lse + rng.random_range(-0.4..0.5));
        v_old.push(v + rng.random_range(-0.5..0.5));
        obs.extend(o);
        actions.push(a);
        adv.push(rng.random_range(-1.0..1.0));
        ret.push(v + rng.random_range(-1.0..1.0));
    }
    let mb = CartPoleMinibatch {
        obs: arr(obs, &[b, 4]),
        actions,
        logp_old: arr(lp_old, &[b]),
        adv: arr(adv, &[b]),
        ret: arr(ret, &[b]),
        v_old: arr(v_old, &[b]),
    };
    (agent, store, mb, cfg)
}

#[test]
fn loss_matches_hand_computation_with_clipped_ratio_and_value() {
    let b = 16;
    let (agent, store, mb, cfg) = setup(b, 8, 3);
    let mut ws = agent.workspace::<f64>();
    let eps = cfg.clip_coef;
    let (mut pg, mut vl, mut ent) = (0.0, 0.0, 0.0);
    let (mut n_clip_r, mut n_clip_v) = (0, 0);
    for i in 0..b {
        let o: Vec<f64> = mb.obs.as_slice().unwrap()[i * 4..i * 4 + 4].to_vec();
        let v = agent.infer(&store, &o, &mut ws);
        let l = ws.logits.clone();
        let lse = (l[0].exp() + l[1].exp()).ln();
        let lp = [l[0] - lse, l[1] - lse];
        let r = (lp[mb.actions[i]] - mb.logp_old[i]).exp();
        let a = mb.adv[i];
        pg += -(r * a).min(r.clamp(1.0 - eps, 1.0 + eps) * a);
        n_clip_r += usize::from((r - 1.0).abs() > eps);
        let vo = mb.v_old[i];
        let vc = vo + (v - vo).clamp(-eps, eps);
        n_clip_v += usize::from((v - vo).abs() > eps);
        vl += ((v - mb.ret[i]).powi(2)).max((vc - mb.ret[i]).powi(2));
        ent += -(lp[0].exp() * lp[0] + lp[1].exp() * lp[1]);
    }
    // the case exercises both clips
    assert!(n_clip_r > 0 && n_clip_r < b, "{n_clip_r}");
    assert!(n_clip_v > 0 && n_clip_v < b, "{n_clip_v}");
    let (pg, vl, ent) = (pg / b as f64, 0.5 * vl / b as f64, ent / b as f64);
    let mask = ArrayD::from_elem(IxDyn(&[b, 2]), true);
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let (loss, parts) = cartpole_ppo_loss_tape(&mut tape, &agent, &vars, &mb, &mask, &cfg);
    assert!(
        (parts.policy_loss - pg).abs() < 1e-12,
        "{} vs {pg}",
        parts.policy_loss
    );
    assert!(
        (parts.value_loss - vl).abs() < 1e-12,
        "{} vs {vl}",
        parts.value_loss
    );
    assert!((parts.entropy - ent).abs() < 1e-12);
    let want = pg - cfg.ent_coef * ent + cfg.vf_coef * vl;
    assert!((tape.scalar(loss) - want).abs() < 1e-12);
    assert!((parts.clip_frac - n_clip_r as f64 / b as f64).abs() < 1e-12);

    // without clip_vloss the value loss is the plain ½ mean (V − R)²
    let plain = CartPoleConfig {
        clip_vloss: false,
        ..cfg
    };
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let (_, p2) = cartpole_ppo_loss_tape(&mut tape, &agent, &vars, &mb, &mask, &plain);
    let vl_plain: f64 = (0..b)
        .map(|i| {
            let o: Vec<f64> = mb.obs.as_slice().unwrap()[i * 4..i * 4 + 4].to_vec();
            (agent.infer(&store, &o, &mut ws) - mb.ret[i]).powi(2)
        })
        .sum::<f64>()
        * 0.5
        / b as f64;
    assert!((p2.value_loss - vl_plain).abs() < 1e-12);
    assert!(
        p2.value_loss < parts.value_loss,
        "the max can only raise it"
    );
}

#[test]
fn loss_gradients_match_finite_differences_for_all_parameters() {
    for seed in [1, 2] {
        let (agent, store, mb, cfg) = setup(12, 5, seed);
        let mask = ArrayD::from_elem(IxDyn(&[12, 2]), true);
        check_full_gradients(
            |tape, vars| cartpole_ppo_loss_tape(tape, &agent, vars, &mb, &mask, &cfg).0,
            store.arrays(),
        )
        .unwrap();
    }
}

#[test]
fn same_seed_same_run_other_seed_differs() {
    let cfg = CartPoleConfig {
        total_timesteps: 2048,
        ..CartPoleConfig::default()
    };
    let run = |seed| run_cartpole_ppo(&cfg, seed, |_| {});
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a.curve.len(), 4);
    assert!(a.episodes.len() > 20);
    assert_eq!(a.episodes, b.episodes);
    assert_eq!(a.curve, b.curve);
    assert_eq!(a.params.max_abs_diff(&b.params), 0.0);
    assert_ne!(a.episodes, c.episodes);
    assert!(a.params.max_abs_diff(&c.params) > 0.0);
}

#[test]
fn progress_reports_every_update_with_annealed_lr() {
    let cfg = CartPoleConfig {
        total_timesteps: 4 * 512 + 100,
        ..CartPoleConfig::default()
    };
    let mut seen = Vec::new();
    let r = run_cartpole_ppo(&cfg, 1, |p| seen.push(*p));
    assert_eq!(seen, r.curve);
    assert_eq!(seen.len(), 4);
    assert_eq!(r.total_steps, 4 * 512);
    let lrs: Vec<f64> = seen.iter().map(|p| p.lr).collect();
    for (k, lr) in lrs.iter().enumerate() {
        assert!((lr - 2.5e-4 * (1.0 - k as f64 / 4.0)).abs() < 1e-15);
    }
    for p in &seen {
        assert_eq!(p.stats.steps, 16, "4 epochs x 4 minibatches");
        assert!(p.stats.grad_norm.is_finite() && p.stats.parts.loss.is_finite());
    }
    // every env step lands in exactly one finished or still-running episode
    let finished: usize = r.episodes.iter().map(|e| e.length).sum();
    assert!(finished <= r.total_steps && finished > r.total_steps - 4 * 500);
    assert!(r
        .episodes
        .iter()
        .all(|e| e.ret == e.length as f64 && e.length <= 500));
}

/// Regression guard: 40k steps (78 updates) must learn far above a random
/// policy (mean return ≈ 22). Seeds 1–8 measured in release: 144–233 (docs/CARTPOLE.md);
/// the threshold sits well below the smallest of them.
#[test]
fn learns_well_above_random_in_40k_steps() {
    let cfg = CartPoleConfig {
        total_timesteps: 40_000,
        ..CartPoleConfig::default()
    };
    for seed in [1, 2] {
        let r = run_cartpole_ppo(&cfg, seed, |_| {});
        assert!(
            r.final_mean_return >= 100.0,
            "seed {seed}: mean of last 20 = {}",
            r.final_mean_return
        );
    }
}
