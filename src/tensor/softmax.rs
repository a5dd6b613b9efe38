//! Masked softmax and log-softmax over one axis (the categorical head and
//! the GAT attention α over {i} ∪ neighbours, SPEC §3).
//!
//! Mask convention: `true` = keep. A masked entry has softmax exactly 0,
//! log-softmax exactly [`MASKED_LOG_PROB`] (finite), and gets gradient
//! exactly 0. A fully masked lane gives softmax zeros and log-softmax
//! `MASKED_LOG_PROB` everywhere — never NaN.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{ArrayD, ArrayView1, ArrayViewD, ArrayViewMut1, ArrayViewMutD, Axis, Zip};

/// Log-probability written for masked entries: finite, and `exp` of it is 0.
pub const MASKED_LOG_PROB: f64 = -1.0e9;

#[inline]
fn kept(mask: Option<&ArrayView1<'_, bool>>, i: usize) -> bool {
    mask.is_none_or(|m| m[i])
}

/// Max over kept entries, or `None` if every entry is masked.
#[inline]
fn kept_max<F: Scalar>(
    row: &ArrayViewMut1<'_, F>,
    mask: Option<&ArrayView1<'_, bool>>,
) -> Option<F> {
    let mut mx: Option<F> = None;
    for (i, &v) in row.iter().enumerate() {
        if kept(mask, i) {
            mx = Some(match mx {
                Some(m) if m >= v => m,
                _ => v,
            });
        }
    }
    mx
}

/// Softmax of one lane in place: `y_i = e^{x_i − max} / Σ_kept e^{x_j − max}`
/// for kept entries, exactly 0 for masked ones (all zeros if none is kept).
pub fn softmax_masked_inplace<F: Scalar>(
    mut row: ArrayViewMut1<'_, F>,
    mask: Option<ArrayView1<'_, bool>>,
) {
    let mask = mask.as_ref();
    if let Some(m) = mask {
        assert_eq!(m.len(), row.len(), "softmax mask length");
    }
    let Some(mx) = kept_max(&row, mask) else {
        row.fill(F::zero());
        return;
    };
    let mut s = F::zero();
    for (i, v) in row.iter_mut().enumerate() {
        if kept(mask, i) {
            *v = (*v - mx).exp();
            s += *v;
        } else {
            *v = F::zero();
        }
    }
    let inv = F::one() / s;
    row.mapv_inplace(|v| v * inv);
}

/// Log-softmax of one lane in place: `x_i − max − ln Σ_kept e^{x_j − max}`
/// for kept entries, [`MASKED_LOG_PROB`] for masked ones.
pub fn log_softmax_masked_inplace<F: Scalar>(
    mut row: ArrayViewMut1<'_, F>,
    mask: Option<ArrayView1<'_, bool>>,
) {
    let mask = mask.as_ref();
    if let Some(m) = mask {
        assert_eq!(m.len(), row.len(), "log_softmax mask length");
    }
    let masked = F::from_f64(MASKED_LOG_PROB);
    let Some(mx) = kept_max(&row, mask) else {
        row.fill(masked);
        return;
    };
    let mut s = F::zero();
    for (i, &v) in row.iter().enumerate() {
        if kept(mask, i) {
            s += (v - mx).exp();
        }
    }
    let shift = mx + s.ln();
    for (i, v) in row.iter_mut().enumerate() {
        *v = if kept(mask, i) { *v - shift } else { masked };
    }
}

/// Applies a lane kernel along `axis` of `x`, with `mask` broadcast to `x`'s shape.
fn along_axis<F: Scalar>(
    mut x: ArrayViewMutD<'_, F>,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
    kernel: impl Fn(ArrayViewMut1<'_, F>, Option<ArrayView1<'_, bool>>),
) {
    assert!(
        axis < x.ndim(),
        "softmax: axis {axis} of shape {:?}",
        x.shape()
    );
    match mask {
        None => x
            .lanes_mut(Axis(axis))
            .into_iter()
            .for_each(|l| kernel(l, None)),
        Some(m) => {
            let mb = broadcast_mask(m, x.shape());
            Zip::from(x.lanes_mut(Axis(axis)))
                .and(mb.lanes(Axis(axis)))
                .for_each(|l, ml| kernel(l, Some(ml)));
        }
    }
}

fn broadcast_mask<'m>(m: &'m ArrayD<bool>, shape: &[usize]) -> ArrayViewD<'m, bool> {
    m.broadcast(shape).unwrap_or_else(|| {
        panic!(
            "softmax: mask {:?} does not broadcast to {:?}",
            m.shape(),
            shape
        )
    })
}

/// Softmax over `axis` of an n-d array in place (mask broadcast to `x`).
pub fn softmax_axis_inplace<F: Scalar>(
    x: ArrayViewMutD<'_, F>,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
) {
    along_axis(x, axis, mask, softmax_masked_inplace);
}

/// Log-softmax over `axis` of an n-d array in place (mask broadcast to `x`).
pub fn log_softmax_axis_inplace<F: Scalar>(
    x: ArrayViewMutD<'_, F>,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
) {
    along_axis(x, axis, mask, log_softmax_masked_inplace);
}

impl<F: Scalar> Tape<F> {
    /// Masked softmax over `axis`; `mask` (true = keep) has `a`'s shape or
    /// broadcasts to it. Masked entries are exactly 0 (SPEC §3 attention α,
    /// categorical head).
    pub fn softmax(&mut self, a: Var, axis: usize, mask: Option<&ArrayD<bool>>) -> Var {
        let mut v = self.value(a).clone();
        softmax_axis_inplace(v.view_mut(), axis, mask);
        self.push(
            Op::Softmax {
                a,
                axis,
                mask: mask.cloned(),
            },
            v,
        )
    }

    /// Masked log-softmax over `axis`; masked entries are [`MASKED_LOG_PROB`].
    pub fn log_softmax(&mut self, a: Var, axis: usize, mask: Option<&ArrayD<bool>>) -> Var {
        let mut v = self.value(a).clone();
        log_softmax_axis_inplace(v.view_mut(), axis, mask);
        self.push(
            Op::LogSoftmax {
                a,
                axis,
                mask: mask.cloned(),
            },
            v,
        )
    }
}

/// Runs a backward lane rule `(g, y, mask)` along `axis`.
fn backward_lanes<F: Scalar>(
    g: &mut Array<F>,
    y: &Array<F>,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
    rule: impl Fn(ArrayViewMut1<'_, F>, ArrayView1<'_, F>, Option<&ArrayView1<'_, bool>>),
) {
    match mask {
        None => Zip::from(g.lanes_mut(Axis(axis)))
            .and(y.lanes(Axis(axis)))
            .for_each(|gl, yl| rule(gl, yl, None)),
        Some(m) => {
            let mb = broadcast_mask(m, y.shape());
            Zip::from(g.lanes_mut(Axis(axis)))
                .and(y.lanes(Axis(axis)))
                .and(mb.lanes(Axis(axis)))
                .for_each(|gl, yl, ml| rule(gl, yl, Some(&ml)));
        }
    }
}

/// softmax: `dx_i = y_i (g_i − Σ_kept g_j y_j)`; masked `dx_i = 0` exactly.
pub(crate) fn softmax_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
    out: Var,
) {
    let y = acc.val(out);
    backward_lanes(&mut g, y, axis, mask, |mut gl, yl, ml| {
        let mut dot = F::zero();
        for (i, (&gv, &yv)) in gl.iter().zip(yl.iter()).enumerate() {
            if kept(ml, i) {
                dot += gv * yv;
            }
        }
        for (i, (gv, &yv)) in gl.iter_mut().zip(yl.iter()).enumerate() {
            *gv = if kept(ml, i) {
                yv * (*gv - dot)
            } else {
                F::zero()
            };
        }
    });
    acc.add(a, g);
}

/// log_softmax: `dx_i = g_i − e^{y_i} Σ_kept g_j`; masked `dx_i = 0` exactly.
pub(crate) fn log_softmax_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    axis: usize,
    mask: Option<&ArrayD<bool>>,
    out: Var,
) {
    let y = acc.val(out);
    backward_lanes(&mut g, y, axis, mask, |mut gl, yl, ml| {
        let mut sum = F::zero();
        for (i, &gv) in gl.iter().enumerate() {
            if kept(ml, i) {
                sum += gv;
            }
        }
        for (i, (gv, &yv)) in gl.iter_mut().zip(yl.iter()).enumerate() {
            *gv = if kept(ml, i) {
                *gv - yv.exp() * sum
            } else {
                F::zero()
            };
        }
    });
    acc.add(a, g);
}
