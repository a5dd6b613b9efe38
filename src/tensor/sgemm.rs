//! Small-matrix f32 gemm for the 16–512-wide layers of the update: no
//! allocation, no packing of a row-contiguous `B` (a strided `B` is copied
//! row-major once per k-block into a reused per-thread buffer), `A` copied per
//! 6-row block into a stack panel; 6 × 16 tiles of FMA accumulators.
//!
//! Bitwise identical to `matrixmultiply::sgemm`'s FMA kernels (AVX2 + FMA and
//! AVX-512), which compute every `c_ij` as `β·c_ij + Σ_p a_ip·b_pj` with the
//! sum an FMA chain over `p` in order, started from 0, restarted per block of
//! [`KC`] = 256 and added to `C` after each block. This kernel does the same
//! arithmetic per element, so it runs only where those kernels would (AVX2 +
//! FMA detected at run time), for `α = 1` and `β ∈ {0, 1}`, ≥ 16 columns, and
//! a strided `B` only under ≥ 32 rows of `A`; every other case goes to
//! `matrixmultiply`. Checked bitwise against it in `tests/tensor_kernels.rs`.
//!
//! On by default ([`enabled`]): on an idle 2-core Zen 3 the update's products
//! alone take ≈ 14 % less time than through `matrixmultiply`, and a 400-sample
//! PPO update ≈ 5 % less (`uavmec bench --sections products,ppo`, issue 18,
//! docs/PERFORMANCE.md).
//!
//! [`sparse_rows_fma`] is the same arithmetic for rows given by their non-zero
//! terms (MADDPG's target actors on the bit-packed replay maps): zeros cost
//! nothing.

/// AVX2 + FMA detected at run time (the kernel's requirement).
pub fn cpu_has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether [`sgemm`] tries the kernel: yes, unless the environment variable
/// `UAVMEC_GEMM=matrixmultiply` (read once) sends every product to
/// `matrixmultiply`, for A/B timing. The bits are the same either way.
pub fn enabled() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| !opts_out(std::env::var("UAVMEC_GEMM").ok().as_deref()))
}

/// `UAVMEC_GEMM`'s value opts out exactly when it is `matrixmultiply`.
fn opts_out(value: Option<&str>) -> bool {
    value == Some("matrixmultiply")
}

/// `matrixmultiply`'s k-block for f32 (`S_KC`): sums restart every `KC` terms.
pub const KC: usize = 256;

/// `C ← α·A·B + β·C` for f32 with any strides (`A [m,k]`, `B [k,n]`,
/// `C [m,n]`): the small-matrix kernel where it is [`enabled`] and applies
/// (see the module docs), else `matrixmultiply::sgemm`. Same contract as `matrixmultiply::sgemm`.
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
        if !(enabled() && small_sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc))
        {
            matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc);
        }
    }
}

/// The small-matrix kernel alone: computes `C` and returns `true`, or returns
/// `false` without touching `C` when it does not apply (no [`cpu_has_fma`],
/// `α ≠ 1`, `β ∉ {0, 1}`, `C` with neither unit stride, or empty), or where it
/// is no faster: after orienting C row-major, `n < 16`, or `B` with strided
/// rows and `m < 32`.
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
        // Make C's columns contiguous: Cᵀ = Bᵀ·Aᵀ has the same products and sums.
        let (m, n, a, rsa, csa, b, rsb, csb, rsc) = if csc == 1 {
            (m, n, a, rsa, csa, b, rsb, csb, rsc)
        } else if rsc == 1 {
            (n, m, b, csb, rsb, a, csa, rsa, csc)
        } else {
            return false;
        };
        // Where it measured no faster (module docs): fewer than 16 columns
        // (masked tails), or B's rows strided (copied per block) with fewer
        // than 32 rows of A to spread the copy over.
        if n < 16 || (csb != 1 && m < 32) || !cpu_has_fma() {
            return false;
        }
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
    use super::{sparse_group_any, SparseRows, KC, SPARSE_NC};
    use std::arch::x86_64::*;

    /// [`super::sparse_rows_fma`] for a group of rows and a full chunk of 64
    /// output columns, with each row's 64 accumulators in 8 registers while its
    /// terms of a sub-block stream past.
    ///
    /// # Safety
    /// AVX2 and FMA available.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn sparse_group(
        rows: &SparseRows,
        g0: usize,
        g: usize,
        k: usize,
        w: &[f32],
        n: usize,
        j0: usize,
        out: &mut [f32],
    ) {
        // Inlined with the chunk width a constant, so the accumulators stay in registers.
        sparse_group_any(rows, g0, g, k, w, n, j0, SPARSE_NC, out);
    }

    /// Rows of C per tile (6 × 16 accumulators: 12 of the 16 ymm registers).
    const MR: usize = 6;
    /// Columns of C per tile (two 8-lane vectors).
    const NR: usize = 16;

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
        thread_local! {
            /// Row-major copy of one k-block of a strided `B` (reused, grown once).
            static B_ROWS: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        B_ROWS.with_borrow_mut(|rows| {
            let mut k0 = 0;
            while k0 < k {
                let kc = KC.min(k - k0);
                // After the first block the sums accumulate into C (β = 1).
                let first = k0 == 0 && overwrite;
                // SAFETY: offsets stay inside A and B for p < k.
                let (ab, mut bb) =
                    unsafe { (a.offset(k0 as isize * csa), b.offset(k0 as isize * rsb)) };
                let mut ldb = rsb;
                if csb != 1 {
                    // Strided rows: copy the block's kc × n values, same values
                    // in the same order of use, so the same bits.
                    rows.resize(kc * n, 0.0);
                    for p in 0..kc {
                        for (j, v) in rows[p * n..(p + 1) * n].iter_mut().enumerate() {
                            // SAFETY: p < kc and j < n index inside this block of B.
                            *v = unsafe { *bb.offset(p as isize * rsb + j as isize * csb) };
                        }
                    }
                    (bb, ldb) = (rows.as_ptr(), n as isize);
                }
                unsafe { blocks(m, kc, n, ab, rsa, csa, bb, ldb, first, c, rsc) };
                k0 += kc;
            }
        });
    }

    /// One k-block: every tile of C, rows outer. Each `R × kc` block of A is
    /// first copied p-major into a stack panel (contiguous broadcasts, in L1
    /// while the rows of B stream past it), whatever A's strides.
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
        let mut panel = [0f32; MR * KC];
        let mut i = 0;
        while i < m {
            let h = MR.min(m - i);
            for p in 0..kc {
                for r in 0..h {
                    // SAFETY: row i + r < m, column p < kc of this block of A.
                    panel[p * MR + r] =
                        unsafe { *a.offset((i + r) as isize * rsa + p as isize * csa) };
                }
            }
            let ap = panel.as_ptr();
            let mut j = 0;
            while j < n {
                let w = NR.min(n - j);
                // SAFETY: the tile's rows i..i+h and columns j..j+w are in bounds.
                unsafe {
                    let (bt, ct) = (b.add(j), c.offset(i as isize * rsc).add(j));
                    match h {
                        6 => tile::<6>(kc, ap, bt, ldb, first, ct, rsc, w),
                        5 => tile::<5>(kc, ap, bt, ldb, first, ct, rsc, w),
                        4 => tile::<4>(kc, ap, bt, ldb, first, ct, rsc, w),
                        3 => tile::<3>(kc, ap, bt, ldb, first, ct, rsc, w),
                        2 => tile::<2>(kc, ap, bt, ldb, first, ct, rsc, w),
                        _ => tile::<1>(kc, ap, bt, ldb, first, ct, rsc, w),
                    }
                }
                j += w;
            }
            i += h;
        }
    }

    /// Lane mask selecting the first `w` of 8 lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes(w: usize) -> __m256i {
        let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        _mm256_cmpgt_epi32(_mm256_set1_epi32(w as i32), idx)
    }

    /// An `R × w` tile (`w ≤ 16`) of C from the A panel (`a[p·MR + r]`): per
    /// element an FMA chain over the block's `kc` terms from 0, then stored
    /// (`first`) or added to C.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const R: usize>(
        kc: usize,
        a: *const f32,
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
        // SAFETY (whole body): rows p < kc of B, columns < w (masked loads
        // read no lane at or beyond w), rows r < R of the panel and of C.
        unsafe {
            for p in 0..kc as isize {
                let bp = b.offset(p * ldb);
                let (b0, b1) = if full {
                    (_mm256_loadu_ps(bp), _mm256_loadu_ps(bp.add(8)))
                } else {
                    (
                        _mm256_maskload_ps(bp, m0),
                        _mm256_maskload_ps(bp.add(8), m1),
                    )
                };
                for r in 0..R {
                    let av = _mm256_broadcast_ss(&*a.offset(p * MR as isize + r as isize));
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

/// Rows of `x` in compressed form for [`sparse_rows_fma`]: row `r`'s terms
/// `(p, x_p)` are `terms[offsets[r]..offsets[r + 1]]`, in increasing `p`;
/// every left-out `x_p` is 0.
#[derive(Clone, Debug, Default)]
pub struct SparseRows {
    /// `R + 1` offsets into `terms`, starting at 0.
    pub offsets: Vec<usize>,
    /// `(p, x_p)`, row after row.
    pub terms: Vec<(u32, f32)>,
}

impl SparseRows {
    /// No rows (`offsets = [0]`).
    pub fn new() -> Self {
        SparseRows {
            offsets: vec![0],
            terms: Vec::new(),
        }
    }

    /// Empties it, keeping the allocations.
    pub fn clear(&mut self) {
        self.offsets.clear();
        self.offsets.push(0);
        self.terms.clear();
    }

    /// Ends the row whose terms were pushed since the last one.
    pub fn end_row(&mut self) {
        self.offsets.push(self.terms.len());
    }

    /// Rows ended so far.
    pub fn rows(&self) -> usize {
        self.offsets.len() - 1
    }
}

/// Rows of `x` per group in [`sparse_rows_fma`] (their accumulators: 4 KiB).
const SPARSE_RG: usize = 16;
/// Columns of `x` (rows of `W`) per sub-block: 64 × 64 f32 = 16 KiB of `W`, kept in L1.
const SPARSE_SB: usize = 64;
/// Output columns per pass (64 accumulators: 8 ymm registers).
const SPARSE_NC: usize = 64;

/// `out ← out + x·W` for the rows of `x` in `rows` (`x [R, k]`, `W [k, n]`
/// row-major with `w.len() == k·n`, `out [R, n]` row-major). The arithmetic per
/// element is that of `matrixmultiply`'s FMA kernels with β = 1, over the
/// terms present: an FMA chain in increasing `p` from 0, restarted every
/// [`KC`] columns of `x`, each block's sum added to `out` (empty blocks too).
/// So, where `matrixmultiply` runs its FMA kernels ([`cpu_has_fma`]) and `W` is
/// finite, `out` equals [`sgemm`]'s on the dense rows bit for bit, except that
/// an element whose sum is zero may differ in the sign of that zero (a
/// left-out `fma(0, w, acc)` can turn −0 into +0). `tests/tensor_kernels.rs`
/// checks it against `matrixmultiply`.
///
/// Zeros cost nothing, so a row of 0/1 features (a bit-packed map) costs its
/// set bits. Rows go in groups of 16 and `W` in sub-blocks of 64 rows, so that
/// each sub-block of `W` is read from L1 by the whole group.
///
/// # Panics
/// If a row's terms are out of order or `p ≥ k`, or the shapes disagree.
pub fn sparse_rows_fma(rows: &SparseRows, k: usize, w: &[f32], out: &mut [f32]) {
    let r_all = rows.rows();
    assert_eq!(w.len() * r_all, k * out.len(), "sparse_rows_fma: shapes");
    if r_all == 0 {
        return;
    }
    let n = out.len() / r_all;
    for r in 0..r_all {
        let t = &rows.terms[rows.offsets[r]..rows.offsets[r + 1]];
        assert!(
            t.windows(2).all(|p| p[0].0 < p[1].0) && t.last().is_none_or(|l| (l.0 as usize) < k),
            "sparse_rows_fma: row {r}'s terms are out of order or range"
        );
    }
    super::flops::add(2 * rows.offsets[r_all] as u64 * n as u64);
    #[cfg(target_arch = "x86_64")]
    let full = n.is_multiple_of(SPARSE_NC) && cpu_has_fma();
    for g0 in (0..r_all).step_by(SPARSE_RG) {
        let g = SPARSE_RG.min(r_all - g0);
        for j0 in (0..n).step_by(SPARSE_NC) {
            let nc = SPARSE_NC.min(n - j0);
            #[cfg(target_arch = "x86_64")]
            if full {
                // SAFETY: AVX2 and FMA were detected.
                unsafe { x86::sparse_group(rows, g0, g, k, w, n, j0, out) };
                continue;
            }
            sparse_group_any(rows, g0, g, k, w, n, j0, nc, out);
        }
    }
}

/// The group of rows `g0..g0 + g`, output columns `j0..j0 + nc` (`nc ≤ 64`):
/// per KC block, per 64-input sub-block, each row's terms of the sub-block
/// into its accumulators, then each block's sums added to `out`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sparse_group_any(
    rows: &SparseRows,
    g0: usize,
    g: usize,
    k: usize,
    w: &[f32],
    n: usize,
    j0: usize,
    nc: usize,
    out: &mut [f32],
) {
    let mut acc = [[0f32; SPARSE_NC]; SPARSE_RG];
    let mut cur: [usize; SPARSE_RG] = std::array::from_fn(|r| rows.offsets[g0 + r.min(g - 1)]);
    for b0 in (0..k).step_by(KC) {
        let b1 = (b0 + KC).min(k);
        for s1 in (b0 + SPARSE_SB..b1 + SPARSE_SB).step_by(SPARSE_SB) {
            let s1 = s1.min(b1);
            for r in 0..g {
                let end = rows.offsets[g0 + r + 1];
                let (mut a, mut c) = (acc[r], cur[r]);
                while c < end {
                    let (p, x) = rows.terms[c];
                    if p as usize >= s1 {
                        break;
                    }
                    let row = &w[p as usize * n + j0..][..nc];
                    for (a, &wv) in a[..nc].iter_mut().zip(row) {
                        *a = x.mul_add(wv, *a);
                    }
                    c += 1;
                }
                (acc[r], cur[r]) = (a, c);
            }
        }
        for (r, a) in acc.iter_mut().enumerate().take(g) {
            let o = &mut out[(g0 + r) * n + j0..(g0 + r) * n + j0 + nc];
            for (o, a) in o.iter_mut().zip(a.iter_mut()) {
                *o += *a;
                *a = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::opts_out;

    #[test]
    fn only_uavmec_gemm_matrixmultiply_opts_out() {
        assert!(opts_out(Some("matrixmultiply")));
        for v in [
            None,
            Some(""),
            Some("small"),
            Some("Matrixmultiply"),
            Some("matrixmultiply "),
        ] {
            assert!(!opts_out(v), "{v:?}");
        }
    }
}
