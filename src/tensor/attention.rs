//! Fused attention aggregation of the factored GAT (SPEC §3, paper eqs. 23–25):
//! scores, masked softmax over {self} ∪ neighbours and the α-weighted input
//! sums in one op, so the GAT needs no concat, bmm, transposes or softmax lanes.
//!
//! Per sample `b`, head `k`, node `j ∈ 0..N` (`x_0 = x_self[b]`, `x_j = x_nb[b, j−1]`):
//! `e_jk = x_j·wa[:, k]`, `z = LeakyReLU_slope(e)`, `α_·k = softmax_j(z_·k)` over kept
//! nodes (self always kept, neighbour `j` kept iff `nb_mask[b, j−1]`), and
//! `out[b, k·d..(k+1)·d] = Σ_j α_jk x_j`.
//!
//! `nn::gat`'s no-tape inference computes the same per sample but stays apart: it
//! writes into caller scratch without allocating, and divides by `Σ` where this op
//! multiplies by `1/Σ` (and its `dot` sums in four lanes, this one in eight), so
//! merging would change the bits of either the rollouts or the updates.

use super::tape::{Acc, Op, Tape, Var};
use super::{Array, Scalar};
use ndarray::{ArrayD, IxDyn};

/// Geometry `(B, K, d, H)` checked against the inputs.
fn dims(xs: &[usize], xn: &[usize], wa: &[usize], mask: &[usize]) -> (usize, usize, usize, usize) {
    assert!(
        xs.len() == 2 && xn.len() == 3 && wa.len() == 2 && mask.len() == 2,
        "gat_attend: x_self {xs:?} [B,d], x_nb {xn:?} [B,K,d], wa {wa:?} [d,H], mask {mask:?} [B,K]"
    );
    let (b, d) = (xs[0], xs[1]);
    let k = xn[1];
    assert!(
        xn[0] == b && xn[2] == d && wa[0] == d && mask == [b, k],
        "gat_attend: x_self {xs:?}, x_nb {xn:?}, wa {wa:?}, mask {mask:?} do not fit"
    );
    (b, k, d, wa[1])
}

/// The nodes of each sample, read from the flat inputs: `x_self [B, d]`,
/// `x_nb [B, K, d]`, `nb_mask [B, K]` (forward and backward index them alike).
struct Nodes<'a, F> {
    xs: &'a [F],
    xn: &'a [F],
    ml: &'a [bool],
    kn: usize,
    d: usize,
}

impl<'a, F> Nodes<'a, F> {
    /// Node `j` of sample `bi`: `x_self[bi]` for `j = 0`, else `x_nb[bi, j − 1]` (`[d]`).
    #[inline]
    fn node(&self, bi: usize, j: usize) -> &'a [F] {
        let (d, kn) = (self.d, self.kn);
        if j == 0 {
            &self.xs[bi * d..(bi + 1) * d]
        } else {
            &self.xn[(bi * kn + j - 1) * d..(bi * kn + j) * d]
        }
    }

    /// Whether node `j` of sample `bi` takes part (self always; a neighbour if present).
    #[inline]
    fn kept(&self, bi: usize, j: usize) -> bool {
        j == 0 || self.ml[bi * self.kn + j - 1]
    }
}

/// Dot product with eight interleaved partial sums (vectorisable; fixed order).
#[inline]
fn dot<F: Scalar>(a: &[F], b: &[F]) -> F {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [F::zero(); 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (&x, &y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

#[inline]
fn axpy<F: Scalar>(alpha: F, x: &[F], y: &mut [F]) {
    y.iter_mut().zip(x).for_each(|(y, &x)| *y += alpha * x);
}

/// `[d, H] → [H, d]` (rows of the result are the per-head query vectors).
fn transpose_dh<F: Scalar>(wa: &[F], d: usize, h: usize) -> Vec<F> {
    let mut t = vec![F::zero(); h * d];
    for i in 0..d {
        for k in 0..h {
            t[k * d + i] = wa[i * h + k];
        }
    }
    t
}

impl<F: Scalar> Tape<F> {
    /// Fused GAT attention: `x_self [B, d]`, `x_nb [B, K, d]`, `wa [d, H]`
    /// (`wa[:, k] = W^kᵀ a^k`), `nb_mask [B, K]` (true = present) →
    /// `[B, H·d]` with block `k` = `Σ_j α_jk x_j` (see the module doc).
    pub fn gat_attend(
        &mut self,
        x_self: Var,
        x_nb: Var,
        wa: Var,
        nb_mask: &ArrayD<bool>,
        slope: F,
    ) -> Var {
        let (b, kn, d, h) = dims(
            self.shape(x_self),
            self.shape(x_nb),
            self.shape(wa),
            nb_mask.shape(),
        );
        let n = 1 + kn;
        let mask = nb_mask.as_standard_layout();
        let ml = mask.as_slice().expect("standard layout");
        let xs = self.value(x_self).as_slice().expect("standard layout");
        let xn = self.value(x_nb).as_slice().expect("standard layout");
        let wat = transpose_dh(self.value(wa).as_slice().expect("standard layout"), d, h);
        // aux [B, N, H, 2]: α and the LeakyReLU slope factor of e.
        let mut aux = vec![F::zero(); b * n * h * 2];
        let mut out = vec![F::zero(); b * h * d];
        let mut e = vec![F::zero(); n * h];
        let nodes = Nodes { xs, xn, ml, kn, d };
        // Per kept node and head: the score's dot and the weighted sum's axpy.
        let kept_nodes = (b + ml.iter().filter(|&&m| m).count()) as u64;
        super::flops::add(4 * kept_nodes * (h * d) as u64);
        for bi in 0..b {
            let node = |j: usize| nodes.node(bi, j);
            let kept = |j: usize| nodes.kept(bi, j);
            let a = &mut aux[bi * n * h * 2..(bi + 1) * n * h * 2];
            for j in (0..n).filter(|&j| kept(j)) {
                let xj = node(j);
                for k in 0..h {
                    let s = dot(xj, &wat[k * d..(k + 1) * d]);
                    let pos = s > F::zero();
                    e[j * h + k] = if pos { s } else { slope * s };
                    a[(j * h + k) * 2 + 1] = if pos { F::one() } else { slope };
                }
            }
            for k in 0..h {
                let mut mx = F::NEG_INF;
                for j in (0..n).filter(|&j| kept(j)) {
                    mx = mx.max(e[j * h + k]);
                }
                let mut sum = F::zero();
                for j in (0..n).filter(|&j| kept(j)) {
                    let v = (e[j * h + k] - mx).exp();
                    a[(j * h + k) * 2] = v;
                    sum += v;
                }
                let inv = F::one() / sum;
                for j in (0..n).filter(|&j| kept(j)) {
                    a[(j * h + k) * 2] *= inv;
                }
            }
            let o = &mut out[bi * h * d..(bi + 1) * h * d];
            for j in (0..n).filter(|&j| kept(j)) {
                let xj = node(j);
                for k in 0..h {
                    axpy(a[(j * h + k) * 2], xj, &mut o[k * d..(k + 1) * d]);
                }
            }
        }
        let aux = self.push(
            Op::Constant {},
            Array::from_shape_vec(IxDyn(&[b, n, h, 2]), aux).expect("B·N·H·2"),
        );
        let out = Array::from_shape_vec(IxDyn(&[b, h * d]), out).expect("B·H·d");
        self.push(
            Op::GatAttend {
                x_self,
                x_nb,
                wa,
                mask: mask.into_owned(),
                aux,
            },
            out,
        )
    }
}

/// gat_attend: with `G_k = ∂L/∂out[b, k]`: `dα_j = G_k·x_j`,
/// `de_j = f_j α_j (dα_j − Σ_i α_i dα_i)` (`f_j` the LeakyReLU factor),
/// `dx_j += α_j G_k + de_j wa[:, k]`, `dwa[:, k] += Σ_b Σ_j de_j x_j`.
/// Masked nodes get exactly 0.
pub(crate) fn gat_attend_backward<F: Scalar>(
    acc: &mut Acc<'_, F>,
    g: Array<F>,
    x_self: Var,
    x_nb: Var,
    wa: Var,
    mask: &ArrayD<bool>,
    aux: Var,
) {
    let (b, kn, d, h) = dims(
        acc.val(x_self).shape(),
        acc.val(x_nb).shape(),
        acc.val(wa).shape(),
        mask.shape(),
    );
    let n = 1 + kn;
    let ml = mask.as_slice().expect("standard layout");
    let xs = acc.val(x_self).as_slice().expect("standard layout");
    let xn = acc.val(x_nb).as_slice().expect("standard layout");
    let wat = transpose_dh(acc.val(wa).as_slice().expect("standard layout"), d, h);
    let al = acc.val(aux).as_slice().expect("standard layout");
    let gl = g.as_slice().expect("standard layout");
    let (want_s, want_n, want_w) = (acc.wants(x_self), acc.wants(x_nb), acc.wants(wa));
    let mut dxs = vec![F::zero(); if want_s { b * d } else { 0 }];
    let mut dxn = vec![F::zero(); if want_n { b * kn * d } else { 0 }];
    let mut dwat = vec![F::zero(); if want_w { h * d } else { 0 }];
    let mut de = vec![F::zero(); n * h];
    let nodes = Nodes { xs, xn, ml, kn, d };
    // Per kept node and head: dα's dot, two axpys into a wanted dx, one into dwa.
    let (kept_self, kept_nb) = (b as u64, ml.iter().filter(|&&m| m).count() as u64);
    let macs = kept_self
        + kept_nb
        + 2 * (kept_self * want_s as u64 + kept_nb * want_n as u64)
        + (kept_self + kept_nb) * want_w as u64;
    super::flops::add(2 * macs * (h * d) as u64);
    for bi in 0..b {
        let node = |j: usize| nodes.node(bi, j);
        let kept = |j: usize| nodes.kept(bi, j);
        let a = &al[bi * n * h * 2..(bi + 1) * n * h * 2];
        let gb = &gl[bi * h * d..(bi + 1) * h * d];
        for k in 0..h {
            let gk = &gb[k * d..(k + 1) * d];
            let mut s = F::zero();
            for j in (0..n).filter(|&j| kept(j)) {
                let da = dot(gk, node(j));
                de[j * h + k] = da;
                s += a[(j * h + k) * 2] * da;
            }
            for j in (0..n).filter(|&j| kept(j)) {
                let (alpha, f) = (a[(j * h + k) * 2], a[(j * h + k) * 2 + 1]);
                de[j * h + k] = f * alpha * (de[j * h + k] - s);
            }
        }
        for j in (0..n).filter(|&j| kept(j)) {
            let dst: Option<&mut [F]> = if j == 0 {
                want_s.then(|| &mut dxs[bi * d..(bi + 1) * d])
            } else {
                want_n.then(|| &mut dxn[(bi * kn + j - 1) * d..(bi * kn + j) * d])
            };
            if let Some(dst) = dst {
                for k in 0..h {
                    axpy(a[(j * h + k) * 2], &gb[k * d..(k + 1) * d], dst);
                    axpy(de[j * h + k], &wat[k * d..(k + 1) * d], dst);
                }
            }
            if want_w {
                let xj = node(j);
                for k in 0..h {
                    axpy(de[j * h + k], xj, &mut dwat[k * d..(k + 1) * d]);
                }
            }
        }
    }
    if want_s {
        acc.add(
            x_self,
            Array::from_shape_vec(IxDyn(&[b, d]), dxs).expect("B·d"),
        );
    }
    if want_n {
        acc.add(
            x_nb,
            Array::from_shape_vec(IxDyn(&[b, kn, d]), dxn).expect("B·K·d"),
        );
    }
    if want_w {
        let dwa = transpose_dh(&dwat, h, d); // [H, d] → [d, H]
        acc.add(wa, Array::from_shape_vec(IxDyn(&[d, h]), dwa).expect("d·H"));
    }
}
