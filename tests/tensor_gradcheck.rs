//! Every `Op` variant against central finite differences in f64, on random
//! shapes that exercise broadcasting. The coverage assertion is in the same
//! (only) test of this binary, so no parallel test can feed the registry.

mod common;

use common::{away_from, rng, uniform, wsum};
use ndarray::{ArrayD, IxDyn};
use rand::Rng;
use std::collections::BTreeSet;
use uavmec::tensor::gradcheck::{check_gradients, op_kinds_checked};
use uavmec::tensor::{Op, Tape, Var};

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
    cases.push(case("fan-out x*x", vec![x.clone()], |t, v| {
        let y = t.mul(v[0], v[0]);
        wsum(t, y)
    }));
    let w = uniform(&mut r, &[4, 2], -1.0, 1.0);
    cases.push(case("fan-out two branches", vec![x.clone(), w], |t, v| {
        let h = t.matmul(v[0], v[1]);
        let a = t.tanh(h);
        let b = t.exp(h);
        let s = t.add(a, b);
        let y = t.mul(s, h);
        wsum(t, y)
    }));
    // PPO clipped surrogate: the ratio is used twice; old log-prob detached.
    let logp = uniform(&mut r, &[6], -1.5, -0.2);
    let adv = uniform(&mut r, &[6], -1.0, 1.0);
    cases.push(case("ppo surrogate", vec![logp, adv], |t, v| {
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

#[test]
fn every_op_matches_finite_differences_and_all_kinds_are_covered() {
    let mut cases = Vec::new();
    for seed in [1, 2] {
        binary_cases(&mut cases, seed);
        unary_cases(&mut cases, 10 + seed);
        linalg_cases(&mut cases, 20 + seed);
        reduce_cases(&mut cases, 30 + seed);
        softmax_cases(&mut cases, 40 + seed);
        shape_cases(&mut cases, 50 + seed);
        autodiff_cases(&mut cases, 60 + seed);
        fused_cases(&mut cases, 70 + seed);
    }
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|c| {
            check_gradients(&*c.f, &c.inputs)
                .err()
                .map(|e| format!("{}: {e}", c.name))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} gradient checks failed:\n{}",
        failures.len(),
        failures.join("\n")
    );

    let checked = op_kinds_checked();
    let all: BTreeSet<&str> = Op::ALL_KINDS.iter().copied().collect();
    assert_eq!(
        all.len(),
        Op::COUNT,
        "duplicate kind names in Op::ALL_KINDS"
    );
    let missing: Vec<_> = all.difference(&checked).collect();
    assert!(
        missing.is_empty(),
        "Op kinds never gradient-checked: {missing:?}"
    );
    let unknown: Vec<_> = checked.difference(&all).collect();
    assert!(
        unknown.is_empty(),
        "kinds outside Op::ALL_KINDS: {unknown:?}"
    );
}
