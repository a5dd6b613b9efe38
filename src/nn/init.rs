//! Seeded initialisation: standard normals (Box–Muller) and orthogonal matrices
//! (modified Gram–Schmidt QR, sign-corrected as `torch.nn.init.orthogonal_`).

use crate::tensor::{Array, Scalar};
use ndarray::{Array2, IxDyn};
use rand::rngs::SmallRng;
use rand::Rng;

/// One standard-normal draw (Box–Muller on two uniforms).
pub fn normal(rng: &mut SmallRng) -> f64 {
    loop {
        let u1: f64 = rng.random();
        if u1 > 1e-300 {
            let u2: f64 = rng.random();
            return (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        }
    }
}

/// An array of shape `shape` with entries `N(0, std^2)`.
pub fn normal_array<F: Scalar>(shape: &[usize], std: f64, rng: &mut SmallRng) -> Array<F> {
    let n: usize = shape.iter().product();
    let data: Vec<F> = (0..n).map(|_| F::from_f64(std * normal(rng))).collect();
    Array::from_shape_vec(IxDyn(shape), data).expect("shape matches length")
}

/// `gain * Q` where `Q [rows, cols]` has orthonormal rows (rows <= cols) or
/// orthonormal columns (rows >= cols); `Q` is the QR factor of a Gaussian matrix
/// with `diag(R) > 0`, the distribution `torch.nn.init.orthogonal_` draws from.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut SmallRng) -> Array2<f64> {
    // Tall orientation [n, m], n >= m; its m columns are kept as the rows of
    // `v [m, n]` (contiguous) while they are orthonormalised.
    let (n, m) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut a = Array2::<f64>::zeros((n, m));
    a.mapv_inplace(|_| normal(rng));
    let mut v = a.t().as_standard_layout().into_owned();
    gram_schmidt_rows(&mut v);
    let q = if rows >= cols {
        v.reversed_axes().as_standard_layout().into_owned()
    } else {
        v
    };
    q * gain
}

/// Orthonormalises the rows of `v [m, n]` (m <= n) in place by modified
/// Gram–Schmidt, run twice for accuracy. Each row keeps a positive component
/// along its original direction, i.e. `diag(R) > 0` of the QR of `vᵀ`.
pub fn gram_schmidt_rows(v: &mut Array2<f64>) {
    let (m, n) = v.dim();
    assert!(
        m <= n,
        "Gram-Schmidt needs at most as many vectors as dimensions"
    );
    let data = v.as_slice_mut().expect("standard layout");
    for j in 0..m {
        let (done, rest) = data.split_at_mut(j * n);
        let vj = &mut rest[..n];
        for _pass in 0..2 {
            for i in 0..j {
                let vi = &done[i * n..(i + 1) * n];
                let dot: f64 = vi.iter().zip(vj.iter()).map(|(a, b)| a * b).sum();
                for (x, &y) in vj.iter_mut().zip(vi) {
                    *x -= dot * y;
                }
            }
        }
        let norm = vj.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(
            norm > 1e-12,
            "Gaussian matrix is rank deficient (probability 0)"
        );
        for x in vj.iter_mut() {
            *x /= norm;
        }
    }
}

/// Orthogonal init of a tensor of any rank >= 2, flattened to
/// `[shape[0], prod(shape[1..])]` (PyTorch's convention for conv weights `[O,C,kh,kw]`).
pub fn orthogonal_array<F: Scalar>(shape: &[usize], gain: f64, rng: &mut SmallRng) -> Array<F> {
    assert!(shape.len() >= 2);
    let rows = shape[0];
    let cols: usize = shape[1..].iter().product();
    let q = orthogonal(rows, cols, gain, rng);
    let data: Vec<F> = q.iter().map(|&x| F::from_f64(x)).collect();
    Array::from_shape_vec(IxDyn(shape), data).expect("shape matches length")
}

/// Orthogonal init of a Linear weight stored `[in, out]`: draws PyTorch's
/// `[out, in]` orthogonal matrix and stores its transpose.
pub fn orthogonal_linear<F: Scalar>(
    d_in: usize,
    d_out: usize,
    gain: f64,
    rng: &mut SmallRng,
) -> Array<F> {
    let q = orthogonal(d_out, d_in, gain, rng).reversed_axes();
    let data: Vec<F> = q
        .as_standard_layout()
        .iter()
        .map(|&x| F::from_f64(x))
        .collect();
    Array::from_shape_vec(IxDyn(&[d_in, d_out]), data).expect("shape matches length")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_is_orthonormal_both_orientations() {
        let mut rng = SmallRng::seed_from_u64(3);
        for &(r, c) in &[(5usize, 9usize), (9, 5), (7, 7), (64, 256)] {
            let q = orthogonal(r, c, 1.0, &mut rng);
            let g = if r <= c { q.dot(&q.t()) } else { q.t().dot(&q) };
            let k = r.min(c);
            for i in 0..k {
                for j in 0..k {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!(
                        (g[[i, j]] - want).abs() < 1e-12,
                        "({r},{c}) G[{i},{j}]={}",
                        g[[i, j]]
                    );
                }
            }
        }
    }

    #[test]
    fn gain_scales_and_seed_repeats() {
        let q1 = orthogonal(4, 6, 2.0, &mut SmallRng::seed_from_u64(1));
        let q2 = orthogonal(4, 6, 2.0, &mut SmallRng::seed_from_u64(1));
        assert_eq!(q1, q2);
        let row_norm: f64 = q1.row(0).iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((row_norm - 2.0).abs() < 1e-12);
    }

    #[test]
    fn normal_moments() {
        let mut rng = SmallRng::seed_from_u64(9);
        let xs: Vec<f64> = (0..200_000).map(|_| normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / xs.len() as f64;
        // standard errors: mean 0.0022, var 0.0032; bounds are ~5 sigma
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "var {var}");
    }
}
