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
use ndarray::{Array2, Array4, ArrayView1, ArrayView2, ArrayView4, Axis, Ix1, Ix4};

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

/// Visits every (cols entry, x entry) pair: `f(col_index, Some(x_index))`,
/// or `None` for zero padding. Shared by im2col and col2im.
#[inline]
fn for_each_patch(g: &Geom, mut f: impl FnMut(usize, Option<usize>)) {
    let n = g.n();
    for ci in 0..g.c {
        for ki in 0..g.kh {
            for kj in 0..g.kw {
                let row = ((ci * g.kh + ki) * g.kw + kj) * n;
                for bi in 0..g.b {
                    let plane = (bi * g.c + ci) * g.h * g.w;
                    for oy in 0..g.ho {
                        let base = row + (bi * g.ho + oy) * g.wo;
                        match g.src(oy, ki, g.h) {
                            None => (0..g.wo).for_each(|ox| f(base + ox, None)),
                            Some(iy) => {
                                let xrow = plane + iy * g.w;
                                for ox in 0..g.wo {
                                    f(base + ox, g.src(ox, kj, g.w).map(|ix| xrow + ix));
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// `cols[K, N]` of standard-layout `x` (zero padding).
fn im2col<F: Scalar>(x: &[F], g: &Geom) -> Array2<F> {
    let mut cols = Array2::zeros((g.k(), g.n()));
    let dst = cols.as_slice_mut().expect("standard layout");
    for_each_patch(g, |ci, xi| {
        if let Some(xi) = xi {
            dst[ci] = x[xi];
        }
    });
    cols
}

/// `dx += col2im(dcols)` (the adjoint of [`im2col`]).
fn col2im<F: Scalar>(dcols: &[F], g: &Geom, dx: &mut [F]) {
    for_each_patch(g, |ci, xi| {
        if let Some(xi) = xi {
            dx[xi] += dcols[ci];
        }
    });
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
    let xs = x.as_standard_layout();
    let cols = im2col(xs.as_slice().expect("standard layout"), &g);
    let ws = w.as_standard_layout();
    let w2 = ws
        .view()
        .into_shape_with_order((g.o, g.k()))
        .expect("standard layout");
    let mut yt = product_new(w2, cols.view(), ndarray::Ix2(g.o, g.n()));
    if let Some(bias) = b {
        assert_eq!(bias.len(), g.o, "conv2d: bias length");
        for (mut row, &bo) in yt.outer_iter_mut().zip(bias.iter()) {
            row.mapv_inplace(|v| v + bo);
        }
    }
    // [O, B, H'W'] → [B, O, H', W'].
    let yt3 = yt
        .into_shape_with_order((g.o, g.b, g.ho * g.wo))
        .expect("standard layout");
    let y = yt3
        .permuted_axes([1, 0, 2])
        .as_standard_layout()
        .into_owned();
    y.into_shape_with_order((g.b, g.o, g.ho, g.wo))
        .expect("standard layout")
}

impl<F: Scalar> Tape<F> {
    /// 2-D convolution: `x [B,C,H,W]`, `w [O,C,kh,kw]`, `b [O]` →
    /// `[B,O,H',W']`, `H' = (H + 2·pad − kh)/stride + 1` (SPEC §3 map CNN).
    pub fn conv2d(&mut self, x: Var, w: Var, b: Option<Var>, stride: usize, pad: usize) -> Var {
        let xv = self
            .value(x)
            .view()
            .into_dimensionality::<Ix4>()
            .expect("conv2d: x must be [B,C,H,W]");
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
        let y = conv2d_forward(xv, wv, bv, stride, pad).into_dyn();
        self.push(
            Op::Conv2d {
                x,
                w,
                b,
                stride,
                pad,
            },
            y,
        )
    }
}

/// conv2d: `db = Σ dY`, `dW = dYᵀ·colsᵀ`, `dX = col2im(Wᵀ·dYᵀ)` with
/// `dYᵀ [O, B·H'·W']`.
pub(crate) fn conv2d_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    gy: Array<F>,
    x: Var,
    w: Var,
    b: Option<Var>,
    stride: usize,
    pad: usize,
) {
    let (xv, wv) = (acc.val(x), acc.val(w));
    let g = Geom::new(xv.shape(), wv.shape(), stride, pad);
    // dY [B,O,H'W'] → dYᵀ [O, B·H'W'].
    let gy3 = gy
        .into_shape_with_order((g.b, g.o, g.ho * g.wo))
        .expect("standard layout");
    let gt = gy3
        .permuted_axes([1, 0, 2])
        .as_standard_layout()
        .into_owned();
    let gt = gt
        .into_shape_with_order((g.o, g.n()))
        .expect("standard layout");
    if let Some(b) = b {
        if acc.wants(b) {
            acc.add(b, gt.sum_axis(Axis(1)).into_dyn());
        }
    }
    let w2: ArrayView2<'_, F> = wv
        .view()
        .into_shape_with_order((g.o, g.k()))
        .expect("standard layout");
    if acc.wants(w) {
        let cols = im2col(xv.as_slice().expect("standard layout"), &g);
        acc.add(w, product_new(gt.view(), cols.t(), wv.raw_dim()));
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
