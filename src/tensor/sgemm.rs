//! Small-matrix f32 gemm for the 16–256-wide layers of the update, with no
//! packing of `A` and no per-call allocation (`matrixmultiply` packs both
//! operands into a freshly allocated buffer on every call, which dominates
//! at these sizes).
//!
//! Bitwise identical to `matrixmultiply::sgemm`'s FMA kernels (AVX2 + FMA and
//! AVX-512), which compute every `c_ij` as `β·c_ij + Σ_p a_ip·b_pj` with the
//! sum an FMA chain over `p` in order, started from 0, restarted per block of
//! [`KC`] = 256 and added to `C` after each block. This kernel does the same
//! arithmetic per element, so it is used only where those kernels would run
//! (AVX2 + FMA detected at run time), for `α = 1` and `β ∈ {0, 1}`; every
//! other case goes to `matrixmultiply`. Checked bitwise against it in
//! `tests/tensor_kernels.rs`.

/// `matrixmultiply`'s k-block for f32 (`S_KC`): sums restart every `KC` terms.
pub const KC: usize = 256;

/// `C ← α·A·B + β·C` for f32 with any strides (`A [m,k]`, `B [k,n]`,
/// `C [m,n]`): the small-matrix kernel where it applies (see the module
/// docs), else `matrixmultiply::sgemm`. Same contract as `matrixmultiply::sgemm`.
///
/// # Safety
/// The pointers and strides must describe valid, in-bounds matrices of the
/// stated sizes, and `C` must not alias `A` or `B`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    csc: isize,
) {
    // SAFETY: forwarded contract.
    unsafe {
        if !small_sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) {
            matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc);
        }
    }
}

/// The small-matrix kernel alone: computes `C` and returns `true`, or returns
/// `false` without touching `C` when it does not apply (no AVX2 + FMA, not
/// x86-64, `α ≠ 1`, `β ∉ {0, 1}`, `C` with neither unit stride, or empty).
///
/// # Safety
/// As [`sgemm`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn small_sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    csc: isize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if alpha != 1.0 || !(beta == 0.0 || beta == 1.0) || m == 0 || n == 0 || k == 0 {
            return false;
        }
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return false;
        }
        // Make C's columns contiguous: Cᵀ = Bᵀ·Aᵀ has the same products and sums.
        let (m, n, a, rsa, csa, b, rsb, csb, rsc) = if csc == 1 {
            (m, n, a, rsa, csa, b, rsb, csb, rsc)
        } else if rsc == 1 {
            (n, m, b, csb, rsb, a, csa, rsa, csc)
        } else {
            return false;
        };
        // SAFETY: forwarded contract; AVX2 and FMA were detected above.
        unsafe { x86::gemm(m, k, n, a, rsa, csa, b, rsb, csb, beta == 0.0, c, rsc) };
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc);
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::KC;
    use std::arch::x86_64::*;
    use std::cell::RefCell;

    /// Rows of C per tile (6 × 16 accumulators: 12 of the 16 ymm registers).
    const MR: usize = 6;
    /// Columns of C per tile (two 8-lane vectors).
    const NR: usize = 16;

    thread_local! {
        /// Row-major copy of one k-block of `B` when its rows are not contiguous.
        static PACK: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    }

    /// `C ← A·B (+ C unless overwrite)`, `C` row-major with row stride `rsc`.
    ///
    /// # Safety
    /// Valid matrices as in `sgemm`; AVX2 and FMA available.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn gemm(
        m: usize,
        k: usize,
        n: usize,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        rsb: isize,
        csb: isize,
        overwrite: bool,
        c: *mut f32,
        rsc: isize,
    ) {
        let mut k0 = 0;
        while k0 < k {
            let kc = KC.min(k - k0);
            // After the first block the sums accumulate into C (β = 1).
            let first = k0 == 0 && overwrite;
            // SAFETY: offsets stay inside A and B for p < k.
            let (ab, bb) = unsafe { (a.offset(k0 as isize * csa), b.offset(k0 as isize * rsb)) };
            if csb == 1 {
                unsafe { blocks(m, kc, n, ab, rsa, csa, bb, rsb, first, c, rsc) };
            } else {
                PACK.with(|p| {
                    let mut p = p.borrow_mut();
                    p.clear();
                    p.reserve(kc * n);
                    for q in 0..kc as isize {
                        // SAFETY: row q of this block of B, n elements of stride csb.
                        p.extend((0..n as isize).map(|j| unsafe { *bb.offset(q * rsb + j * csb) }));
                    }
                    unsafe { blocks(m, kc, n, ab, rsa, csa, p.as_ptr(), n as isize, first, c, rsc) };
                });
            }
            k0 += kc;
        }
    }

    /// One k-block: every tile of C, columns outer (a `[kc, 16]` panel of B
    /// stays in L1 while the rows of A stream past it).
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn blocks(
        m: usize,
        kc: usize,
        n: usize,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        ldb: isize,
        first: bool,
        c: *mut f32,
        rsc: isize,
    ) {
        let mut j = 0;
        while j < n {
            let w = NR.min(n - j);
            let mut i = 0;
            while i < m {
                let h = MR.min(m - i);
                // SAFETY: the tile's rows i..i+h and columns j..j+w are in bounds.
                unsafe {
                    let (at, bt, ct) = (
                        a.offset(i as isize * rsa),
                        b.add(j),
                        c.offset(i as isize * rsc).add(j),
                    );
                    match h {
                        6 => tile::<6>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                        5 => tile::<5>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                        4 => tile::<4>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                        3 => tile::<3>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                        2 => tile::<2>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                        _ => tile::<1>(kc, at, rsa, csa, bt, ldb, first, ct, rsc, w),
                    }
                }
                i += h;
            }
            j += w;
        }
    }

    /// Lane mask selecting the first `w` of 8 lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes(w: usize) -> __m256i {
        let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        _mm256_cmpgt_epi32(_mm256_set1_epi32(w as i32), idx)
    }

    /// An `R × w` tile (`w ≤ 16`) of C: per element an FMA chain over the
    /// block's `kc` terms from 0, then stored (`first`) or added to C.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const R: usize>(
        kc: usize,
        a: *const f32,
        rsa: isize,
        csa: isize,
        b: *const f32,
        ldb: isize,
        first: bool,
        c: *mut f32,
        rsc: isize,
        w: usize,
    ) {
        let (m0, m1) = (lanes(w), lanes(w.saturating_sub(8)));
        let full = w == NR;
        let mut acc0 = [_mm256_setzero_ps(); R];
        let mut acc1 = [_mm256_setzero_ps(); R];
        // SAFETY (whole body): rows p < kc of the panel, columns < w (masked
        // loads read no lane at or beyond w), rows r < R of A and C.
        unsafe {
            for p in 0..kc as isize {
                let bp = b.offset(p * ldb);
                let (b0, b1) = if full {
                    (_mm256_loadu_ps(bp), _mm256_loadu_ps(bp.add(8)))
                } else {
                    (_mm256_maskload_ps(bp, m0), _mm256_maskload_ps(bp.add(8), m1))
                };
                for r in 0..R {
                    let av = _mm256_broadcast_ss(&*a.offset(r as isize * rsa + p * csa));
                    acc0[r] = _mm256_fmadd_ps(av, b0, acc0[r]);
                    acc1[r] = _mm256_fmadd_ps(av, b1, acc1[r]);
                }
            }
            for r in 0..R {
                let cr = c.offset(r as isize * rsc);
                let (mut v0, mut v1) = (acc0[r], acc1[r]);
                if first {
                    // + 0 as matrixmultiply's `fma(1, ab, 0)` does: −0 → +0.
                    v0 = _mm256_add_ps(v0, _mm256_setzero_ps());
                    v1 = _mm256_add_ps(v1, _mm256_setzero_ps());
                }
                if full {
                    if !first {
                        v0 = _mm256_add_ps(_mm256_loadu_ps(cr), v0);
                        v1 = _mm256_add_ps(_mm256_loadu_ps(cr.add(8)), v1);
                    }
                    _mm256_storeu_ps(cr, v0);
                    _mm256_storeu_ps(cr.add(8), v1);
                } else {
                    if !first {
                        v0 = _mm256_add_ps(_mm256_maskload_ps(cr, m0), v0);
                        v1 = _mm256_add_ps(_mm256_maskload_ps(cr.add(8), m1), v1);
                    }
                    _mm256_maskstore_ps(cr, m0, v0);
                    _mm256_maskstore_ps(cr.add(8), m1, v1);
                }
            }
        }
    }
}
