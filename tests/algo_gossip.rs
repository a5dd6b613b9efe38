//! Gossip averaging (SPEC §4): invariance, consensus, mean preservation.

use ndarray::Array2;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::algo::gossip::{gossip_average, Gossip, GossipWeights, NeighbourLists};

const M: usize = 10;

/// The simulator's graph: each UAV hears its K nearest within `r_com`
/// (directed, not symmetric in general). Returns the padded [M, K] form.
fn knn_graph(seed: u64, k: usize, r_com: f64) -> (Array2<usize>, Array2<bool>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let pos: Vec<[f64; 2]> = (0..M)
        .map(|_| [rng.random_range(0.0..250.0), rng.random_range(0.0..250.0)])
        .collect();
    let mut idx = Array2::from_shape_fn((M, k), |(i, _)| i);
    let mut mask = Array2::from_elem((M, k), false);
    for i in 0..M {
        let mut d: Vec<(f64, usize)> = (0..M)
            .filter(|&j| j != i)
            .map(|j| {
                (
                    ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt(),
                    j,
                )
            })
            .filter(|&(d, _)| d <= r_com)
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (slot, &(_, j)) in d.iter().take(k).enumerate() {
            idx[[i, slot]] = j;
            mask[[i, slot]] = true;
        }
    }
    (idx, mask)
}

fn random_params<T: From<f32>>(seed: u64, p: usize) -> Vec<Vec<T>> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..M)
        .map(|_| {
            (0..p)
                .map(|_| T::from(rng.random_range(-1.0f32..1.0)))
                .collect()
        })
        .collect()
}

/// Directed ring i <- i+1 plus i <- i+3: strongly connected, asymmetric.
fn ring() -> NeighbourLists {
    NeighbourLists::from_lists((0..M).map(|i| vec![(i + 1) % M, (i + 3) % M]).collect())
}

fn max_dev(params: &[Vec<f64>]) -> f64 {
    let p = params[0].len();
    (0..p)
        .map(|k| {
            let (lo, hi) = params
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x[k]), b.max(x[k]))
                });
            hi - lo
        })
        .fold(0.0, f64::max)
}

fn means(params: &[Vec<f64>]) -> Vec<f64> {
    (0..params[0].len())
        .map(|k| params.iter().map(|x| x[k]).sum::<f64>() / M as f64)
        .collect()
}

#[test]
fn identical_parameters_stay_bit_identical() {
    let (idx, mask) = knn_graph(1, 4, 120.0);
    let graph = NeighbourLists::from_padded(&idx, &mask);
    let base: Vec<f32> = {
        let mut v = random_params::<f32>(2, 257).remove(0);
        v[0] = -0.0;
        v[1] = 1e-30;
        v[2] = 3.0e7;
        v
    };
    for kind in [GossipWeights::Uniform, GossipWeights::Metropolis] {
        let mut params = vec![base.clone(); M];
        let mut g = Gossip::new(M);
        for _ in 0..5 {
            gossip_average(&mut params, &graph, &[true; M], kind, &mut g);
        }
        for x in &params {
            assert!(
                x.iter().zip(&base).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{kind:?}"
            );
        }
    }
}

#[test]
fn repeated_rounds_reach_consensus_on_a_connected_graph() {
    for kind in [GossipWeights::Uniform, GossipWeights::Metropolis] {
        let mut params = random_params::<f64>(3, 64);
        let start = max_dev(&params);
        assert!(start > 1.0);
        let mut g = Gossip::new(M);
        let graph = ring();
        for _ in 0..200 {
            gossip_average(&mut params, &graph, &[true; M], kind, &mut g);
        }
        let dev = max_dev(&params);
        assert!(dev < 1e-5, "{kind:?}: max deviation {dev} after 200 rounds");
    }
    // f32 parameters too.
    let mut params = random_params::<f32>(4, 64);
    let mut g = Gossip::<f32>::new(M);
    for _ in 0..200 {
        gossip_average(
            &mut params,
            &ring(),
            &[true; M],
            GossipWeights::Metropolis,
            &mut g,
        );
    }
    let p64: Vec<Vec<f64>> = params
        .iter()
        .map(|x| x.iter().map(|&v| v as f64).collect())
        .collect();
    assert!(max_dev(&p64) < 1e-5);
}

#[test]
fn metropolis_preserves_the_mean() {
    let mut params = random_params::<f64>(5, 500);
    let before = means(&params);
    let mut g = Gossip::new(M);
    for round in 0..50 {
        // A fresh directed K-nearest graph each round (UAVs move).
        let (idx, mask) = knn_graph(100 + round, 4, 90.0);
        gossip_average(
            &mut params,
            &NeighbourLists::from_padded(&idx, &mask),
            &[true; M],
            GossipWeights::Metropolis,
            &mut g,
        );
    }
    let after = means(&params);
    let drift = before
        .iter()
        .zip(&after)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(drift < 1e-13, "mean drifted by {drift}");
    assert!(
        max_dev(&params) < max_dev(&random_params::<f64>(5, 500)),
        "no mixing happened"
    );
}

#[test]
fn uniform_on_an_asymmetric_graph_drifts_the_mean() {
    // Everyone listens to UAV 0, UAV 0 listens to nobody (a K-nearest graph
    // can be this lopsided). Algorithm 1's uniform average pulls the swarm to
    // θ_0; Metropolis on the symmetrised graph keeps the mean.
    let graph = NeighbourLists::from_lists(
        (0..M)
            .map(|i| if i == 0 { vec![] } else { vec![0] })
            .collect(),
    );
    let init = random_params::<f64>(6, 100);
    let mean0 = means(&init);
    let mut uni = init.clone();
    let mut met = init.clone();
    let mut g = Gossip::new(M);
    // Metropolis on a star mixes slowly (second eigenvalue 0.9): 200 rounds.
    for _ in 0..200 {
        gossip_average(&mut uni, &graph, &[true; M], GossipWeights::Uniform, &mut g);
        gossip_average(
            &mut met,
            &graph,
            &[true; M],
            GossipWeights::Metropolis,
            &mut g,
        );
    }
    // Uniform: consensus on θ_0, not on the mean.
    for x in &uni {
        for (a, b) in x.iter().zip(&init[0]) {
            assert!((a - b).abs() < 1e-12);
        }
    }
    let drift_uni = means(&uni)
        .iter()
        .zip(&mean0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(drift_uni > 0.5, "uniform drift {drift_uni}");
    let drift_met = means(&met)
        .iter()
        .zip(&mean0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(drift_met < 1e-13, "metropolis drift {drift_met}");
    assert!(max_dev(&met) < 1e-5);
}

#[test]
fn grounded_agents_keep_their_weights_and_influence_nobody() {
    let mut params = random_params::<f64>(7, 32);
    params[4] = vec![1e6; 32];
    let mut active = [true; M];
    active[4] = false;
    // Undirected-enough graph where 4 is everybody's neighbour.
    let graph = NeighbourLists::from_lists(
        (0..M)
            .map(|i| vec![4, (i + 1) % M, (i + M - 1) % M])
            .collect(),
    );
    let mut g = Gossip::new(M);
    for kind in [GossipWeights::Uniform, GossipWeights::Metropolis] {
        for _ in 0..10 {
            gossip_average(&mut params, &graph, &active, kind, &mut g);
        }
        assert!(params[4].iter().all(|&v| v == 1e6));
        for (i, x) in params.iter().enumerate() {
            if i != 4 {
                assert!(
                    x.iter().all(|v| v.abs() <= 1.0),
                    "agent {i} touched by a grounded UAV"
                );
            }
        }
    }
}

#[test]
fn synchronous_round_uses_pre_round_parameters() {
    // 0 <- 1 and 1 <- 0 with scalars 0 and 1: both must become 0.5 (a
    // sequential in-place update would give 0.5 and 0.75).
    let graph = NeighbourLists::from_lists(vec![vec![1], vec![0]]);
    let mut params = vec![vec![0.0f64], vec![1.0]];
    let mut g = Gossip::new(2);
    gossip_average(
        &mut params,
        &graph,
        &[true, true],
        GossipWeights::Uniform,
        &mut g,
    );
    assert_eq!(params, vec![vec![0.5], vec![0.5]]);
}

/// One round on a 4-agent graph written out by hand: 0 hears 1, 1 hears 2, 2
/// hears 1, 3 hears 0 but is grounded. Metropolis symmetrises the active edges
/// (0–1, 1–2; degrees 1, 2, 1): W_ij = 1/(1 + max(d_i, d_j)), W_ii = 1 − Σ_j W_ij.
/// Uniform (Algorithm 1) averages each agent with the ones it hears. The
/// grounded agent keeps its parameters and is heard by nobody.
#[test]
fn one_round_matches_hand_computed_weights() {
    let graph = NeighbourLists::from_lists(vec![vec![1], vec![2], vec![1], vec![0]]);
    let active = [true, true, true, false];
    let init: Vec<Vec<f64>> = vec![
        vec![3.0, 1.0],
        vec![6.0, -2.0],
        vec![0.0, 4.0],
        vec![10.0, 10.0],
    ];
    let t = 1.0 / 3.0;
    let cases = [
        (
            GossipWeights::Metropolis,
            [
                [2.0 * t, t, 0.0, 0.0],
                [t, t, t, 0.0],
                [0.0, t, 2.0 * t, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            [[4.0, 0.0], [3.0, 1.0], [2.0, 2.0], [10.0, 10.0]],
        ),
        (
            GossipWeights::Uniform,
            [
                [0.5, 0.5, 0.0, 0.0],
                [0.0, 0.5, 0.5, 0.0],
                [0.0, 0.5, 0.5, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            [[4.5, -0.5], [3.0, 1.0], [3.0, 1.0], [10.0, 10.0]],
        ),
    ];
    for (kind, w, want) in cases {
        let mut g = Gossip::<f64>::new(4);
        assert_eq!(g.num_agents(), 4);
        // Before any graph, W is the identity [4, 4].
        let eye: Vec<f64> = (0..16).map(|k| f64::from(u8::from(k % 5 == 0))).collect();
        assert_eq!(g.mixing(), &eye[..]);
        let mut p = init.clone();
        gossip_average(&mut p, &graph, &active, kind, &mut g);
        for (i, row) in w.iter().enumerate() {
            for (j, &wij) in row.iter().enumerate() {
                let got = g.mixing()[i * 4 + j];
                assert!(
                    (got - wij).abs() < 1e-15,
                    "{kind:?} W[{i},{j}] {got} vs {wij}"
                );
            }
        }
        for (m, (got, want)) in p.iter().zip(&want).enumerate() {
            for (a, b) in got.iter().zip(want) {
                assert!(
                    (a - b).abs() < 1e-12,
                    "{kind:?} agent {m}: {got:?} vs {want:?}"
                );
            }
        }
    }
}

/// Zero-weight terms are skipped, not multiplied by 0: an agent nobody hears
/// (here with NaN parameters, as after a diverged update) cannot reach the
/// others, because 0 · NaN would be NaN. 0 and 1 hear each other; 2 hears
/// nobody (Metropolis would otherwise make any edge of 2 two-way).
#[test]
fn an_unheard_agents_non_finite_parameters_reach_nobody() {
    let graph = NeighbourLists::from_lists(vec![vec![1], vec![0], vec![]]);
    let active = [true, true, true];
    for kind in [GossipWeights::Uniform, GossipWeights::Metropolis] {
        let mut p: Vec<Vec<f64>> = vec![vec![2.0, -4.0], vec![6.0, 0.0], vec![f64::NAN, 1.0]];
        let mut g = Gossip::<f64>::new(3);
        gossip_average(&mut p, &graph, &active, kind, &mut g);
        assert_eq!(g.mixing()[2], 0.0, "{kind:?}: W[0,2]");
        assert_eq!(g.mixing()[5], 0.0, "{kind:?}: W[1,2]");
        for (m, row) in p.iter().take(2).enumerate() {
            assert!(
                row.iter().all(|v| v.is_finite()),
                "{kind:?} agent {m}: {row:?}"
            );
        }
        // Uniform: 0 and 1 each average with the other (degree 1): W = 1/2.
        if kind == GossipWeights::Uniform {
            assert_eq!(p[0], vec![4.0, -2.0]);
            assert_eq!(p[1], vec![4.0, -2.0]);
        }
    }
}
