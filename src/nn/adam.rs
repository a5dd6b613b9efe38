//! Adam (Kingma & Ba; PyTorch's update order) with global grad-norm clipping
//! (`torch.nn.utils.clip_grad_norm_`). Defaults of SPEC §4: lr 3e-4, eps 1e-5.

use super::params::ParamStore;
use crate::tensor::{Array, Grads, Scalar, Var};

/// Adam hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamConfig {
    /// Step size.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Added to `sqrt(v_hat)` (SPEC §4: 1e-5, as CleanRL's PPO).
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 3e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
        }
    }
}

/// Adam state for one [`ParamStore`]: moments `m`, `v` of the same layout and the step count.
#[derive(Clone, Debug)]
pub struct Adam<F: Scalar> {
    /// Hyper-parameters (may be changed between steps, e.g. lr annealing).
    pub cfg: AdamConfig,
    m: Vec<Array<F>>,
    v: Vec<Array<F>>,
    t: u64,
}

impl<F: Scalar> Adam<F> {
    /// Zero moments shaped like `store`.
    pub fn new(cfg: AdamConfig, store: &ParamStore<F>) -> Self {
        let z: Vec<Array<F>> = store
            .arrays()
            .iter()
            .map(|a| Array::zeros(a.raw_dim()))
            .collect();
        Adam {
            cfg,
            m: z.clone(),
            v: z,
            t: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// The moments `(m, v)` (one array per parameter tensor, store order) and the
    /// step count, for checkpoints.
    pub fn state(&self) -> (&[Array<F>], &[Array<F>], u64) {
        (&self.m, &self.v, self.t)
    }

    /// Restores what [`Adam::state`] returned; every array must have the shape
    /// of the current moment it replaces.
    pub fn set_state(&mut self, m: Vec<Array<F>>, v: Vec<Array<F>>, t: u64) -> Result<(), String> {
        let fits = |new: &[Array<F>], old: &[Array<F>]| {
            new.len() == old.len() && new.iter().zip(old).all(|(a, b)| a.shape() == b.shape())
        };
        if !fits(&m, &self.m) || !fits(&v, &self.v) {
            return Err("Adam state does not match the parameter layout".into());
        }
        self.m = m;
        self.v = v;
        self.t = t;
        Ok(())
    }

    /// Resets the moments and the step count.
    pub fn reset(&mut self) {
        for a in self.m.iter_mut().chain(self.v.iter_mut()) {
            a.fill(F::zero());
        }
        self.t = 0;
    }

    /// One Adam step: for every tensor, `m = b1 m + (1-b1) g`, `v = b2 v + (1-b2) g^2`,
    /// `p -= lr/(1-b1^t) * m / (sqrt(v)/sqrt(1-b2^t) + eps)`.
    /// `grads[i]` is the gradient of tensor `i` (same shape).
    pub fn step(&mut self, store: &mut ParamStore<F>, grads: &[Array<F>]) {
        assert_eq!(
            grads.len(),
            store.len(),
            "one gradient per parameter tensor"
        );
        self.t += 1;
        let c = self.cfg;
        let t = self.t as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2_sqrt = (1.0 - c.beta2.powi(t)).sqrt();
        let (b1, b2) = (F::from_f64(c.beta1), F::from_f64(c.beta2));
        let (ob1, ob2) = (F::from_f64(1.0 - c.beta1), F::from_f64(1.0 - c.beta2));
        let step = F::from_f64(c.lr / bc1);
        let inv_bc2 = F::from_f64(1.0 / bc2_sqrt);
        let eps = F::from_f64(c.eps);
        for (i, g) in grads.iter().enumerate() {
            let p = store.get_mut(i);
            assert_eq!(p.shape(), g.shape(), "gradient shape of tensor {i}");
            let (ps, gs) = (
                p.as_slice_mut().expect("contiguous"),
                g.as_slice().expect("contiguous"),
            );
            let ms = self.m[i].as_slice_mut().expect("contiguous");
            let vs = self.v[i].as_slice_mut().expect("contiguous");
            assert!(gs.len() == ps.len() && ms.len() == ps.len() && vs.len() == ps.len());
            // zip, no indexing: no bounds checks, so the loop vectorises
            for (((p, &gj), m), v) in ps.iter_mut().zip(gs).zip(ms.iter_mut()).zip(vs.iter_mut()) {
                let mj = b1 * *m + ob1 * gj;
                let vj = b2 * *v + ob2 * gj * gj;
                *m = mj;
                *v = vj;
                *p -= step * mj / (vj.sqrt() * inv_bc2 + eps);
            }
        }
    }
}

/// Global L2 norm of all gradients, then scales them by `max_norm / (norm + 1e-6)`
/// when that is below 1 (PyTorch's `clip_grad_norm_`). Returns the norm before clipping.
pub fn clip_grad_norm<F: Scalar>(grads: &mut [Array<F>], max_norm: f64) -> f64 {
    // Eight interleaved f64 partial sums per tensor (fixed order: deterministic,
    // independent of threads) instead of one serial chain.
    let sq: f64 = grads
        .iter()
        .map(|g| {
            let gs = g.as_standard_layout();
            let gs = gs.as_slice().expect("standard layout");
            let mut acc = [0.0f64; 8];
            let mut chunks = gs.chunks_exact(8);
            for c in &mut chunks {
                for (a, &x) in acc.iter_mut().zip(c) {
                    let x = x.to_f64();
                    *a += x * x;
                }
            }
            let tail: f64 = chunks
                .remainder()
                .iter()
                .map(|&x| x.to_f64() * x.to_f64())
                .sum();
            acc.iter().sum::<f64>() + tail
        })
        .sum();
    let norm = sq.sqrt();
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = F::from_f64(coef);
        for g in grads.iter_mut() {
            match g.as_slice_mut() {
                Some(gs) => gs.iter_mut().for_each(|x| *x *= c),
                None => g.mapv_inplace(|x| x * c),
            }
        }
    }
    norm
}

/// Takes the gradient of every parameter leaf (`vars` from [`ParamStore::to_tape`])
/// out of `grads`, in store order; a parameter no gradient reached gets zeros.
pub fn collect_grads<F: Scalar>(
    grads: &mut Grads<F>,
    vars: &[Var],
    store: &ParamStore<F>,
) -> Vec<Array<F>> {
    vars.iter()
        .zip(store.arrays())
        .map(|(&v, a)| match grads.take(v) {
            Some(g) => {
                assert_eq!(g.shape(), a.shape(), "gradient shape");
                if g.is_standard_layout() {
                    g
                } else {
                    g.as_standard_layout().into_owned()
                }
            }
            None => Array::zeros(a.raw_dim()),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{arr1, IxDyn};

    #[test]
    fn first_step_moves_by_lr_times_sign() {
        // t=1: m_hat = g, v_hat = g^2, step = lr * g / (|g| + eps) ~ lr * sign(g)
        let mut store = ParamStore::<f64>::new();
        store.add("p", arr1(&[1.0, -2.0, 0.5]).into_dyn());
        let mut adam = Adam::new(
            AdamConfig {
                lr: 0.1,
                eps: 1e-8,
                ..Default::default()
            },
            &store,
        );
        let g = vec![arr1(&[3.0, -0.5, 0.0]).into_dyn()];
        adam.step(&mut store, &g);
        let p = store.get(0);
        assert!((p[0] - 0.9).abs() < 1e-8);
        assert!((p[1] - (-1.9)).abs() < 1e-8);
        assert_eq!(p[2], 0.5);
    }

    #[test]
    fn matches_hand_computed_second_step() {
        let mut store = ParamStore::<f64>::new();
        store.add("p", Array::from_elem(IxDyn(&[1]), 0.0));
        let cfg = AdamConfig {
            lr: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
        };
        let mut adam = Adam::new(cfg, &store);
        adam.step(&mut store, &[arr1(&[1.0]).into_dyn()]);
        adam.step(&mut store, &[arr1(&[-2.0]).into_dyn()]);
        // by hand
        let (mut p, mut m, mut v) = (0.0f64, 0.0f64, 0.0f64);
        for (t, g) in [(1, 1.0f64), (2, -2.0)] {
            m = 0.9 * m + 0.1 * g;
            v = 0.999 * v + 0.001 * g * g;
            let mh = m / (1.0 - 0.9f64.powi(t));
            let vh = v / (1.0 - 0.999f64.powi(t));
            p -= 0.01 * mh / (vh.sqrt() + 1e-5);
        }
        assert!(
            (store.get(0)[0] - p).abs() < 1e-10,
            "{} vs {p}",
            store.get(0)[0]
        );
    }

    fn two_tensors() -> ParamStore<f64> {
        let mut store = ParamStore::<f64>::new();
        store.add("a", arr1(&[1.0, -2.0, 0.5]).into_dyn());
        store.add("b", Array::from_elem(IxDyn(&[2, 2]), 0.25));
        store
    }

    #[test]
    fn reset_returns_to_a_fresh_optimiser() {
        let g = vec![
            arr1(&[3.0, -0.5, 1.0]).into_dyn(),
            Array::from_elem(IxDyn(&[2, 2]), -1.5),
        ];
        let (mut used, mut fresh) = (two_tensors(), two_tensors());
        let mut adam = Adam::new(AdamConfig::default(), &used);
        adam.step(&mut used, &g);
        adam.step(&mut used, &g);
        adam.reset();
        assert_eq!(adam.steps(), 0);
        let (m, v, t) = adam.state();
        assert_eq!(t, 0);
        assert!(m.iter().chain(v).all(|a| a.iter().all(|&x| x == 0.0)));
        // from the same parameters, the step after reset is a first step
        let before = used.clone();
        adam.step(&mut used, &g);
        let mut first = Adam::new(AdamConfig::default(), &fresh);
        fresh.arrays_mut().clone_from_slice(before.arrays());
        first.step(&mut fresh, &g);
        assert_eq!(used.arrays(), fresh.arrays());
    }

    #[test]
    fn set_state_takes_a_matching_layout_and_refuses_any_other() {
        let store = two_tensors();
        let mut adam = Adam::new(AdamConfig::default(), &store);
        let like =
            |x: f64| -> Vec<Array<f64>> { store.arrays().iter().map(|a| a.mapv(|_| x)).collect() };
        adam.set_state(like(0.5), like(2.0), 7).unwrap();
        let (m, v, t) = adam.state();
        assert_eq!((m.to_vec(), v.to_vec(), t), (like(0.5), like(2.0), 7));
        let short = like(1.0)[..1].to_vec();
        let mut wrong_shape = like(1.0);
        wrong_shape[1] = Array::zeros(IxDyn(&[4]));
        for (m, v) in [
            (short.clone(), like(1.0)),
            (like(1.0), short),
            (wrong_shape.clone(), like(1.0)),
            (like(1.0), wrong_shape),
        ] {
            assert!(adam.set_state(m, v, 9).is_err());
            // a refused state leaves the optimiser as it was
            assert_eq!(adam.steps(), 7);
            assert_eq!(adam.state().0, &like(0.5)[..]);
        }
    }

    #[test]
    fn clip_norm_over_full_chunks_and_a_remainder_is_the_plain_norm() {
        // 19 and 8 entries: two full chunks of 8 plus 3, and one chunk exactly;
        // and a transposed (non-contiguous) [2, 3], scaled element by element
        let a: Vec<f64> = (0..19).map(|i| 0.3 * i as f64 - 2.0).collect();
        let b: Vec<f64> = (0..8).map(|i| 1.0 + 0.5 * i as f64).collect();
        let c = ndarray::arr2(&[[1.0, -2.0, 3.0], [0.5, 4.0, -1.0]]).reversed_axes();
        let want = a
            .iter()
            .chain(&b)
            .chain(&c)
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        let mut g = vec![
            arr1(&a).into_dyn(),
            arr1(&b).into_dyn(),
            c.clone().into_dyn(),
        ];
        assert!(g[2].as_slice_mut().is_none());
        let n = clip_grad_norm(&mut g, 1.0);
        assert!((n - want).abs() < 1e-12 * want, "{n} vs {want}");
        let scale = 1.0 / (want + 1e-6);
        let before = a.iter().chain(&b).chain(c.iter());
        for (got, x) in g.iter().flat_map(|t| t.iter()).zip(before) {
            assert!((got - x * scale).abs() < 1e-15);
        }
    }

    #[test]
    fn clip_scales_to_max_norm_and_leaves_small_alone() {
        let mut g = vec![arr1(&[3.0f64, 0.0]).into_dyn(), arr1(&[4.0f64]).into_dyn()];
        let n = clip_grad_norm(&mut g, 0.5);
        assert!((n - 5.0).abs() < 1e-12);
        let after: f64 = g
            .iter()
            .flat_map(|a| a.iter())
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        assert!((after - 0.5 * 5.0 / (5.0 + 1e-6)).abs() < 1e-12);
        let mut small = vec![arr1(&[0.1f64]).into_dyn()];
        clip_grad_norm(&mut small, 0.5);
        assert_eq!(small[0][0], 0.1);
    }
}
