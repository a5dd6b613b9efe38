//! Every `Op` variant against central finite differences in f64 (step
//! `gradcheck::EPS` = 1e-6, tolerances 1e-7 absolute + 1e-6 relative per entry
//! and 1e-6 on each gradient's norm) and its f32 result against its f64 result
//! (forward of every node and the leaves' gradients), on random shapes that
//! exercise broadcasting. Inputs and the `wsum` weights are O(1), so gradient
//! entries are O(1). One `#[test]` per op kind (`op::<kind>`), generated from
//! one list that must equal `Op::ALL_KINDS`; a case belongs to the op its name
//! starts with.

mod common;

use common::{away_from, rng, uniform, wsum};
use ndarray::{ArrayD, IxDyn};
use rand::Rng;
use std::collections::BTreeSet;
use uavmec::tensor::gradcheck::{
    check_full_gradients, check_gradients, compare_f32, op_kinds_checked,
};
use uavmec::tensor::{Op, Tape, Var};

/// f32 vs f64: relative error of every node value and leaf gradient (to the
/// entry plus the node's mean magnitude). f32 rounding is 6e-8; the graphs
/// chain a few ops and sums of ≤ 60 terms.
const F32_TOL: f64 = 1e-5;

type Loss = Box<dyn Fn(&mut Tape<f64>, &[Var]) -> Var>;

struct Case {
    name: String,
    f: Loss,
    inputs: Vec<ArrayD<f64>>,
}

fn case(
    name: impl Into<String>,
    inputs: Vec<ArrayD<f64>>,
    f: impl Fn(&mut Tape<f64>, &[Var]) -> Var + 'static,
) -> Case {
    Case {
        name: name.into(),
        f: Box::new(f),
        inputs,
    }
}

/// Broadcasting shape pairs `(a, b)` with random sizes 2..=4.
fn shape_pairs(r: &mut impl Rng) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut d = || r.random_range(2..=4usize);
    let (d0, d1, d2) = (d(), d(), d());
    vec![
        (vec![d0, d1], vec![d0, d1]),   // same shape
        (vec![d0, 1, d2], vec![d1, 1]), // both broadcast: [3,1,4] + [2,1]
        (vec![d0, d1], vec![d1]),       // bias-style
        (vec![d2], vec![d0, d1, d2]),   // a broadcast over leading axes
        (vec![d0, 1], vec![1, d1]),     // outer
    ]
}

/// Binary ops on every broadcasting pair.
fn binary_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    for (sa, sb) in shape_pairs(&mut r) {
        let tag = format!("{sa:?}{sb:?}");
        let (a, b) = (
            uniform(&mut r, &sa, -1.0, 1.0),
            uniform(&mut r, &sb, -1.0, 1.0),
        );
        cases.push(case(
            format!("add {tag}"),
            vec![a.clone(), b.clone()],
            |t, v| {
                let y = t.add(v[0], v[1]);
                wsum(t, y)
            },
        ));
        cases.push(case(
            format!("sub {tag}"),
            vec![a.clone(), b.clone()],
            |t, v| {
                let y = t.sub(v[0], v[1]);
                wsum(t, y)
            },
        ));
        cases.push(case(
            format!("mul {tag}"),
            vec![a.clone(), b.clone()],
            |t, v| {
                let y = t.mul(v[0], v[1]);
                wsum(t, y)
            },
        ));
        let bpos = uniform(&mut r, &sb, 0.5, 1.5);
        cases.push(case(format!("div {tag}"), vec![a.clone(), bpos], |t, v| {
            let y = t.div(v[0], v[1]);
            wsum(t, y)
        }));
        // min/max: no ties within 1e-3 over the broadcast pairs.
        let (a, b) = loop {
            let (a, b) = (
                uniform(&mut r, &sa, -1.0, 1.0),
                uniform(&mut r, &sb, -1.0, 1.0),
            );
            let shape = uavmec::tensor::kernels::broadcast_shape(&sa, &sb);
            let (av, bv) = (
                a.broadcast(shape.clone()).unwrap(),
                b.broadcast(shape).unwrap(),
            );
            if av.iter().zip(bv.iter()).all(|(x, y)| (x - y).abs() > 1e-3) {
                break (a, b);
            }
        };
        cases.push(case(
            format!("minimum {tag}"),
            vec![a.clone(), b.clone()],
            |t, v| {
                let y = t.minimum(v[0], v[1]);
                wsum(t, y)
            },
        ));
        cases.push(case(format!("maximum {tag}"), vec![a, b], |t, v| {
            let y = t.maximum(v[0], v[1]);
            wsum(t, y)
        }));
    }
}

fn unary_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let s = [r.random_range(2..=4usize), r.random_range(2..=5usize)];
    let x = uniform(&mut r, &s, -1.5, 1.5);
    let pos = uniform(&mut r, &s, 0.3, 2.0);
    let off0 = away_from(&mut r, &s, &[0.0], 1e-3);
    let off_clamp = away_from(&mut r, &s, &[-0.5, 0.5], 1e-3);
    type U = fn(&mut Tape<f64>, Var) -> Var;
    let list: Vec<(&str, ArrayD<f64>, U)> = vec![
        ("neg", x.clone(), |t, a| t.neg(a)),
        ("add_scalar", x.clone(), |t, a| t.add_scalar(a, 0.7)),
        ("mul_scalar", x.clone(), |t, a| t.mul_scalar(a, -1.9)),
        ("exp", x.clone(), |t, a| t.exp(a)),
        ("log", pos.clone(), |t, a| t.log(a)),
        ("sqrt", pos, |t, a| t.sqrt(a)),
        ("square", x.clone(), |t, a| t.square(a)),
        ("tanh", x.clone(), |t, a| t.tanh(a)),
        ("sigmoid", x.mapv(|v| v * 4.0), |t, a| t.sigmoid(a)),
        ("relu", off0.clone(), |t, a| t.relu(a)),
        ("leaky_relu", off0.clone(), |t, a| t.leaky_relu(a, 0.2)),
        ("elu", off0, |t, a| t.elu(a, 1.0)),
        ("clamp", off_clamp, |t, a| t.clamp(a, -0.5, 0.5)),
    ];
    for (name, input, op) in list {
        cases.push(case(format!("{name} {s:?}"), vec![input], move |t, v| {
            let y = op(t, v[0]);
            wsum(t, y)
        }));
    }
}

fn linalg_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let mut d = || r.random_range(2..=5usize);
    let (n, k, m, b) = (d(), d(), d(), d());
    let mut r = rng(seed + 1);
    cases.push(case(
        format!("matmul [{n},{k}]x[{k},{m}]"),
        vec![
            uniform(&mut r, &[n, k], -1.0, 1.0),
            uniform(&mut r, &[k, m], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.matmul(v[0], v[1]);
            wsum(t, y)
        },
    ));
    cases.push(case(
        format!("matmul [{b},{n},{k}]x[{k},{m}]"),
        vec![
            uniform(&mut r, &[b, n, k], -1.0, 1.0),
            uniform(&mut r, &[k, m], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.matmul(v[0], v[1]);
            wsum(t, y)
        },
    ));
    cases.push(case(
        format!("bmm [{b},{n},{k}]x[{b},{k},{m}]"),
        vec![
            uniform(&mut r, &[b, n, k], -1.0, 1.0),
            uniform(&mut r, &[b, k, m], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.bmm(v[0], v[1]);
            wsum(t, y)
        },
    ));
    // conv2d as in the map CNN (3x3, stride 2, pad 1), and stride 1 / pad 0 / no bias.
    cases.push(case(
        "conv2d x[2,2,5,5] w[3,2,3,3] b[3] s2 p1",
        vec![
            uniform(&mut r, &[2, 2, 5, 5], -1.0, 1.0),
            uniform(&mut r, &[3, 2, 3, 3], -1.0, 1.0),
            uniform(&mut r, &[3], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.conv2d(v[0], v[1], Some(v[2]), 2, 1);
            wsum(t, y)
        },
    ));
    cases.push(case(
        "conv2d x[1,3,4,5] w[2,3,2,3] s1 p0",
        vec![
            uniform(&mut r, &[1, 3, 4, 5], -1.0, 1.0),
            uniform(&mut r, &[2, 3, 2, 3], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.conv2d(v[0], v[1], None, 1, 0);
            wsum(t, y)
        },
    ));
}

/// Fused ops: linear (each activation, with and without bias, 3-D input) and
/// the factored-GAT attention with masked neighbours.
fn fused_cases(cases: &mut Vec<Case>, seed: u64) {
    use uavmec::tensor::Act;
    let mut r = rng(seed);
    for (act, tag) in [
        (Act::Identity, "id"),
        (Act::Relu, "relu"),
        (Act::Tanh, "tanh"),
    ] {
        // relu: pre-activations kept away from the kink by a large bias offset mix
        let x = uniform(&mut r, &[4, 3], -1.0, 1.0);
        let w = uniform(&mut r, &[3, 5], -1.0, 1.0);
        let b = away_from(&mut r, &[5], &[0.0], 0.3);
        cases.push(case(
            format!("linear x[4,3] w[3,5] b[5] {tag}"),
            vec![x, w, b],
            move |t, v| {
                let y = t.linear(v[0], v[1], Some(v[2]), act);
                wsum(t, y)
            },
        ));
    }
    cases.push(case(
        "linear x[2,3,4] w[4,2] no bias tanh",
        vec![
            uniform(&mut r, &[2, 3, 4], -1.0, 1.0),
            uniform(&mut r, &[4, 2], -1.0, 1.0),
        ],
        |t, v| {
            let y = t.linear(v[0], v[1], None, Act::Tanh);
            wsum(t, y)
        },
    ));
    // gat_attend: B=3, K=3, d=4, H=2; sample 0 has no neighbour, sample 2 all.
    let mask = ArrayD::from_shape_vec(
        IxDyn(&[3, 3]),
        vec![false, false, false, true, false, true, true, true, true],
    )
    .expect("[3,3]");
    for slope in [0.2, 1.0] {
        let m = mask.clone();
        cases.push(case(
            format!("gat_attend B3 K3 d4 H2 masked slope {slope}"),
            vec![
                uniform(&mut r, &[3, 4], -1.0, 1.0),
                uniform(&mut r, &[3, 3, 4], -1.0, 1.0),
                uniform(&mut r, &[4, 2], -1.5, 1.5),
            ],
            move |t, v| {
                let y = t.gat_attend(v[0], v[1], v[2], &m, slope);
                wsum(t, y)
            },
        ));
    }
}

fn reduce_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let s = [
        r.random_range(2..=4usize),
        r.random_range(2..=4usize),
        r.random_range(2..=4usize),
    ];
    let x = uniform(&mut r, &s, -1.0, 1.0);
    for axis in 0..3 {
        for keepdim in [false, true] {
            cases.push(case(
                format!("sum_axis {s:?} ax{axis} keep{keepdim}"),
                vec![x.clone()],
                move |t, v| {
                    let y = t.sum_axis(v[0], axis, keepdim);
                    wsum(t, y)
                },
            ));
            cases.push(case(
                format!("mean_axis {s:?} ax{axis} keep{keepdim}"),
                vec![x.clone()],
                move |t, v| {
                    let y = t.mean_axis(v[0], axis, keepdim);
                    wsum(t, y)
                },
            ));
        }
    }
    cases.push(case(format!("sum_all {s:?}"), vec![x.clone()], |t, v| {
        let y = t.square(v[0]);
        t.sum_all(y)
    }));
    cases.push(case(format!("mean_all {s:?}"), vec![x], |t, v| {
        let y = t.square(v[0]);
        t.mean_all(y)
    }));
}

fn softmax_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let (rows, cols) = (r.random_range(3..=5usize), r.random_range(3..=6usize));
    let x = uniform(&mut r, &[rows, cols], -2.0, 2.0);
    // Row 0 fully masked, the others keep a random non-empty subset.
    let mask = ArrayD::from_shape_fn(IxDyn(&[rows, cols]), |ix| {
        ix[0] != 0 && (ix[1] == 0 || (ix[0] * 7 + ix[1] * 3) % 4 != 1)
    });
    for axis in [0, 1] {
        cases.push(case(
            format!("softmax [{rows},{cols}] ax{axis}"),
            vec![x.clone()],
            move |t, v| {
                let y = t.softmax(v[0], axis, None);
                wsum(t, y)
            },
        ));
        cases.push(case(
            format!("log_softmax [{rows},{cols}] ax{axis}"),
            vec![x.clone()],
            move |t, v| {
                let y = t.log_softmax(v[0], axis, None);
                wsum(t, y)
            },
        ));
    }
    let m = mask.clone();
    cases.push(case("softmax masked", vec![x.clone()], move |t, v| {
        let y = t.softmax(v[0], 1, Some(&m));
        wsum(t, y)
    }));
    // Masked log-probs are the constant MASKED_LOG_PROB (-1e9); weighting them
    // would make the loss ~1e9 and the finite difference pure round-off, so the
    // weights are zero there (as in real use: p·log p, or gathering kept actions).
    let m = mask.clone();
    cases.push(case("log_softmax masked", vec![x.clone()], move |t, v| {
        let y = t.log_softmax(v[0], 1, Some(&m));
        let keep = t.constant(m.mapv(|k| if k { 1.0 } else { 0.0 }));
        let y = t.mul(y, keep);
        wsum(t, y)
    }));
    // Broadcast mask [1, cols] over rows, softmax over axis 1.
    let mb = ArrayD::from_shape_fn(IxDyn(&[1, cols]), |ix| ix[1] % 3 != 2);
    cases.push(case(
        "softmax broadcast mask",
        vec![x.clone()],
        move |t, v| {
            let y = t.softmax(v[0], 1, Some(&mb));
            wsum(t, y)
        },
    ));
    // 3-D, softmax over the middle axis (GAT attention over neighbours).
    let x3 = uniform(&mut r, &[2, 4, 3], -2.0, 2.0);
    cases.push(case("log_softmax [2,4,3] ax1", vec![x3], |t, v| {
        let y = t.log_softmax(v[0], 1, None);
        wsum(t, y)
    }));
}

fn shape_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let (a, b, c) = (
        r.random_range(2..=4usize),
        r.random_range(2..=4usize),
        r.random_range(2..=4usize),
    );
    let x = uniform(&mut r, &[a, b, c], -1.0, 1.0);
    cases.push(case(
        format!("reshape [{a},{b},{c}]->[{a},{}]", b * c),
        vec![x.clone()],
        move |t, v| {
            let y = t.reshape(v[0], &[a, b * c]);
            wsum(t, y)
        },
    ));
    cases.push(case("transpose 0,2", vec![x.clone()], |t, v| {
        let y = t.transpose(v[0], 0, 2);
        wsum(t, y)
    }));
    cases.push(case("transpose 1,2", vec![x.clone()], |t, v| {
        let y = t.transpose(v[0], 1, 2);
        wsum(t, y)
    }));
    let p1 = uniform(&mut r, &[a, 1, c], -1.0, 1.0);
    let p2 = uniform(&mut r, &[a, 3, c], -1.0, 1.0);
    cases.push(case("concat axis 1", vec![x.clone(), p1, p2], |t, v| {
        let y = t.concat(&[v[0], v[1], v[2]], 1);
        wsum(t, y)
    }));
    cases.push(case("slice_axis", vec![x.clone()], move |t, v| {
        let y = t.slice_axis(v[0], 1, 1, b);
        wsum(t, y)
    }));
    cases.push(case(
        "index_select repeats",
        vec![x.clone()],
        move |t, v| {
            let y = t.index_select(v[0], 0, &[a - 1, 0, a - 1, 1]);
            wsum(t, y)
        },
    ));
    let idx = ArrayD::from_shape_fn(IxDyn(&[a, 5, c]), |ix| (ix[0] * 3 + ix[1] * 5 + ix[2]) % b);
    cases.push(case("gather axis 1", vec![x.clone()], move |t, v| {
        let y = t.gather(v[0], 1, &idx);
        wsum(t, y)
    }));
}

fn autodiff_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let x = uniform(&mut r, &[3, 4], -1.0, 1.0);
    // detach: FD holds the detached value fixed, so d/dx Σ R⊙x⊙sg(x) = R⊙x
    // (a detach that leaked gradient would give 2R⊙x and fail).
    cases.push(case("detach", vec![x.clone()], |t, v| {
        let d = t.detach(v[0]);
        let y = t.mul(v[0], d);
        wsum(t, y)
    }));
    // fan-out: x*x and a var used in two branches.
    cases.push(case("mul fan-out x*x", vec![x.clone()], |t, v| {
        let y = t.mul(v[0], v[0]);
        wsum(t, y)
    }));
    let w = uniform(&mut r, &[4, 2], -1.0, 1.0);
    cases.push(case(
        "exp fan-out two branches",
        vec![x.clone(), w],
        |t, v| {
            let h = t.matmul(v[0], v[1]);
            let a = t.tanh(h);
            let b = t.exp(h);
            let s = t.add(a, b);
            let y = t.mul(s, h);
            wsum(t, y)
        },
    ));
    // PPO clipped surrogate: the ratio is used twice; old log-prob detached.
    let logp = uniform(&mut r, &[6], -1.5, -0.2);
    let adv = uniform(&mut r, &[6], -1.0, 1.0);
    cases.push(case("minimum ppo surrogate", vec![logp, adv], |t, v| {
        let old = t.add_scalar(v[0], 0.15);
        let old = t.detach(old);
        let d = t.sub(v[0], old);
        let ratio = t.exp(d);
        let adv = t.detach(v[1]);
        let s1 = t.mul(ratio, adv);
        let c = t.clamp(ratio, 0.8, 1.2);
        let s2 = t.mul(c, adv);
        let m = t.minimum(s1, s2);
        let l = t.mean_all(m);
        t.neg(l)
    }));
}

/// A bare leaf and a constant factor: the smallest graphs of their kinds.
fn input_cases(cases: &mut Vec<Case>, seed: u64) {
    let mut r = rng(seed);
    let x = uniform(&mut r, &[3, 2], -1.0, 1.0);
    let c = uniform(&mut r, &[3, 2], -1.0, 1.0);
    cases.push(case("leaf", vec![x.clone()], |t, v| wsum(t, v[0])));
    cases.push(case("constant factor", vec![x], move |t, v| {
        let k = t.constant(c.clone());
        let y = t.mul(v[0], k);
        wsum(t, y)
    }));
}

fn all_cases() -> Vec<Case> {
    let mut cases = Vec::new();
    for seed in [1, 2] {
        input_cases(&mut cases, seed);
        binary_cases(&mut cases, seed);
        unary_cases(&mut cases, 10 + seed);
        linalg_cases(&mut cases, 20 + seed);
        reduce_cases(&mut cases, 30 + seed);
        softmax_cases(&mut cases, 40 + seed);
        shape_cases(&mut cases, 50 + seed);
        autodiff_cases(&mut cases, 60 + seed);
        fused_cases(&mut cases, 70 + seed);
    }
    cases
}

/// The op a case belongs to: the first word of its name (`constant factor` → `constant`).
fn owner(name: &str) -> &str {
    name.split_whitespace().next().unwrap_or("")
}

/// Every case of `op`: f64 finite differences, f32 against f64, and a non-zero
/// gradient propagated through `op` in at least one passing check.
fn check_op(op: &str) {
    let cases: Vec<Case> = all_cases()
        .into_iter()
        .filter(|c| owner(&c.name) == op)
        .collect();
    assert!(!cases.is_empty(), "no gradient check for op {op}");
    let mut failures = Vec::new();
    let mut propagated = false;
    for c in &cases {
        match check_gradients(&*c.f, &c.inputs) {
            Ok(r) => {
                propagated |= r.propagated.contains(op);
                eprintln!(
                    "{}: max |a-n| {:.2e}, max norm rel {:.2e}, |grad| {:.2e}",
                    c.name, r.max_abs_err, r.max_norm_rel_err, r.grad_norm
                );
            }
            Err(e) => failures.push(format!("{}: {e}", c.name)),
        }
        match compare_f32(&*c.f, &c.inputs, F32_TOL) {
            Ok(r) => eprintln!(
                "{} f32: value {:.2e}, grad {:.2e}",
                c.name, r.max_value_err, r.max_grad_err
            ),
            Err(e) => failures.push(format!("{} (f32): {e}", c.name)),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} checks of {op} failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    assert!(
        propagated,
        "no check of {op} propagated a non-zero gradient through it"
    );
}

/// One `#[test]` per op kind, and the list they come from.
macro_rules! op_tests {
    ($($op:ident),* $(,)?) => {
        const TESTED: &[&str] = &[$(stringify!($op)),*];
        mod op {
            $( #[test] fn $op() { super::check_op(stringify!($op)); } )*
        }
    };
}

op_tests!(
    leaf,
    constant,
    detach,
    add,
    sub,
    mul,
    div,
    minimum,
    maximum,
    neg,
    add_scalar,
    mul_scalar,
    exp,
    log,
    sqrt,
    square,
    tanh,
    relu,
    leaky_relu,
    elu,
    sigmoid,
    clamp,
    matmul,
    linear,
    bmm,
    conv2d,
    sum_axis,
    mean_axis,
    sum_all,
    mean_all,
    softmax,
    log_softmax,
    gat_attend,
    reshape,
    transpose,
    concat,
    slice_axis,
    index_select,
    gather,
);

#[test]
fn every_kind_has_its_test_and_a_propagating_check() {
    let all: BTreeSet<&str> = Op::ALL_KINDS.iter().copied().collect();
    assert_eq!(
        all.len(),
        Op::COUNT,
        "duplicate kind names in Op::ALL_KINDS"
    );
    let tested: BTreeSet<&str> = TESTED.iter().copied().collect();
    assert_eq!(tested, all, "op tests vs Op::ALL_KINDS");
    for c in all_cases() {
        check_gradients(&*c.f, &c.inputs).unwrap_or_else(|e| panic!("{}: {e}", c.name));
    }
    let checked = op_kinds_checked();
    let missing: Vec<_> = all.difference(&checked).collect();
    assert!(
        missing.is_empty(),
        "op kinds never propagated through: {missing:?}"
    );
}

/// The registry counts an op only when a non-zero gradient went through it: not
/// on a constant-only path, nor a relu whose every input is negative.
#[test]
fn registry_ignores_ops_no_gradient_went_through() {
    let x = uniform(&mut rng(5), &[2, 3], 0.5, 1.0);
    let r = check_gradients(
        |t, v| {
            let c = t.constant(ArrayD::from_elem(IxDyn(&[2, 3]), 0.3));
            let dead = t.exp(c); // constant path
            let neg = t.neg(v[0]);
            let off = t.relu(neg); // every input < 0: passes zeros
            let a = t.add(dead, off);
            let y = t.add(a, v[0]);
            wsum(t, y)
        },
        &[x],
    )
    .unwrap();
    assert!(!r.propagated.contains("exp"), "{:?}", r.propagated);
    assert!(!r.propagated.contains("relu"), "{:?}", r.propagated);
    assert!(r.propagated.contains("add") && !r.propagated.contains("neg"));
}

/// The full check recomputes detaches: it passes where the loss has no
/// stop-gradient and fails on `x ⊙ sg(x)`, whose frozen check passes.
#[test]
fn full_check_sees_through_detach() {
    let x = uniform(&mut rng(6), &[3, 4], -1.0, 1.0);
    let loss = |t: &mut Tape<f64>, v: &[Var]| {
        let d = t.detach(v[0]);
        let y = t.mul(v[0], d);
        wsum(t, y)
    };
    check_gradients(loss, std::slice::from_ref(&x)).unwrap();
    let e = check_full_gradients(loss, std::slice::from_ref(&x)).unwrap_err();
    assert!(e.contains("analytic"), "{e}");
    check_full_gradients(
        |t, v| {
            let y = t.mul(v[0], v[0]);
            wsum(t, y)
        },
        &[x],
    )
    .unwrap();
}
