//! Matrix products through `matrixmultiply` (sgemm/dgemm): `matmul`
//! (`[..., k]·[k, m]`) and batched `bmm`. Backward uses gemm on transposed
//! stride views, never materialised transposes: `dA = dC·Bᵀ`, `dB = Aᵀ·dC`.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{Array2, ArrayView2, ArrayView3, ArrayViewMut2, Axis, Ix2, Ix3, IxDyn};

/// `C ← α·A·B + β·C` for any strides (`A [m,k]`, `B [k,n]`, `C [m,n]`).
/// No copies: strided and transposed views go straight to the gemm kernel.
/// With `beta == 0`, `C` is overwritten without being read.
pub fn gemm<F: Scalar>(
    alpha: F,
    a: ArrayView2<'_, F>,
    b: ArrayView2<'_, F>,
    beta: F,
    mut c: ArrayViewMut2<'_, F>,
) {
    let (m, k) = a.dim();
    let (k2, n) = b.dim();
    assert_eq!(k, k2, "gemm: inner dimensions {m}x{k} · {k2}x{n}");
    assert_eq!(c.dim(), (m, n), "gemm: output shape");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if beta == F::zero() {
            c.fill(F::zero());
        } else {
            c.mapv_inplace(|x| x * beta);
        }
        return;
    }
    let (sa, sb, sc) = (a.strides(), b.strides(), c.strides());
    let (rsa, csa, rsb, csb, rsc, csc) = (sa[0], sa[1], sb[0], sb[1], sc[0], sc[1]);
    let cp = c.as_mut_ptr();
    super::flops::add_gemm(m, k, n, csa, csb);
    // SAFETY: the views are valid for their shapes and strides, and `c` is a
    // unique mutable borrow, so it cannot alias `a` or `b`.
    unsafe {
        F::gemm_raw(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            cp,
            rsc,
            csc,
        );
    }
}

/// `a·b` (`[m,k]·[k,n]`) into a new standard-layout array of `shape`
/// (`m·n` elements), written by gemm with `beta = 0`: no zero-fill first.
pub(crate) fn product_new<F: Scalar, D: ndarray::Dimension>(
    a: ArrayView2<'_, F>,
    b: ArrayView2<'_, F>,
    shape: D,
) -> ndarray::Array<F, D> {
    let ((m, k), (k2, n)) = (a.dim(), b.dim());
    assert_eq!(k, k2, "gemm: inner dimensions {m}x{k} · {k2}x{n}");
    assert_eq!(shape.size(), m * n, "gemm: output size");
    if k == 0 || m * n == 0 {
        return ndarray::Array::zeros(shape);
    }
    let mut out = ndarray::Array::<F, D>::uninit(shape);
    let (sa, sb) = (a.strides(), b.strides());
    let cp = out.as_mut_ptr() as *mut F;
    super::flops::add_gemm(m, k, n, sa[1], sb[1]);
    // SAFETY: `out` is a fresh standard-layout buffer of m·n elements, seen as
    // an [m, n] row-major matrix; with beta = 0 gemm writes every element
    // without reading it, so `assume_init` is sound afterwards.
    unsafe {
        F::gemm_raw(
            m,
            k,
            n,
            F::one(),
            a.as_ptr(),
            sa[0],
            sa[1],
            b.as_ptr(),
            sb[0],
            sb[1],
            F::zero(),
            cp,
            n as isize,
            1,
        );
        out.assume_init()
    }
}

/// `out ← a·b + beta·out` (`a [n,k]`, `b [k,m]`, `out [n,m]`), the no-tape matmul.
pub fn matmul_into<F: Scalar>(
    a: ArrayView2<'_, F>,
    b: ArrayView2<'_, F>,
    out: ArrayViewMut2<'_, F>,
    beta: F,
) {
    gemm(F::one(), a, b, beta, out);
}

/// Affine layer without a tape: `out ← x·w + b` (`x [n,k]`, `w [k,m]`,
/// `b [m]`, `out [n,m]`).
pub fn linear_into<F: Scalar>(
    x: ArrayView2<'_, F>,
    w: ArrayView2<'_, F>,
    b: Option<ndarray::ArrayView1<'_, F>>,
    mut out: ArrayViewMut2<'_, F>,
) {
    match b {
        Some(b) => {
            assert_eq!(b.len(), out.ncols(), "linear_into: bias length");
            out.rows_mut().into_iter().for_each(|mut r| r.assign(&b));
            gemm(F::one(), x, w, F::one(), out);
        }
        None => gemm(F::one(), x, w, F::zero(), out),
    }
}

/// `a·b` into a new array (`[n,k]·[k,m] → [n,m]`).
pub fn matmul<F: Scalar>(a: ArrayView2<'_, F>, b: ArrayView2<'_, F>) -> Array2<F> {
    let dim = ndarray::Ix2(a.nrows(), b.ncols());
    product_new(a, b, dim)
}

/// Batched product `[B,n,k]·[B,k,m] → [B,n,m]` written into `out`
/// (`out ← a·b + beta·out`).
pub fn bmm_into<F: Scalar>(
    a: ArrayView3<'_, F>,
    b: ArrayView3<'_, F>,
    mut out: ndarray::ArrayViewMut3<'_, F>,
    beta: F,
) {
    assert_eq!(a.len_of(Axis(0)), b.len_of(Axis(0)), "bmm: batch sizes");
    for ((ai, bi), oi) in a.outer_iter().zip(b.outer_iter()).zip(out.outer_iter_mut()) {
        gemm(F::one(), ai, bi, beta, oi);
    }
}

/// Views a standard-layout `[..., k]` array as `[rows, k]`.
fn as_rows<F: Scalar>(x: &Array<F>, k: usize) -> ArrayView2<'_, F> {
    let rows = x.shape()[..x.ndim() - 1].iter().product();
    x.view()
        .into_shape_with_order((rows, k))
        .expect("standard layout")
}

impl<F: Scalar> Tape<F> {
    /// Matrix product `a [..., k] · b [k, m] → [..., m]` (leading axes of `a`
    /// are flattened into rows; `[n,k]·[k,m] → [n,m]` is the plain case).
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        let (av, bv) = (self.value(a), self.value(b));
        assert!(
            av.ndim() >= 1 && bv.ndim() == 2,
            "matmul: shapes {:?} · {:?}",
            av.shape(),
            bv.shape()
        );
        let (k, m) = (bv.shape()[0], bv.shape()[1]);
        assert_eq!(
            av.shape()[av.ndim() - 1],
            k,
            "matmul: shapes {:?} · {:?}",
            av.shape(),
            bv.shape()
        );
        let mut shape = av.shape().to_vec();
        *shape.last_mut().expect("ndim >= 1") = m;
        let b2 = bv.view().into_dimensionality::<Ix2>().expect("2-D");
        let out = product_new(as_rows(av, k), b2, IxDyn(&shape));
        self.push(Op::Matmul { a, b }, out)
    }

    /// Batched matrix product `[B,n,k] · [B,k,m] → [B,n,m]`.
    pub fn bmm(&mut self, a: Var, b: Var) -> Var {
        let (av, bv) = (self.value(a), self.value(b));
        let a3 = av
            .view()
            .into_dimensionality::<Ix3>()
            .expect("bmm: a must be [B,n,k]");
        let b3 = bv
            .view()
            .into_dimensionality::<Ix3>()
            .expect("bmm: b must be [B,k,m]");
        let (bs, n, k) = a3.dim();
        let (bs2, k2, m) = b3.dim();
        assert!(
            bs == bs2 && k == k2,
            "bmm: shapes {:?} · {:?}",
            av.shape(),
            bv.shape()
        );
        let mut out = Array::zeros(IxDyn(&[bs, n, m]));
        bmm_into(
            a3,
            b3,
            out.view_mut().into_dimensionality::<Ix3>().expect("3-D"),
            F::zero(),
        );
        self.push(Op::Bmm { a, b }, out)
    }
}

/// Activation fused into [`Tape::linear`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    /// `y = xW + b`.
    Identity,
    /// `y = max(xW + b, 0)`.
    Relu,
    /// `y = tanh(xW + b)`.
    Tanh,
}

impl<F: Scalar> Tape<F> {
    /// Fused affine layer `y = act(x·w + b)`: `x [..., k]`, `w [k, m]`, `b [m]`
    /// → `[..., m]`, one node instead of matmul + add (+ activation). Same
    /// values as the unfused ops up to the bias being added inside the gemm.
    pub fn linear(&mut self, x: Var, w: Var, b: Option<Var>, act: Act) -> Var {
        let (xv, wv) = (self.value(x), self.value(w));
        assert!(
            xv.ndim() >= 1 && wv.ndim() == 2 && xv.shape()[xv.ndim() - 1] == wv.shape()[0],
            "linear: shapes {:?} · {:?}",
            xv.shape(),
            wv.shape()
        );
        let (k, m) = (wv.shape()[0], wv.shape()[1]);
        let mut shape = xv.shape().to_vec();
        *shape.last_mut().expect("ndim >= 1") = m;
        let w2 = wv.view().into_dimensionality::<Ix2>().expect("2-D");
        let mut out = match b {
            None => product_new(as_rows(xv, k), w2, IxDyn(&shape)),
            Some(b) => {
                let bv = self.value(b);
                assert_eq!(bv.shape(), [m], "linear: bias shape");
                let bl = bv.as_slice().expect("standard layout");
                let rows: usize = shape[..shape.len() - 1].iter().product();
                let mut data = Vec::with_capacity(rows * m);
                for _ in 0..rows {
                    data.extend_from_slice(bl);
                }
                let mut out = Array::from_shape_vec(IxDyn(&shape), data).expect("rows·m");
                {
                    let o2 = out
                        .view_mut()
                        .into_shape_with_order((rows, m))
                        .expect("standard layout");
                    gemm(F::one(), as_rows(xv, k), w2, F::one(), o2);
                }
                out
            }
        };
        let o = out.as_slice_mut().expect("standard layout");
        match act {
            Act::Identity => {}
            Act::Relu => o
                .iter_mut()
                .for_each(|v| *v = if *v > F::zero() { *v } else { F::zero() }),
            Act::Tanh => o.iter_mut().for_each(|v| *v = v.tanh()),
        }
        self.push(Op::Linear { x, w, b, act }, out)
    }
}

/// linear: `G ← G ⊙ act'(y)`, `db = Σ_rows G`, `dW = xᵀ·G`, `dx = G·Wᵀ`.
pub(crate) fn linear_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    x: Var,
    w: Var,
    b: Option<Var>,
    act: Act,
    out: Var,
) {
    let y = acc.val(out).as_slice().expect("standard layout");
    {
        let gl = g.as_slice_mut().expect("standard layout");
        match act {
            Act::Identity => {}
            // Select, not a branch: exact 0 even if g is not finite.
            Act::Relu => gl.iter_mut().zip(y).for_each(|(g, &y)| {
                *g = if y > F::zero() { *g } else { F::zero() };
            }),
            Act::Tanh => gl
                .iter_mut()
                .zip(y)
                .for_each(|(g, &y)| *g *= F::one() - y * y),
        }
    }
    let (xv, wv) = (acc.val(x), acc.val(w));
    let (k, m) = (wv.shape()[0], wv.shape()[1]);
    if let Some(b) = b {
        if acc.wants(b) {
            let mut db = vec![F::zero(); m];
            for row in g.as_slice().expect("standard layout").chunks_exact(m) {
                db.iter_mut().zip(row).for_each(|(d, &v)| *d += v);
            }
            acc.add(b, Array::from_shape_vec(IxDyn(&[m]), db).expect("[m]"));
        }
    }
    let w2 = wv.view().into_dimensionality::<Ix2>().expect("2-D");
    let g2 = as_rows(&g, m);
    if acc.wants(w) {
        acc.add(w, product_new(as_rows(xv, k).t(), g2, IxDyn(&[k, m])));
    }
    if acc.wants(x) {
        acc.add(x, product_new(g2, w2.t(), xv.raw_dim()));
    }
}

/// matmul: `dA = dC·Bᵀ`, `dB = Aᵀ·dC` (rows of `a` flattened).
pub(crate) fn matmul_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, b: Var) {
    let (av, bv) = (acc.val(a), acc.val(b));
    let (k, m) = (bv.shape()[0], bv.shape()[1]);
    let b2 = bv.view().into_dimensionality::<Ix2>().expect("2-D");
    let g2 = as_rows(&g, m);
    if acc.wants(b) {
        acc.add(b, product_new(as_rows(av, k).t(), g2, IxDyn(&[k, m])));
    }
    if acc.wants(a) {
        acc.add(a, product_new(g2, b2.t(), av.raw_dim()));
    }
}

/// bmm: per batch `dA_i = dC_i·B_iᵀ`, `dB_i = A_iᵀ·dC_i`.
pub(crate) fn bmm_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, b: Var) {
    let (av, bv) = (acc.val(a), acc.val(b));
    let a3 = av.view().into_dimensionality::<Ix3>().expect("3-D");
    let b3 = bv.view().into_dimensionality::<Ix3>().expect("3-D");
    let g3 = g.view().into_dimensionality::<Ix3>().expect("3-D");
    if acc.wants(b) {
        let mut db = Array::zeros(bv.raw_dim());
        let mut db3 = db.view_mut().into_dimensionality::<Ix3>().expect("3-D");
        for ((ai, gi), dbi) in a3
            .outer_iter()
            .zip(g3.outer_iter())
            .zip(db3.outer_iter_mut())
        {
            gemm(F::one(), ai.t(), gi, F::zero(), dbi);
        }
        acc.add(b, db);
    }
    if acc.wants(a) {
        let mut da = Array::zeros(av.raw_dim());
        let mut da3 = da.view_mut().into_dimensionality::<Ix3>().expect("3-D");
        for ((gi, bi), dai) in g3
            .outer_iter()
            .zip(b3.outer_iter())
            .zip(da3.outer_iter_mut())
        {
            gemm(F::one(), gi, bi.t(), F::zero(), dai);
        }
        acc.add(a, da);
    }
}
