//! Gossip averaging of parameters across UAVs (Algorithm 1's consensus step,
//! SPEC §4).
//!
//! After each local update every active UAV m replaces its parameters by a
//! weighted average of its own and its neighbours' **pre-round** parameters
//! (synchronous): θ_m ← Σ_j W_mj θ̃_j, with W row-stochastic.
//!
//! - [`GossipWeights::Uniform`] — Algorithm 1 literally: W_mj = 1/(1+|N_m|)
//!   for j ∈ {m} ∪ N_m, with N_m as given (the K nearest within R_com, **not**
//!   symmetric), so W is not column-stochastic and the swarm mean drifts.
//! - [`GossipWeights::Metropolis`] — symmetrise (i~j iff j∈N_i or i∈N_j),
//!   W_ij = 1/(1+max(deg_i, deg_j)), W_ii = 1 − Σ_{j≠i} W_ij: symmetric and
//!   doubly stochastic, so the mean is preserved.
//!
//! Inactive (grounded) UAVs keep their parameters and are nobody's neighbour.
//! The update is computed as θ̃_m + Σ_{j≠m} W_mj (θ̃_j − θ̃_m), accumulated in
//! f64: identical parameters stay bit-identical, and under Metropolis the
//! pairwise terms cancel exactly (up to the final rounding per agent).

use crate::tensor::Scalar;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// Which mixing weights the gossip round uses (config `gossip.weights`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GossipWeights {
    /// Algorithm 1: plain mean over {m} ∪ N_m (directed graph as given).
    #[default]
    Uniform,
    /// Metropolis–Hastings weights on the symmetrised graph (mean-preserving).
    Metropolis,
}

/// Communication graph: `neighbours[m]` = the UAVs m receives from (N_m).
/// Self-loops and duplicates are allowed in the input and ignored.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighbourLists {
    neighbours: Vec<Vec<usize>>,
}

impl NeighbourLists {
    /// From neighbour lists, one per agent (`[M][≤K]`). Panics on an index ≥ M.
    pub fn from_lists(neighbours: Vec<Vec<usize>>) -> Self {
        let m = neighbours.len();
        for (i, list) in neighbours.iter().enumerate() {
            for &j in list {
                assert!(
                    j < m,
                    "NeighbourLists: agent {i} lists neighbour {j} >= M = {m}"
                );
            }
        }
        Self { neighbours }
    }

    /// From the simulator's padded form: `index` `[M, K]` (padding = self) and
    /// `mask` `[M, K]` (true = real neighbour). Panics on shape mismatch.
    pub fn from_padded(index: &Array2<usize>, mask: &Array2<bool>) -> Self {
        let mut g = Self::default();
        g.set_from_padded(index, mask);
        g
    }

    /// Like [`from_padded`](Self::from_padded), reusing this graph's buffers.
    pub fn set_from_padded(&mut self, index: &Array2<usize>, mask: &Array2<bool>) {
        assert_eq!(
            index.dim(),
            mask.dim(),
            "NeighbourLists: index and mask shapes differ"
        );
        let m = index.nrows();
        self.neighbours.resize_with(m, Vec::new);
        for (i, list) in self.neighbours.iter_mut().enumerate() {
            list.clear();
            for (&j, &on) in index.row(i).iter().zip(mask.row(i).iter()) {
                if on && j != i {
                    assert!(
                        j < m,
                        "NeighbourLists: agent {i} lists neighbour {j} >= M = {m}"
                    );
                    list.push(j);
                }
            }
        }
    }

    /// Number of agents M.
    pub fn num_agents(&self) -> usize {
        self.neighbours.len()
    }

    /// N_m as given (may contain m or duplicates).
    pub fn neighbours(&self, m: usize) -> &[usize] {
        &self.neighbours[m]
    }
}

/// A flat parameter vector (all of one network's parameters, `[P]`). The nn
/// parameter store implements this so gossip can average it in place.
pub trait ParamVec<T> {
    /// The parameters as one slice `[P]`.
    fn as_flat(&self) -> &[T];
    /// The parameters as one mutable slice `[P]`.
    fn as_flat_mut(&mut self) -> &mut [T];
}

impl<T> ParamVec<T> for Vec<T> {
    fn as_flat(&self) -> &[T] {
        self
    }
    fn as_flat_mut(&mut self) -> &mut [T] {
        self
    }
}

/// Reusable gossip state: the mixing matrix W `[M, M]` and scratch buffers
/// (a snapshot of θ̃ `[M, P]` and an f64 accumulator `[P]`). After the first
/// call with a given (M, P) no call allocates.
#[derive(Clone, Debug)]
pub struct Gossip<T> {
    m: usize,
    weights: Vec<f64>,
    adj: Vec<bool>,
    deg: Vec<usize>,
    snapshot: Vec<T>,
    acc: Vec<f64>,
}

impl<T: Scalar> Gossip<T> {
    /// State for `num_agents` agents; W starts as the identity.
    pub fn new(num_agents: usize) -> Self {
        let m = num_agents;
        let mut weights = vec![0.0; m * m];
        for i in 0..m {
            weights[i * m + i] = 1.0;
        }
        Self {
            m,
            weights,
            adj: vec![false; m * m],
            deg: vec![0; m],
            snapshot: Vec::new(),
            acc: Vec::new(),
        }
    }

    /// Number of agents M.
    pub fn num_agents(&self) -> usize {
        self.m
    }

    /// The mixing matrix W, row-major `[M, M]`: θ_m ← Σ_j W[m·M + j] θ̃_j.
    pub fn mixing(&self) -> &[f64] {
        &self.weights
    }

    /// Compute W from the graph, the active flags `[M]` and the weighting.
    pub fn set_graph(&mut self, graph: &NeighbourLists, active: &[bool], kind: GossipWeights) {
        let m = self.m;
        assert_eq!(graph.num_agents(), m, "gossip: graph has wrong M");
        assert_eq!(active.len(), m, "gossip: active has wrong M");
        self.adj.iter_mut().for_each(|a| *a = false);
        self.weights.iter_mut().for_each(|w| *w = 0.0);
        // Directed edges i <- j among active agents, deduplicated.
        for i in 0..m {
            if !active[i] {
                continue;
            }
            for &j in graph.neighbours(i) {
                if j != i && active[j] {
                    self.adj[i * m + j] = true;
                    if kind == GossipWeights::Metropolis {
                        self.adj[j * m + i] = true;
                    }
                }
            }
        }
        for i in 0..m {
            self.deg[i] = self.adj[i * m..(i + 1) * m].iter().filter(|&&a| a).count();
        }
        for i in 0..m {
            let row = &mut self.weights[i * m..(i + 1) * m];
            let adj = &self.adj[i * m..(i + 1) * m];
            let deg_i = self.deg[i];
            let mut off = 0.0;
            for ((w, &a), &deg_j) in row.iter_mut().zip(adj).zip(&self.deg) {
                if a {
                    *w = match kind {
                        GossipWeights::Uniform => 1.0 / (1.0 + deg_i as f64),
                        GossipWeights::Metropolis => 1.0 / (1.0 + deg_i.max(deg_j) as f64),
                    };
                    off += *w;
                }
            }
            row[i] = match kind {
                // Exactly the same value as the neighbours' weight.
                GossipWeights::Uniform => 1.0 / (1.0 + deg_i as f64),
                GossipWeights::Metropolis => 1.0 - off,
            };
        }
    }

    /// One synchronous round θ_m ← Σ_j W_mj θ̃_j over `params` `[M][P]`,
    /// using the W of the last [`set_graph`](Self::set_graph).
    /// Panics if `params.len() != M` or the vectors differ in length.
    pub fn apply<P: ParamVec<T>>(&mut self, params: &mut [P]) {
        let m = self.m;
        assert_eq!(params.len(), m, "gossip: params has wrong M");
        if m == 0 {
            return;
        }
        let p = params[0].as_flat().len();
        for (i, x) in params.iter().enumerate() {
            assert_eq!(
                x.as_flat().len(),
                p,
                "gossip: agent {i} has a different parameter count"
            );
        }
        self.snapshot.clear();
        for x in params.iter() {
            self.snapshot.extend_from_slice(x.as_flat());
        }
        self.acc.resize(p, 0.0);
        for (i, x) in params.iter_mut().enumerate() {
            let row = &self.weights[i * m..(i + 1) * m];
            if row.iter().enumerate().all(|(j, &w)| j == i || w == 0.0) {
                continue;
            }
            self.acc.iter_mut().for_each(|a| *a = 0.0);
            let own = &self.snapshot[i * p..(i + 1) * p];
            for (j, &w) in row.iter().enumerate() {
                if j == i || w == 0.0 {
                    continue;
                }
                let other = &self.snapshot[j * p..(j + 1) * p];
                for ((a, &o), &s) in self.acc.iter_mut().zip(other).zip(own) {
                    *a += w * (o.to_f64() - s.to_f64());
                }
            }
            for ((d, &s), &a) in x.as_flat_mut().iter_mut().zip(own).zip(&self.acc) {
                if a != 0.0 {
                    *d = T::from_f64(s.to_f64() + a);
                }
            }
        }
    }
}

/// One gossip round (SPEC §4): set W from `graph`, `active` `[M]` and `kind`,
/// then average `params` `[M][P]` in place. `scratch` is reused across calls.
pub fn gossip_average<T: Scalar, P: ParamVec<T>>(
    params: &mut [P],
    graph: &NeighbourLists,
    active: &[bool],
    kind: GossipWeights,
    scratch: &mut Gossip<T>,
) {
    scratch.set_graph(graph, active, kind);
    scratch.apply(params);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph() -> NeighbourLists {
        // 0 <- 1, 1 <- 2, 2 <- 0, 3 <- 0 (directed, asymmetric), 4 isolated.
        NeighbourLists::from_lists(vec![vec![1, 0], vec![2], vec![0], vec![0, 0], vec![]])
    }

    #[test]
    fn uniform_rows_sum_to_one_and_dedup() {
        let mut g = Gossip::<f64>::new(5);
        g.set_graph(&graph(), &[true; 5], GossipWeights::Uniform);
        let w = g.mixing();
        for i in 0..5 {
            let s: f64 = w[i * 5..(i + 1) * 5].iter().sum();
            assert!((s - 1.0).abs() < 1e-15);
        }
        assert_eq!(w[3 * 5], 0.5); // duplicate 0 counted once
        assert_eq!(w[3 * 5 + 3], 0.5);
        assert_eq!(w[4 * 5 + 4], 1.0);
    }

    #[test]
    fn metropolis_is_symmetric_doubly_stochastic() {
        let mut g = Gossip::<f64>::new(5);
        g.set_graph(&graph(), &[true; 5], GossipWeights::Metropolis);
        let w = g.mixing();
        for i in 0..5 {
            let s: f64 = w[i * 5..(i + 1) * 5].iter().sum();
            assert!((s - 1.0).abs() < 1e-15);
            for j in 0..5 {
                assert_eq!(w[i * 5 + j], w[j * 5 + i]);
                assert!(w[i * 5 + j] >= 0.0);
            }
        }
        // deg: 0 -> {1,2,3} = 3, 1 -> {0,2} = 2; w01 = 1/(1+3).
        assert_eq!(w[1], 0.25);
    }

    #[test]
    fn inactive_agents_are_untouched_and_excluded() {
        let mut g = Gossip::<f64>::new(5);
        let active = [true, false, true, true, true];
        g.set_graph(&graph(), &active, GossipWeights::Metropolis);
        let w = g.mixing();
        assert_eq!(w[5 + 1], 1.0);
        for j in 0..5 {
            if j != 1 {
                assert_eq!(w[j * 5 + 1], 0.0);
                assert_eq!(w[5 + j], 0.0);
            }
        }
    }

    #[test]
    fn from_padded_drops_self_and_masked() {
        let idx = Array2::from_shape_vec((3, 2), vec![1, 0, 0, 1, 2, 2]).unwrap();
        let mask =
            Array2::from_shape_vec((3, 2), vec![true, true, true, false, false, false]).unwrap();
        let g = NeighbourLists::from_padded(&idx, &mask);
        assert_eq!(g.neighbours(0), &[1]);
        assert_eq!(g.neighbours(1), &[0]);
        assert!(g.neighbours(2).is_empty());
    }
}
