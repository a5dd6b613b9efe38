//! Forward equalities: GAT direct == factored, tape path == inference path,
//! masked neighbours get attention 0, sampling never picks a masked choice.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::experiments::bench::{synthetic_buffer, synthetic_slots, SwarmRollout};
use uavmec::nn::init::normal_array;
use uavmec::nn::{dist, ActorCritic, ActorCriticConfig, GatForm, GatLayer, ParamStore};
use uavmec::tensor::{Scalar, Tape};

fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

#[test]
fn gat_direct_equals_factored_on_tape_and_in_inference() {
    let mut s = ParamStore::<f64>::new();
    let gat = GatLayer::new(&mut s, "gat", 128, 4, 64, &mut rng(1));
    let (b, k, d) = (5, 4, 128);
    let xs = normal_array::<f64>(&[b, d], 1.0, &mut rng(2)).mapv(|x| x.max(0.0));
    let xn = normal_array::<f64>(&[b, k, d], 1.0, &mut rng(3)).mapv(|x| x.max(0.0));
    let mut r = rng(4);
    let mask = ArrayD::from_shape_fn(IxDyn(&[b, k]), |ix| ix[0] == 0 || r.random::<f64>() < 0.6);
    let mut outs = Vec::new();
    for form in [GatForm::Direct, GatForm::Factored] {
        let mut t = Tape::new();
        let v = s.to_tape(&mut t);
        let a = t.constant(xs.clone());
        let n = t.constant(xn.clone());
        let y = gat.forward_tape(&mut t, &v, a, n, &mask, form);
        outs.push(t.value(y).clone());
    }
    let diff = (&outs[0] - &outs[1])
        .mapv(f64::abs)
        .fold(0.0f64, |m, &x| m.max(x));
    assert!(diff < 1e-12, "tape direct vs factored: {diff}");
    // inference, both forms, per sample
    let pre = gat.precompute(&s);
    let mut sc = gat.scratch(k);
    for bi in 0..b {
        let xsv: Vec<f64> = xs
            .index_axis(ndarray::Axis(0), bi)
            .iter()
            .copied()
            .collect();
        let xnv: Vec<f64> = xn
            .index_axis(ndarray::Axis(0), bi)
            .iter()
            .copied()
            .collect();
        let m: Vec<bool> = (0..k).map(|j| mask[[bi, j]]).collect();
        for (form, p) in [(GatForm::Direct, None), (GatForm::Factored, Some(&pre))] {
            let mut out = vec![0.0; 64];
            gat.infer(&s, p, form, &xsv, &xnv, &m, &mut sc, &mut out);
            for c in 0..64 {
                assert!(
                    (out[c] - outs[0][[bi, c]]).abs() < 1e-12,
                    "{form:?} sample {bi} ch {c}"
                );
            }
            // attention of masked neighbours is exactly 0, the rest sums to 1 per head
            for h in 0..4 {
                let mut tot = sc.alpha[h];
                for j in 0..k {
                    let aj = sc.alpha[(1 + j) * 4 + h];
                    if !m[j] {
                        assert_eq!(aj, 0.0);
                    }
                    tot += aj;
                }
                assert!((tot - 1.0).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn gat_inference_softmax_is_stable_at_scores_past_exp_overflow() {
    // Inputs × 10⁴ give attention scores of ±10⁴–10⁵, far past exp's overflow
    // (≈ 709 in f64): the max subtracted before exp (eq. 7's softmax written
    // stably) keeps both forms finite and equal to the tape's forward.
    let mut s = ParamStore::<f64>::new();
    let gat = GatLayer::new(&mut s, "gat", 16, 2, 8, &mut rng(5));
    let k = 3;
    let xs: Vec<f64> = (0..16)
        .map(|i| 1e4 * ((i as f64) * 0.7).sin().max(0.0))
        .collect();
    let xn: Vec<f64> = (0..k * 16)
        .map(|i| 1e4 * ((i as f64) * 1.3).cos().max(0.0))
        .collect();
    let mask = [true, true, false];
    let mut t = Tape::new();
    let v = s.to_tape(&mut t);
    let a = t.constant(ArrayD::from_shape_vec(IxDyn(&[1, 16]), xs.clone()).unwrap());
    let n = t.constant(ArrayD::from_shape_vec(IxDyn(&[1, k, 16]), xn.clone()).unwrap());
    let m = ArrayD::from_shape_vec(IxDyn(&[1, k]), mask.to_vec()).unwrap();
    let y = gat.forward_tape(&mut t, &v, a, n, &m, GatForm::Direct);
    let want = t.value(y).clone();
    assert!(want.iter().all(|x| x.is_finite()), "tape: {want:?}");
    let pre = gat.precompute(&s);
    let mut sc = gat.scratch(k);
    for (form, p) in [(GatForm::Direct, None), (GatForm::Factored, Some(&pre))] {
        let mut out = vec![0.0; 8];
        gat.infer(&s, p, form, &xs, &xn, &mask, &mut sc, &mut out);
        for c in 0..8 {
            let tol = 1e-9 * want[[0, c]].abs().max(1.0);
            assert!(
                (out[c] - want[[0, c]]).abs() <= tol,
                "{form:?} ch {c}: {} vs {}",
                out[c],
                want[[0, c]]
            );
        }
    }
}

#[test]
fn masked_neighbour_input_does_not_change_the_output() {
    let mut s = ParamStore::<f64>::new();
    let gat = GatLayer::new(&mut s, "gat", 8, 2, 3, &mut rng(1));
    let xs = vec![0.3; 8];
    let mut xn: Vec<f64> = (0..16).map(|i| (i as f64).sin()).collect();
    let mask = [true, false];
    let mut sc = gat.scratch(2);
    let (mut o1, mut o2) = (vec![0.0; 3], vec![0.0; 3]);
    gat.infer(&s, None, GatForm::Direct, &xs, &xn, &mask, &mut sc, &mut o1);
    for v in &mut xn[8..] {
        *v = 1e3;
    }
    gat.infer(&s, None, GatForm::Direct, &xs, &xn, &mask, &mut sc, &mut o2);
    assert_eq!(o1, o2);
}

fn tape_vs_infer<F: Scalar>(tol: f64) {
    let cfg = ActorCriticConfig::default();
    let (net, store) = ActorCritic::new::<f32>(cfg.clone(), 3);
    let buf32 = synthetic_buffer(&net, &store, 6, &mut rng(4));
    let store: ParamStore<F> = store.cast();
    let pre = net.precompute(&store);
    let idx: Vec<usize> = (0..6).collect();
    let mb = buf32.minibatch(&idx, false);
    let cast = |a: &ndarray::ArrayD<f32>| a.mapv(|x| F::from_f64(x as f64));
    let inputs = uavmec::nn::PolicyInputs {
        maps: cast(&mb.inputs.maps),
        feats: cast(&mb.inputs.feats),
        msg1: cast(&mb.inputs.msg1),
        msg2: cast(&mb.inputs.msg2),
        nb_mask: mb.inputs.nb_mask.clone(),
    };
    for form in [GatForm::Factored, GatForm::Direct] {
        let mut t = Tape::new();
        let vars = store.to_tape(&mut t);
        let out = net.forward_tape(&mut t, &vars, inputs.clone(), form);
        let mut ws = net.workspace::<F>();
        for bi in 0..6 {
            let row = |a: &ndarray::ArrayD<F>| -> Vec<F> {
                a.index_axis(ndarray::Axis(0), bi).iter().copied().collect()
            };
            let (map, feats, m1, m2) = (
                row(&inputs.maps),
                row(&inputs.feats),
                row(&inputs.msg1),
                row(&inputs.msg2),
            );
            let mask: Vec<bool> = (0..cfg.k_nb).map(|j| inputs.nb_mask[[bi, j]]).collect();
            let (mut g, mut h1, mut h2) = (
                vec![F::zero(); 128],
                vec![F::zero(); 64],
                vec![F::zero(); 64],
            );
            let p = if form == GatForm::Factored {
                Some(&pre)
            } else {
                None
            };
            net.encode_infer(&store, &mut ws, &map, &feats, &mut g);
            net.gat_infer(1, &store, p, &mut ws, &g, &m1, &mask, &mut h1);
            net.gat_infer(2, &store, p, &mut ws, &h1, &m2, &mask, &mut h2);
            let (mut mu, mut lg) = (vec![F::zero(); 2], vec![F::zero(); 9]);
            let v = net.heads_infer(&store, &mut ws, &g, &h2, &mut mu, &mut lg);
            let close = |a: F, b: F, what: &str| {
                let (a, b) = (a.to_f64(), b.to_f64());
                assert!(
                    (a - b).abs() <= tol * (1.0 + b.abs()),
                    "{form:?} {what} sample {bi}: {a} vs {b}"
                );
            };
            for c in 0..128 {
                close(g[c], t.value(out.g)[[bi, c]], "g");
            }
            for c in 0..192 {
                let zv = if c < 128 { g[c] } else { h2[c - 128] };
                close(zv, t.value(out.z)[[bi, c]], "z");
            }
            close(v, t.value(out.value)[[bi]], "value");
            for c in 0..2 {
                close(mu[c], t.value(out.mu)[[bi, c]], "mu");
            }
            for c in 0..9 {
                close(lg[c], t.value(out.logits)[[bi, c]], "logits");
            }
        }
    }
}

#[test]
fn tape_forward_equals_inference_forward_f64() {
    tape_vs_infer::<f64>(1e-12);
}

#[test]
fn tape_forward_equals_inference_forward_f32() {
    tape_vs_infer::<f32>(2e-5);
}

#[test]
fn act_infer_never_samples_a_masked_choice_and_reports_its_logp() {
    let cfg = ActorCriticConfig::default();
    let (net, store) = ActorCritic::new::<f64>(cfg.clone(), 8);
    // sharper logits so masked choices would be likely if the mask were ignored
    let mut store = store;
    store
        .get_mut(net.logits.b)
        .assign(&ndarray::arr1(&[0.0, 5.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).into_dyn());
    let mut ws = net.workspace::<f64>();
    let g = vec![0.1; 128];
    let h2 = vec![0.2; 64];
    let mask = [true, false, false, true, false, true, false, false, false];
    let mut r = rng(9);
    let mut mv = [0.0; 2];
    let mut counts = [0usize; 9];
    for _ in 0..2000 {
        let out = net.act_infer(&store, &mut ws, &g, &h2, &mask, &mut r, &mut mv);
        counts[out.choice] += 1;
        let want = dist::gaussian_log_prob(&mv, ws.last_mu(), store.slice(net.log_std))
            + ws.last_log_probs()[out.choice];
        assert!((out.logp - want).abs() < 1e-12);
        assert_eq!(ws.last_log_probs()[1], f64::NEG_INFINITY);
        // the kept choices' log-probs are the raw logits' masked log-softmax
        let lg = ws.last_logits();
        assert_eq!(lg.len(), 9);
        let lse = (0..9)
            .filter(|&c| mask[c])
            .map(|c| lg[c].exp())
            .sum::<f64>()
            .ln();
        for c in (0..9).filter(|&c| mask[c]) {
            assert!((ws.last_log_probs()[c] - (lg[c] - lse)).abs() < 1e-12);
        }
    }
    for (c, &n) in counts.iter().enumerate() {
        assert_eq!(n > 0, mask[c], "choice {c} drawn {n} times");
    }
}

#[test]
fn swarm_rollout_is_deterministic_and_respects_masks() {
    let cfg = ActorCriticConfig::default();
    let slots = synthetic_slots(&cfg, 10, 3, &mut rng(1));
    let mut a = SwarmRollout::new(cfg.clone(), 10, 5);
    let mut b = SwarmRollout::new(cfg.clone(), 10, 5);
    for s in &slots {
        a.step(s);
        b.step(s);
        assert_eq!(a.logps, b.logps);
        assert_eq!(a.moves, b.moves);
        for i in 0..10 {
            assert!(s.cat_mask[i * 9 + a.choices[i]]);
            assert!(a.logps[i].is_finite() && a.values[i].is_finite());
        }
    }
    assert!(a.h1.iter().any(|&x| x != 0.0));
}
