//! The paper's simplified graph-attention layer (SPEC §3, paper eqs. (23)–(25)).
//!
//! Per head `k`: a matrix `W^k [d, C]` (key = value) and a query vector `a^k [C]`.
//! Over the node set `j ∈ {self} ∪ present neighbours`:
//! `ζ_jk = LeakyReLU_0.2(a^k · W^k x_j)`, `α_·k = softmax_j(ζ_·k)`,
//! `out = ELU(mean_k Σ_j α_jk W^k x_j)`.
//!
//! Two forms of the same function:
//! - **direct**: `h_jk = W^k x_j` for every node and head, as the equations read;
//! - **factored** (5x fewer multiply-adds): `a^k·(W^k x_j) = x_j·(W^kᵀ a^k)` and
//!   `Σ_j α_jk W^k x_j = W^k (Σ_j α_jk x_j)`.
//!
//! Storage: `W [d, H*C]` (head `k` is columns `k*C..(k+1)*C`), `a [H, C]`.
//!
//! Four code paths compute this one function; none can serve for another without
//! changing the float order of its sums (and so the bits of training runs):
//! - [`GatLayer::forward_tape`] `Direct`: the equations as read, generic tape ops
//!   (the reference the gradient checks compare the others with);
//! - [`GatLayer::forward_tape`] `Factored`: the update's path; `W^kᵀa^k` by
//!   `sum_axis`, the fused [`Tape::gat_attend`] (softmax by `× 1/Σ`) and one `matmul`;
//! - [`GatLayer::infer`] `Factored`: the rollout's path, one sample, no tape and no
//!   allocation; `W^kᵀa^k` by [`dot`] ([`GatLayer::precompute`]), softmax by `/ Σ`,
//!   [`kernels::gemv_acc`] in place of the matmul;
//! - [`GatLayer::infer`] `Direct`: the equations with no tape (`h_jk` kept in scratch),
//!   the no-tape check of the factored inference.

use super::init::{normal_array, orthogonal_array};
use super::kernels::{self, axpy, dot};
use super::params::{ParamId, ParamStore};
use crate::tensor::{Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;

/// Negative slope of the score LeakyReLU.
pub const GAT_LEAKY_SLOPE: f64 = 0.2;

/// Which of the two equal forms to compute (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GatForm {
    /// `h_jk = W^k x_j` for every node and head, as eqs. (23)–(25) read.
    Direct,
    /// Scores from `x_j·(W^kᵀa^k)`, aggregate `W^k (Σ_j α_jk x_j)`.
    Factored,
}

/// One GAT layer.
#[derive(Clone, Debug)]
pub struct GatLayer {
    /// `W [d_in, heads*width]` (name `<prefix>.W`).
    pub w: ParamId,
    /// `a [heads, width]` (name `<prefix>.a`).
    pub a: ParamId,
    pub d_in: usize,
    pub heads: usize,
    pub width: usize,
}

/// Precomputed `wa [heads, d_in]`, `wa[k,:] = W^k a^k`, for factored inference
/// with frozen weights (recompute after every update: [`GatLayer::precompute`]).
#[derive(Clone, Debug)]
pub struct GatPre<F> {
    pub wa: Vec<F>,
}

/// Scratch for [`GatLayer::infer`] (no allocation per call).
#[derive(Clone, Debug)]
pub struct GatScratch<F> {
    /// Scores / attention `[1+K, heads]`.
    pub alpha: Vec<F>,
    /// Factored: `xa [heads, d_in]`; direct: `h [1+K, heads*width]`.
    pub buf: Vec<F>,
}

impl GatLayer {
    /// Adds `<name>.W` (orthogonal, gain √2) and `<name>.a` (`N(0, 0.1²)`), as torch_policy.py.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        name: &str,
        d_in: usize,
        heads: usize,
        width: usize,
        rng: &mut SmallRng,
    ) -> Self {
        let w = store.add(
            &format!("{name}.W"),
            orthogonal_array(&[d_in, heads * width], 2f64.sqrt(), rng),
        );
        let a = store.add(
            &format!("{name}.a"),
            normal_array(&[heads, width], 0.1, rng),
        );
        GatLayer {
            w,
            a,
            d_in,
            heads,
            width,
        }
    }

    /// Softmax keep-mask `[B, 1+K, H]` from the neighbour mask `[B, K]` (self always kept).
    pub fn score_mask(&self, nb_mask: &ArrayD<bool>) -> ArrayD<bool> {
        let (b, k) = (nb_mask.shape()[0], nb_mask.shape()[1]);
        ArrayD::from_shape_fn(IxDyn(&[b, 1 + k, self.heads]), |ix| {
            ix[1] == 0 || nb_mask[[ix[0], ix[1] - 1]]
        })
    }

    /// Tape forward. `x_self [B, d]`, `x_nb [B, K, d]` (received messages; a constant
    /// in training, a leaf in gradient checks), `nb_mask [B, K]` (true = present) -> `[B, width]`.
    pub fn forward_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        x_self: Var,
        x_nb: Var,
        nb_mask: &ArrayD<bool>,
        form: GatForm,
    ) -> Var {
        let (h, c, d) = (self.heads, self.width, self.d_in);
        let b = tape.shape(x_self)[0];
        let k = tape.shape(x_nb)[1];
        let n = 1 + k;
        let (w, a) = (vars[self.w], vars[self.a]);
        let out = match form {
            GatForm::Direct => {
                let keep = self.score_mask(nb_mask);
                let xs = tape.reshape(x_self, &[b, 1, d]);
                let x = tape.concat(&[xs, x_nb], 1); // [B, N, d]
                let x2 = tape.reshape(x, &[b * n, d]);
                let hh = tape.matmul(x2, w); // [B*N, H*C]
                let h4 = tape.reshape(hh, &[b, n, h, c]);
                let ha = tape.mul(h4, a); // broadcast a [H, C]
                let s = tape.sum_axis(ha, 3, false); // [B, N, H]
                let s = tape.leaky_relu(s, F::from_f64(GAT_LEAKY_SLOPE));
                let alpha = tape.softmax(s, 1, Some(&keep));
                let alpha4 = tape.reshape(alpha, &[b, n, h, 1]);
                let wsum = tape.mul(alpha4, h4);
                let agg = tape.sum_axis(wsum, 1, false); // [B, H, C]
                tape.mean_axis(agg, 1, false) // [B, C]
            }
            GatForm::Factored => {
                let w3 = tape.reshape(w, &[d, h, c]);
                let wa_full = tape.mul(w3, a);
                let wa = tape.sum_axis(wa_full, 2, false); // [d, H]
                                                           // scores, masked softmax and Σ_j α_jk x_j in one op: [B, H*d]
                let xa2 = tape.gat_attend(x_self, x_nb, wa, nb_mask, F::from_f64(GAT_LEAKY_SLOPE));
                let wt = tape.transpose(w3, 0, 1); // [H, d, C]
                let wr = tape.reshape(wt, &[h * d, c]);
                let o = tape.matmul(xa2, wr);
                tape.mul_scalar(o, F::from_f64(1.0 / h as f64))
            }
        };
        tape.elu(out, F::one())
    }

    /// `wa = W^k a^k` for every head (factored inference).
    pub fn precompute<F: Scalar>(&self, store: &ParamStore<F>) -> GatPre<F> {
        let (h, c, d) = (self.heads, self.width, self.d_in);
        let (w, a) = (store.slice(self.w), store.slice(self.a));
        let mut wa = vec![F::zero(); d * h];
        for i in 0..d {
            for k in 0..h {
                wa[k * d + i] = dot(
                    &w[i * h * c + k * c..i * h * c + (k + 1) * c],
                    &a[k * c..(k + 1) * c],
                );
            }
        }
        GatPre { wa }
    }

    /// Scratch sized for `k_nb` neighbour slots.
    pub fn scratch<F: Scalar>(&self, k_nb: usize) -> GatScratch<F> {
        let n = 1 + k_nb;
        GatScratch {
            alpha: vec![F::zero(); n * self.heads],
            buf: vec![F::zero(); (self.heads * self.d_in).max(n * self.heads * self.width)],
        }
    }

    /// One sample, no tape. `x_self [d]`, `x_nb [K*d]` (neighbour `j` at `j*d..`),
    /// `nb_mask [K]` -> `out [width]`. `pre` is needed for [`GatForm::Factored`].
    #[allow(clippy::too_many_arguments)]
    pub fn infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        pre: Option<&GatPre<F>>,
        form: GatForm,
        x_self: &[F],
        x_nb: &[F],
        nb_mask: &[bool],
        s: &mut GatScratch<F>,
        out: &mut [F],
    ) {
        let (h, c, d) = (self.heads, self.width, self.d_in);
        let k = nb_mask.len();
        let n = 1 + k;
        debug_assert_eq!(x_nb.len(), k * d);
        let node = |j: usize| -> &[F] {
            if j == 0 {
                x_self
            } else {
                &x_nb[(j - 1) * d..j * d]
            }
        };
        let kept = |j: usize| j == 0 || nb_mask[j - 1];
        let w = store.slice(self.w);
        let slope = F::from_f64(GAT_LEAKY_SLOPE);
        let alpha = &mut s.alpha[..n * h];
        // Per kept node and head: the score's dot and the aggregation's axpy
        // (their products through `gemv_acc` count themselves).
        let kept_nodes = (0..n).filter(|&j| kept(j)).count();
        let len = match form {
            GatForm::Factored => d,
            GatForm::Direct => c,
        };
        crate::tensor::flops::add(4 * (kept_nodes * h * len) as u64);
        // scores ζ_jk
        match form {
            GatForm::Factored => {
                let wa = &pre.expect("factored GAT inference needs GatPre").wa;
                for j in 0..n {
                    if !kept(j) {
                        continue;
                    }
                    let xj = node(j);
                    for kk in 0..h {
                        alpha[j * h + kk] = dot(xj, &wa[kk * d..(kk + 1) * d]);
                    }
                }
            }
            GatForm::Direct => {
                let a = store.slice(self.a);
                let hc = h * c;
                for j in 0..n {
                    if !kept(j) {
                        continue;
                    }
                    let hj = &mut s.buf[j * hc..(j + 1) * hc];
                    hj.fill(F::zero());
                    kernels::gemv_acc(node(j), w, hc, 0, hj);
                    for kk in 0..h {
                        alpha[j * h + kk] =
                            dot(&hj[kk * c..(kk + 1) * c], &a[kk * c..(kk + 1) * c]);
                    }
                }
            }
        }
        // α = masked softmax over nodes, per head
        for kk in 0..h {
            let mut m = F::NEG_INF;
            for j in (0..n).filter(|&j| kept(j)) {
                let z = kernels::leaky_relu(alpha[j * h + kk], slope);
                alpha[j * h + kk] = z;
                m = m.max(z);
            }
            let mut sum = F::zero();
            for j in 0..n {
                if kept(j) {
                    let e = (alpha[j * h + kk] - m).exp();
                    alpha[j * h + kk] = e;
                    sum += e;
                } else {
                    alpha[j * h + kk] = F::zero();
                }
            }
            for j in 0..n {
                alpha[j * h + kk] /= sum;
            }
        }
        // aggregate, mean over heads
        out[..c].fill(F::zero());
        let inv_h = F::from_f64(1.0 / h as f64);
        match form {
            GatForm::Factored => {
                let xa = &mut s.buf[..h * d];
                xa.fill(F::zero());
                for j in (0..n).filter(|&j| kept(j)) {
                    let xj = node(j);
                    for kk in 0..h {
                        axpy(alpha[j * h + kk], xj, &mut xa[kk * d..(kk + 1) * d]);
                    }
                }
                // out = (1/H) Σ_k W^kᵀ xa_k ; W^k is columns k*C.. of W [d, H*C]
                for kk in 0..h {
                    kernels::gemv_acc(&xa[kk * d..(kk + 1) * d], w, h * c, kk * c, &mut out[..c]);
                }
                for o in &mut out[..c] {
                    *o *= inv_h;
                }
            }
            GatForm::Direct => {
                let hc = h * c;
                for j in (0..n).filter(|&j| kept(j)) {
                    for kk in 0..h {
                        let hjk = &s.buf[j * hc + kk * c..j * hc + (kk + 1) * c];
                        axpy(alpha[j * h + kk] * inv_h, hjk, &mut out[..c]);
                    }
                }
            }
        }
        kernels::elu_inplace(&mut out[..c], F::one());
    }
}
