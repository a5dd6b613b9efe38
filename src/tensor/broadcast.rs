//! Broadcast-aware loops over standard-layout slices (numpy alignment).
//! ndarray's `Zip`/`sum_axis` on `IxDyn` broadcast views cost a few ns per
//! element; these walk the outer axes recursively and run specialised,
//! vectorisable inner loops (stride 1 or 0).

use super::Scalar;

/// Element strides of a standard-layout array of shape `src` as seen from
/// the (broadcast) shape `out`: 0 on broadcast or missing leading axes.
pub(crate) fn bcast_strides(src: &[usize], out: &[usize]) -> Vec<usize> {
    let lead = out.len() - src.len();
    let mut strides = vec![0; out.len()];
    let mut s = 1;
    for d in (0..src.len()).rev() {
        if src[d] != 1 {
            debug_assert_eq!(src[d], out[lead + d]);
            strides[lead + d] = s;
        }
        s *= src[d];
    }
    strides
}

/// `f(&mut out[i], a[i·sa], b[i·sb])` over `shape`; `out` is contiguous.
pub(crate) fn zip3<F: Scalar>(
    shape: &[usize],
    out: &mut [F],
    (a, sa): (&[F], &[usize]),
    (b, sb): (&[F], &[usize]),
    f: &impl Fn(&mut F, F, F),
) {
    match shape.len() {
        0 => f(&mut out[0], a[0], b[0]),
        1 => {
            let n = shape[0];
            let out = &mut out[..n];
            match (sa[0], sb[0]) {
                (1, 1) => out
                    .iter_mut()
                    .zip(&a[..n])
                    .zip(&b[..n])
                    .for_each(|((o, &x), &y)| f(o, x, y)),
                (1, 0) => out
                    .iter_mut()
                    .zip(&a[..n])
                    .for_each(|(o, &x)| f(o, x, b[0])),
                (0, 1) => out
                    .iter_mut()
                    .zip(&b[..n])
                    .for_each(|(o, &y)| f(o, a[0], y)),
                (ia, ib) => out
                    .iter_mut()
                    .enumerate()
                    .for_each(|(i, o)| f(o, a[i * ia], b[i * ib])),
            }
        }
        _ => {
            for (i, chunk) in rows_mut(shape, out) {
                let (ra, rb) = (&a[i * sa[0]..], &b[i * sb[0]..]);
                zip3(&shape[1..], chunk, (ra, &sa[1..]), (rb, &sb[1..]), f);
            }
        }
    }
}

/// The first `shape[0]` rows of the contiguous `out`, `shape[1..]` elements each, numbered.
fn rows_mut<'a, F>(
    shape: &[usize],
    out: &'a mut [F],
) -> impl Iterator<Item = (usize, &'a mut [F])> + 'a {
    let (inner, n): (usize, usize) = (shape[1..].iter().product(), shape[0]);
    out.chunks_exact_mut(inner.max(1)).take(n).enumerate()
}

/// `out[i·so] += g[i]` over `shape` (`g` contiguous; `so` 0 on summed axes).
pub(crate) fn sum_into<F: Scalar>(shape: &[usize], g: &[F], out: &mut [F], so: &[usize]) {
    match shape.len() {
        0 => out[0] += g[0],
        1 => {
            let n = shape[0];
            match so[0] {
                1 => out[..n].iter_mut().zip(&g[..n]).for_each(|(o, &x)| *o += x),
                0 => out[0] += g[..n].iter().fold(F::zero(), |s, &x| s + x),
                s => g[..n]
                    .iter()
                    .enumerate()
                    .for_each(|(i, &x)| out[i * s] += x),
            }
        }
        _ => {
            let inner: usize = shape[1..].iter().product();
            for (i, chunk) in g.chunks_exact(inner.max(1)).take(shape[0]).enumerate() {
                sum_into(&shape[1..], chunk, &mut out[i * so[0]..], &so[1..]);
            }
        }
    }
}

/// `out[i] = src[i·ss]` over `shape` (`out` contiguous; `ss` 0 on broadcast axes).
pub(crate) fn broadcast_copy<F: Scalar>(shape: &[usize], src: &[F], ss: &[usize], out: &mut [F]) {
    match shape.len() {
        0 => out[0] = src[0],
        1 => {
            let n = shape[0];
            match ss[0] {
                1 => out[..n].copy_from_slice(&src[..n]),
                0 => out[..n].fill(src[0]),
                s => out[..n]
                    .iter_mut()
                    .enumerate()
                    .for_each(|(i, o)| *o = src[i * s]),
            }
        }
        _ => {
            for (i, chunk) in rows_mut(shape, out) {
                broadcast_copy(&shape[1..], &src[i * ss[0]..], &ss[1..], chunk);
            }
        }
    }
}
