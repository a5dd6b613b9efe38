//! MAPPO: gradient check of the PPO loss through the shared actor and the
//! centralised critic; short runs on a tiny env (deterministic, finite, resumable).

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::algo::learner::Learner;
use uavmec::algo::mappo::{
    mappo_loss_tape, Mappo, MappoConfig, MappoDims, MappoMinibatch, MappoNet,
};
use uavmec::env::{Action, Env};
use uavmec::nn::{dist, init::normal_array};
use uavmec::tensor::gradcheck::check_full_gradients;
use uavmec::tensor::{Array, Tape};

mod common;
use common::tiny_env;

const B: usize = 4;

fn arr(shape: &[usize], seed: u64) -> Array<f64> {
    normal_array::<f64>(shape, 1.0, &mut SmallRng::seed_from_u64(seed))
}

#[test]
fn mappo_loss_gradients_through_actor_and_centralised_critic() {
    let dims = MappoDims {
        grid: 4,
        n_feat: 5,
        n_cat: 3,
        critic_in: 6,
    };
    let cfg = MappoConfig {
        conv1: 2,
        conv2: 2,
        cnn_out: 3,
        mlp: 3,
        hidden: 4,
        ..MappoConfig::default()
    };
    let (net, store) = MappoNet::new::<f64>(dims, &cfg, 9);
    // a generic point: non-zero biases (no pre-activation sits exactly on a ReLU
    // kink, as zero biases on all-zero ReLU inputs would), log-std away from 0
    let mut store = store;
    for i in 0..store.len() {
        if store.name(i).ends_with(".b") {
            let shape = store.get(i).shape().to_vec();
            let v = arr(&shape, 50 + i as u64).mapv(|x| 0.1 * x);
            store.get_mut(i).assign(&v);
        }
    }
    store.get_mut(net.log_std).fill(-0.3);
    let maps = arr(&[B, 2, 4, 4], 1).mapv(|x| (x > 0.0) as u8 as f64);
    let feats = arr(&[B, 5], 2);
    let critic_in = arr(&[B, 6], 3);
    let cat_mask =
        ArrayD::from_shape_fn(IxDyn(&[B, 3]), |ix| ix[1] == 0 || (ix[0] + ix[1]) % 2 == 0);
    let a_move = arr(&[B, 2], 4);
    let a_cat: Vec<usize> = (0..B)
        .map(|r| if cat_mask[[r, 2]] { 2 } else { 0 })
        .collect();
    // old log-probs near the current ones: ratios inside (0.8, 1.2), away from the clip kinks
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let mv = tape.constant(maps.clone());
    let fv = tape.constant(feats.clone());
    let (mu, logits) = net.policy_tape(&mut tape, &vars, mv, fv);
    let am = tape.constant(a_move.clone());
    let lp_m = dist::gaussian_log_prob_tape(&mut tape, mu, vars[net.log_std], am);
    let cat = dist::MaskedCategoricalTape::new(&mut tape, logits, &cat_mask);
    let lp_c = cat.log_prob(&mut tape, &a_cat);
    let lp = tape.add(lp_m, lp_c);
    let offs = [0.05, -0.08, 0.1, -0.02];
    let logp_old = Array::from_shape_fn(IxDyn(&[B]), |ix| tape.value(lp)[ix.clone()] + offs[ix[0]]);
    let mb = MappoMinibatch {
        maps,
        feats,
        cat_mask,
        critic_in,
        a_move,
        a_cat,
        logp_old,
        adv: arr(&[B], 5),
        ret: arr(&[B], 6),
    };
    let inputs: Vec<Array<f64>> = store.arrays().to_vec();
    check_full_gradients(
        |tape, vars| mappo_loss_tape(tape, &net, vars, mb.clone(), &cfg).0,
        &inputs,
    )
    .unwrap();
    // the critic's parameters get a gradient (value term), and only through critic_in
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let (loss, parts) = mappo_loss_tape(&mut tape, &net, &vars, mb.clone(), &cfg);
    assert!(parts.value_loss > 0.0 && parts.entropy.is_finite());
    let g = tape.backward(loss);
    let w = store.id("critic.fc1.W").unwrap();
    assert!(g.get(vars[w]).unwrap().iter().any(|x| x.abs() > 1e-8));
}

fn tiny_cfg() -> MappoConfig {
    MappoConfig {
        hidden: 16,
        ..MappoConfig::default()
    }
}

fn play(l: &mut dyn Learner, env: &mut Env, first: u64, n: u64) -> Vec<[u64; 5]> {
    let mut out = Vec::new();
    for st in common::play_episodes(l, env, (200, 2000), first, n) {
        let v = [
            st.policy_loss,
            st.value_loss,
            st.entropy,
            st.approx_kl,
            st.clip_frac,
        ];
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
        out.push(v.map(f64::to_bits));
    }
    out
}

/// MAPPO of [`tiny_cfg`] on [`tiny_env`] from `seed`.
fn mappo(seed: u64) -> Mappo {
    Mappo::new(&tiny_env(), &tiny_cfg(), seed).unwrap()
}

fn params(l: &Mappo) -> Vec<f32> {
    l.net().1.iter_scalars().collect()
}

#[test]
fn few_episodes_are_deterministic_and_finite() {
    let env_cfg = tiny_env();
    let mut env = Env::new(env_cfg.clone()).unwrap();
    let mut a = Mappo::new(&env_cfg, &tiny_cfg(), 4).unwrap();
    let init = params(&a);
    let sa = play(&mut a, &mut env, 0, 3);
    let mut b = Mappo::new(&env_cfg, &tiny_cfg(), 4).unwrap();
    let sb = play(&mut b, &mut env, 0, 3);
    assert_eq!(sa, sb);
    assert_eq!(params(&a), params(&b));
    assert_ne!(params(&a), init, "the update changed the parameters");
    let mut c = Mappo::new(&env_cfg, &tiny_cfg(), 5).unwrap();
    play(&mut c, &mut env, 0, 3);
    assert_ne!(params(&a), params(&c));
}

#[test]
fn checkpoint_resume_equals_uninterrupted_run() {
    let play = |l: &mut Mappo, env: &mut Env, first, n| play(l, env, first, n);
    let dir = common::check_resume("mappo", mappo, [6, 6, 99], play, params);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn evaluation_is_noise_free_and_stores_nothing() {
    let (mut env, mut l) = (Env::new(tiny_env()).unwrap(), mappo(1));
    env.reset(3);
    let (mut a1, mut a2) = (vec![Action::default(); 3], vec![Action::default(); 3]);
    l.begin_episode(1);
    l.act(&env, &mut a1, false);
    l.begin_episode(2);
    l.act(&env, &mut a2, false);
    assert_eq!(a1, a2);
    assert_eq!(l.samples(), 0);
    let st = l.end_episode().unwrap();
    assert!(st.policy_loss.is_nan(), "no samples, no update");
    l.act(&env, &mut a1, true);
    assert_eq!(l.samples(), 3);
}

#[test]
fn config_validation_names_the_field() {
    let bad = MappoConfig {
        gae_lambda: 1.5,
        ..MappoConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("algo.mappo.gae_lambda"));
    assert!(serde_json::from_str::<MappoConfig>(r#"{"epoch": 3}"#).is_err());
    let c: MappoConfig = serde_json::from_str(r#"{"epochs": 3}"#).unwrap();
    assert_eq!((c.epochs, c.minibatches), (3, 4));
}
