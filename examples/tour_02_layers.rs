//! Tour 2: layers (`src/nn/layers.rs`) on the tape, and their gradient check.
//!
//! An [`Mlp`] `[B, 5] -> [B, 8] -> [B, 3]` and a [`Conv2d`] `[B, 2, 6, 6] -> [B, 4, 3, 3]`
//! (3×3 kernel, stride 2, padding 1: the shape of the encoder's CNN, SPEC §3). Each
//! layer keeps its tensors in a [`ParamStore`]; `to_tape` turns them into leaves, the
//! layer's `forward_tape` records the minibatch forward, and the one-sample `infer`
//! (the rollout path, no tape) must give the same numbers. Then
//! [`check_gradients`] compares every weight's, bias's and input's gradient with a
//! central finite difference (pass: `|analytic − numeric| ≤ 1e-5 + 1e-3·|numeric|`).
//!
//! Run: `cargo run --release --example tour_02_layers`

use ndarray::{ArrayD, Axis, Dimension, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::nn::{Activation, Conv2d, Mlp, ParamStore};
use uavmec::tensor::gradcheck::check_gradients;
use uavmec::tensor::{Tape, Var};

/// A tensor of `shape` with entries uniform in [−1, 1].
fn random(shape: &[usize], rng: &mut SmallRng) -> ArrayD<f64> {
    ArrayD::from_shape_fn(IxDyn(shape), |_| rng.random_range(-1.0..1.0))
}

/// A scalar loss of `y`: Σ y·c with fixed distinct weights c (so no gradient cancels).
fn loss(tape: &mut Tape<f64>, y: Var) -> Var {
    let c = ArrayD::from_shape_fn(IxDyn(tape.shape(y)), |ix| {
        0.3 + 0.1 * ix.slice().iter().sum::<usize>() as f64
    });
    let c = tape.constant(c);
    let yc = tape.mul(y, c);
    tape.sum_all(yc)
}

/// Gradient check of `forward` over the store's tensors and the input `x`
/// (leaves `0..P` are the parameters in store order, leaf `P` is `x`).
fn gradcheck(
    what: &str,
    store: &ParamStore<f64>,
    x: &ArrayD<f64>,
    forward: impl Fn(&mut Tape<f64>, &[Var], Var) -> Var,
) {
    let mut inputs: Vec<ArrayD<f64>> = store.arrays().to_vec();
    inputs.push(x.clone());
    let n: usize = inputs.iter().map(|a| a.len()).sum();
    let p = store.len();
    let result = check_gradients(
        |tape, v| {
            let y = forward(tape, &v[..p], v[p]);
            loss(tape, y)
        },
        &inputs,
    );
    match result {
        Ok(r) => println!(
            "{what} gradient check: ok ({n} scalars, each against a central difference; \
             max |analytic - numeric| {:.1e})",
            r.max_abs_err
        ),
        Err(e) => {
            println!("{what} gradient check: FAILED: {e}");
            std::process::exit(1);
        }
    }
}

fn main() {
    let mut rng = SmallRng::seed_from_u64(2);
    let b = 3;

    // --- MLP: Linear(5->8), tanh, Linear(8->3), tanh.
    let mut store = ParamStore::<f64>::new();
    let mlp = Mlp::new(
        &mut store,
        "mlp",
        &[5, 8, 3],
        Activation::Tanh,
        1.0,
        &mut rng,
    );
    for (name, a) in store.iter() {
        println!("  {name:10} {:?}", a.shape());
    }
    let x = random(&[b, 5], &mut rng);
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let xv = tape.constant(x.clone());
    let y = mlp.forward_tape(&mut tape, &vars, xv);
    println!("MLP: x {:?} -> y {:?}", tape.shape(xv), tape.shape(y));
    // The rollout path: one sample at a time, no tape.
    let mut bufs = mlp.buffers::<f64>();
    let mut worst: f64 = 0.0;
    for s in 0..b {
        let row: Vec<f64> = x.index_axis(Axis(0), s).iter().copied().collect();
        let out = mlp.infer(&store, &row, &mut bufs);
        for (k, o) in out.iter().enumerate() {
            worst = worst.max((o - tape.value(y)[[s, k]]).abs());
        }
    }
    println!("MLP: max |tape forward - infer| = {worst:.3e}");
    gradcheck("MLP", &store, &x, |t, v, x| mlp.forward_tape(t, v, x));

    // --- Conv2d: 2 -> 4 channels, 3x3, stride 2, padding 1.
    let mut store = ParamStore::<f64>::new();
    let conv = Conv2d::new(&mut store, "conv", 2, 4, 3, 2, 1, 2f64.sqrt(), &mut rng);
    for (name, a) in store.iter() {
        println!("  {name:10} {:?}", a.shape());
    }
    let x = random(&[2, 2, 6, 6], &mut rng);
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let xv = tape.constant(x.clone());
    let y = conv.forward_tape(&mut tape, &vars, xv);
    let g = conv.geom(6, 6);
    println!(
        "Conv2d: x {:?} -> y {:?} (H' = (H + 2·pad − k)/stride + 1 = {})",
        tape.shape(xv),
        tape.shape(y),
        g.out_hw().0
    );
    let mut cols = vec![0.0; g.cols_len()];
    let mut out = vec![0.0; g.out_len()];
    let mut worst: f64 = 0.0;
    for s in 0..2 {
        let sample: Vec<f64> = x.index_axis(Axis(0), s).iter().copied().collect();
        conv.infer(&store, &g, &sample, &mut cols, &mut out);
        let want = tape.value(y).index_axis(Axis(0), s).to_owned();
        for (o, w) in out.iter().zip(want.iter()) {
            worst = worst.max((o - w).abs());
        }
    }
    println!("Conv2d: max |tape forward - infer| = {worst:.3e}");
    gradcheck("Conv2d", &store, &x, |t, v, x| conv.forward_tape(t, v, x));
}
