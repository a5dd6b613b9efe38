//! Indexing ops: index_select (rows may repeat) and gather
//! (`take_along_axis`). Backward scatter-adds the gradient.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{ArrayD, Axis, Zip};

impl<F: Scalar> Tape<F> {
    /// Picks indices `idx` along `axis`: `[.., n, ..] → [.., idx.len(), ..]`.
    /// Indices may repeat (their gradients add up).
    pub fn index_select(&mut self, a: Var, axis: usize, idx: &[usize]) -> Var {
        let x = self.value(a);
        let n = x.shape()[axis];
        assert!(
            idx.iter().all(|&i| i < n),
            "index_select: index out of 0..{n}"
        );
        let v = x.select(Axis(axis), idx);
        self.push(
            Op::IndexSelect {
                a,
                axis,
                idx: idx.to_vec(),
            },
            v,
        )
    }

    /// `take_along_axis`: `out[.., j, ..] = a[.., idx[.., j, ..], ..]`.
    /// `idx` has `a`'s shape except along `axis` (any length there).
    pub fn gather(&mut self, a: Var, axis: usize, idx: &ArrayD<usize>) -> Var {
        let x = self.value(a);
        check_gather_shape(x.shape(), idx.shape(), axis);
        let n = x.shape()[axis];
        let mut out = Array::zeros(idx.raw_dim());
        Zip::from(out.lanes_mut(Axis(axis)))
            .and(x.lanes(Axis(axis)))
            .and(idx.lanes(Axis(axis)))
            .for_each(|mut o, xl, il| {
                for (o, &i) in o.iter_mut().zip(il.iter()) {
                    assert!(i < n, "gather: index {i} out of 0..{n}");
                    *o = xl[i];
                }
            });
        self.push(
            Op::Gather {
                a,
                axis,
                idx: idx.clone(),
            },
            out,
        )
    }
}

fn check_gather_shape(x: &[usize], idx: &[usize], axis: usize) {
    let ok =
        x.len() == idx.len() && axis < x.len() && (0..x.len()).all(|d| d == axis || x[d] == idx[d]);
    assert!(
        ok,
        "gather: index shape {idx:?} does not fit {x:?} along axis {axis}"
    );
}

/// index_select: `ga[.., idx[k], ..] += g[.., k, ..]`.
pub(crate) fn index_select_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    axis: usize,
    idx: &[usize],
) {
    let mut ga = Array::zeros(acc.val(a).raw_dim());
    for (k, &i) in idx.iter().enumerate() {
        let mut dst = ga.index_axis_mut(Axis(axis), i);
        dst += &g.index_axis(Axis(axis), k);
    }
    acc.add(a, ga);
}

/// gather: `ga[.., idx[.., j, ..], ..] += g[.., j, ..]`.
pub(crate) fn gather_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    axis: usize,
    idx: &ArrayD<usize>,
) {
    let mut ga = Array::zeros(acc.val(a).raw_dim());
    Zip::from(ga.lanes_mut(Axis(axis)))
        .and(g.lanes(Axis(axis)))
        .and(idx.lanes(Axis(axis)))
        .for_each(|mut dl, gl, il| {
            for (&gv, &i) in gl.iter().zip(il.iter()) {
                dl[i] += gv;
            }
        });
    acc.add(a, ga);
}
