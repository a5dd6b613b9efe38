//! Tour 1: the tape (reverse-mode autodiff, `src/tensor/tape.rs`).
//!
//! Builds `f(x, y, z) = tanh(x·y + z) · exp(x) / (1 + y²)` from scalar leaves on a
//! [`Tape`], runs `backward` once, and compares every gradient with a central finite
//! difference `(f(v + h) − f(v − h)) / 2h`. In f64 with h = 1e-5 the difference
//! quotient has truncation error ≈ h²·|f'''|/6 ≈ 1e-11 and rounding error
//! ≈ 1e-16·|f|/h ≈ 1e-11, so the two must agree to far better than 1e-8.
//!
//! Run: `cargo run --release --example tour_01_tape`

use ndarray::{arr0, IxDyn};
use uavmec::tensor::{Array, Tape, Var};

/// Central-difference step.
const H: f64 = 1e-5;

/// Records `f(x, y, z)` on `tape` from its three scalar leaves and returns the output node.
fn build(tape: &mut Tape<f64>, v: [Var; 3]) -> Var {
    let [x, y, z] = v;
    let xy = tape.mul(x, y); // every op appends one node and returns its handle
    let s = tape.add(xy, z);
    let t = tape.tanh(s);
    let e = tape.exp(x);
    let num = tape.mul(t, e);
    let y2 = tape.square(y);
    let den = tape.add_scalar(y2, 1.0);
    tape.div(num, den)
}

/// f at plain values, through a fresh tape (no backward).
fn f(v: [f64; 3]) -> f64 {
    let mut tape = Tape::new();
    let leaves = v.map(|a| tape.leaf(arr0(a).into_dyn()));
    let out = build(&mut tape, leaves);
    tape.scalar(out)
}

fn main() {
    let point = [0.7, -1.3, 0.4];
    let mut tape: Tape<f64> = Tape::new();
    let leaves: [Var; 3] = point.map(|a| tape.leaf(Array::from_elem(IxDyn(&[]), a)));
    let out = build(&mut tape, leaves);
    println!(
        "f(x={}, y={}, z={}) = {:.12} ({} tape nodes)",
        point[0],
        point[1],
        point[2],
        tape.scalar(out),
        tape.len()
    );
    // The graph, walked back from the output: node index, op, input nodes.
    let mut nodes = std::collections::BTreeMap::new();
    let mut todo = vec![out];
    while let Some(v) = todo.pop() {
        let mut inputs = Vec::new();
        tape.op(v).for_each_input(|a| inputs.push(a));
        todo.extend(&inputs);
        let ids: Vec<usize> = inputs.iter().map(|a| a.index()).collect();
        nodes.insert(v.index(), (tape.op(v).kind(), ids));
    }
    for (i, (kind, ids)) in &nodes {
        println!("  node {i:2}: {kind:10} inputs {ids:?}");
    }
    let grads = tape.backward(out); // one reverse sweep gives all three gradients
    println!("gradient     analytic (tape)      central difference   |difference|");
    let mut worst: f64 = 0.0;
    for (k, name) in ["df/dx", "df/dy", "df/dz"].iter().enumerate() {
        let analytic = grads.get(leaves[k]).expect("a leaf on the path")[IxDyn(&[])];
        let (mut up, mut down) = (point, point);
        up[k] += H;
        down[k] -= H;
        let numeric = (f(up) - f(down)) / (2.0 * H);
        let diff = (analytic - numeric).abs();
        worst = worst.max(diff);
        println!("{name:8} {analytic:20.12} {numeric:20.12} {diff:14.3e}");
    }
    println!("max |analytic - finite difference| = {worst:.3e}");
}
