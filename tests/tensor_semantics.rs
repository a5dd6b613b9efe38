//! Exact autodiff semantics: masks, detach, fan-out, broadcasting, grads API.

mod common;

use common::{rng, uniform, weights};
use ndarray::{array, ArrayD, IxDyn};
use uavmec::tensor::{Tape, Var, MASKED_LOG_PROB};

/// A scalar formula of one and of two arguments (the forwards' references).
type F1 = fn(f64) -> f64;
type F2 = fn(f64, f64) -> f64;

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
    // A masked action has probability exactly 0: the kept ones still sum to 1.
    assert_eq!(v[[0, 1]].exp(), 0.0);
    assert!(((v[[0, 0]].exp() + v[[0, 2]].exp()) - 1.0).abs() < 1e-6);
    assert_eq!((MASKED_LOG_PROB).exp(), 0.0);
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
    assert!(
        t.requires_grad(x) && !t.requires_grad(d),
        "a detached value needs no gradient"
    );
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
    assert!(cap >= 21, "21 nodes recorded, capacity {cap}");
    t.truncate(1);
    assert_eq!(t.len(), 1);
    let q = t.square(p);
    let l = t.sum_all(q);
    assert_eq!(
        t.backward(l).get(p).unwrap(),
        &array![2.0f32, 4.0].into_dyn()
    );
    assert!(!t.is_empty());
    t.clear();
    assert!(t.is_empty());
    assert_eq!(t.nodes_capacity(), cap);
    assert!(Tape::<f32>::with_capacity(64).nodes_capacity() >= 64);
}

/// Same shape, and every entry within `atol + rtol·|want|`.
fn assert_close(name: &str, got: &ArrayD<f64>, want: &ArrayD<f64>, atol: f64, rtol: f64) {
    assert_eq!(got.shape(), want.shape(), "{name}: shape");
    for (g, w) in got.iter().zip(want.iter()) {
        assert!((g - w).abs() <= atol + rtol * w.abs(), "{name}: {g} vs {w}");
    }
}

/// Each elementwise and reduction forward against its formula in plain f64 (a gradient check
/// cannot see a forward that is wrong by a constant, e.g. `a + s` computed as `a − s`).
#[test]
fn forwards_match_their_formulas() {
    let mut r = rng(11);
    let x = uniform(&mut r, &[3, 4], -1.5, 1.5);
    let pos = uniform(&mut r, &[3, 4], 0.3, 2.0);
    let y = uniform(&mut r, &[4], 0.5, 1.5);
    let close = |name: &str, got: &ArrayD<f64>, want: &ArrayD<f64>| {
        assert_close(name, got, want, 1e-13, 1e-13)
    };
    type U = fn(&mut Tape<f64>, Var) -> Var;
    let unary: Vec<(&str, &ArrayD<f64>, U, F1)> = vec![
        ("neg", &x, |t, a| t.neg(a), |v| -v),
        ("add_scalar", &x, |t, a| t.add_scalar(a, 0.7), |v| v + 0.7),
        ("mul_scalar", &x, |t, a| t.mul_scalar(a, -1.9), |v| v * -1.9),
        ("exp", &x, |t, a| t.exp(a), f64::exp),
        ("log", &pos, |t, a| t.log(a), f64::ln),
        ("sqrt", &pos, |t, a| t.sqrt(a), f64::sqrt),
        ("square", &x, |t, a| t.square(a), |v| v * v),
        ("tanh", &x, |t, a| t.tanh(a), f64::tanh),
        (
            "sigmoid",
            &x,
            |t, a| t.sigmoid(a),
            |v| 1.0 / (1.0 + (-v).exp()),
        ),
        ("relu", &x, |t, a| t.relu(a), |v| v.max(0.0)),
        (
            "leaky_relu",
            &x,
            |t, a| t.leaky_relu(a, 0.2),
            |v| if v > 0.0 { v } else { 0.2 * v },
        ),
        (
            "elu",
            &x,
            |t, a| t.elu(a, 1.3),
            |v| if v > 0.0 { v } else { 1.3 * (v.exp() - 1.0) },
        ),
        (
            "clamp",
            &x,
            |t, a| t.clamp(a, -0.5, 0.8),
            |v| v.clamp(-0.5, 0.8),
        ),
    ];
    for (name, input, op, f) in unary {
        let mut t = Tape::<f64>::new();
        let a = t.leaf(input.clone());
        let out = op(&mut t, a);
        close(name, t.value(out), &input.mapv(f));
    }
    // The sigmoid takes the branch that cannot overflow on either side of 0.
    let mut t = Tape::<f64>::new();
    let big = t.leaf(array![-800.0, -30.0, 0.0, 30.0, 800.0].into_dyn());
    let s = t.sigmoid(big);
    let want = array![
        0.0,
        1.0 / (1.0 + 30f64.exp()),
        0.5,
        1.0 / (1.0 + (-30f64).exp()),
        1.0
    ];
    close("sigmoid far out", t.value(s), &want.into_dyn());
    // Binary ops, `[3, 4] ∘ [4]` broadcast over rows.
    type B = fn(&mut Tape<f64>, Var, Var) -> Var;
    let binary: Vec<(&str, B, F2)> = vec![
        ("add", |t, a, b| t.add(a, b), |p, q| p + q),
        ("sub", |t, a, b| t.sub(a, b), |p, q| p - q),
        ("mul", |t, a, b| t.mul(a, b), |p, q| p * q),
        ("div", |t, a, b| t.div(a, b), |p, q| p / q),
        ("minimum", |t, a, b| t.minimum(a, b), f64::min),
        ("maximum", |t, a, b| t.maximum(a, b), f64::max),
    ];
    for (name, op, f) in binary {
        let mut t = Tape::<f64>::new();
        let (a, b) = (t.leaf(x.clone()), t.leaf(y.clone()));
        let out = op(&mut t, a, b);
        let want = ArrayD::from_shape_fn(IxDyn(&[3, 4]), |i| f(x[[i[0], i[1]]], y[[i[1]]]));
        close(name, t.value(out), &want);
    }
    // Both sides broadcast along the innermost axis: `[3, 1] + [1]`.
    let mut t = Tape::<f64>::new();
    let (a, b) = (
        t.leaf(array![[1.0], [2.0], [3.0]].into_dyn()),
        t.leaf(array![0.5].into_dyn()),
    );
    let sum = t.add(a, b);
    close(
        "add [3,1]+[1]",
        t.value(sum),
        &array![[1.5], [2.5], [3.5]].into_dyn(),
    );
    // Reductions.
    let mut t = Tape::<f64>::new();
    let a = t.leaf(x.clone());
    let rows = t.sum_axis(a, 1, false);
    let cols = t.mean_axis(a, 0, true);
    let all = t.sum_all(a);
    let mean = t.mean_all(a);
    let row_sum = |i: usize| (0..4).map(|j| x[[i, j]]).sum::<f64>();
    close(
        "sum_axis",
        t.value(rows),
        &ArrayD::from_shape_fn(IxDyn(&[3]), |i| row_sum(i[0])),
    );
    let col_mean = |j: usize| (0..3).map(|i| x[[i, j]]).sum::<f64>() / 3.0;
    close(
        "mean_axis",
        t.value(cols),
        &ArrayD::from_shape_fn(IxDyn(&[1, 4]), |i| col_mean(i[1])),
    );
    let total: f64 = (0..3).map(row_sum).sum();
    assert!((t.scalar(all) - total).abs() < 1e-13, "sum_all");
    assert!((t.scalar(mean) - total / 12.0).abs() < 1e-13, "mean_all");
}

/// The message of the panic `f` raises (`None` if it returns).
fn panic_message(f: impl FnOnce()) -> Option<String> {
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(prev);
    r.err().map(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

/// A gather index that does not fit its input is refused by the shape check, by name,
/// before any indexing: wrong rank, an axis past the last, a mismatch off the gather axis.
#[test]
fn gather_refuses_an_index_of_the_wrong_shape() {
    let x = ArrayD::from_shape_fn(IxDyn(&[2, 3]), |i| (i[0] * 3 + i[1]) as f64);
    let cases: [(&[usize], usize); 3] = [(&[2], 1), (&[2, 3], 2), (&[2, 4], 0)];
    for (shape, axis) in cases {
        let idx = ArrayD::<usize>::zeros(IxDyn(shape));
        let msg = panic_message(|| {
            let mut t = Tape::<f64>::new();
            let a = t.leaf(x.clone());
            t.gather(a, axis, &idx);
        });
        let msg = msg.unwrap_or_else(|| panic!("index {shape:?} on axis {axis} was accepted"));
        assert!(
            msg.contains("does not fit"),
            "index {shape:?} on axis {axis}: {msg}"
        );
    }
    // A fitting index (rows picked per column) passes the check and gathers.
    let mut t = Tape::<f64>::new();
    let a = t.leaf(x.clone());
    let idx = array![[1usize, 0, 1]].into_dyn();
    let g = t.gather(a, 0, &idx);
    assert_eq!(t.value(g), &array![[3.0, 1.0, 5.0]].into_dyn());
}

/// `gemm` with an empty inner dimension: `C ← β·C`, and with β = 0 `C` is overwritten, not read.
#[test]
fn gemm_with_no_inner_terms_scales_or_clears_c() {
    use uavmec::tensor::kernels::gemm;
    let (a, b) = (
        ndarray::Array2::<f64>::zeros((2, 0)),
        ndarray::Array2::<f64>::zeros((0, 3)),
    );
    let mut c = array![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
    gemm(1.0, a.view(), b.view(), 2.5, c.view_mut());
    assert_eq!(c, array![[2.5, 5.0, 7.5], [10.0, 12.5, 15.0]]);
    c.fill(f64::NAN);
    gemm(1.0, a.view(), b.view(), 0.0, c.view_mut());
    assert_eq!(c, ndarray::Array2::<f64>::zeros((2, 3)));
}

/// matmul, bmm and the fused linear (each activation, with and without bias) against loops.
#[test]
fn products_match_their_loops() {
    use uavmec::tensor::Act;
    let mut r = rng(12);
    let (n, k, m, bs) = (3, 4, 5, 2);
    let x = uniform(&mut r, &[n, k], -1.0, 1.0);
    let w = uniform(&mut r, &[k, m], -1.0, 1.0);
    let bias = uniform(&mut r, &[m], -1.0, 1.0);
    let xb = uniform(&mut r, &[bs, n, k], -1.0, 1.0);
    let wb = uniform(&mut r, &[bs, k, m], -1.0, 1.0);
    let dot = |i: usize, j: usize| (0..k).map(|l| x[[i, l]] * w[[l, j]]).sum::<f64>();
    let close = |name: &str, got: &ArrayD<f64>, want: &ArrayD<f64>| {
        assert_close(name, got, want, 1e-13, 0.0)
    };
    let mut t = Tape::<f64>::new();
    let (xv, wv, bv) = (t.leaf(x.clone()), t.leaf(w.clone()), t.leaf(bias.clone()));
    let p = t.matmul(xv, wv);
    close(
        "matmul",
        t.value(p),
        &ArrayD::from_shape_fn(IxDyn(&[n, m]), |i| dot(i[0], i[1])),
    );
    let acts: [(Act, F1); 3] = [
        (Act::Identity, |v| v),
        (Act::Relu, |v| v.max(0.0)),
        (Act::Tanh, f64::tanh),
    ];
    for (act, f) in acts {
        for with_bias in [false, true] {
            let y = t.linear(xv, wv, with_bias.then_some(bv), act);
            let want = ArrayD::from_shape_fn(IxDyn(&[n, m]), |i| {
                f(dot(i[0], i[1]) + if with_bias { bias[[i[1]]] } else { 0.0 })
            });
            close(
                &format!("linear {act:?} bias {with_bias}"),
                t.value(y),
                &want,
            );
        }
    }
    let (xbv, wbv) = (t.leaf(xb.clone()), t.leaf(wb.clone()));
    let y = t.bmm(xbv, wbv);
    let want = ArrayD::from_shape_fn(IxDyn(&[bs, n, m]), |i| {
        (0..k)
            .map(|l| xb[[i[0], i[1], l]] * wb[[i[0], l, i[2]]])
            .sum::<f64>()
    });
    close("bmm", t.value(y), &want);
}

/// Softmax and log-softmax subtract the lane's kept maximum, so logits far past `exp`'s range
/// (e^800 overflows f64) give the exact answer wherever the maximum sits in the lane.
#[test]
fn softmax_is_exact_for_logits_past_exps_range() {
    let x = array![[0.0, 800.0, -5.0], [800.0, 0.0, 790.0], [-5.0, 0.0, 800.0]].into_dyn();
    let mut t = Tape::<f64>::new();
    let a = t.leaf(x.clone());
    let p = t.softmax(a, 1, None);
    let lp = t.log_softmax(a, 1, None);
    for i in 0..3 {
        let mx = (0..3).map(|j| x[[i, j]]).fold(f64::MIN, f64::max);
        let ln_z = mx + (0..3).map(|j| (x[[i, j]] - mx).exp()).sum::<f64>().ln();
        for j in 0..3 {
            let want = x[[i, j]] - ln_z;
            let (got_p, got_lp) = (t.value(p)[[i, j]], t.value(lp)[[i, j]]);
            assert!(
                (got_lp - want).abs() < 1e-9,
                "log_softmax [{i},{j}]: {got_lp} vs {want}"
            );
            assert!(
                (got_p - want.exp()).abs() < 1e-12,
                "softmax [{i},{j}]: {got_p}"
            );
        }
    }
}

/// At a kink the backward takes the left-hand derivative, as each op's doc states: relu 0,
/// leaky_relu the slope, elu `y + α` = α, clamp 1 on the closed range [lo, hi].
#[test]
fn kinks_take_the_documented_derivative_at_the_kink() {
    type K = fn(&mut Tape<f64>, Var) -> Var;
    let kinks: [(&str, f64, K, f64); 5] = [
        ("relu", 0.0, |t, a| t.relu(a), 0.0),
        ("leaky_relu", 0.0, |t, a| t.leaky_relu(a, 0.2), 0.2),
        ("elu", 0.0, |t, a| t.elu(a, 1.3), 1.3),
        ("clamp lo", -0.5, |t, a| t.clamp(a, -0.5, 0.8), 1.0),
        ("clamp hi", 0.8, |t, a| t.clamp(a, -0.5, 0.8), 1.0),
    ];
    for (name, at, op, want) in kinks {
        let mut t = Tape::<f64>::new();
        let x = t.leaf(array![at].into_dyn());
        let y = op(&mut t, x);
        let l = t.sum_all(y);
        let g = t.backward(l).get(x).unwrap()[[0]];
        assert_eq!(g, want, "{name} at {at}");
    }
}

/// The fused GAT attention against its module doc's formula, written out per node, with
/// `d = 11` so its 8-lane dot products have a remainder (and sample 0 has no neighbour); at
/// scale 600 the scores pass `exp`'s range, so only the kept maximum's shift is exact.
#[test]
fn gat_attend_matches_its_formula() {
    for scale in [1.0, 600.0] {
        gat_attend_against_formula(scale);
    }
}

fn gat_attend_against_formula(scale: f64) {
    let (bs, kn, d, h, slope) = (3, 3, 11, 2, 0.2);
    let mut r = rng(13);
    let xs = uniform(&mut r, &[bs, d], -1.0, 1.0);
    let xn = uniform(&mut r, &[bs, kn, d], -1.0, 1.0);
    let wa = uniform(&mut r, &[d, h], -1.5, 1.5).mapv(|v| v * scale);
    let mask = array![
        [false, false, false],
        [true, false, true],
        [true, true, true]
    ]
    .into_dyn();
    let mut t = Tape::<f64>::new();
    let (a, b, w) = (t.leaf(xs.clone()), t.leaf(xn.clone()), t.leaf(wa.clone()));
    let y = t.gat_attend(a, b, w, &mask, slope);
    let got = t.value(y);
    assert_eq!(got.shape(), &[bs, h * d]);
    for s in 0..bs {
        let node = |j: usize, i: usize| {
            if j == 0 {
                xs[[s, i]]
            } else {
                xn[[s, j - 1, i]]
            }
        };
        let kept: Vec<usize> = (0..=kn).filter(|&j| j == 0 || mask[[s, j - 1]]).collect();
        for k in 0..h {
            let z: Vec<f64> = kept
                .iter()
                .map(|&j| {
                    let e: f64 = (0..d).map(|i| node(j, i) * wa[[i, k]]).sum();
                    if e > 0.0 {
                        e
                    } else {
                        slope * e
                    }
                })
                .collect();
            let mx = z.iter().cloned().fold(f64::MIN, f64::max);
            let total: f64 = z.iter().map(|v| (v - mx).exp()).sum();
            for i in 0..d {
                let want: f64 = kept
                    .iter()
                    .zip(&z)
                    .map(|(&j, v)| (v - mx).exp() / total * node(j, i))
                    .sum();
                let g = got[[s, k * d + i]];
                assert!(
                    (g - want).abs() < 1e-12,
                    "scale {scale}, sample {s} head {k} entry {i}: {g} vs {want}"
                );
            }
        }
    }
}

/// At a score of exactly 0 the fused GAT takes leaky_relu's derivative at its kink (the slope),
/// as the same attention composed from tape ops does: the gradients agree to rounding.
#[test]
fn gat_attend_takes_leaky_relus_kink_at_a_zero_score() {
    let slope = 0.2;
    let xs = array![[0.0, 0.0]].into_dyn();
    let xn = array![[[1.0, 2.0]]].into_dyn();
    let wa = array![[0.5], [-0.3]].into_dyn();
    let weights = array![[0.7, -1.1]].into_dyn();
    let mut t = Tape::<f64>::new();
    let (a, b, w) = (t.leaf(xs.clone()), t.leaf(xn.clone()), t.leaf(wa.clone()));
    let c = t.constant(weights.clone());
    let y = t.gat_attend(a, b, w, &array![[true]].into_dyn(), slope);
    let yw = t.mul(y, c);
    let l = t.sum_all(yw);
    let g = t.backward(l);
    let fused = g.get(a).unwrap().clone();
    // The same attention from tape ops: nodes [2, d], e = nodes·wa, α = softmax(leaky(e)).
    let mut t = Tape::<f64>::new();
    let (a, b, w) = (t.leaf(xs), t.leaf(xn), t.leaf(wa));
    let nb = t.reshape(b, &[1, 2]);
    let nodes = t.concat(&[a, nb], 0);
    let e = t.matmul(nodes, w);
    let z = t.leaky_relu(e, slope);
    let alpha = t.softmax(z, 0, None);
    let at = t.transpose(alpha, 0, 1);
    let y = t.matmul(at, nodes);
    let c = t.constant(weights);
    let yw = t.mul(y, c);
    let l = t.sum_all(yw);
    let composed = t.backward(l).get(a).unwrap().clone();
    assert!(
        fused.iter().any(|v| v.abs() > 1e-3),
        "a non-zero gradient: {fused}"
    );
    for (f, c) in fused.iter().zip(composed.iter()) {
        assert!(
            (f - c).abs() < 1e-12,
            "fused {fused} vs composed {composed}"
        );
    }
}
