//! MADDPG: gradient checks of the critic and actor losses (through the
//! straight-through Gumbel-softmax), soft update, and short runs on a tiny env.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::algo::ctde::{self, params_as_constants};
use uavmec::algo::learner::Learner;
use uavmec::algo::maddpg::{
    actor_loss_tape, batch_actions, critic_loss_tape, gumbel, row_action,
    straight_through_gumbel_tape, td_target, ActorLossInputs, ActorNoise, Maddpg, MaddpgActor,
    MaddpgConfig, MaddpgCritic,
};
use uavmec::env::{Action, Env, EnvConfig};
use uavmec::nn::{init::normal_array, ParamStore};
use uavmec::tensor::gradcheck::{check_full_gradients, check_gradients, stop_gradients};
use uavmec::tensor::{Array, Tape};

mod common;
use common::tiny_env;

const B: usize = 5;
const M: usize = 3;
const N_MOVE: usize = 2;
const N_CAT: usize = 4;
const A: usize = N_MOVE + N_CAT;
const D: usize = 6;
const O: usize = 7;

fn arr(shape: &[usize], seed: u64) -> Array<f64> {
    normal_array::<f64>(shape, 1.0, &mut SmallRng::seed_from_u64(seed))
}

fn mask(seed: u64) -> ArrayD<bool> {
    // slot 0 always allowed, others pseudo-random
    ArrayD::from_shape_fn(IxDyn(&[B, N_CAT]), |ix| {
        ix[1] == 0 || !(ix[0] * 7 + ix[1] * 3 + seed as usize).is_multiple_of(3)
    })
}

fn critic(seed: u64) -> (MaddpgCritic, ParamStore<f64>) {
    let mut s = ParamStore::new();
    let c = MaddpgCritic::new(&mut s, D + M * A, 5, &mut SmallRng::seed_from_u64(seed));
    (c, s)
}

fn actor(seed: u64) -> (MaddpgActor, ParamStore<f64>) {
    let mut s = ParamStore::new();
    let a = MaddpgActor::new(
        &mut s,
        O,
        5,
        N_MOVE,
        N_CAT,
        &mut SmallRng::seed_from_u64(seed),
    );
    (a, s)
}

/// Joint one-hot actions `[B, M*A]` from random actor outputs.
fn joint_actions(seed: u64) -> Array<f64> {
    let mut blocks = Vec::new();
    for j in 0..M {
        let out = arr(&[B, A], seed + j as u64);
        blocks.push(batch_actions(&out, &mask(j as u64), None, N_MOVE, 1.0));
    }
    let views: Vec<_> = blocks.iter().map(|b| b.view()).collect();
    ndarray::concatenate(ndarray::Axis(1), &views)
        .unwrap()
        .into_dyn()
}

#[test]
fn critic_loss_gradients_with_target_nets_as_constants() {
    let (net, store) = critic(1);
    let (_, target_store) = critic(2);
    let state = arr(&[B, D], 3);
    let acts = joint_actions(4);
    let x = ndarray::concatenate(
        ndarray::Axis(1),
        &[
            state.view().into_dimensionality::<ndarray::Ix2>().unwrap(),
            acts.view().into_dimensionality::<ndarray::Ix2>().unwrap(),
        ],
    )
    .unwrap()
    .into_dyn();
    // target: r + γ(1−d) Q'(s', a') from the target critic (no tape gradient)
    let next_x = arr(&[B, D + M * A], 5);
    let mut t = Tape::new();
    let tv = params_as_constants(&target_store, &mut t);
    let xv = t.constant(next_x);
    let q_next = net.forward_tape(&mut t, &tv, xv);
    let q_next: Vec<f64> = t.value(q_next).iter().copied().collect();
    let rewards = [0.5, -1.0, 0.25, 2.0, 0.0];
    let done = [false, true, false, false, true];
    let y = td_target(&rewards, &done, &q_next, 0.99);
    assert_eq!(y[1], -1.0);
    assert!((y[0] - (0.5 + 0.99 * q_next[0])).abs() < 1e-12);
    let inputs: Vec<Array<f64>> = store.arrays().to_vec();
    // no stop-gradient is intended inside the critic loss: the full check
    check_full_gradients(
        |tape, vars| critic_loss_tape(tape, &net, vars, x.clone(), y.clone()),
        &inputs,
    )
    .unwrap();
}

/// An actor loss's networks and inputs: actor, its store, critic, its store,
/// obs, state, joint actions, noise.
type ActorCase = (
    MaddpgActor,
    ParamStore<f64>,
    MaddpgCritic,
    ParamStore<f64>,
    Array<f64>,
    Array<f64>,
    Array<f64>,
    ActorNoise<f64>,
);

/// An [`ActorCase`] from seeds `seed..seed + 6`.
fn actor_case(seed: u64) -> ActorCase {
    let (an, astore) = actor(seed);
    let (cn, cstore) = critic(seed + 1);
    let noise = ActorNoise::draw(B, N_MOVE, N_CAT, &mut SmallRng::seed_from_u64(seed + 5));
    let (obs, state) = (arr(&[B, O], seed + 2), arr(&[B, D], seed + 3));
    (
        an,
        astore,
        cn,
        cstore,
        obs,
        state,
        joint_actions(seed + 4),
        noise,
    )
}

#[test]
fn actor_loss_gradients_through_straight_through_gumbel_softmax() {
    let (an, astore, cn, cstore, obs, state, acts, noise) = actor_case(10);
    let cfg = MaddpgConfig {
        gumbel_temperature: 0.7,
        move_noise_std: 0.5,
        ..MaddpgConfig::default()
    };
    for agent in [0, 1, M - 1] {
        let build = |tape: &mut Tape<f64>, vars: &[uavmec::tensor::Var]| {
            let cv = params_as_constants(&cstore, tape);
            let inp = ActorLossInputs {
                obs: obs.clone(),
                mask: mask(20),
                state: state.clone(),
                actions: acts.clone(),
                agent,
                noise: Some(noise.clone()),
            };
            actor_loss_tape(tape, &an, vars, &cn, &cv, inp, &cfg).0
        };
        let inputs: Vec<Array<f64>> = astore.arrays().to_vec();
        check_gradients(build, &inputs).unwrap();
        // the user-logit columns of the output layer get a gradient (soft path)
        let mut tape = Tape::new();
        let vars = astore.to_tape(&mut tape);
        let loss = build(&mut tape, &vars);
        let grads = tape.backward(loss);
        let w = astore.id("actor.out.W").unwrap();
        let gw = grads.get(vars[w]).unwrap();
        let logit_grad: f64 = gw
            .slice(ndarray::s![.., N_MOVE..])
            .iter()
            .map(|x| x.abs())
            .sum();
        assert!(logit_grad > 1e-8, "no gradient through the Gumbel-softmax");
    }
}

#[test]
fn straight_through_forward_is_one_hot_and_backward_is_softmax() {
    let logits = arr(&[B, N_CAT], 30);
    let g = ActorNoise::<f64>::draw(B, N_MOVE, N_CAT, &mut SmallRng::seed_from_u64(31)).gumbel;
    let m = mask(32);
    let w = arr(&[B, N_CAT], 33);
    let tau = 0.5;
    let grad_of = |st: bool| {
        let mut tape = Tape::new();
        let l = tape.leaf(logits.clone());
        let y = if st {
            straight_through_gumbel_tape(&mut tape, l, Some(&g), &m, tau)
        } else {
            let gv = tape.constant(g.clone());
            let z = tape.add(l, gv);
            let z = tape.mul_scalar(z, 1.0 / tau);
            tape.softmax(z, 1, Some(&m))
        };
        let value = tape.value(y).clone();
        let wv = tape.constant(w.clone());
        let p = tape.mul(y, wv);
        let s = tape.sum_all(p);
        (value, tape.backward(s).get(l).unwrap().clone())
    };
    let (hard, g_st) = grad_of(true);
    let (_, g_soft) = grad_of(false);
    for r in 0..B {
        let row: Vec<f64> = (0..N_CAT).map(|k| hard[[r, k]]).collect();
        assert_eq!(
            row.iter().filter(|&&x| x == 1.0).count(),
            1,
            "row {r}: {row:?}"
        );
        assert_eq!(row.iter().filter(|&&x| x == 0.0).count(), N_CAT - 1);
        let k = row.iter().position(|&x| x == 1.0).unwrap();
        assert!(m[[r, k]], "masked choice picked");
        // argmax of logits + g over allowed
        for j in 0..N_CAT {
            if m[[r, j]] {
                assert!(logits[[r, k]] + g[[r, k]] >= logits[[r, j]] + g[[r, j]]);
            }
        }
    }
    assert_eq!(g_st, g_soft);
}

#[test]
fn gumbel_noise_is_minus_log_minus_log_uniform_drawn_after_the_move_normals() {
    // Each draw is −ln(−ln u) of the next uniform (replayed on a cloned rng) ...
    let mut r = SmallRng::seed_from_u64(41);
    let mut replay = r.clone();
    let n = 20_000;
    let mut sum = 0.0;
    for _ in 0..n {
        let u: f64 = replay.random();
        let g = gumbel(&mut r);
        assert_eq!(g, -(-u.ln()).ln());
        sum += g;
    }
    // ... so the mean is Euler's γ ≈ 0.5772 (sd of the mean π/√6/√n ≈ 0.009).
    assert!(
        (sum / n as f64 - 0.577_215_664_9).abs() < 0.04,
        "{}",
        sum / n as f64
    );
    // ActorNoise: all B·n_move normals first, then the B·n_cat Gumbels.
    let noise = ActorNoise::<f64>::draw(B, N_MOVE, N_CAT, &mut SmallRng::seed_from_u64(42));
    let mut replay = SmallRng::seed_from_u64(42);
    for i in 0..B * N_MOVE {
        assert_eq!(
            noise.move_eps.as_slice().unwrap()[i],
            uavmec::nn::init::normal(&mut replay)
        );
    }
    for i in 0..B * N_CAT {
        assert_eq!(noise.gumbel.as_slice().unwrap()[i], gumbel(&mut replay));
    }
}

#[test]
fn straight_through_breaks_ties_as_acting_does_first_allowed_choice() {
    // Tied logits: the tape's one-hot and `row_action` both take the first
    // allowed maximum, so the critic is trained on the action that was played.
    let logits =
        Array::<f64>::from_shape_vec(IxDyn(&[2, 4]), vec![1., 3., 3., 0., 2., 2., 2., 2.]).unwrap();
    let m = ArrayD::from_shape_vec(
        IxDyn(&[2, 4]),
        vec![true, true, true, true, false, true, true, true],
    )
    .unwrap();
    let mut tape = Tape::new();
    let l = tape.leaf(logits.clone());
    let y = straight_through_gumbel_tape(&mut tape, l, None, &m, 1.0);
    let hard = tape.value(y).clone();
    for (r, want) in [(0, 1), (1, 1)] {
        let row: Vec<f64> = (0..4).map(|k| hard[[r, k]]).collect();
        let mut one_hot = vec![0.0; 4];
        one_hot[want] = 1.0;
        assert_eq!(row, one_hot, "row {r}");
        let out: Vec<f64> = (0..4).map(|k| logits[[r, k]]).collect();
        let mask: Vec<bool> = (0..4).map(|k| m[[r, k]]).collect();
        assert_eq!(row_action(&out, &mask, None, None, 0.0, &mut []), want);
    }
}

#[test]
fn soft_update_is_polyak_average() {
    let mut online = ParamStore::<f64>::new();
    online.add("w", arr(&[3, 2], 40));
    let mut target = ParamStore::<f64>::new();
    target.add("w", arr(&[3, 2], 41));
    let before = target.get(0).clone();
    ctde::soft_update(&mut target, &online, 0.01);
    for ((t, b), o) in target
        .get(0)
        .iter()
        .zip(before.iter())
        .zip(online.get(0).iter())
    {
        assert!((t - (0.01 * o + 0.99 * b)).abs() < 1e-15);
    }
    ctde::soft_update(&mut target, &online, 1.0);
    assert_eq!(target.get(0), online.get(0));
}

// ------------------------------------------------------------ learner runs

fn tiny_cfg() -> MaddpgConfig {
    MaddpgConfig {
        batch_size: 16,
        num_units: 16,
        update_every: 5,
        learning_starts: 10,
        ..MaddpgConfig::default()
    }
}

/// Plays episodes `first..first+n` (env seed 100 + k) and returns the stats.
fn play(learner: &mut dyn Learner, env: &mut Env, first: u64, n: u64) -> Vec<[f64; 2]> {
    common::play_episodes(learner, env, (100, 1000), first, n)
        .iter()
        .map(|st| [st.policy_loss, st.value_loss])
        .collect()
}

/// [`tiny_cfg`] with one minibatch shared by every UAV's update.
fn shared_tiny_cfg() -> MaddpgConfig {
    MaddpgConfig {
        shared_minibatch: true,
        ..tiny_cfg()
    }
}

/// The bits of `play`'s losses.
fn bits(stats: &[[f64; 2]]) -> Vec<[u64; 2]> {
    stats.iter().map(|s| s.map(f64::to_bits)).collect()
}

/// Three episodes of `cfg` from seed 7 on one thread and on two: the same losses and
/// parameters to the bit; 30 steps, 5 updates (steps 10, 15, 20, 25, 30), finite
/// losses after the first episode. Returns the one-thread learner.
fn on_one_and_two_threads(env_cfg: &EnvConfig, cfg: &MaddpgConfig, env: &mut Env) -> Maddpg {
    let mut a = Maddpg::new(env_cfg, cfg, 7).unwrap();
    let sa = play(&mut a, env, 0, 3);
    let mut b = Maddpg::new(env_cfg, cfg, 7).unwrap();
    b.set_threads(2);
    let sb = play(&mut b, env, 0, 3);
    assert_eq!(a.counters(), (30, 5));
    assert_eq!(sa.len(), 3);
    for s in &sa[1..] {
        assert!(s[0].is_finite() && s[1].is_finite(), "{s:?}");
    }
    assert_eq!(bits(&sa), bits(&sb));
    assert_eq!(params_of(&a, 3), params_of(&b, 3));
    a
}

#[test]
fn few_episodes_are_deterministic_finite_and_thread_independent() {
    let env_cfg = tiny_env();
    let mut env = Env::new(env_cfg.clone()).unwrap();
    let a = on_one_and_two_threads(&env_cfg, &tiny_cfg(), &mut env);
    assert_eq!(a.replay().len(), 30);
    // the targets moved toward the online nets but are not equal to them
    let (on, _) = a.params(0);
    let (ta, _) = a.target_params(0);
    assert!(on.max_abs_diff(ta) > 0.0);
    // another seed differs
    let mut c = Maddpg::new(&env_cfg, &tiny_cfg(), 8).unwrap();
    play(&mut c, &mut env, 0, 3);
    assert_ne!(params_of(&a, 3), params_of(&c, 3));
}

#[test]
fn checkpoint_resume_equals_uninterrupted_run() {
    let dir = common::check_resume(
        "maddpg",
        |seed| Maddpg::new(&tiny_env(), &tiny_cfg(), seed).unwrap(),
        [3, 3, 3],
        |l, env, first, n| bits(&play(l, env, first, n)),
        |l| params_of(l, 3),
    );
    // a wrong layout is refused
    let other = EnvConfig {
        num_users: 9,
        ..tiny_env()
    };
    let mut wrong = Maddpg::new(&other, &tiny_cfg(), 3).unwrap();
    assert!(wrong.load(&dir).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn evaluation_acts_without_noise_and_stores_nothing() {
    let env_cfg = tiny_env();
    let mut env = Env::new(env_cfg.clone()).unwrap();
    let mut l = Maddpg::new(&env_cfg, &tiny_cfg(), 5).unwrap();
    env.reset(1);
    let mut a1 = vec![Action::default(); 3];
    let mut a2 = vec![Action::default(); 3];
    l.begin_episode(1);
    l.act(&env, &mut a1, false);
    l.begin_episode(2);
    l.act(&env, &mut a2, false);
    assert_eq!(a1, a2, "noise-free actions do not depend on the RNG");
    let o = env.step(&a1);
    l.record(&env, o);
    assert_eq!(l.replay().len(), 0);
    for a in &a1 {
        assert!(a.mv.iter().all(|x| x.abs() <= 1.0));
        assert!(env.observations().action_mask.ncols() > a.serve);
    }
}

#[test]
fn config_validation_names_the_field() {
    let bad = MaddpgConfig {
        tau: 1.5,
        ..MaddpgConfig::default()
    };
    let e = bad.validate().unwrap_err();
    assert_eq!(e.field, "algo.maddpg.tau", "{e}");
    let j: Result<MaddpgConfig, _> = serde_json::from_str(r#"{"tua": 0.1}"#);
    assert!(j.is_err());
    let j: MaddpgConfig = serde_json::from_str(r#"{"tau": 0.05}"#).unwrap();
    assert_eq!(j.tau, 0.05);
    assert_eq!(j.batch_size, 1024);
}

fn params_of(l: &Maddpg, m: usize) -> Vec<f32> {
    (0..m)
        .flat_map(|a| {
            let (on, c) = l.params(a);
            let (ta, tc) = l.target_params(a);
            [on, c, ta, tc]
                .into_iter()
                .flat_map(|s| s.iter_scalars().collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn shared_minibatch_with_one_uav_equals_the_per_uav_update() {
    // With M = 1 "one minibatch for all" and "one per UAV" are the same
    // update, so the two code paths must agree bit for bit.
    let env_cfg = EnvConfig {
        num_uavs: 1,
        ..tiny_env()
    };
    let mut env = Env::new(env_cfg.clone()).unwrap();
    let mut own = Maddpg::new(&env_cfg, &tiny_cfg(), 4).unwrap();
    let s_own = play(&mut own, &mut env, 0, 3);
    let mut shared = Maddpg::new(&env_cfg, &shared_tiny_cfg(), 4).unwrap();
    let s_shared = play(&mut shared, &mut env, 0, 3);
    assert_eq!(own.counters(), shared.counters());
    assert!(own.counters().1 >= 4, "updates ran: {:?}", own.counters());
    assert_eq!(bits(&s_own), bits(&s_shared));
    assert_eq!(params_of(&own, 1), params_of(&shared, 1));
}

#[test]
fn shared_minibatch_is_deterministic_thread_independent_and_differs_from_per_uav() {
    let env_cfg = tiny_env();
    let mut env = Env::new(env_cfg.clone()).unwrap();
    let a = on_one_and_two_threads(&env_cfg, &shared_tiny_cfg(), &mut env);
    // Agents 1.. draw from other minibatches in the per-UAV update.
    let mut own = Maddpg::new(&env_cfg, &tiny_cfg(), 7).unwrap();
    play(&mut own, &mut env, 0, 3);
    assert_ne!(params_of(&a, 3), params_of(&own, 3));
}

/// `x·W + b` of layer `name` of `s` (the reference forward of the value tests).
fn dense(s: &ParamStore<f64>, name: &str, x: &ndarray::Array2<f64>) -> ndarray::Array2<f64> {
    let w = s.get(s.id(&format!("{name}.W")).unwrap());
    let b = s.get(s.id(&format!("{name}.b")).unwrap());
    let w = w.view().into_dimensionality::<ndarray::Ix2>().unwrap();
    let b = b.view().into_dimensionality::<ndarray::Ix1>().unwrap();
    x.dot(&w) + b
}

/// The 2-hidden-layer ReLU MLP `prefix.fc1, fc2, last` by plain ndarray algebra.
fn mlp_ref(s: &ParamStore<f64>, prefix: &str, last: &str, x: &Array<f64>) -> ndarray::Array2<f64> {
    let x = x
        .view()
        .into_dimensionality::<ndarray::Ix2>()
        .unwrap()
        .to_owned();
    let h = dense(s, &format!("{prefix}.fc1"), &x).mapv(|v| v.max(0.0));
    let h = dense(s, &format!("{prefix}.fc2"), &h).mapv(|v| v.max(0.0));
    dense(s, &format!("{prefix}.{last}"), &h)
}

/// The critic loss `mean((Q(x) − y)²)` and the TD target `r + γ(1 − d)·Q'`
/// against the same formulas computed with ndarray, and no stop-gradient on the
/// tape (the target enters as a constant).
#[test]
fn critic_loss_and_target_match_an_independent_formula() {
    let (net, store) = critic(51);
    let x = arr(&[B, D + M * A], 52);
    let q_next: [f64; 5] = [0.3, -1.2, 2.0, 0.7, -0.1];
    let rewards: [f64; 5] = [1.0, 0.5, -0.25, 0.0, 2.0];
    let done = [false, false, true, false, true];
    let y = td_target(&rewards, &done, &q_next, 0.95);
    let want_y: [f64; 5] = [1.0 + 0.95 * 0.3, 0.5 - 0.95 * 1.2, -0.25, 0.95 * 0.7, 2.0];
    for (i, (y, w)) in y.iter().zip(want_y).enumerate() {
        assert!((y - w).abs() < 1e-12, "y[{i}] {y} vs {w}");
    }
    let q = mlp_ref(&store, "critic", "q", &x);
    let want: f64 = (0..B).map(|i| (q[[i, 0]] - want_y[i]).powi(2)).sum::<f64>() / B as f64;
    let mut t = Tape::new();
    let vars = store.to_tape(&mut t);
    let l = critic_loss_tape(&mut t, &net, &vars, x, y);
    assert!(
        (t.scalar(l) - want).abs() < 1e-12,
        "{} vs {want}",
        t.scalar(l)
    );
    assert!(stop_gradients(&t).is_empty());
}

/// Agent m's actor loss `−mean(Q(s, a_1..μ_m(o_m)..a_M)) + reg·mean(out²)`
/// against an independent computation (move = tanh(pre + σε), choice = argmax
/// of logits + g over the allowed users as a one-hot, the other agents' stored
/// blocks kept), and its stop-gradients exactly the one straight-through
/// `detach` of the Gumbel softmax; the critic, a constant, gets no gradient.
#[test]
fn actor_loss_matches_an_independent_formula_and_its_only_stop_gradient_is_the_straight_through() {
    let (an, astore, cn, cstore, obs, state, acts, noise) = actor_case(60);
    let cfg = MaddpgConfig {
        gumbel_temperature: 0.7,
        move_noise_std: 0.4,
        actor_reg: 0.05,
        ..MaddpgConfig::default()
    };
    let m = mask(66);
    for agent in [0, 1, M - 1] {
        let out = mlp_ref(&astore, "actor", "out", &obs);
        let mut x = ndarray::Array2::<f64>::zeros((B, D + M * A));
        for i in 0..B {
            for j in 0..D {
                x[[i, j]] = state[[i, j]];
            }
            for j in 0..M * A {
                x[[i, D + j]] = acts[[i, j]];
            }
            let base = D + agent * A;
            for d in 0..N_MOVE {
                let pre = out[[i, d]] + 0.4 * noise.move_eps[[i, d]];
                x[[i, base + d]] = pre.tanh();
            }
            let best = (0..N_CAT)
                .filter(|&k| m[[i, k]])
                .max_by(|&a, &b| {
                    let va = out[[i, N_MOVE + a]] + noise.gumbel[[i, a]];
                    let vb = out[[i, N_MOVE + b]] + noise.gumbel[[i, b]];
                    va.partial_cmp(&vb).unwrap()
                })
                .unwrap();
            for k in 0..N_CAT {
                x[[i, base + N_MOVE + k]] = if k == best { 1.0 } else { 0.0 };
            }
        }
        let q = mlp_ref(&cstore, "critic", "q", &x.into_dyn());
        let mean_q = q.sum() / B as f64;
        let reg = out.mapv(|v| v * v).sum() / (B * A) as f64;
        let want = -mean_q + 0.05 * reg;

        let mut t = Tape::new();
        let av = astore.to_tape(&mut t);
        let cv = params_as_constants(&cstore, &mut t);
        let inp = ActorLossInputs {
            obs: obs.clone(),
            mask: m.clone(),
            state: state.clone(),
            actions: acts.clone(),
            agent,
            noise: Some(noise.clone()),
        };
        let (loss, pg) = actor_loss_tape(&mut t, &an, &av, &cn, &cv, inp, &cfg);
        assert!(
            (t.scalar(loss) - want).abs() < 1e-12,
            "agent {agent}: {} vs {want}",
            t.scalar(loss)
        );
        assert!((t.scalar(pg) + mean_q).abs() < 1e-12);
        let sg = stop_gradients(&t);
        assert_eq!(sg.len(), 1, "agent {agent}: {sg:?}");
        assert_eq!(
            sg[0].1, "softmax",
            "the detached value is the Gumbel softmax"
        );
        let g = t.backward(loss);
        assert!(
            cv.iter().all(|&v| g.get(v).is_none()),
            "the critic got a gradient"
        );
        assert!(
            av.iter().all(|&v| g.get(v).is_some()),
            "an actor tensor got none"
        );
    }
}

/// The straight-through Gumbel-softmax on one row written out by hand:
/// value = one-hot of argmax((l + g)/τ) over the allowed, gradient of `Σ w·y` =
/// `(1/τ)·p_k·(w_k − Σ_j p_j w_j)` with `p` the masked softmax, 0 on the masked.
#[test]
fn straight_through_gumbel_matches_hand_values() {
    let logits = Array::from_shape_vec(IxDyn(&[1, 4]), vec![1.0, 2.0, 0.5, 3.0]).unwrap();
    let g = Array::from_shape_vec(IxDyn(&[1, 4]), vec![0.2, -0.1, 0.0, 5.0]).unwrap();
    let m = ArrayD::from_shape_vec(IxDyn(&[1, 4]), vec![true, true, true, false]).unwrap();
    let w = [1.0, 0.0, -1.0, 4.0];
    let tau = 0.5;
    let mut t = Tape::new();
    let l = t.leaf(logits);
    let y = straight_through_gumbel_tape(&mut t, l, Some(&g), &m, tau);
    // z = (l + g)/τ = [2.4, 3.8, 1.0, masked]: choice 1 (3 is masked despite 16)
    assert_eq!(
        t.value(y).iter().copied().collect::<Vec<_>>(),
        vec![0.0, 1.0, 0.0, 0.0]
    );
    let wv = t.constant(Array::from_shape_vec(IxDyn(&[1, 4]), w.to_vec()).unwrap());
    let p = t.mul(y, wv);
    let s = t.sum_all(p);
    let grad = t.backward(s).get(l).unwrap().clone();
    let z = [2.4f64, 3.8, 1.0];
    let zs: f64 = z.iter().map(|v| v.exp()).sum();
    let pr: Vec<f64> = z.iter().map(|v| v.exp() / zs).collect();
    let pw: f64 = (0..3).map(|k| pr[k] * w[k]).sum();
    for k in 0..3 {
        let want = pr[k] * (w[k] - pw) / tau;
        assert!(
            (grad[[0, k]] - want).abs() < 1e-12,
            "k {k}: {} vs {want}",
            grad[[0, k]]
        );
    }
    assert_eq!(grad[[0, 3]], 0.0);
}
