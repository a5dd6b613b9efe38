//! Tour 7: one update of Algorithm 1 end to end (`src/algo/eps_ppo.rs`, `src/algo/gossip.rs`).
//!
//! A small world (5 UAVs, 12 users, 8 slots, 120 m, K = 2 nearest neighbours) and a
//! small network. One exploring episode fills each UAV's trajectory; then the update:
//! 1. experience sharing — UAV m's buffer D_m holds its own samples and every sample of
//!    each UAV j that was in m's neighbourhood N_m(t) at that slot (line 12);
//! 2. one PPO update per UAV on its own D_m (line 13; each touches only θ_m/φ_m);
//! 3. gossip — θ_m ← Σ_j W_mj θ_j over the last slot's graph (lines 14–15).
//!
//! The learner here has gossip switched off, so the PPO step and the gossip step are
//! shown apart; the gossip is then applied by hand with Metropolis weights (doubly
//! stochastic, so the swarm's mean parameter vector is preserved) and with Algorithm 1's
//! uniform weights (row-stochastic only). A second learner with Metropolis gossip built
//! in must end with exactly the parameters of PPO-then-gossip done by hand.
//!
//! Run: `cargo run --release --example tour_07_update`

use uavmec::algo::config::{AlgoName, GossipMode, RunConfig};
use uavmec::algo::eps_ppo::{gossip_stores, EpsPpo};
use uavmec::algo::evaluate::{play_episode, Player};
use uavmec::algo::gossip::{Gossip, GossipWeights, NeighbourLists};
use uavmec::algo::learner::Learner;
use uavmec::env::Env;
use uavmec::nn::ParamStore;

const SEED: u64 = 5;

/// Every agent's parameters as one flat vector `[M][P]`.
fn flat(stores: &[ParamStore<f32>]) -> Vec<Vec<f32>> {
    stores.iter().map(|s| s.iter_scalars().collect()).collect()
}

/// The swarm mean `[P]` (f64).
fn mean(f: &[Vec<f32>]) -> Vec<f64> {
    let p = f[0].len();
    (0..p)
        .map(|i| f.iter().map(|v| f64::from(v[i])).sum::<f64>() / f.len() as f64)
        .collect()
}

/// Root-mean-square distance of the agents to their mean.
fn spread(f: &[Vec<f32>]) -> f64 {
    let mu = mean(f);
    let ss: f64 = f
        .iter()
        .flat_map(|v| v.iter().zip(&mu).map(|(&x, m)| (f64::from(x) - m).powi(2)))
        .sum();
    (ss / f.len() as f64).sqrt()
}

/// A learner with gossip `gossip` after one exploring episode (not yet updated) and its env.
fn after_one_episode(cfg: &RunConfig, gossip: GossipMode) -> (EpsPpo, Env) {
    let mut eps = cfg.algo.eps.clone();
    eps.gossip = gossip;
    let mut l = EpsPpo::new(AlgoName::GatEpsPpo, &cfg.env, &eps, &cfg.algo.ppo, 1).expect("valid");
    let mut env = Env::new(cfg.env.clone()).expect("valid env");
    let mut p = Player::Learner {
        learner: &mut l,
        explore: true,
        record: true,
    };
    play_episode(&mut env, &mut p, SEED);
    (l, env)
}

fn main() {
    // A config file's text: only what differs from configs/default.json.
    let cfg = RunConfig::from_json_str(
        r#"{"env": {"num_uavs": 5, "num_users": 12, "num_slots": 8, "area_m": 120,
                    "obs": {"num_neighbours": 2}},
            "algo": {"eps": {"net": {"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
                                     "gat_heads": 2, "gat_width": 6, "hidden": 6}}}}"#,
    )
    .expect("a valid config");
    let m_all = cfg.env.num_uavs;
    let (mut l, env) = after_one_episode(&cfg, GossipMode::None);

    println!("1. experience sharing: samples of sampler j that receiver m gets");
    let mut shared = vec![vec![0usize; m_all]; m_all]; // [j][m]
    for (j, row) in shared.iter_mut().enumerate() {
        for &(_, m) in &l.trajectory(j).receivers {
            row[m] += 1;
        }
    }
    print!("   j \\ m");
    (0..m_all).for_each(|m| print!("{m:>4}"));
    println!("   own samples");
    for (j, row) in shared.iter().enumerate() {
        print!("   {j:5}");
        row.iter().for_each(|c| print!("{c:>4}"));
        println!("   {}", l.trajectory(j).len());
    }
    let received: usize = shared.iter().flatten().sum();
    println!("   received samples in total: {received}");
    let want: Vec<usize> = (0..m_all)
        .map(|m| l.trajectory(m).len() + (0..m_all).map(|j| shared[j][m]).sum::<usize>())
        .collect();
    let before: Vec<ParamStore<f32>> = (0..m_all).map(|m| l.store(m).clone()).collect();
    let stats = l.end_episode().expect("finite update");

    println!(
        "2. PPO on each D_m (mean policy loss {:.4}, approx KL {:.2e})",
        stats.policy_loss, stats.approx_kl
    );
    let after: Vec<ParamStore<f32>> = (0..m_all).map(|m| l.store(m).clone()).collect();
    let (fb, fa) = (flat(&before), flat(&after));
    for m in 0..m_all {
        let step: f64 = fa[m]
            .iter()
            .zip(&fb[m])
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum();
        println!(
            "   UAV {m}: |D_m| = {} (own + received = {}), ‖θ_m after − before‖ = {:.5}",
            l.buffer_len(m),
            want[m],
            step.sqrt()
        );
    }
    let sizes_ok = (0..m_all).all(|m| l.buffer_len(m) == want[m]);
    println!("   every |D_m| = own + received: {sizes_ok}");

    println!("3. gossip over the last slot's graph (N_m: the K nearest within R_com)");
    let g = env.graph();
    let graph = NeighbourLists::from_padded(&g.neighbours, &g.mask);
    for m in 0..m_all {
        println!("   N_{m} = {:?}", graph.neighbours(m));
    }
    let mu0 = mean(&fa);
    let bound = f64::from(f32::EPSILON)
        * fa.iter()
            .flatten()
            .fold(0.0f64, |a, &x| a.max(f64::from(x.abs())));
    let mut metro = None;
    for kind in [GossipWeights::Metropolis, GossipWeights::Uniform] {
        let mut stores = after.clone();
        let mut refs: Vec<&mut ParamStore<f32>> = stores.iter_mut().collect();
        let mut scratch = Gossip::new(m_all);
        gossip_stores(
            &mut refs,
            &graph,
            env.active(),
            kind,
            &mut scratch,
            &mut Vec::new(),
        );
        println!("   {kind:?} weights W (row m: what m keeps of each j):");
        for row in scratch.mixing().chunks(m_all) {
            println!(
                "     {}",
                row.iter()
                    .map(|w| format!("{w:.3}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
        let f = flat(&stores);
        println!(
            "   RMS distance of θ_m to the swarm mean: {:.5} before the round, {:.5} after",
            spread(&fa),
            spread(&f)
        );
        println!(
            "   {kind:?}: max |mean after - mean before| = {:.3e}",
            mean(&f)
                .iter()
                .zip(&mu0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        );
        if kind == GossipWeights::Metropolis {
            metro = Some(stores);
        }
    }
    println!("   f32 rounding bound on the mean: {bound:.3e}");

    // The same episode and update with gossip inside the learner.
    let (mut l2, _) = after_one_episode(&cfg, GossipMode::Metropolis);
    l2.end_episode().expect("finite update");
    let manual = metro.expect("Metropolis ran");
    let same = (0..m_all).all(|m| l2.store(m).iter_scalars().eq(manual[m].iter_scalars()));
    println!("learner with built-in Metropolis gossip equals PPO + gossip by hand: {same}");
}
