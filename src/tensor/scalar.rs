//! The element type of tensors: `f32` (training) or `f64` (gradient checks).

use ndarray::{LinalgScalar, ScalarOperand};
use std::fmt::{Debug, Display};
use std::ops::{AddAssign, DivAssign, MulAssign, Neg, SubAssign};

/// A real floating-point scalar, implemented for `f32` and `f64` only
/// (no `num-traits` dependency). Math methods forward to the std ones.
pub trait Scalar:
    LinalgScalar
    + ScalarOperand
    + Copy
    + Send
    + Sync
    + Default
    + Debug
    + Display
    + PartialOrd
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + 'static
{
    /// Machine epsilon.
    const EPSILON: Self;
    /// Negative infinity.
    const NEG_INF: Self;
    /// Lossy conversion from `f64` (exact for values that came from `Self`).
    fn from_f64(x: f64) -> Self;
    /// Exact widening to `f64`.
    fn to_f64(self) -> f64;
    /// `e^self`.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Larger of two (IEEE `max`: ignores a NaN operand).
    fn max(self, o: Self) -> Self;
    /// Smaller of two (IEEE `min`).
    fn min(self, o: Self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;

    /// General matrix multiply `C ← α·A·B + β·C` through `matrixmultiply`
    /// (`dgemm`; f32 through [`super::sgemm::sgemm`], the small-matrix kernel
    /// with the same bits as `matrixmultiply::sgemm`), with arbitrary element strides. `A` is `[m, k]`,
    /// `B` is `[k, n]`, `C` is `[m, n]`. If `beta` is zero, `C` is not read.
    ///
    /// # Safety
    /// The pointers and strides must describe valid, in-bounds matrices of the
    /// stated sizes, and `C` must not alias `A` or `B`.
    #[doc(hidden)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );
}

/// `tanh` for f32 (Cephes `tanhf`, ~1–2 ulp): odd polynomial for
/// |x| < 0.625, else `1 − 2/(e^{2|x|} + 1)`. About 3× faster than libm's
/// `tanhf`; saturates to ±1 without NaN.
#[inline]
#[allow(clippy::excessive_precision)] // Cephes coefficients as published
fn tanh_f32(x: f32) -> f32 {
    let z = x.abs();
    if z > 0.625 {
        let t = 1.0 - 2.0 / ((2.0 * z).exp() + 1.0);
        t.copysign(x)
    } else {
        let s = x * x;
        let p = (((-5.704_988_7e-3 * s + 2.063_908_9e-2) * s - 5.373_971_6e-2) * s
            + 1.333_144_2e-1)
            * s
            - 3.333_328_2e-1;
        p * s * x + x
    }
}

macro_rules! impl_scalar {
    ($t:ty, $gemm:path, $tanh:path) => {
        impl Scalar for $t {
            const EPSILON: Self = <$t>::EPSILON;
            const NEG_INF: Self = <$t>::NEG_INFINITY;
            #[inline]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            #[inline]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
            #[inline]
            fn powi(self, n: i32) -> Self {
                <$t>::powi(self, n)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline]
            unsafe fn gemm_raw(
                m: usize,
                k: usize,
                n: usize,
                alpha: Self,
                a: *const Self,
                rsa: isize,
                csa: isize,
                b: *const Self,
                rsb: isize,
                csb: isize,
                beta: Self,
                c: *mut Self,
                rsc: isize,
                csc: isize,
            ) {
                // SAFETY: forwarded contract of `gemm_raw`.
                unsafe { $gemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
            }
        }
    };
}

impl_scalar!(f32, super::sgemm::sgemm, tanh_f32);
impl_scalar!(f64, matrixmultiply::dgemm, f64::tanh);

#[cfg(test)]
mod tests {
    use super::tanh_f32;

    #[test]
    fn fast_tanh_f32_is_within_a_few_ulp_of_f64() {
        let mut worst = 0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4; // [-20, 20], dense around the 0.625 switch (measured worst: 1.4e-7)
            let want = (x as f64).tanh();
            let err = (tanh_f32(x) as f64 - want).abs() / want.abs().max(f32::MIN_POSITIVE as f64);
            worst = worst.max(err);
        }
        assert!(
            worst < 4.0 * f32::EPSILON as f64,
            "relative error {worst:e}"
        );
        assert_eq!(tanh_f32(100.0), 1.0);
        assert_eq!(tanh_f32(-1e30), -1.0);
        assert_eq!(tanh_f32(0.0), 0.0);
    }
}
