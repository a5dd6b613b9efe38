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

/// `f(&mut out[i], a[i·sa], b[i·sb])` over `shape` (at least one axis);
/// `out` is contiguous; `sa`, `sb` from [`bcast_strides`] (innermost stride 0 or 1).
/// The innermost axis is the base case; outer axes recurse.
pub(crate) fn zip3<F: Scalar>(
    shape: &[usize],
    out: &mut [F],
    (a, sa): (&[F], &[usize]),
    (b, sb): (&[F], &[usize]),
    f: &impl Fn(&mut F, F, F),
) {
    match *shape {
        [n] => {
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
                (0, 0) => out.iter_mut().for_each(|o| f(o, a[0], b[0])),
                (ia, ib) => {
                    unreachable!("innermost strides {ia}, {ib}: bcast_strides gives 0 or 1")
                }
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

/// `out[i·so] += g[i]` over `shape` (at least one axis; `g` contiguous; `so`
/// from [`bcast_strides`], 0 on summed axes, so the innermost stride is 0 or 1).
pub(crate) fn sum_into<F: Scalar>(shape: &[usize], g: &[F], out: &mut [F], so: &[usize]) {
    match *shape {
        [n] => match so[0] {
            0 => out[0] += g[..n].iter().fold(F::zero(), |s, &x| s + x),
            1 => out[..n].iter_mut().zip(&g[..n]).for_each(|(o, &x)| *o += x),
            s => unreachable!("innermost stride {s}: bcast_strides gives 0 or 1"),
        },
        _ => {
            let inner: usize = shape[1..].iter().product();
            for (i, chunk) in g.chunks_exact(inner.max(1)).take(shape[0]).enumerate() {
                sum_into(&shape[1..], chunk, &mut out[i * so[0]..], &so[1..]);
            }
        }
    }
}

/// `out[i] = src[i·ss]` over `shape` (at least one axis; `out` contiguous; `ss`
/// from [`bcast_strides`], 0 on broadcast axes, so the innermost stride is 0 or 1).
pub(crate) fn broadcast_copy<F: Scalar>(shape: &[usize], src: &[F], ss: &[usize], out: &mut [F]) {
    match *shape {
        [n] => match ss[0] {
            0 => out[..n].fill(src[0]),
            1 => out[..n].copy_from_slice(&src[..n]),
            s => unreachable!("innermost stride {s}: bcast_strides gives 0 or 1"),
        },
        _ => {
            for (i, chunk) in rows_mut(shape, out) {
                broadcast_copy(&shape[1..], &src[i * ss[0]..], &ss[1..], chunk);
            }
        }
    }
}
