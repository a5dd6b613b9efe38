//! Binary elementwise ops with numpy broadcasting (add, sub, mul, div,
//! minimum, maximum) and the scalar ops (neg, add_scalar, mul_scalar).
//! Backward of a broadcast operand sums the gradient over its broadcast axes.

use super::broadcast::{bcast_strides, sum_into, zip3};
use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{ArrayViewD, IxDyn, Zip};

/// Numpy broadcast shape of `a` and `b` (trailing axes aligned; a size-1 axis
/// stretches). Panics if the shapes are incompatible.
pub fn broadcast_shape(a: &[usize], b: &[usize]) -> IxDyn {
    let n = a.len().max(b.len());
    let mut out = vec![0; n];
    for (i, o) in out.iter_mut().enumerate() {
        let da = if i + a.len() >= n {
            a[i + a.len() - n]
        } else {
            1
        };
        let db = if i + b.len() >= n {
            b[i + b.len() - n]
        } else {
            1
        };
        *o = match (da, db) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => panic!("cannot broadcast shapes {a:?} and {b:?}"),
        };
    }
    IxDyn(&out)
}

/// `f(a, b)` elementwise with broadcasting; output in standard layout.
pub fn binary_map<F: Scalar>(a: &Array<F>, b: &Array<F>, f: impl Fn(F, F) -> F) -> Array<F> {
    if a.shape() == b.shape() {
        Zip::from(a).and(b).map_collect(|&x, &y| f(x, y))
    } else {
        let mut out = Array::zeros(broadcast_shape(a.shape(), b.shape()));
        zip_broadcast(&mut out, a, b, |o, x, y| *o = f(x, y));
        out
    }
}

/// `f(&mut out, a, b)` elementwise, `a` and `b` broadcast to `out`'s shape.
pub(crate) fn zip_broadcast<F: Scalar>(
    out: &mut Array<F>,
    a: &Array<F>,
    b: &Array<F>,
    f: impl Fn(&mut F, F, F),
) {
    let shape = out.shape().to_vec();
    let (a, b) = (a.as_standard_layout(), b.as_standard_layout());
    let (sa, sb) = (
        bcast_strides(a.shape(), &shape),
        bcast_strides(b.shape(), &shape),
    );
    let (al, bl) = (
        a.as_slice().expect("standard"),
        b.as_slice().expect("standard"),
    );
    let ol = out.as_slice_mut().expect("standard layout output");
    if a.shape() == &shape[..] && b.shape() == &shape[..] {
        let n = [ol.len()];
        zip3(&n, ol, (al, &[1]), (bl, &[1]), &f);
    } else {
        zip3(&shape, ol, (al, &sa), (bl, &sb), &f);
    }
}

/// `f(&mut g, x)` elementwise, `x` broadcast to `g`'s shape.
fn zip_broadcast_inplace<F: Scalar>(g: &mut Array<F>, x: &Array<F>, f: impl Fn(&mut F, F)) {
    if g.shape() == x.shape() {
        Zip::from(g).and(x).for_each(|g, &x| f(g, x));
    } else {
        zip_broadcast(g, x, x, |g, x, _| f(g, x));
    }
}

/// Sums `g` down to `shape` (the inverse of broadcasting `shape` up to
/// `g.shape()`): over extra leading axes and over axes where `shape` is 1.
/// Moves `g` through unchanged when the shapes already agree.
pub fn reduce_to_shape<F: Scalar>(g: Array<F>, shape: &[usize]) -> Array<F> {
    if g.shape() == shape {
        g
    } else {
        reduce_view_to_shape(g.view(), shape)
    }
}

/// As [`reduce_to_shape`] but from a view (always allocates).
pub fn reduce_view_to_shape<F: Scalar>(g: ArrayViewD<'_, F>, shape: &[usize]) -> Array<F> {
    if g.shape() == shape {
        return g.to_owned();
    }
    let g = g.as_standard_layout();
    let mut out = Array::zeros(IxDyn(shape));
    let so = bcast_strides(shape, g.shape());
    sum_into(
        g.shape(),
        g.as_slice().expect("standard"),
        out.as_slice_mut().expect("standard"),
        &so,
    );
    out
}

impl<F: Scalar> Tape<F> {
    /// `a + b` with broadcasting. Shapes broadcast as in numpy, e.g. `[3,1,4] + [2,1] → [3,2,4]`.
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(self.value(a), self.value(b), |x, y| x + y);
        self.push(Op::Add { a, b }, v)
    }

    /// `a - b` with broadcasting.
    pub fn sub(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(self.value(a), self.value(b), |x, y| x - y);
        self.push(Op::Sub { a, b }, v)
    }

    /// `a ⊙ b` with broadcasting.
    pub fn mul(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(self.value(a), self.value(b), |x, y| x * y);
        self.push(Op::Mul { a, b }, v)
    }

    /// `a / b` with broadcasting.
    pub fn div(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(self.value(a), self.value(b), |x, y| x / y);
        self.push(Op::Div { a, b }, v)
    }

    /// Elementwise `min(a, b)` with broadcasting; on ties the gradient goes to `a`.
    pub fn minimum(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(
            self.value(a),
            self.value(b),
            |x, y| if x <= y { x } else { y },
        );
        self.push(Op::Minimum { a, b }, v)
    }

    /// Elementwise `max(a, b)` with broadcasting; on ties the gradient goes to `a`.
    pub fn maximum(&mut self, a: Var, b: Var) -> Var {
        let v = binary_map(
            self.value(a),
            self.value(b),
            |x, y| if x >= y { x } else { y },
        );
        self.push(Op::Maximum { a, b }, v)
    }

    /// `-a`.
    pub fn neg(&mut self, a: Var) -> Var {
        let v = self.value(a).mapv(|x| -x);
        self.push(Op::Neg { a }, v)
    }

    /// `a + s`.
    pub fn add_scalar(&mut self, a: Var, s: F) -> Var {
        let v = self.value(a).mapv(|x| x + s);
        self.push(Op::AddScalar { a, s: s.to_f64() }, v)
    }

    /// `a · s`.
    pub fn mul_scalar(&mut self, a: Var, s: F) -> Var {
        let v = self.value(a).mapv(|x| x * s);
        self.push(Op::MulScalar { a, s: s.to_f64() }, v)
    }
}

/// add/sub: `ga = Σ_bcast g`, `gb = ±Σ_bcast g` (minus when `negate_b`).
pub(crate) fn add_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    b: Var,
    negate_b: bool,
) {
    let (sa, sb) = (acc.val(a).shape(), acc.val(b).shape());
    let sign = |mut g: Array<F>| {
        if negate_b {
            g.mapv_inplace(|x| -x);
        }
        g
    };
    match (acc.wants(a), acc.wants(b)) {
        (true, true) => {
            // Reduce b's share from a view: no clone of g when b is broadcast.
            acc.add(b, sign(reduce_view_to_shape(g.view(), sb)));
            acc.add(a, reduce_to_shape(g, sa));
        }
        (true, false) => acc.add(a, reduce_to_shape(g, sa)),
        (false, true) => acc.add(b, sign(reduce_to_shape(g, sb))),
        (false, false) => {}
    }
}

/// Runs `rule_a` / `rule_b` on the gradient for the operands that want one,
/// cloning `g` only when both do.
fn binary_rule<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    b: Var,
    rule_a: impl FnOnce(Array<F>) -> Array<F>,
    rule_b: impl FnOnce(Array<F>) -> Array<F>,
) {
    match (acc.wants(a), acc.wants(b)) {
        (true, true) => {
            let gb = rule_b(g.clone());
            acc.add(b, gb);
            acc.add(a, rule_a(g));
        }
        (true, false) => acc.add(a, rule_a(g)),
        (false, true) => acc.add(b, rule_b(g)),
        (false, false) => {}
    }
}

/// mul: `ga = Σ_bcast g⊙b`, `gb = Σ_bcast g⊙a`.
pub(crate) fn mul_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, b: Var) {
    let (av, bv) = (acc.val(a), acc.val(b));
    let rule_a = |mut g: Array<F>| {
        zip_broadcast_inplace(&mut g, bv, |g, b| *g *= b);
        reduce_to_shape(g, av.shape())
    };
    let rule_b = |mut g: Array<F>| {
        zip_broadcast_inplace(&mut g, av, |g, a| *g *= a);
        reduce_to_shape(g, bv.shape())
    };
    binary_rule(acc, g, a, b, rule_a, rule_b);
}

/// div, `y = a/b`: `ga = Σ_bcast g/b`, `gb = −Σ_bcast g⊙y/b`.
pub(crate) fn div_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, b: Var, out: Var) {
    let (av, bv, y) = (acc.val(a), acc.val(b), acc.val(out));
    let rule_a = |mut g: Array<F>| {
        zip_broadcast_inplace(&mut g, bv, |g, b| *g /= b);
        reduce_to_shape(g, av.shape())
    };
    let rule_b = |mut g: Array<F>| {
        zip_broadcast(&mut g, y, bv, |g, y, b| *g = -*g * y / b);
        reduce_to_shape(g, bv.shape())
    };
    binary_rule(acc, g, a, b, rule_a, rule_b);
}

/// minimum/maximum: the gradient goes to the selected operand (`a` on ties).
pub(crate) fn min_max_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    b: Var,
    is_max: bool,
) {
    let (av, bv) = (acc.val(a), acc.val(b));
    // Keep g where the selected operand is `a` (for a) or `b` (for b).
    let keep = |mut g: Array<F>, for_a: bool| {
        zip_broadcast(&mut g, av, bv, |g, x, y| {
            let picks_a = if is_max { x >= y } else { x <= y };
            *g = if picks_a == for_a { *g } else { F::zero() };
        });
        reduce_to_shape(g, if for_a { av.shape() } else { bv.shape() })
    };
    binary_rule(acc, g, a, b, |g| keep(g, true), |g| keep(g, false));
}

/// neg: `ga = −g`.
pub(crate) fn neg_backward<F: Scalar>(acc: &mut Acc<'_, F>, mut g: Array<F>, a: Var) {
    g.mapv_inplace(|x| -x);
    acc.add(a, g);
}

/// mul_scalar: `ga = s·g`.
pub(crate) fn mul_scalar_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    s: f64,
) {
    let s = F::from_f64(s);
    g.mapv_inplace(|x| x * s);
    acc.add(a, g);
}
