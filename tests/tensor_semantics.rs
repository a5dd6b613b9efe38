//! Exact autodiff semantics: masks, detach, fan-out, broadcasting, grads API.

mod common;

use common::{rng, uniform, weights};
use ndarray::{array, ArrayD, IxDyn};
use uavmec::tensor::{Tape, MASKED_LOG_PROB};

fn mask_2x4() -> ArrayD<bool> {
    // Row 0 keeps entries 0 and 2; row 1 is fully masked.
    array![[true, false, true, false], [false, false, false, false]].into_dyn()
}

#[test]
fn masked_softmax_weight_and_gradient_are_exactly_zero() {
    let mut t = Tape::<f64>::new();
    let x = t.leaf(array![[0.3, 5.0, -1.2, 2.0], [1.0, 2.0, 3.0, 4.0]].into_dyn());
    let m = mask_2x4();
    let p = t.softmax(x, 1, Some(&m));
    let pv = t.value(p).clone();
    for (k, &v) in m.iter().zip(pv.iter()) {
        if !k {
            assert_eq!(v, 0.0, "masked softmax weight must be exactly 0");
        }
        assert!(v.is_finite());
    }
    assert!((pv[[0, 0]] + pv[[0, 2]] - 1.0).abs() < 1e-12);
    // Upstream gradient is non-zero on the masked entries too.
    let r = t.constant(weights(&[2, 4]));
    let y = t.mul(p, r);
    let l = t.sum_all(y);
    let g = t.backward(l);
    let gx = g.get(x).expect("x gets a gradient");
    for (k, &v) in m.iter().zip(gx.iter()) {
        assert!(v.is_finite());
        if !k {
            assert_eq!(v, 0.0, "masked entry must get exactly zero gradient");
        }
    }
    assert!(gx[[0, 0]] != 0.0);
}

#[test]
fn masked_log_softmax_is_finite_with_zero_gradient() {
    let mut t = Tape::<f32>::new();
    let x = t.leaf(array![[0.3f32, 5.0, -1.2, 2.0], [1.0, 2.0, 3.0, 4.0]].into_dyn());
    let m = mask_2x4();
    let lp = t.log_softmax(x, 1, Some(&m));
    let v = t.value(lp).clone();
    assert!(v.iter().all(|x| x.is_finite()));
    assert_eq!(v[[0, 1]], MASKED_LOG_PROB as f32);
    assert_eq!(
        v[[1, 3]],
        MASKED_LOG_PROB as f32,
        "fully masked row: MASKED_LOG_PROB, not NaN"
    );
    let ln_z = (0.3f32.exp() + (-1.2f32).exp()).ln();
    assert!((v[[0, 0]] - (0.3 - ln_z)).abs() < 1e-6);
    let r = t.constant(weights(&[2, 4]).mapv(|w| w as f32));
    let y = t.mul(lp, r);
    let l = t.sum_all(y);
    let g = t.backward(l);
    let gx = g.get(x).unwrap();
    for (k, &v) in m.iter().zip(gx.iter()) {
        assert!(v.is_finite());
        if !k {
            assert_eq!(v, 0.0);
        }
    }
    // Kept entries of row 0: dx = g − softmax·Σ_kept g.
    let (r0, r2) = (
        weights(&[2, 4])[[0, 0]] as f32,
        weights(&[2, 4])[[0, 2]] as f32,
    );
    let p0 = (0.3 - ln_z).exp();
    assert!((gx[[0, 0]] - (r0 - p0 * (r0 + r2))).abs() < 1e-5);
}

#[test]
fn fully_masked_softmax_row_is_zero_and_finite() {
    let mut t = Tape::<f64>::new();
    let x = t.leaf(array![[1.0, 2.0], [3.0, 4.0]].into_dyn());
    let m = array![[false, false], [true, true]].into_dyn();
    let p = t.softmax(x, 1, Some(&m));
    let pv = t.value(p);
    assert!(pv.index_axis(ndarray::Axis(0), 0).iter().all(|&v| v == 0.0));
    assert!((pv[[1, 0]] + pv[[1, 1]] - 1.0).abs() < 1e-12);
    let l = t.sum_all(p);
    let g = t.backward(l);
    assert!(g.get(x).unwrap().iter().all(|v| v.is_finite()));
}

#[test]
fn detach_blocks_the_gradient() {
    let mut t = Tape::<f64>::new();
    let x = t.leaf(array![1.0, -2.0, 3.0].into_dyn());
    let d = t.detach(x);
    assert_eq!(t.value(d), t.value(x));
    let y = t.mul_scalar(d, 3.0);
    let l = t.sum_all(y);
    assert!(
        t.backward(l).get(x).is_none(),
        "no gradient through detach alone"
    );
    // x + sg(x): the gradient is 1, not 2.
    let s = t.add(x, d);
    let l = t.sum_all(s);
    assert_eq!(
        t.backward(l).get(x).unwrap(),
        &array![1.0, 1.0, 1.0].into_dyn()
    );
}

#[test]
fn fan_out_sums_gradients() {
    let mut t = Tape::<f64>::new();
    let xv = array![0.5, -1.5, 2.0].into_dyn();
    let x = t.leaf(xv.clone());
    let sq = t.mul(x, x);
    let l = t.sum_all(sq);
    assert_eq!(t.backward(l).get(x).unwrap(), &xv.mapv(|v| 2.0 * v));
    // Two branches: Σ tanh(x) + Σ 2x → 1 − tanh² + 2.
    let a = t.tanh(x);
    let b = t.mul_scalar(x, 2.0);
    let sa = t.sum_all(a);
    let sb = t.sum_all(b);
    let l = t.add(sa, sb);
    let g = t.backward(l);
    let want = xv.mapv(|v| 1.0 - v.tanh().powi(2) + 2.0);
    for (g, w) in g.get(x).unwrap().iter().zip(want.iter()) {
        assert!((g - w).abs() < 1e-14);
    }
}

#[test]
fn broadcast_backward_sums_over_broadcast_axes() {
    let mut r = rng(7);
    let mut t = Tape::<f64>::new();
    let a = t.leaf(uniform(&mut r, &[3, 1, 4], -1.0, 1.0));
    let b = t.leaf(uniform(&mut r, &[2, 1], -1.0, 1.0));
    let y = t.add(a, b);
    assert_eq!(t.shape(y), &[3, 2, 4]);
    let l = t.sum_all(y);
    let g = t.backward(l);
    assert_eq!(
        g.get(a).unwrap(),
        &ArrayD::from_elem(IxDyn(&[3, 1, 4]), 2.0)
    );
    assert_eq!(g.get(b).unwrap(), &ArrayD::from_elem(IxDyn(&[2, 1]), 12.0));
}

#[test]
fn constants_get_no_gradient_and_grads_take_moves() {
    let mut t = Tape::<f32>::new();
    let x = t.constant(array![[1.0f32, 2.0]].into_dyn());
    let w = t.leaf(array![[1.0f32], [3.0]].into_dyn());
    assert!(!t.requires_grad(x) && t.requires_grad(w));
    let y = t.matmul(x, w);
    assert_eq!(t.scalar(y), 7.0);
    let mut g = t.backward(y);
    assert!(g.get(x).is_none());
    assert_eq!(g.take(w).unwrap(), array![[1.0f32], [2.0]].into_dyn());
    assert!(g.get(w).is_none(), "take moves the gradient out");
}

#[test]
fn clear_and_truncate_keep_capacity() {
    let mut t = Tape::<f32>::new();
    let p = t.leaf(array![1.0f32, 2.0].into_dyn());
    for _ in 0..10 {
        let q = t.square(p);
        t.sum_all(q);
    }
    let cap = t.nodes_capacity();
    t.truncate(1);
    assert_eq!(t.len(), 1);
    let q = t.square(p);
    let l = t.sum_all(q);
    assert_eq!(
        t.backward(l).get(p).unwrap(),
        &array![2.0f32, 4.0].into_dyn()
    );
    t.clear();
    assert!(t.is_empty());
    assert_eq!(t.nodes_capacity(), cap);
}
