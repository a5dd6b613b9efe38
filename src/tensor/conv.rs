//! 2-D convolution (cross-correlation, as in PyTorch `conv2d`) by im2col +
//! gemm, for the map CNN of SPEC §3 (2→8→16 channels, 3×3, stride 2, pad 1).
//!
//! Layout: `x [B,C,H,W]`, `w [O,C,kh,kw]`, `b [O]`, `y [B,O,H',W']` with
//! `H' = (H + 2·pad − kh)/stride + 1`. `cols [C·kh·kw, B·H'·W']` holds one
//! receptive field per column, so the whole batch is one gemm:
//! `Y = W·cols`; backward `dW = dY·colsᵀ`, `dcols = Wᵀ·dY`, `dX = col2im(dcols)`.

use super::matmul::product_new;
use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{Array2, Array4, ArrayView1, ArrayView2, ArrayView4, Ix1, Ix4};

/// Geometry of one convolution.
#[derive(Clone, Copy, Debug)]
struct Geom {
    b: usize,
    c: usize,
    h: usize,
    w: usize,
    o: usize,
    kh: usize,
    kw: usize,
    stride: usize,
    pad: usize,
    ho: usize,
    wo: usize,
}

impl Geom {
    fn new(x: &[usize], w: &[usize], stride: usize, pad: usize) -> Self {
        assert!(
            x.len() == 4 && w.len() == 4,
            "conv2d: x {x:?} must be [B,C,H,W], w {w:?} [O,C,kh,kw]"
        );
        assert_eq!(x[1], w[1], "conv2d: channels of x {x:?} and w {w:?}");
        assert!(stride >= 1, "conv2d: stride 0");
        let (h, wd, kh, kw) = (x[2], x[3], w[2], w[3]);
        assert!(
            h + 2 * pad >= kh && wd + 2 * pad >= kw,
            "conv2d: kernel larger than padded input"
        );
        Geom {
            b: x[0],
            c: x[1],
            h,
            w: wd,
            o: w[0],
            kh,
            kw,
            stride,
            pad,
            ho: (h + 2 * pad - kh) / stride + 1,
            wo: (wd + 2 * pad - kw) / stride + 1,
        }
    }
    /// Rows of `cols` (`C·kh·kw`).
    fn k(&self) -> usize {
        self.c * self.kh * self.kw
    }
    /// Columns of `cols` (`B·H'·W'`).
    fn n(&self) -> usize {
        self.b * self.ho * self.wo
    }
    /// Input coordinate of output index `o` at kernel offset `k`, if inside.
    #[inline]
    fn src(&self, o: usize, k: usize, len: usize) -> Option<usize> {
        (o * self.stride + k)
            .checked_sub(self.pad)
            .filter(|&i| i < len)
    }
}

/// Range `lo..hi` of output columns `o` whose input coordinate
/// `o·stride + k − pad` lies in `0..len` (empty if none).
#[inline]
fn valid_range(g: &Geom, k: usize, len: usize, n_out: usize) -> (usize, usize) {
    let lo = g.pad.saturating_sub(k).div_ceil(g.stride).min(n_out);
    // o·stride + k < len + pad  ⇔  o < (len + pad − k) / stride, rounded up
    let hi = if len + g.pad > k {
        (len + g.pad - k).div_ceil(g.stride).min(n_out)
    } else {
        0
    };
    (lo, hi.max(lo))
}

/// Calls `f(cols_row_segment_start, x_start, lo, hi)` for every output row
/// `(c, ki, kj, b, oy)` of the patches whose input row is inside the image;
/// rows in the vertical padding are reported with `x_start = None`.
/// Shared by im2col and col2im, so both walk the same geometry.
#[inline]
fn for_each_patch_row(g: &Geom, mut f: impl FnMut(usize, Option<usize>, usize, usize)) {
    let n = g.n();
    for ci in 0..g.c {
        for ki in 0..g.kh {
            for kj in 0..g.kw {
                let row = ((ci * g.kh + ki) * g.kw + kj) * n;
                let (lo, hi) = valid_range(g, kj, g.w, g.wo);
                for bi in 0..g.b {
                    let plane = (bi * g.c + ci) * g.h * g.w;
                    for oy in 0..g.ho {
                        let base = row + (bi * g.ho + oy) * g.wo;
                        // x index of output column ox is xrow + ox·stride + kj − pad;
                        // reported as the index at ox = lo (valid when lo < hi).
                        let xs = g
                            .src(oy, ki, g.h)
                            .filter(|_| lo < hi)
                            .map(|iy| plane + iy * g.w + lo * g.stride + kj - g.pad);
                        f(base, xs, lo, hi);
                    }
                }
            }
        }
    }
}

/// Writes `cols[K, N]` of standard-layout `x` into `dst` (every element, zero padding).
fn im2col_into<F: Scalar>(x: &[F], g: &Geom, dst: &mut [F]) {
    debug_assert_eq!(dst.len(), g.k() * g.n());
    let (s, wo) = (g.stride, g.wo);
    for_each_patch_row(g, |base, xs, lo, hi| {
        let d = &mut dst[base..base + wo];
        match xs {
            None => d.fill(F::zero()),
            Some(x0) => {
                d[..lo].fill(F::zero());
                if s == 1 {
                    d[lo..hi].copy_from_slice(&x[x0..x0 + (hi - lo)]);
                } else {
                    for (i, v) in d[lo..hi].iter_mut().enumerate() {
                        *v = x[x0 + i * s];
                    }
                }
                d[hi..].fill(F::zero());
            }
        }
    });
}

/// `cols[K, N]` of standard-layout `x` (zero padding).
fn im2col<F: Scalar>(x: &[F], g: &Geom) -> Array2<F> {
    let mut v = Vec::with_capacity(g.k() * g.n());
    // SAFETY: f32/f64 have no invalid bit patterns and `im2col_into` writes
    // every element before anything reads it.
    #[allow(clippy::uninit_vec)]
    unsafe {
        v.set_len(g.k() * g.n())
    };
    im2col_into(x, g, &mut v);
    Array2::from_shape_vec((g.k(), g.n()), v).expect("K·N elements")
}

/// `dx += col2im(dcols)` (the adjoint of [`im2col`]).
fn col2im<F: Scalar>(dcols: &[F], g: &Geom, dx: &mut [F]) {
    let (s, wo) = (g.stride, g.wo);
    for_each_patch_row(g, |base, xs, lo, hi| {
        if let Some(x0) = xs {
            let d = &dcols[base..base + wo];
            for (i, &v) in d[lo..hi].iter().enumerate() {
                dx[x0 + i * s] += v;
            }
        }
    });
}

/// `y [B,O,H',W'] = W·cols + b` from the patches `cols [K, N]`.
fn conv_from_cols<F: Scalar>(
    cols: ArrayView2<'_, F>,
    w: ArrayView4<'_, F>,
    b: Option<ArrayView1<'_, F>>,
    g: &Geom,
) -> Array4<F> {
    let ws = w.as_standard_layout();
    let w2 = ws
        .view()
        .into_shape_with_order((g.o, g.k()))
        .expect("standard layout");
    let yt = product_new(w2, cols, ndarray::Ix2(g.o, g.n()));
    // [O, B, H'W'] → [B, O, H'W'], bias added during the copy.
    let hw = g.ho * g.wo;
    let src = yt.as_slice().expect("standard layout");
    let mut out = Vec::with_capacity(g.b * g.o * hw);
    for bi in 0..g.b {
        for o in 0..g.o {
            let bo = b.map_or(F::zero(), |b| b[o]);
            let s = &src[(o * g.b + bi) * hw..(o * g.b + bi + 1) * hw];
            out.extend(s.iter().map(|&v| v + bo));
        }
    }
    Array4::from_shape_vec((g.b, g.o, g.ho, g.wo), out).expect("B·O·H'·W' elements")
}

/// Forward convolution without a tape: `x [B,C,H,W]`, `w [O,C,kh,kw]`,
/// `b [O]` → `[B,O,H',W']`.
pub fn conv2d_forward<F: Scalar>(
    x: ArrayView4<'_, F>,
    w: ArrayView4<'_, F>,
    b: Option<ArrayView1<'_, F>>,
    stride: usize,
    pad: usize,
) -> Array4<F> {
    let g = Geom::new(x.shape(), w.shape(), stride, pad);
    if let Some(bias) = b {
        assert_eq!(bias.len(), g.o, "conv2d: bias length");
    }
    let xs = x.as_standard_layout();
    let cols = im2col(xs.as_slice().expect("standard layout"), &g);
    conv_from_cols(cols.view(), w, b, &g)
}

impl<F: Scalar> Tape<F> {
    /// 2-D convolution: `x [B,C,H,W]`, `w [O,C,kh,kw]`, `b [O]` →
    /// `[B,O,H',W']`, `H' = (H + 2·pad − kh)/stride + 1` (SPEC §3 map CNN).
    /// The patches `cols [C·kh·kw, B·H'·W']` are kept on the tape (a constant
    /// node) for the backward pass, so im2col runs once per convolution.
    pub fn conv2d(&mut self, x: Var, w: Var, b: Option<Var>, stride: usize, pad: usize) -> Var {
        let g = Geom::new(self.shape(x), self.shape(w), stride, pad);
        let cols = {
            let xv = self.value(x);
            im2col(xv.as_slice().expect("standard layout"), &g)
        };
        let y = {
            let wv = self
                .value(w)
                .view()
                .into_dimensionality::<Ix4>()
                .expect("conv2d: w must be [O,C,kh,kw]");
            let bv = b.map(|b| {
                self.value(b)
                    .view()
                    .into_dimensionality::<Ix1>()
                    .expect("conv2d: b must be [O]")
            });
            if let Some(bv) = &bv {
                assert_eq!(bv.len(), g.o, "conv2d: bias length");
            }
            conv_from_cols(cols.view(), wv, bv, &g).into_dyn()
        };
        let cols = self.push(Op::Constant {}, cols.into_dyn());
        self.push(
            Op::Conv2d {
                x,
                w,
                b,
                stride,
                pad,
                cols,
            },
            y,
        )
    }
}

/// conv2d: `db = Σ dY`, `dW = dYᵀ·colsᵀ`, `dX = col2im(Wᵀ·dYᵀ)` with
/// `dYᵀ [O, B·H'·W']` and the forward's `cols`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn conv2d_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    gy: Array<F>,
    x: Var,
    w: Var,
    b: Option<Var>,
    stride: usize,
    pad: usize,
    cols: Var,
) {
    let (xv, wv) = (acc.val(x), acc.val(w));
    let g = Geom::new(xv.shape(), wv.shape(), stride, pad);
    let hw = g.ho * g.wo;
    // dY [B,O,H'W'] → dYᵀ [O, B·H'W'] (one pass), bias gradient on the way.
    let src = gy.as_slice().expect("standard layout");
    let mut gt = Vec::with_capacity(g.o * g.n());
    for o in 0..g.o {
        for bi in 0..g.b {
            gt.extend_from_slice(&src[(bi * g.o + o) * hw..(bi * g.o + o + 1) * hw]);
        }
    }
    let want_b = b.is_some_and(|b| acc.wants(b));
    let db: Vec<F> = if want_b {
        // eight interleaved partial sums per channel (fixed order)
        gt.chunks_exact(g.n())
            .map(|row| {
                let mut a = [F::zero(); 8];
                let mut it = row.chunks_exact(8);
                for c in &mut it {
                    for i in 0..8 {
                        a[i] += c[i];
                    }
                }
                let s = ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]));
                it.remainder().iter().fold(s, |s, &v| s + v)
            })
            .collect()
    } else {
        Vec::new()
    };
    let gt = Array2::from_shape_vec((g.o, g.n()), gt).expect("O·N elements");
    if let (Some(b), true) = (b, want_b) {
        acc.add(
            b,
            Array::from_shape_vec(ndarray::IxDyn(&[g.o]), db).expect("[O]"),
        );
    }
    let w2: ArrayView2<'_, F> = wv
        .view()
        .into_shape_with_order((g.o, g.k()))
        .expect("standard layout");
    if acc.wants(w) {
        let cv = acc
            .val(cols)
            .view()
            .into_shape_with_order((g.k(), g.n()))
            .expect("standard layout");
        acc.add(w, product_new(gt.view(), cv.t(), wv.raw_dim()));
    }
    if acc.wants(x) {
        let dcols = product_new(w2.t(), gt.view(), ndarray::Ix2(g.k(), g.n()));
        let mut dx = Array::zeros(xv.raw_dim());
        col2im(
            dcols.as_slice().expect("standard layout"),
            &g,
            dx.as_slice_mut().expect("standard layout"),
        );
        acc.add(x, dx);
    }
}
