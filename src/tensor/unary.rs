//! Elementwise unary ops: exp, log, sqrt, square, tanh, relu, leaky_relu,
//! elu, sigmoid, clamp. Each has an in-place kernel (also used by the no-tape
//! inference path, see [`super::kernels`]) and a backward rule that scales the
//! incoming gradient in place.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{ArrayViewMut, Dimension, Zip};

/// `x ← max(x, 0)` in place.
pub fn relu_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>) {
    let zero = F::zero();
    x.mapv_inplace(|v| if v > zero { v } else { zero });
}

/// `x ← tanh x` in place.
pub fn tanh_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>) {
    x.mapv_inplace(Scalar::tanh);
}

/// `x ← 1/(1+e^−x)` in place (stable for large |x|).
pub fn sigmoid_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>) {
    x.mapv_inplace(sigmoid);
}

/// `x ← x if x > 0 else slope·x` in place (paper Eq. for ζ uses slope 0.2).
pub fn leaky_relu_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>, slope: F) {
    let zero = F::zero();
    x.mapv_inplace(|v| if v > zero { v } else { slope * v });
}

/// `x ← x if x > 0 else alpha·(e^x − 1)` in place.
pub fn elu_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>, alpha: F) {
    let zero = F::zero();
    x.mapv_inplace(|v| {
        if v > zero {
            v
        } else {
            alpha * (v.exp() - F::one())
        }
    });
}

/// `x ← min(max(x, lo), hi)` in place.
pub fn clamp_inplace<F: Scalar, D: Dimension>(mut x: ArrayViewMut<'_, F, D>, lo: F, hi: F) {
    x.mapv_inplace(|v| clamp(v, lo, hi));
}

#[inline]
fn sigmoid<F: Scalar>(v: F) -> F {
    let one = F::one();
    if v >= F::zero() {
        one / (one + (-v).exp())
    } else {
        let e = v.exp();
        e / (one + e)
    }
}

#[inline]
fn clamp<F: Scalar>(v: F, lo: F, hi: F) -> F {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

impl<F: Scalar> Tape<F> {
    fn unary(&mut self, a: Var, op: Op, f: impl Fn(F) -> F) -> Var {
        let v = self.value(a).mapv(f);
        self.push(op, v)
    }

    /// `e^a`.
    pub fn exp(&mut self, a: Var) -> Var {
        self.unary(a, Op::Exp { a }, Scalar::exp)
    }

    /// `ln a` (a > 0).
    pub fn log(&mut self, a: Var) -> Var {
        self.unary(a, Op::Log { a }, Scalar::ln)
    }

    /// `√a` (a > 0 for a finite gradient).
    pub fn sqrt(&mut self, a: Var) -> Var {
        self.unary(a, Op::Sqrt { a }, Scalar::sqrt)
    }

    /// `a²`.
    pub fn square(&mut self, a: Var) -> Var {
        self.unary(a, Op::Square { a }, |x| x * x)
    }

    /// `tanh a`.
    pub fn tanh(&mut self, a: Var) -> Var {
        self.unary(a, Op::Tanh { a }, Scalar::tanh)
    }

    /// `max(a, 0)`; gradient 0 at 0.
    pub fn relu(&mut self, a: Var) -> Var {
        let zero = F::zero();
        self.unary(a, Op::Relu { a }, |x| if x > zero { x } else { zero })
    }

    /// `a` if `a > 0` else `slope·a`.
    pub fn leaky_relu(&mut self, a: Var, slope: F) -> Var {
        let zero = F::zero();
        self.unary(
            a,
            Op::LeakyRelu {
                a,
                slope: slope.to_f64(),
            },
            |x| if x > zero { x } else { slope * x },
        )
    }

    /// `a` if `a > 0` else `alpha·(e^a − 1)`.
    pub fn elu(&mut self, a: Var, alpha: F) -> Var {
        let zero = F::zero();
        self.unary(
            a,
            Op::Elu {
                a,
                alpha: alpha.to_f64(),
            },
            |x| {
                if x > zero {
                    x
                } else {
                    alpha * (x.exp() - F::one())
                }
            },
        )
    }

    /// Logistic sigmoid `1/(1+e^−a)`.
    pub fn sigmoid(&mut self, a: Var) -> Var {
        self.unary(a, Op::Sigmoid { a }, sigmoid)
    }

    /// `min(max(a, lo), hi)`; gradient 1 inside `[lo, hi]`, 0 outside.
    pub fn clamp(&mut self, a: Var, lo: F, hi: F) -> Var {
        assert!(lo <= hi, "clamp: lo > hi");
        self.unary(
            a,
            Op::Clamp {
                a,
                lo: lo.to_f64(),
                hi: hi.to_f64(),
            },
            |x| clamp(x, lo, hi),
        )
    }
}

/// `g ← g ⊙ d(other)` elementwise, then accumulate into `a`.
#[inline]
fn scale_by<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    by: &Array<F>,
    d: impl Fn(F) -> F,
) {
    Zip::from(&mut g).and(by).for_each(|g, &v| *g *= d(v));
    acc.add(a, g);
}

/// `g ← 0` where `cut(other)` (an exact zero even if g is not finite), then
/// accumulate into `a`.
#[inline]
fn zero_where<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    by: &Array<F>,
    cut: impl Fn(F) -> bool,
) {
    // Select, not a branch: signs are unpredictable.
    Zip::from(&mut g)
        .and(by)
        .for_each(|g, &v| *g = if cut(v) { F::zero() } else { *g });
    acc.add(a, g);
}

/// exp: `ga = g ⊙ y`.
pub(crate) fn exp_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, out: Var) {
    let y = acc.val(out);
    scale_by(acc, g, a, y, |y| y);
}

/// log: `ga = g / x`.
pub(crate) fn log_backward<F: Scalar>(acc: &mut Acc<'_, F>, mut g: Array<F>, a: Var) {
    let x = acc.val(a);
    Zip::from(&mut g).and(x).for_each(|g, &x| *g /= x);
    acc.add(a, g);
}

/// sqrt: `ga = g / (2y)`.
pub(crate) fn sqrt_backward<F: Scalar>(acc: &mut Acc<'_, F>, mut g: Array<F>, a: Var, out: Var) {
    let y = acc.val(out);
    let two = F::from_f64(2.0);
    Zip::from(&mut g).and(y).for_each(|g, &y| *g /= two * y);
    acc.add(a, g);
}

/// square: `ga = 2 g ⊙ x`.
pub(crate) fn square_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var) {
    let x = acc.val(a);
    let two = F::from_f64(2.0);
    scale_by(acc, g, a, x, |x| two * x);
}

/// tanh: `ga = g ⊙ (1 − y²)`.
pub(crate) fn tanh_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, out: Var) {
    let y = acc.val(out);
    scale_by(acc, g, a, y, |y| F::one() - y * y);
}

/// relu: `ga = g ⊙ [y > 0]`.
pub(crate) fn relu_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, out: Var) {
    let y = acc.val(out);
    zero_where(acc, g, a, y, |y| y <= F::zero());
}

/// leaky_relu: `ga = g ⊙ (1 if x > 0 else slope)`.
pub(crate) fn leaky_relu_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    slope: f64,
) {
    let x = acc.val(a);
    let slope = F::from_f64(slope);
    scale_by(
        acc,
        g,
        a,
        x,
        |x| if x > F::zero() { F::one() } else { slope },
    );
}

/// elu: `ga = g ⊙ (1 if x > 0 else y + alpha)`.
pub(crate) fn elu_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    mut g: Array<F>,
    a: Var,
    alpha: f64,
    out: Var,
) {
    let (x, y) = (acc.val(a), acc.val(out));
    let alpha = F::from_f64(alpha);
    Zip::from(&mut g)
        .and(x)
        .and(y)
        .for_each(|g, &x, &y| *g *= if x > F::zero() { F::one() } else { y + alpha });
    acc.add(a, g);
}

/// sigmoid: `ga = g ⊙ y(1 − y)`.
pub(crate) fn sigmoid_backward<F: Scalar>(acc: &mut Acc<'_, F>, g: Array<F>, a: Var, out: Var) {
    let y = acc.val(out);
    scale_by(acc, g, a, y, |y| y * (F::one() - y));
}

/// clamp: `ga = g ⊙ [lo ≤ x ≤ hi]`.
pub(crate) fn clamp_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    a: Var,
    lo: f64,
    hi: f64,
) {
    let x = acc.val(a);
    let (lo, hi) = (F::from_f64(lo), F::from_f64(hi));
    zero_where(acc, g, a, x, |x| !(x >= lo && x <= hi));
}
