//! f32 forward agrees with f64 forward on a small composite network
//! (conv → relu → flatten → linear → tanh, masked softmax head).

mod common;

use common::{rng, uniform};
use ndarray::{ArrayD, IxDyn};
use uavmec::tensor::{Scalar, Tape};

fn forward<F: Scalar>(inputs: &[ArrayD<f64>], mask: &ArrayD<bool>) -> Vec<f64> {
    let mut t = Tape::<F>::new();
    let v: Vec<_> = inputs.iter().map(|x| t.leaf(x.mapv(F::from_f64))).collect();
    let h = t.conv2d(v[0], v[1], Some(v[2]), 2, 1); // [2,4,4,4]
    let h = t.relu(h);
    let h = t.reshape(h, &[2, 64]);
    let h = t.matmul(h, v[3]);
    let h = t.add(h, v[4]);
    let h = t.tanh(h); // [2,5]
    let e = t.elu(h, F::one());
    let lp = t.log_softmax(e, 1, Some(mask));
    let p = t.softmax(h, 1, Some(mask));
    let s = t.sum_axis(p, 0, false);
    let out = t.concat(&[lp, h], 0);
    let mut r: Vec<f64> = t.value(out).iter().map(|x| x.to_f64()).collect();
    r.extend(t.value(s).iter().map(|x| x.to_f64()));
    r
}

#[test]
fn f32_forward_matches_f64_forward() {
    let mut r = rng(3);
    let inputs = vec![
        uniform(&mut r, &[2, 2, 8, 8], -1.0, 1.0),
        uniform(&mut r, &[4, 2, 3, 3], -0.5, 0.5),
        uniform(&mut r, &[4], -0.1, 0.1),
        uniform(&mut r, &[64, 5], -0.3, 0.3),
        uniform(&mut r, &[5], -0.1, 0.1),
    ];
    let mask = ArrayD::from_shape_fn(IxDyn(&[2, 5]), |ix| (ix[0] + ix[1]) % 3 != 0);
    let (a, b) = (
        forward::<f32>(&inputs, &mask),
        forward::<f64>(&inputs, &mask),
    );
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max);
    assert!(
        worst > 0.0,
        "f32 and f64 paths must really differ in precision"
    );
    assert!(worst < 1e-5, "f32 vs f64 relative difference {worst:e}");
}
