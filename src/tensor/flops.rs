//! A running count of the floating-point operations of the products: every
//! gemm (tape and raw), the rollout's gemv, the sparse-rows kernel's terms and
//! the fused GAT attention's dot products and weighted sums, 2 FLOP per
//! multiply-add, all threads together. Elementwise ops, reductions, the softmax
//! and the optimiser are not counted, so the count is a lower bound on the
//! arithmetic and `count / peak` a lower bound on the time (the compute bound
//! that `uavmec train` reports a run's wall against).
//!
//! One relaxed atomic add per product call: far below a product's own cost,
//! and it never changes a value.

use std::sync::atomic::{AtomicU64, Ordering};

static COUNTED: AtomicU64 = AtomicU64::new(0);

/// FLOPs counted since the process started (all threads).
pub fn counted() -> u64 {
    COUNTED.load(Ordering::Relaxed)
}

/// Adds `flops` to the count.
#[inline]
pub fn add(flops: u64) {
    COUNTED.fetch_add(flops, Ordering::Relaxed);
}

/// Adds the `2·m·k·n` FLOPs of an `[m, k]·[k, n]` product.
#[inline]
pub fn add_product(m: usize, k: usize, n: usize) {
    add(2 * (m as u64) * (k as u64) * (n as u64));
}

/// One product shape as the tape's gemm saw it: `[m, k]·[k, n]`, each operand
/// with unit column stride (`false`: row-major) or not (`true`: a transposed view).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ProductShape {
    pub m: usize,
    pub k: usize,
    pub n: usize,
    pub a_col_major: bool,
    pub b_col_major: bool,
}

static RECORDING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static SHAPES: std::sync::Mutex<Vec<ProductShape>> = std::sync::Mutex::new(Vec::new());

/// Starts recording every tape gemm's shape (all threads), dropping earlier ones.
/// For benchmarks: recording takes a lock per product.
pub fn start_recording() {
    SHAPES.lock().expect("shape log").clear();
    RECORDING.store(true, Ordering::SeqCst);
}

/// Stops recording and returns the distinct shapes with their call counts, in order.
pub fn stop_recording() -> Vec<(ProductShape, u64)> {
    RECORDING.store(false, Ordering::SeqCst);
    let mut v = std::mem::take(&mut *SHAPES.lock().expect("shape log"));
    v.sort_unstable();
    let mut out: Vec<(ProductShape, u64)> = Vec::new();
    for s in v {
        match out.last_mut() {
            Some((t, c)) if *t == s => *c += 1,
            _ => out.push((s, 1)),
        }
    }
    out
}

/// Counts a tape gemm (`cs*`: the operands' column strides, 1 when row-major)
/// and records its shape while [`start_recording`] is on.
#[inline]
pub(crate) fn add_gemm(m: usize, k: usize, n: usize, csa: isize, csb: isize) {
    add_product(m, k, n);
    if RECORDING.load(Ordering::Relaxed) {
        SHAPES.lock().expect("shape log").push(ProductShape {
            m,
            k,
            n,
            a_col_major: csa != 1,
            b_col_major: csb != 1,
        });
    }
}
