//! Gemm throughput: f32 square matrix product through the tape layer
//! (`Tape::matmul` forward on two leaves, output allocation and node push
//! included) and through raw `matrixmultiply::sgemm` into a preallocated
//! output, so the layer's overhead shows.

use super::{Array, Tape};
use ndarray::IxDyn;
use std::time::Instant;

/// One benchmark row.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GemmResult {
    /// Matrix side (`[n,n]·[n,n]`).
    pub n: usize,
    /// `"tensor"` (`Tape::matmul`) or `"matrixmultiply"` (raw `sgemm`).
    pub via: &'static str,
    /// `2n³ · iterations / seconds / 1e9`.
    pub gflops: f64,
    /// Products timed.
    pub iterations: u64,
    /// Wall time of the timed loop.
    pub seconds: f64,
}

fn input(n: usize, salt: usize) -> Array<f32> {
    Array::from_shape_fn(IxDyn(&[n, n]), |ix| {
        let h = (ix[0] * 7919 + ix[1] * 104_729 + salt * 31) % 2003;
        h as f32 / 2003.0 - 0.5
    })
}

/// Runs `step` (one product) until `min_seconds` pass (at least 3 times).
fn time(min_seconds: f64, mut step: impl FnMut()) -> (u64, f64) {
    step(); // warm-up
    let t = Instant::now();
    let mut iters = 0u64;
    loop {
        step();
        iters += 1;
        let s = t.elapsed().as_secs_f64();
        if iters >= 3 && s >= min_seconds {
            return (iters, s);
        }
    }
}

/// For each `n` in `sizes`: GFLOP/s of `[n,n]·[n,n]` in f32 through
/// `Tape::matmul` and through raw `sgemm`, each timed for at least
/// `min_seconds`. Single-threaded (matrixmultiply without its `threading` feature).
pub fn bench_gemm(sizes: &[usize], min_seconds: f64) -> Vec<GemmResult> {
    let mut out = Vec::with_capacity(2 * sizes.len());
    for &n in sizes {
        let flops = 2.0 * (n as f64).powi(3);
        let (a, b) = (input(n, 1), input(n, 2));

        let mut tape = Tape::<f32>::with_capacity(3);
        let (va, vb) = (tape.leaf(a.clone()), tape.leaf(b.clone()));
        let (iters, secs) = time(min_seconds, || {
            tape.truncate(2);
            std::hint::black_box(tape.matmul(va, vb));
        });
        out.push(GemmResult {
            n,
            via: "tensor",
            gflops: flops * iters as f64 / secs / 1e9,
            iterations: iters,
            seconds: secs,
        });

        let (ap, bp) = (
            a.as_slice().expect("standard"),
            b.as_slice().expect("standard"),
        );
        let mut c = vec![0f32; n * n];
        let s = n as isize;
        let (iters, secs) = time(min_seconds, || {
            // SAFETY: a, b, c are n×n row-major buffers; c is distinct.
            unsafe {
                matrixmultiply::sgemm(
                    n,
                    n,
                    n,
                    1.0,
                    ap.as_ptr(),
                    s,
                    1,
                    bp.as_ptr(),
                    s,
                    1,
                    0.0,
                    c.as_mut_ptr(),
                    s,
                    1,
                );
            }
            std::hint::black_box(&mut c);
        });
        out.push(GemmResult {
            n,
            via: "matrixmultiply",
            gflops: flops * iters as f64 / secs / 1e9,
            iterations: iters,
            seconds: secs,
        });
    }
    out
}
