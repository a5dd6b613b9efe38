//! No-tape kernels against naive references and against the tape ops.

mod common;

use common::{rng, uniform};
use ndarray::{s, Array2, Array4, ArrayD, Axis, Ix2, Ix4, IxDyn};
use uavmec::tensor::{kernels, Tape};

fn naive_matmul(a: &Array2<f64>, b: &Array2<f64>) -> Array2<f64> {
    Array2::from_shape_fn((a.nrows(), b.ncols()), |(i, j)| {
        (0..a.ncols()).map(|k| a[[i, k]] * b[[k, j]]).sum()
    })
}

fn v2(a: &ArrayD<f64>) -> ndarray::ArrayView2<'_, f64> {
    a.view().into_dimensionality::<Ix2>().unwrap()
}

fn close(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>, tol: f64) {
    let (a, b): (Vec<f64>, Vec<f64>) = (a.into_iter().collect(), b.into_iter().collect());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= tol, "{x} vs {y}");
    }
}

#[test]
fn gemm_handles_strided_and_transposed_views() {
    let mut r = rng(1);
    let a = uniform(&mut r, &[7, 5], -1.0, 1.0)
        .into_dimensionality::<Ix2>()
        .unwrap();
    let b = uniform(&mut r, &[6, 5], -1.0, 1.0)
        .into_dimensionality::<Ix2>()
        .unwrap();
    // a · bᵀ through a transposed view; and a column-strided slice of a.
    let want = naive_matmul(&a, &b.t().to_owned());
    close(kernels::matmul(a.view(), b.t()), want, 1e-12);
    let a2 = a.slice(s![.., ..;2]); // [7,3], column stride 2
    let b2 = b.slice(s![..3, ..]); // [3,5]
    let want = naive_matmul(&a2.to_owned(), &b2.to_owned());
    // out = a2·b2 + 2·out, into a preallocated buffer.
    let mut out = Array2::from_elem((7, 5), 1.0);
    kernels::matmul_into(a2, b2, out.view_mut(), 2.0);
    close(out, want.mapv(|v| v + 2.0), 1e-12);
}

#[test]
fn linear_into_and_bmm_into_match_tape() {
    let mut r = rng(2);
    let x = uniform(&mut r, &[4, 3], -1.0, 1.0);
    let w = uniform(&mut r, &[3, 2], -1.0, 1.0);
    let b = uniform(&mut r, &[2], -1.0, 1.0);
    let mut t = Tape::<f64>::new();
    let (vx, vw, vb) = (t.leaf(x.clone()), t.leaf(w.clone()), t.leaf(b.clone()));
    let h = t.matmul(vx, vw);
    let y = t.add(h, vb);
    let mut out = Array2::zeros((4, 2));
    kernels::linear_into(
        v2(&x),
        v2(&w),
        Some(b.view().into_dimensionality().unwrap()),
        out.view_mut(),
    );
    close(out, t.value(y).iter().copied(), 1e-12);

    let a3 = uniform(&mut r, &[3, 2, 4], -1.0, 1.0);
    let b3 = uniform(&mut r, &[3, 4, 5], -1.0, 1.0);
    let (va, vb) = (t.leaf(a3.clone()), t.leaf(b3.clone()));
    let y = t.bmm(va, vb);
    let mut out = ndarray::Array3::zeros((3, 2, 5));
    kernels::bmm_into(
        a3.view().into_dimensionality().unwrap(),
        b3.view().into_dimensionality().unwrap(),
        out.view_mut(),
        0.0,
    );
    close(out.iter().copied(), t.value(y).iter().copied(), 1e-12);
    for i in 0..3 {
        let (ai, bi) = (a3.index_axis(Axis(0), i), b3.index_axis(Axis(0), i));
        let ai = ai.into_dimensionality::<Ix2>().unwrap().to_owned();
        let want = naive_matmul(&ai, &bi.into_dimensionality::<Ix2>().unwrap().to_owned());
        close(out.index_axis(Axis(0), i).iter().copied(), want, 1e-12);
    }
}

fn naive_conv(
    x: &Array4<f64>,
    w: &Array4<f64>,
    b: &[f64],
    stride: usize,
    pad: usize,
) -> Array4<f64> {
    let (bs, c, h, wd) = x.dim();
    let (o, _, kh, kw) = w.dim();
    let (ho, wo) = (
        (h + 2 * pad - kh) / stride + 1,
        (wd + 2 * pad - kw) / stride + 1,
    );
    Array4::from_shape_fn((bs, o, ho, wo), |(n, oc, oy, ox)| {
        let mut s = b[oc];
        for ci in 0..c {
            for ki in 0..kh {
                for kj in 0..kw {
                    let (iy, ix) = (
                        (oy * stride + ki) as isize - pad as isize,
                        (ox * stride + kj) as isize - pad as isize,
                    );
                    if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < wd {
                        s += x[[n, ci, iy as usize, ix as usize]] * w[[oc, ci, ki, kj]];
                    }
                }
            }
        }
        s
    })
}

#[test]
fn conv2d_matches_direct_convolution() {
    let mut r = rng(3);
    // The map CNN's first layer (2→8, 3×3, stride 2, pad 1 on 16×16), odd geometries,
    // no padding (an image as wide as the kernel; stride 3 skipping columns).
    for (xs, ws, stride, pad) in [
        ([3, 2, 16, 16], [8, 2, 3, 3], 2, 1),
        ([2, 3, 7, 6], [4, 3, 2, 3], 1, 2),
        ([1, 2, 5, 3], [3, 2, 3, 3], 1, 0),
        ([2, 1, 9, 8], [2, 1, 2, 2], 3, 0),
    ] {
        let x = uniform(&mut r, &xs, -1.0, 1.0)
            .into_dimensionality::<Ix4>()
            .unwrap();
        let w = uniform(&mut r, &ws, -1.0, 1.0)
            .into_dimensionality::<Ix4>()
            .unwrap();
        let b = uniform(&mut r, &[ws[0]], -1.0, 1.0);
        let want = naive_conv(&x, &w, b.as_slice().unwrap(), stride, pad);
        let got = kernels::conv2d_forward(
            x.view(),
            w.view(),
            Some(b.view().into_dimensionality().unwrap()),
            stride,
            pad,
        );
        assert_eq!(got.dim(), want.dim());
        close(got, want.iter().copied(), 1e-12);
    }
}

#[test]
fn inplace_kernels_match_tape_ops() {
    let mut r = rng(4);
    let x = uniform(&mut r, &[3, 5], -2.0, 2.0);
    let mask = ArrayD::from_shape_fn(IxDyn(&[3, 5]), |ix| (ix[0] + 2 * ix[1]) % 3 != 0);
    let mut t = Tape::<f64>::new();
    let v = t.leaf(x.clone());
    let ys = [
        t.relu(v),
        t.tanh(v),
        t.sigmoid(v),
        t.leaky_relu(v, 0.2),
        t.elu(v, 1.0),
        t.clamp(v, -0.5, 0.5),
    ];
    let sm = t.softmax(v, 1, Some(&mask));
    let lsm = t.log_softmax(v, 1, Some(&mask));
    let kern: [fn(&mut ArrayD<f64>); 6] = [
        |a| kernels::relu_inplace(a.view_mut()),
        |a| kernels::tanh_inplace(a.view_mut()),
        |a| kernels::sigmoid_inplace(a.view_mut()),
        |a| kernels::leaky_relu_inplace(a.view_mut(), 0.2),
        |a| kernels::elu_inplace(a.view_mut(), 1.0),
        |a| kernels::clamp_inplace(a.view_mut(), -0.5, 0.5),
    ];
    for (y, k) in ys.iter().zip(kern) {
        let mut a = x.clone();
        k(&mut a);
        assert_eq!(&a, t.value(*y));
    }
    let mut a = x.clone();
    for (row, m) in a.outer_iter_mut().zip(mask.outer_iter()) {
        kernels::softmax_masked_inplace(
            row.into_dimensionality().unwrap(),
            Some(m.into_dimensionality().unwrap()),
        );
    }
    assert_eq!(&a, t.value(sm));
    let mut a = x.clone();
    kernels::log_softmax_axis_inplace(a.view_mut(), 1, Some(&mask));
    assert_eq!(&a, t.value(lsm));
}

/// The peer's FLOP count, recomputed from its formula: 331,072 multiply-adds
/// per sample direct, 142,144 factored, ≈ 1.3646 GFLOP per factored update.
#[test]
fn the_update_flop_count_is_the_peers() {
    use uavmec::experiments::bench::{forward_macs, update_gflop};
    let c = uavmec::nn::ActorCriticConfig::default();
    // conv 9216 + 18432, fc 16384, mlp 57·64 + 64², heads 2·192·64 + 2·64² + 64·11 + 64
    let common = 9216 + 18432 + 16384 + (57 * 64 + 4096) + (24576 + 8192 + 704 + 64);
    let direct = common + 5 * 128 * 4 * 64 + 5 * 64 * 4 * 64;
    let factored = common + (5 * 128 * 4 * 2 + 4 * 128 * 64) + (5 * 64 * 4 * 2 + 4 * 64 * 64);
    assert_eq!(forward_macs(&c, false), direct as f64);
    assert_eq!(direct, 331_072);
    assert_eq!(forward_macs(&c, true), factored as f64);
    let cfg = uavmec::algo::ppo::PpoConfig::default();
    let g = update_gflop(&c, &cfg, true);
    assert!(
        (g - 4.0 * 400.0 * 142_144.0 * 6.0 / 1e9).abs() < 1e-12,
        "{g}"
    );
}

/// The peak probe runs and reports a positive rate on any CPU.
#[test]
fn the_fma_peak_probe_reports_a_positive_rate() {
    let p = uavmec::tensor::fma_peak(1, 0.01);
    assert!(p.gflops > 0.0 && p.gflops.is_finite(), "{p:?}");
    assert!(["fma_avx512", "fma_avx2", "scalar"].contains(&p.impl_name));
}

/// Layouts of one gemm operand: row-major, or the transpose of a row-major array.
fn operand(v: &[f32], rows: usize, cols: usize, transposed: bool) -> (Vec<f32>, isize, isize) {
    if transposed {
        // stored as [cols, rows]: element (i, j) at j·rows + i
        let mut t = vec![0.0; rows * cols];
        for i in 0..rows {
            for j in 0..cols {
                t[j * rows + i] = v[i * cols + j];
            }
        }
        (t, 1, rows as isize)
    } else {
        (v.to_vec(), cols as isize, 1)
    }
}

/// Values of mixed magnitude and sign, with exact zeros and −0.
fn gemm_values(r: &mut rand::rngs::SmallRng, len: usize) -> Vec<f32> {
    use rand::Rng;
    (0..len)
        .map(|_| match r.random_range(0..10) {
            0 => 0.0,
            1 => -0.0,
            2 => r.random_range(-1e3f32..1e3),
            _ => r.random_range(-1.0f32..1.0),
        })
        .collect()
}

#[test]
fn the_small_sgemm_kernel_is_bitwise_matrixmultiply() {
    use uavmec::tensor::sgemm::{cpu_has_fma, small_sgemm, KC};
    // (m, k, n): the update's products (minibatch 100, 64/128-wide layers,
    // conv1/conv2 im2col gemms and their dW with k = B·H'·W' > KC) and odd shapes.
    let shapes = [
        (100, 256, 64),
        (100, 64, 128),
        (100, 128, 64),
        (64, 100, 128),
        (256, 100, 64),
        (8, 18, 6400),
        (8, 6400, 18),
        (16, 72, 1600),
        (16, 1600, 72),
        (400, 64, 64),
        (100, 64, 512),
        (100, 300, 64),
        (40, 513, 20),
        (32, 9, 31),
        (1, 1, 1),
        (7, 5, 3),
        (13, 257, 17),
        (6, 513, 16),
        (5, 300, 9),
        (33, 1, 70),
        (2, 256, 23),
        (11, 7, 8),
    ];
    let on = cpu_has_fma();
    // the kernel's requirement is exactly both features (so on CI's AVX2 machines it runs)
    #[cfg(target_arch = "x86_64")]
    assert_eq!(
        on,
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    );
    let mut r = rng(18);
    let mut checked = 0;
    for &(m, k, n) in &shapes {
        let (av, bv, cv) = (
            gemm_values(&mut r, m * k),
            gemm_values(&mut r, k * n),
            gemm_values(&mut r, m * n),
        );
        for layout in 0..8 {
            let (ta, tb, tc) = (layout & 1 != 0, layout & 2 != 0, layout & 4 != 0);
            let (a, rsa, csa) = operand(&av, m, k, ta);
            let (b, rsb, csb) = operand(&bv, k, n, tb);
            for beta in [0.0f32, 1.0] {
                let (mut c_ref, rsc, csc) = operand(&cv, m, n, tc);
                let mut c_new = c_ref.clone();
                // Same arguments for both; SAFETY: every buffer holds its matrix with the strides given.
                macro_rules! call {
                    ($f:path, $c:expr) => {
                        unsafe {
                            $f(
                                m,
                                k,
                                n,
                                1.0,
                                a.as_ptr(),
                                rsa,
                                csa,
                                b.as_ptr(),
                                rsb,
                                csb,
                                beta,
                                $c,
                                rsc,
                                csc,
                            )
                        }
                    };
                }
                call!(matrixmultiply::sgemm, c_ref.as_mut_ptr());
                let used = call!(small_sgemm, c_new.as_mut_ptr());
                // Taken for ≥ 16 columns once C is row-major, and B's rows
                // contiguous or at least 32 rows (B copied per block).
                let (b_cs, rows, cols) = if csc == 1 { (csb, m, n) } else { (rsa, n, m) };
                assert_eq!(
                    used,
                    on && cols >= 16 && (b_cs == 1 || rows >= 32),
                    "{m}x{k}x{n} layout {layout}"
                );
                if !used {
                    continue;
                }
                for (idx, (x, y)) in c_ref.iter().zip(&c_new).enumerate() {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "{m}x{k}x{n} layout {layout} beta {beta} element {idx}: {x} vs {y}"
                    );
                }
                // For k ≤ KC both equal one FMA chain from 0 per element.
                if k <= KC && !tc {
                    for i in 0..m {
                        for j in 0..n {
                            let s =
                                (0..k).fold(0.0f32, |s, p| av[i * k + p].mul_add(bv[p * n + j], s));
                            let want = if beta == 0.0 {
                                s + 0.0
                            } else {
                                cv[i * n + j] + s
                            };
                            assert_eq!(want.to_bits(), c_new[i * n + j].to_bits());
                        }
                    }
                }
                checked += 1;
            }
        }
    }
    // Most of the cases above take the kernel where it is enabled (AVX2 + FMA).
    assert!(!on || checked > shapes.len() * 4, "{checked} cases checked");
}

/// `sparse_rows_fma` against `matrixmultiply::sgemm` (β = 1) on the dense rows:
/// rows of 0/1 map bits after float features (the MADDPG actor's first layer),
/// k across several KC blocks and sub-blocks, full and partial 64-column chunks,
/// row counts not a multiple of the 16-row group, empty rows.
#[test]
fn the_sparse_rows_kernel_is_bitwise_matrixmultiply_on_its_terms() {
    use rand::Rng;
    use uavmec::tensor::sgemm::{cpu_has_fma, sparse_rows_fma, SparseRows, KC};
    let mut r = rng(31);
    for &(rows_n, k, n, density) in &[
        (37, 569, 64, 0.5),
        (16, 569, 64, 0.05),
        (5, 2 * KC + 1, 128, 0.9),
        (3, 70, 100, 0.3),
        (20, KC, 64, 1.0),
        (1, 1, 1, 1.0),
        (4, 600, 64, 0.0),
    ] {
        let n_feat = 7.min(k);
        let mut dense = vec![0f32; rows_n * k];
        let mut rows = SparseRows::new();
        for i in 0..rows_n {
            for p in 0..k {
                let x = if p < n_feat {
                    r.random_range(-2.0f32..2.0)
                } else if r.random_bool(density) {
                    1.0
                } else {
                    0.0
                };
                dense[i * k + p] = x;
                if x != 0.0 || p < n_feat {
                    rows.terms.push((p as u32, x));
                }
            }
            rows.end_row();
        }
        let w = gemm_values(&mut r, k * n)
            .into_iter()
            .map(|v| v.clamp(-4.0, 4.0))
            .collect::<Vec<_>>();
        let bias = gemm_values(&mut r, rows_n * n);
        let mut want = bias.clone();
        // SAFETY: row-major buffers of the stated shapes.
        unsafe {
            matrixmultiply::sgemm(
                rows_n,
                k,
                n,
                1.0,
                dense.as_ptr(),
                k as isize,
                1,
                w.as_ptr(),
                n as isize,
                1,
                1.0,
                want.as_mut_ptr(),
                n as isize,
                1,
            );
        }
        let mut got = bias.clone();
        sparse_rows_fma(&rows, k, &w, &mut got);
        for (e, (g, w_)) in got.iter().zip(&want).enumerate() {
            if cpu_has_fma() {
                // Bit for bit, but for the sign of an exact zero.
                assert!(
                    g.to_bits() == w_.to_bits() || (*g == 0.0 && *w_ == 0.0),
                    "{rows_n}x{k}x{n} element {e}: {g} vs {w_}"
                );
            } else {
                assert!((g - w_).abs() <= 1e-4 * (1.0 + w_.abs()), "{g} vs {w_}");
            }
        }
    }
}

#[test]
#[should_panic(expected = "out of order or range")]
fn the_sparse_rows_kernel_refuses_unordered_terms() {
    use uavmec::tensor::sgemm::{sparse_rows_fma, SparseRows};
    let mut rows = SparseRows::new();
    rows.terms.extend([(3, 1.0), (1, 1.0)]);
    rows.end_row();
    let mut out = vec![0f32; 2];
    sparse_rows_fma(&rows, 4, &[0.0; 8], &mut out);
}
