//! A minimal float trait so numeric kernels run in `f32` (training) and `f64`
//! (reference checks) from one source.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Sub};

/// The float operations [`gae`](super::gae) and [`gossip`](super::gossip) need.
pub trait Real:
    Copy + Debug + PartialEq + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + AddAssign
{
    /// Additive identity.
    const ZERO: Self;
    /// Multiplicative identity.
    const ONE: Self;
    /// Widen to `f64` (exact for `f32` and `f64`).
    fn to_f64(self) -> f64;
    /// Round from `f64` to nearest.
    fn from_f64(v: f64) -> Self;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
}
