//! n-dimensional tensors (ndarray, generic over `f32`/`f64`) and a
//! reverse-mode autodiff tape (see `docs/AUTODIFF.md`).
//!
//! - [`Tape`]: arena of nodes, `Copy` handles [`Var`], one closed [`Op`] enum
//!   and one exhaustive backward `match`;
//! - one file per op family, holding its forward and its backward rule:
//!   `elementwise`, `unary`, `matmul`, `conv`, `reduce`, `softmax`, `shape`, `index`;
//! - [`kernels`]: the same forward kernels without a tape (rollouts);
//! - [`gradcheck`]: finite-difference gradient checks (used by tests);
//! - [`bench_gemm`]: gemm throughput through the tape vs raw `matrixmultiply`;
//! - [`fma_peak`]: the machine's own f32 FMA peak, the bound benchmarks report against;
//! - [`flops`]: the running count of the products' FLOPs, the work that bound is taken of.
//! - [`sgemm`]: the small-matrix f32 gemm every f32 product goes through where it
//!   applies, and a gemm over rows' non-zero terms, both bitwise `matrixmultiply::sgemm`'s.

mod attention;
mod bench;
mod broadcast;
mod conv;
mod elementwise;
pub mod flops;
pub mod gradcheck;
mod index;
pub mod kernels;
mod matmul;
mod peak;
mod reduce;
mod scalar;
pub mod sgemm;
mod shape;
mod softmax;
mod tape;
mod unary;

pub use bench::{bench_gemm, GemmResult};
pub use matmul::Act;
pub use peak::{fma_peak, PeakResult};
pub use scalar::Scalar;
pub use softmax::MASKED_LOG_PROB;
pub use tape::{Grads, Op, Tape, Var};

/// Tensor values: dynamic-rank ndarray arrays (standard layout on the tape).
pub type Array<F> = ndarray::ArrayD<F>;
