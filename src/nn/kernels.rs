//! No-tape inference kernels on plain slices (one sample, row-major), used by
//! the rollout path. None of them allocates.

use crate::tensor::Scalar;

/// `out[j] = b[j] + sum_i x[i] * w[i*n + j]`, `x [in]`, `w [in, n]`, `b [n]`, `out [n]`.
#[inline]
pub fn linear_vec<F: Scalar>(x: &[F], w: &[F], b: &[F], out: &mut [F]) {
    let n = out.len();
    debug_assert_eq!(w.len(), x.len() * n);
    debug_assert_eq!(b.len(), n);
    out.copy_from_slice(b);
    gemv_acc(x, w, n, 0, out);
}

/// `out[j] += sum_i x[i] * w[i*rs + off + j]` for `j < out.len()`: a row-major
/// matrix-vector product over columns `off..off+n` of `w` (row stride `rs`).
/// Register-blocked: 32, 16, 8 columns at a time, accumulators held across rows.
#[inline]
pub fn gemv_acc<F: Scalar>(x: &[F], w: &[F], rs: usize, off: usize, out: &mut [F]) {
    let n = out.len();
    if x.is_empty() || n == 0 {
        return;
    }
    assert!(
        (x.len() - 1) * rs + off + n <= w.len(),
        "gemv_acc: matrix too small"
    );
    crate::tensor::flops::add_product(1, x.len(), n);
    let mut j = 0;
    while j + 32 <= n {
        gemv_block::<F, 32>(x, w, rs, off + j, &mut out[j..j + 32]);
        j += 32;
    }
    if j + 16 <= n {
        gemv_block::<F, 16>(x, w, rs, off + j, &mut out[j..j + 16]);
        j += 16;
    }
    if j + 8 <= n {
        gemv_block::<F, 8>(x, w, rs, off + j, &mut out[j..j + 8]);
        j += 8;
    }
    if j < n {
        for (i, &xi) in x.iter().enumerate() {
            let row = &w[i * rs + off + j..i * rs + off + n];
            for (o, &r) in out[j..].iter_mut().zip(row) {
                *o += xi * r;
            }
        }
    }
}

#[inline(always)]
fn gemv_block<F: Scalar, const BL: usize>(x: &[F], w: &[F], rs: usize, col: usize, out: &mut [F]) {
    let mut acc = [F::zero(); BL];
    acc.copy_from_slice(&out[..BL]);
    for (i, &xi) in x.iter().enumerate() {
        let row: &[F; BL] = w[i * rs + col..i * rs + col + BL]
            .try_into()
            .expect("block");
        for l in 0..BL {
            acc[l] += xi * row[l];
        }
    }
    out[..BL].copy_from_slice(&acc);
}

/// `y += alpha * x` (same length).
#[inline]
pub fn axpy<F: Scalar>(alpha: F, x: &[F], y: &mut [F]) {
    debug_assert_eq!(x.len(), y.len());
    for (yj, &xj) in y.iter_mut().zip(x) {
        *yj += alpha * xj;
    }
}

/// Dot product of two slices of equal length.
#[inline]
pub fn dot<F: Scalar>(a: &[F], b: &[F]) -> F {
    debug_assert_eq!(a.len(), b.len());
    // four accumulators: lets the compiler vectorise without reassociating one sum
    let mut acc = [F::zero(); 4];
    let chunks = a.len() / 4;
    for c in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..a.len() {
        s += a[i] * b[i];
    }
    s
}

/// Output side of a convolution: `(n + 2 pad - k) / stride + 1`.
pub fn conv_out_size(n: usize, k: usize, stride: usize, pad: usize) -> usize {
    (n + 2 * pad - k) / stride + 1
}

/// Shape of one convolution, single sample.
#[derive(Clone, Copy, Debug)]
pub struct ConvGeom {
    /// Input channels, height, width.
    pub c: usize,
    pub h: usize,
    pub w: usize,
    /// Output channels, kernel side, stride, zero padding.
    pub o: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
}

impl ConvGeom {
    /// Output height and width.
    pub fn out_hw(&self) -> (usize, usize) {
        (
            conv_out_size(self.h, self.k, self.stride, self.pad),
            conv_out_size(self.w, self.k, self.stride, self.pad),
        )
    }
    /// Length of the im2col buffer `[c*k*k, h'*w']`.
    pub fn cols_len(&self) -> usize {
        let (oh, ow) = self.out_hw();
        self.c * self.k * self.k * oh * ow
    }
    /// Length of the output `[o, h', w']`.
    pub fn out_len(&self) -> usize {
        let (oh, ow) = self.out_hw();
        self.o * oh * ow
    }
}

/// 2-D convolution of one sample: `x [c,h,w]`, `weight [o,c,k,k]`, `bias [o]` ->
/// `out [o,h',w']` via im2col into `cols [c*k*k, h'*w']` (scratch) and
/// `out[o,p] = bias[o] + sum_q weight[o,q] cols[q,p]`.
pub fn conv2d_single<F: Scalar>(
    g: &ConvGeom,
    x: &[F],
    weight: &[F],
    bias: &[F],
    cols: &mut [F],
    out: &mut [F],
) {
    let (oh, ow) = g.out_hw();
    let p_len = oh * ow;
    let q_len = g.c * g.k * g.k;
    debug_assert_eq!(x.len(), g.c * g.h * g.w);
    debug_assert_eq!(weight.len(), g.o * q_len);
    let cols = &mut cols[..q_len * p_len];
    let out = &mut out[..g.o * p_len];
    for c in 0..g.c {
        for ky in 0..g.k {
            for kx in 0..g.k {
                let q = (c * g.k + ky) * g.k + kx;
                let row = &mut cols[q * p_len..(q + 1) * p_len];
                for oy in 0..oh {
                    let iy = (oy * g.stride + ky) as isize - g.pad as isize;
                    for ox in 0..ow {
                        let ix = (ox * g.stride + kx) as isize - g.pad as isize;
                        row[oy * ow + ox] =
                            if iy >= 0 && (iy as usize) < g.h && ix >= 0 && (ix as usize) < g.w {
                                x[(c * g.h + iy as usize) * g.w + ix as usize]
                            } else {
                                F::zero()
                            };
                    }
                }
            }
        }
    }
    for o in 0..g.o {
        let orow = &mut out[o * p_len..(o + 1) * p_len];
        orow.fill(bias[o]);
        gemv_acc(&weight[o * q_len..(o + 1) * q_len], cols, p_len, 0, orow);
    }
}

/// `x = max(x, 0)` in place.
#[inline]
pub fn relu_inplace<F: Scalar>(x: &mut [F]) {
    for v in x {
        if *v < F::zero() {
            *v = F::zero();
        }
    }
}

/// `x = tanh(x)` in place.
#[inline]
pub fn tanh_inplace<F: Scalar>(x: &mut [F]) {
    for v in x {
        *v = v.tanh();
    }
}

/// `x = ELU_alpha(x)` in place: `x` if `x > 0`, else `alpha (e^x - 1)`.
#[inline]
pub fn elu_inplace<F: Scalar>(x: &mut [F], alpha: F) {
    for v in x {
        if *v <= F::zero() {
            *v = alpha * (v.exp() - F::one());
        }
    }
}

/// LeakyReLU with negative slope `slope`.
#[inline]
pub fn leaky_relu<F: Scalar>(x: F, slope: F) -> F {
    if x > F::zero() {
        x
    } else {
        slope * x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conv_out_size_counts_the_kernel_positions() {
        // positions o with o·stride + k ≤ n + 2·pad, counted by hand
        for (n, k, stride, pad, want) in [
            (16, 3, 2, 1, 8),
            (10, 3, 1, 0, 8),
            (7, 2, 1, 2, 10),
            (9, 2, 3, 0, 3),
            (5, 3, 2, 3, 5),
        ] {
            let count = (0..).take_while(|o| o * stride + k <= n + 2 * pad).count();
            assert_eq!(count, want);
            assert_eq!(
                conv_out_size(n, k, stride, pad),
                want,
                "{n} {k} {stride} {pad}"
            );
        }
    }

    #[test]
    fn conv_single_matches_naive() {
        // an odd height and then an odd width, so the padding below and right is read
        for (h, w, out_hw) in [(5, 4, (3, 2)), (4, 5, (2, 3))] {
            let g = ConvGeom {
                c: 2,
                h,
                w,
                o: 3,
                k: 3,
                stride: 2,
                pad: 1,
            };
            let x: Vec<f64> = (0..2 * h * w).map(|i| (i as f64 * 0.37).sin()).collect();
            let wt: Vec<f64> = (0..54).map(|i| (i as f64 * 0.11).cos()).collect();
            let b = vec![0.1, -0.2, 0.3];
            let mut cols = vec![0.0; g.cols_len()];
            let mut out = vec![0.0; g.out_len()];
            conv2d_single(&g, &x, &wt, &b, &mut cols, &mut out);
            let (oh, ow) = g.out_hw();
            assert_eq!((oh, ow), out_hw);
            for o in 0..3 {
                for oy in 0..oh {
                    for ox in 0..ow {
                        let mut s = b[o];
                        for c in 0..2 {
                            for ky in 0..3 {
                                for kx in 0..3 {
                                    let iy = (oy * 2 + ky) as isize - 1;
                                    let ix = (ox * 2 + kx) as isize - 1;
                                    if (0..h as isize).contains(&iy)
                                        && (0..w as isize).contains(&ix)
                                    {
                                        s += wt[((o * 2 + c) * 3 + ky) * 3 + kx]
                                            * x[(c * h + iy as usize) * w + ix as usize];
                                    }
                                }
                            }
                        }
                        assert!((out[(o * oh + oy) * ow + ox] - s).abs() < 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn gemv_acc_matches_the_plain_sum_at_every_width_and_offset() {
        // Integer-valued entries: every sum is exact, so any wrong column,
        // block or offset shows as an inequality.
        for n in 1..=100 {
            for off in [0, 5] {
                let (rows, rs) = (3, n + off + 2);
                let x: Vec<f64> = (0..rows).map(|i| (i as f64) - 1.5).collect();
                let w: Vec<f64> = (0..rows * rs)
                    .map(|i| ((i * 7) % 11) as f64 - 5.0)
                    .collect();
                let mut out: Vec<f64> = (0..n).map(|j| j as f64).collect();
                gemv_acc(&x, &w, rs, off, &mut out);
                for j in 0..n {
                    let want =
                        j as f64 + (0..rows).map(|i| x[i] * w[i * rs + off + j]).sum::<f64>();
                    assert_eq!(out[j], want, "n {n}, off {off}, column {j}");
                }
            }
        }
        // No inputs: nothing to add (and no row to index).
        let mut out = [1.0, 2.0];
        gemv_acc(&[], &[], 3, 0, &mut out);
        assert_eq!(out, [1.0, 2.0]);
    }

    #[test]
    fn linear_and_dot() {
        let x = [1.0, 0.0, -2.0];
        let w = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut out = [0.0; 2];
        linear_vec(&x, &w, &[0.5, -0.5], &mut out);
        assert_eq!(out, [0.5 + 1.0 - 10.0, -0.5 + 2.0 - 12.0]);
        let a: Vec<f64> = (0..11).map(|i| i as f64).collect();
        assert_eq!(dot(&a, &a), (0..11).map(|i| (i * i) as f64).sum::<f64>());
    }
}
