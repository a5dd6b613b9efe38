//! Reductions: sum/mean over one axis (optionally keeping it) and over all
//! elements. Backward broadcasts the gradient back over the reduced axes.

use super::broadcast::{bcast_strides, broadcast_copy, sum_into};
use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{arr0, Axis, Dimension};

impl<F: Scalar> Tape<F> {
    /// Sum over `axis`: `[.., n, ..] → [.., ..]` (or `[.., 1, ..]` with `keepdim`).
    pub fn sum_axis(&mut self, a: Var, axis: usize, keepdim: bool) -> Var {
        let v = reduce_axis(self.value(a), axis, keepdim, false);
        self.push(Op::SumAxis { a, axis, keepdim }, v)
    }

    /// Mean over `axis` (same shapes as [`Tape::sum_axis`]).
    pub fn mean_axis(&mut self, a: Var, axis: usize, keepdim: bool) -> Var {
        let v = reduce_axis(self.value(a), axis, keepdim, true);
        self.push(Op::MeanAxis { a, axis, keepdim }, v)
    }

    /// Sum of all elements → shape `[]`.
    pub fn sum_all(&mut self, a: Var) -> Var {
        let v = arr0(self.value(a).sum()).into_dyn();
        self.push(Op::SumAll { a }, v)
    }

    /// Mean of all elements → shape `[]` (NaN for an empty tensor).
    pub fn mean_all(&mut self, a: Var) -> Var {
        let x = self.value(a);
        let v = arr0(x.sum() / F::from_f64(x.len() as f64)).into_dyn();
        self.push(Op::MeanAll { a }, v)
    }
}

fn reduce_axis<F: Scalar>(x: &Array<F>, axis: usize, keepdim: bool, mean: bool) -> Array<F> {
    assert!(
        axis < x.ndim(),
        "reduce: axis {axis} of shape {:?}",
        x.shape()
    );
    let mut kept = x.raw_dim();
    kept[axis] = 1;
    let x = x.as_standard_layout();
    let mut s = Array::zeros(kept.clone());
    let so = bcast_strides(kept.slice(), x.shape());
    sum_into(
        x.shape(),
        x.as_slice().expect("standard"),
        s.as_slice_mut().expect("standard"),
        &so,
    );
    if mean {
        let n = F::from_f64(x.shape()[axis] as f64);
        s.mapv_inplace(|v| v / n);
    }
    if keepdim {
        s
    } else {
        s.remove_axis(Axis(axis))
    }
}

/// sum_axis/mean_axis: `ga = broadcast(g over axis)` (`/ n` for the mean).
pub(crate) fn sum_axis_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    axis: usize,
    keepdim: bool,
    mean: bool,
) {
    let x = acc.val(a);
    let g = if keepdim {
        g
    } else {
        g.insert_axis(Axis(axis))
    };
    let mut ga = Array::zeros(x.raw_dim());
    let ss = bcast_strides(g.shape(), x.shape());
    let gl = g.as_slice().expect("standard");
    broadcast_copy(x.shape(), gl, &ss, ga.as_slice_mut().expect("standard"));
    if mean {
        let n = F::from_f64(x.shape()[axis] as f64);
        ga.mapv_inplace(|v| v / n);
    }
    acc.add(a, ga);
}

/// sum_all/mean_all: `ga = g` everywhere (`/ len` for the mean).
pub(crate) fn sum_all_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, mean: bool) {
    let x = acc.val(a);
    let mut s = g.iter().copied().next().expect("one element");
    if mean {
        s /= F::from_f64(x.len() as f64);
    }
    acc.add(a, Array::from_elem(x.raw_dim(), s));
}
