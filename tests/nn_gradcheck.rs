//! f64 finite-difference gradient checks of every nn layer, both heads, the
//! GAT in both forms with masked neighbours, and the whole actor-critic PPO loss.
//! None of these has an intended stop-gradient (the PPO loss's held inputs —
//! old log-prob, advantages, returns, actions, received messages — enter as
//! constants), so every check is the *full* one (`check_full_gradients`:
//! detaches recomputed), which a stray `detach` on a differentiable path fails.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::algo::ppo::{ppo_loss_tape, PpoBuffer, PpoConfig, SampleRef};
use uavmec::nn::dist::{gaussian_entropy_tape, gaussian_log_prob_tape, MaskedCategoricalTape};
use uavmec::nn::init::normal_array;
use uavmec::nn::{
    Activation, ActorCritic, ActorCriticConfig, Conv2d, GatForm, GatLayer, Linear, Mlp, ParamStore,
    PolicyInputs,
};
use uavmec::tensor::gradcheck::{check_full_gradients, op_counts, stop_gradients};
use uavmec::tensor::{Array, Tape, Var};

fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

/// `Σ out ⊙ R` with a fixed random `R`: a scalar that depends on every output.
fn weighted_sum(tape: &mut Tape<f64>, x: Var, seed: u64) -> Var {
    let shape = tape.shape(x).to_vec();
    let r = tape.constant(normal_array(&shape, 1.0, &mut rng(seed)));
    let p = tape.mul(x, r);
    tape.sum_all(p)
}

/// Store tensors first, then `extra` inputs; `vars[..store.len()]` index by ParamId.
fn inputs_of(store: &ParamStore<f64>, extra: Vec<Array<f64>>) -> Vec<Array<f64>> {
    let mut v: Vec<Array<f64>> = store.arrays().to_vec();
    v.extend(extra);
    v
}

/// Small-width network for full checks.
/// The `(row, column)` of every false cell of a `[rows, cols]` mask.
fn masked_cells(mask: &ArrayD<bool>) -> Vec<(usize, usize)> {
    let m2 = mask.view().into_dimensionality::<ndarray::Ix2>().unwrap();
    m2.indexed_iter()
        .filter(|&(_, &m)| !m)
        .map(|(ij, _)| ij)
        .collect()
}

fn tiny() -> ActorCriticConfig {
    ActorCriticConfig {
        grid: 6,
        map_channels: 2,
        conv1: 2,
        conv2: 3,
        cnn_out: 4,
        n_feat: 5,
        mlp: 4,
        gat_heads: 2,
        gat_width: 3,
        k_nb: 3,
        hidden: 5,
        n_move: 2,
        n_cat: 4,
    }
}

#[test]
fn linear_gradients() {
    let mut s = ParamStore::<f64>::new();
    let lin = Linear::new(&mut s, "l", 4, 3, 1.0, &mut rng(1));
    s.get_mut(lin.b)
        .assign(&normal_array(&[3], 0.5, &mut rng(2)));
    let x = normal_array(&[5, 4], 1.0, &mut rng(3));
    check_full_gradients(
        |t, v| {
            let y = lin.forward_tape(t, v, v[2]);
            weighted_sum(t, y, 4)
        },
        &inputs_of(&s, vec![x]),
    )
    .unwrap();
}

#[test]
fn conv2d_gradients() {
    let mut s = ParamStore::<f64>::new();
    let conv = Conv2d::new(&mut s, "c", 2, 3, 3, 2, 1, 1.0, &mut rng(1));
    s.get_mut(conv.b)
        .assign(&normal_array(&[3], 0.5, &mut rng(2)));
    let x = normal_array(&[2, 2, 5, 5], 1.0, &mut rng(3));
    check_full_gradients(
        |t, v| {
            let y = conv.forward_tape(t, v, v[2]);
            let y = t.relu(y);
            weighted_sum(t, y, 4)
        },
        &inputs_of(&s, vec![x]),
    )
    .unwrap();
}

#[test]
fn mlp_gradients_relu_and_tanh() {
    for act in [Activation::Relu, Activation::Tanh] {
        let mut s = ParamStore::<f64>::new();
        let mlp = Mlp::new(&mut s, "m", &[4, 6, 3], act, 2f64.sqrt(), &mut rng(1));
        assert_eq!((mlp.layers.len(), mlp.d_out()), (2, 3));
        let x = normal_array(&[3, 4], 1.0, &mut rng(3));
        let n = s.len();
        check_full_gradients(
            |t, v| {
                let y = mlp.forward_tape(t, v, v[n]);
                weighted_sum(t, y, 5)
            },
            &inputs_of(&s, vec![x]),
        )
        .unwrap();
    }
}

#[test]
fn map_cnn_and_feature_mlp_gradients() {
    let cfg = tiny();
    let (net, s) = ActorCritic::new::<f64>(cfg.clone(), 3);
    let maps = normal_array(&[2, 2, cfg.grid, cfg.grid], 1.0, &mut rng(4));
    let feats = normal_array(&[2, cfg.n_feat], 1.0, &mut rng(5));
    let n = s.len();
    // only the encoder's tensors are inputs; the rest stay constants
    check_full_gradients(
        |t, v| {
            let g = net.encode_tape(t, v, v[n], v[n + 1]);
            weighted_sum(t, g, 6)
        },
        &inputs_of(&s, vec![maps, feats]),
    )
    .unwrap();
}

fn gat_case(form: GatForm) {
    let mut s = ParamStore::<f64>::new();
    let gat = GatLayer::new(&mut s, "gat", 5, 3, 4, &mut rng(7));
    s.get_mut(gat.a)
        .assign(&normal_array(&[3, 4], 1.0, &mut rng(8))); // sharper attention
    let (b, k, d) = (3, 4, 5);
    let x_self = normal_array(&[b, d], 1.0, &mut rng(9));
    let x_nb = normal_array(&[b, k, d], 1.0, &mut rng(10));
    let mask = ArrayD::from_shape_vec(
        IxDyn(&[b, k]),
        vec![
            true, false, true, false, false, false, false, false, true, true, true, true,
        ],
    )
    .unwrap();
    let loss = |t: &mut Tape<f64>, v: &[Var]| {
        let y = gat.forward_tape(t, v, v[2], v[3], &mask, form);
        weighted_sum(t, y, 11)
    };
    let inputs = inputs_of(&s, vec![x_self, x_nb]);
    check_full_gradients(loss, &inputs).unwrap();
    // a masked neighbour's input gets gradient exactly 0, present ones do not
    let mut t = Tape::new();
    let v: Vec<Var> = inputs.iter().map(|a| t.leaf(a.clone())).collect();
    let l = loss(&mut t, &v);
    let g = t.backward(l);
    let gnb = g.get(v[3]).expect("x_nb reached");
    for bi in 0..b {
        for ki in 0..k {
            let row_abs: f64 = (0..d).map(|di| gnb[[bi, ki, di]].abs()).sum();
            if mask[[bi, ki]] {
                assert!(
                    row_abs > 0.0,
                    "present neighbour ({bi},{ki}) has zero gradient"
                );
            } else {
                assert_eq!(row_abs, 0.0, "masked neighbour ({bi},{ki}) got gradient");
            }
        }
    }
}

#[test]
fn gat_direct_gradients_with_masked_neighbours() {
    gat_case(GatForm::Direct);
}

#[test]
fn gat_factored_gradients_with_masked_neighbours() {
    gat_case(GatForm::Factored);
}

#[test]
fn gaussian_head_gradients() {
    let mu = normal_array(&[4, 2], 1.0, &mut rng(1));
    let log_std = normal_array(&[2], 0.3, &mut rng(2));
    let act = normal_array(&[4, 2], 1.0, &mut rng(3));
    check_full_gradients(
        |t, v| {
            let a = t.constant(act.clone());
            let lp = gaussian_log_prob_tape(t, v[0], v[1], a);
            let lp = weighted_sum(t, lp, 4);
            let h = gaussian_entropy_tape(t, v[1]);
            let h = t.mul_scalar(h, 0.7);
            t.add(lp, h)
        },
        &[mu, log_std],
    )
    .unwrap();
}

#[test]
fn masked_categorical_gradients_and_masked_choice_has_zero_probability() {
    let logits = normal_array(&[3, 5], 1.0, &mut rng(1));
    let mask = ArrayD::from_shape_vec(
        IxDyn(&[3, 5]),
        vec![
            true, false, true, true, false, true, true, true, true, true, true, false, false,
            false, false,
        ],
    )
    .unwrap();
    let choice = [3usize, 4, 0];
    check_full_gradients(
        |t, v| {
            let c = MaskedCategoricalTape::new(t, v[0], &mask);
            let lp = c.log_prob(t, &choice);
            let lp = weighted_sum(t, lp, 2);
            let h = c.entropy(t);
            let h = weighted_sum(t, h, 3);
            t.add(lp, h)
        },
        std::slice::from_ref(&logits),
    )
    .unwrap();
    let mut t = Tape::new();
    let l = t.leaf(logits.clone());
    let c = MaskedCategoricalTape::new(&mut t, l, &mask);
    let p = t.exp(c.log_probs);
    let h = c.entropy(&mut t);
    let pv = t.value(p).clone();
    for (i, j) in masked_cells(&mask) {
        assert_eq!(pv[[i, j]], 0.0, "masked choice ({i},{j}) has probability");
    }
    for i in 0..3 {
        let row: f64 = (0..5).map(|j| pv[[i, j]]).sum();
        assert!((row - 1.0).abs() < 1e-12);
    }
    // row 2 has one allowed choice: entropy exactly 0
    assert_eq!(t.value(h)[[2]], 0.0);
    let hs = weighted_sum(&mut t, h, 1);
    let g = t.backward(hs);
    let gl = g.get(l).unwrap();
    for (i, j) in masked_cells(&mask) {
        assert_eq!(gl[[i, j]], 0.0, "masked logit ({i},{j}) got gradient");
    }
}

/// A synthetic buffer for `cfg` with logp_old near the current policy's.
fn tiny_buffer(cfg: &ActorCriticConfig, n: usize, seed: u64) -> PpoBuffer<f64> {
    let mut r = rng(seed);
    let mut buf = PpoBuffer::new(cfg);
    for _ in 0..n {
        let map: Vec<f64> = (0..cfg.map_len())
            .map(|_| if r.random::<f64>() < 0.3 { 1.0 } else { 0.0 })
            .collect();
        let feats: Vec<f64> = (0..cfg.n_feat)
            .map(|_| r.random::<f64>() * 2.0 - 1.0)
            .collect();
        let mut cat: Vec<bool> = (0..cfg.n_cat).map(|_| r.random::<f64>() < 0.6).collect();
        cat[0] = true;
        let msg1: Vec<f64> = (0..cfg.k_nb * cfg.d_g())
            .map(|_| r.random::<f64>())
            .collect();
        let msg2: Vec<f64> = (0..cfg.k_nb * cfg.gat_width)
            .map(|_| r.random::<f64>() - 0.3)
            .collect();
        let nbm: Vec<bool> = (0..cfg.k_nb).map(|_| r.random::<f64>() < 0.6).collect();
        let mv: Vec<f64> = (0..cfg.n_move).map(|_| r.random::<f64>() - 0.5).collect();
        let allowed: Vec<usize> = (0..cfg.n_cat).filter(|&c| cat[c]).collect();
        let a_cat = allowed[r.random_range(0..allowed.len())];
        buf.push(&SampleRef {
            map: &map,
            feats: &feats,
            cat_mask: &cat,
            msg1: &msg1,
            msg2: &msg2,
            nb_mask: &nbm,
            a_move: &mv,
            a_cat,
            // near the initial policy's log-prob, so some ratios clip and some do not
            logp_old: -1.84 * cfg.n_move as f64 - (allowed.len() as f64).ln()
                + 0.3 * (r.random::<f64>() - 0.5),
            adv: r.random::<f64>() * 2.0 - 1.0,
            ret: r.random::<f64>(),
        });
    }
    buf
}

/// The tiny actor-critic from init seed `seed`, every parameter moved by N(0, 0.2²)
/// noise (rng `seed + 1`): non-zero biases and log-std, so every path is exercised.
fn perturbed_tiny(seed: u64) -> (ActorCritic, ParamStore<f64>) {
    let (net, mut s) = ActorCritic::new::<f64>(tiny(), seed);
    let mut r = rng(seed + 1);
    for a in s.arrays_mut() {
        let noise = normal_array(a.shape(), 0.2, &mut r);
        *a += &noise;
    }
    (net, s)
}

/// [`perturbed_tiny`] from `seed`, a 6-sample buffer from `seed + 2`, all its indices.
fn tiny_case(seed: u64) -> (ActorCritic, ParamStore<f64>, PpoBuffer<f64>, Vec<usize>) {
    let (net, s) = perturbed_tiny(seed);
    (net, s, tiny_buffer(&tiny(), 6, seed + 2), (0..6).collect())
}

#[test]
fn whole_actor_critic_ppo_loss_gradients_all_parameters_tiny() {
    for form in [GatForm::Factored, GatForm::Direct] {
        let cfg = tiny();
        let (net, s) = perturbed_tiny(11);
        let buf = tiny_buffer(&cfg, 6, 13);
        let idx: Vec<usize> = (0..6).collect();
        // SPEC's one entropy coefficient, and a separate one on the move Gaussian
        for ent_coef_move in [None, Some(0.0), Some(0.05)] {
            let ppo = PpoConfig {
                factored_gat: form == GatForm::Factored,
                ent_coef_move,
                ..PpoConfig::default()
            };
            check_full_gradients(
                |t, v| ppo_loss_tape(t, &net, v, buf.minibatch(&idx, true), &ppo).0,
                s.arrays(),
            )
            .unwrap_or_else(|e| panic!("{form:?}, ent_coef_move {ent_coef_move:?}: {e}"));
        }
    }
}

/// `ent_coef_move` = c_m moves only the move Gaussian's entropy term: the loss by
/// (c_e − c_m)·H_move, `∂L/∂log_std_d` by exactly c_e − c_m (∂H_move/∂σ_d = 1), and no
/// other parameter's gradient.
#[test]
fn move_entropy_coefficient_shifts_only_the_log_std_gradient() {
    let (net, s, buf, idx) = tiny_case(31);
    let loss_and_grads = |ent_coef_move: Option<f64>| {
        let ppo = PpoConfig {
            ent_coef_move,
            ..PpoConfig::default()
        };
        let mut t = Tape::new();
        let v = s.to_tape(&mut t);
        let loss = ppo_loss_tape(&mut t, &net, &v, buf.minibatch(&idx, true), &ppo).0;
        let g = t.backward(loss);
        let grads: Vec<Array<f64>> = v.iter().map(|&x| g.get(x).unwrap().clone()).collect();
        (t.scalar(loss), grads)
    };
    let c_e = PpoConfig::default().ent_coef;
    let c_m = 0.0;
    let (l_spec, g_spec) = loss_and_grads(None);
    let (l_move, g_move) = loss_and_grads(Some(c_m));
    let ls = s.id("actor.log_std").unwrap();
    let h_move: f64 = s
        .get(ls)
        .iter()
        .map(|&x| 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + x)
        .sum();
    assert!(
        ((l_move - l_spec) - (c_e - c_m) * h_move).abs() < 1e-12,
        "loss moved by {}, expected {}",
        l_move - l_spec,
        (c_e - c_m) * h_move
    );
    for (i, (a, b)) in g_spec.iter().zip(&g_move).enumerate() {
        if i == ls {
            for (x, y) in a.iter().zip(b.iter()) {
                assert!(
                    ((y - x) - (c_e - c_m)).abs() < 1e-12,
                    "log_std grad {x} -> {y}"
                );
            }
        } else {
            let d = (a - b).iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(d < 1e-12, "{} gradient moved by {d}", s.name(i));
        }
    }
}

#[test]
fn full_size_ppo_loss_gradients_on_a_sample_of_parameters() {
    let cfg = ActorCriticConfig::default();
    let (net, mut s) = ActorCritic::new::<f64>(cfg.clone(), 21);
    let mut r = rng(22);
    for a in s.arrays_mut() {
        let noise = normal_array(a.shape(), 0.01, &mut r);
        *a += &noise;
    }
    let buf = tiny_buffer(&cfg, 3, 23);
    let idx = [0usize, 1, 2];
    let checked = [
        "enc.conv1.b",
        "feat.fc2.b",
        "gat1.a",
        "gat2.a",
        "actor.logits.b",
        "actor.log_std",
        "critic.v.b",
    ];
    let ids: Vec<usize> = checked.iter().map(|n| s.id(n).unwrap()).collect();
    let inputs: Vec<Array<f64>> = ids.iter().map(|&i| s.get(i).clone()).collect();
    let ppo = PpoConfig::default();
    check_full_gradients(
        |t, leaves| {
            let vars: Vec<Var> = (0..s.len())
                .map(|i| match ids.iter().position(|&j| j == i) {
                    Some(p) => leaves[p],
                    None => t.constant(s.get(i).clone()),
                })
                .collect();
            ppo_loss_tape(t, &net, &vars, buf.minibatch(&idx, true), &ppo).0
        },
        &inputs,
    )
    .unwrap();
}

#[test]
fn received_messages_are_constants_on_the_tape() {
    let cfg = tiny();
    let (net, s) = ActorCritic::new::<f64>(cfg.clone(), 5);
    let buf = tiny_buffer(&cfg, 4, 6);
    let mb = buf.minibatch(&[0, 1, 2, 3], true);
    let mut t = Tape::new();
    let vars = s.to_tape(&mut t);
    let inputs: PolicyInputs<f64> = mb.inputs.clone();
    let out = net.forward_tape(&mut t, &vars, inputs, GatForm::Factored);
    let l = weighted_sum(&mut t, out.value, 1);
    let g = t.backward(l);
    // every parameter leaf on the value path gets a gradient; nothing else is a leaf
    assert!(g.get(vars[net.gat1.w]).is_some());
    assert!(g.get(vars[net.value.w]).is_some());
    assert!(
        g.get(vars[net.mu.w]).is_none(),
        "the critic loss does not reach the actor head"
    );
}

/// The PPO loss's stop-gradients are exactly the intended ones: the tape has no
/// `detach` at all, every parameter's gradient is the full derivative (the
/// whole-loss checks above), and the held inputs — old log-prob, advantages,
/// returns and both received messages — are constants the loss does depend on
/// (changing each moves the loss) while no gradient is asked of them.
#[test]
fn ppo_loss_stop_gradients_are_exactly_the_held_inputs() {
    let (net, s, buf, idx) = tiny_case(41);
    let ppo = PpoConfig::default();
    let loss_of = |mb| {
        let mut t = Tape::new();
        let v = s.to_tape(&mut t);
        let (l, _) = ppo_loss_tape(&mut t, &net, &v, mb, &ppo);
        assert!(stop_gradients(&t).is_empty(), "{:?}", stop_gradients(&t));
        let counts = op_counts(&t);
        assert_eq!(
            counts["leaf"],
            s.len(),
            "the parameters are the only leaves"
        );
        assert!(!counts.contains_key("detach"));
        t.scalar(l)
    };
    let base = loss_of(buf.minibatch(&idx, true));
    type Edit = fn(&mut uavmec::algo::ppo::Minibatch<f64>);
    let held: [(&str, Edit); 5] = [
        ("logp_old", |mb| mb.logp_old.mapv_inplace(|x| x + 0.05)),
        ("adv", |mb| mb.adv.mapv_inplace(|x| x + 0.05)),
        ("ret", |mb| mb.ret.mapv_inplace(|x| x + 0.05)),
        ("msg1", |mb| mb.inputs.msg1.mapv_inplace(|x| x + 0.05)),
        ("msg2", |mb| mb.inputs.msg2.mapv_inplace(|x| x + 0.05)),
    ];
    for (name, edit) in held {
        let mut mb = buf.minibatch(&idx, true);
        edit(&mut mb);
        let l = loss_of(mb);
        assert!((l - base).abs() > 1e-9, "{name} does not reach the loss");
    }
}
