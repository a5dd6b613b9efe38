use ndarray::{array, ArrayD};
use uavmec::tensor::gradcheck::check_gradients;

fn a(v: ndarray::Array2<f64>) -> ArrayD<f64> {
    v.into_dyn()
}

#[test]
fn smoke_linear_relu_mean() {
    let x = a(array![[0.3, -0.2, 0.5], [0.1, 0.4, -0.6]]);
    let w = a(array![[0.2, -0.1], [0.3, 0.7], [-0.5, 0.25]]);
    let b = array![0.1, -0.3].into_dyn();
    check_gradients(
        |t, v| {
            let h = t.matmul(v[0], v[1]);
            let h = t.add(h, v[2]);
            let h = t.tanh(h);
            let h = t.mul(h, h);
            t.mean_all(h)
        },
        &[x, w, b],
    )
    .unwrap();
}
