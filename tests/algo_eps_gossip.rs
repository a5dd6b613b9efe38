//! Gossip over real actor-critic parameter stores (`eps_ppo::gossip_stores`):
//! every tensor becomes the weighted average of the neighbours' tensors.

use uavmec::algo::eps_ppo::gossip_stores;
use uavmec::algo::gossip::{Gossip, GossipWeights, NeighbourLists};
use uavmec::nn::{ActorCritic, ActorCriticConfig, ParamStore};

fn cfg() -> ActorCriticConfig {
    ActorCriticConfig {
        grid: 8,
        conv1: 2,
        conv2: 3,
        cnn_out: 8,
        n_feat: 9,
        mlp: 8,
        gat_heads: 2,
        gat_width: 8,
        hidden: 8,
        ..Default::default()
    }
}

fn stores(seeds: &[u64]) -> Vec<ParamStore<f32>> {
    seeds
        .iter()
        .map(|&s| ActorCritic::new::<f32>(cfg(), s).1)
        .collect()
}

fn run(st: &mut [ParamStore<f32>], g: &NeighbourLists, active: &[bool], w: GossipWeights) {
    let mut refs: Vec<&mut ParamStore<f32>> = st.iter_mut().collect();
    let mut scratch = Gossip::new(refs.len());
    let mut flat = Vec::new();
    gossip_stores(&mut refs, g, active, w, &mut scratch, &mut flat);
}

#[test]
fn uniform_gossip_averages_every_tensor_over_self_and_neighbours() {
    // 0 <- 1, 1 <- {0, 2}, 2 <- 1, 3 isolated, 4 grounded (listed by 2 but inactive)
    let g = NeighbourLists::from_lists(vec![vec![1], vec![0, 2], vec![1, 4], vec![], vec![2]]);
    let active = [true, true, true, true, false];
    let before = stores(&[1, 2, 3, 4, 5]);
    let mut after = before.clone();
    run(&mut after, &g, &active, GossipWeights::Uniform);
    let expect: [&[usize]; 3] = [&[0, 1], &[0, 1, 2], &[1, 2]];
    for (m, set) in expect.iter().enumerate() {
        for (id, a) in after[m].arrays().iter().enumerate() {
            for (k, &v) in a.iter().enumerate() {
                let mean: f64 = set
                    .iter()
                    .map(|&j| before[j].arrays()[id].as_slice().unwrap()[k] as f64)
                    .sum::<f64>()
                    / set.len() as f64;
                assert!(
                    (v as f64 - mean).abs() <= 1e-6 * (1.0 + mean.abs()),
                    "UAV {m} tensor {} [{k}]: {v} vs {mean}",
                    after[m].name(id)
                );
            }
        }
    }
    assert_eq!(
        after[3].max_abs_diff(&before[3]),
        0.0,
        "isolated UAV changed"
    );
    assert_eq!(
        after[4].max_abs_diff(&before[4]),
        0.0,
        "grounded UAV changed"
    );
    assert!(after[0].max_abs_diff(&before[0]) > 0.0);
}

#[test]
fn identical_stores_stay_bit_identical_and_metropolis_keeps_the_mean() {
    let g = NeighbourLists::from_lists(vec![vec![1, 2], vec![2], vec![0], vec![0, 2]]);
    let active = [true; 4];
    let same = stores(&[7, 7, 7, 7]);
    for w in [GossipWeights::Uniform, GossipWeights::Metropolis] {
        let mut s = same.clone();
        run(&mut s, &g, &active, w);
        for x in &s {
            assert_eq!(
                x.max_abs_diff(&same[0]),
                0.0,
                "{w:?} moved identical weights"
            );
        }
    }
    let before = stores(&[1, 2, 3, 4]);
    let mut after = before.clone();
    run(&mut after, &g, &active, GossipWeights::Metropolis);
    for id in 0..before[0].len() {
        let n = before[0].arrays()[id].len();
        for k in 0..n {
            let mean = |st: &[ParamStore<f32>]| {
                st.iter()
                    .map(|s| s.arrays()[id].as_slice().unwrap()[k] as f64)
                    .sum::<f64>()
                    / 4.0
            };
            let (m0, m1) = (mean(&before), mean(&after));
            assert!(
                (m0 - m1).abs() < 1e-6,
                "tensor {id}[{k}]: mean {m0} -> {m1}"
            );
        }
    }
    // repeated rounds on a connected graph reach consensus
    for _ in 0..200 {
        run(&mut after, &g, &active, GossipWeights::Metropolis);
    }
    for x in &after[1..] {
        assert!(x.max_abs_diff(&after[0]) < 1e-5, "no consensus");
    }
}
