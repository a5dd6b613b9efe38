//! Shape ops: reshape, transpose (swap two axes), concat, slice_axis.
//! Outputs are copied into standard layout; backward maps the gradient back.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{Axis, IxDyn, Slice};

impl<F: Scalar> Tape<F> {
    /// Same elements (row-major order), new shape with the same element count.
    pub fn reshape(&mut self, a: Var, shape: &[usize]) -> Var {
        let v = self.value(a).clone();
        let n = v.len();
        let v = v
            .into_shape_with_order(IxDyn(shape))
            .unwrap_or_else(|_| panic!("reshape: {n} elements into {shape:?}"));
        self.push(Op::Reshape { a }, v)
    }

    /// Swaps axes `ax0` and `ax1` (`[.., n, .., m, ..] → [.., m, .., n, ..]`).
    pub fn transpose(&mut self, a: Var, ax0: usize, ax1: usize) -> Var {
        let mut view = self.value(a).view();
        view.swap_axes(ax0, ax1);
        let v = view.as_standard_layout().into_owned();
        self.push(Op::Transpose { a, ax0, ax1 }, v)
    }

    /// Joins `parts` along `axis` (all other axes equal).
    pub fn concat(&mut self, parts: &[Var], axis: usize) -> Var {
        assert!(!parts.is_empty(), "concat of nothing");
        let views: Vec<_> = parts.iter().map(|&p| self.value(p).view()).collect();
        let v =
            ndarray::concatenate(Axis(axis), &views).expect("concat: shapes differ off the axis");
        self.push(
            Op::Concat {
                parts: parts.to_vec(),
                axis,
            },
            v,
        )
    }

    /// `a[.., start..end, ..]` along `axis`.
    pub fn slice_axis(&mut self, a: Var, axis: usize, start: usize, end: usize) -> Var {
        let x = self.value(a);
        assert!(
            start <= end && end <= x.shape()[axis],
            "slice_axis: {start}..{end} of {:?}",
            x.shape()
        );
        let v = x.slice_axis(Axis(axis), Slice::from(start..end)).to_owned();
        self.push(
            Op::SliceAxis {
                a,
                axis,
                start,
                end,
            },
            v,
        )
    }
}

/// reshape: `ga = reshape(g, shape(a))` (free).
pub(crate) fn reshape_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var) {
    let shape = acc.val(a).raw_dim();
    acc.add(a, g.into_shape_with_order(shape).expect("standard layout"));
}

/// transpose: `ga = swap(g, ax0, ax1)`.
pub(crate) fn transpose_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    ax0: usize,
    ax1: usize,
) {
    let mut g = g;
    g.swap_axes(ax0, ax1);
    acc.add(a, g.as_standard_layout().into_owned());
}

/// concat: each part gets its slice of `g`.
pub(crate) fn concat_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    parts: &[Var],
    axis: usize,
) {
    let mut start = 0;
    for &p in parts {
        let len = acc.val(p).shape()[axis];
        if acc.wants(p) {
            acc.add(
                p,
                g.slice_axis(Axis(axis), Slice::from(start..start + len))
                    .to_owned(),
            );
        }
        start += len;
    }
}

/// slice_axis: `ga` is zero except `g` in the slice.
pub(crate) fn slice_axis_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    axis: usize,
    start: usize,
    end: usize,
) {
    let mut ga = Array::zeros(acc.val(a).raw_dim());
    ga.slice_axis_mut(Axis(axis), Slice::from(start..end))
        .assign(&g);
    acc.add(a, ga);
}
