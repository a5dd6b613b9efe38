//! Network benchmarks reported under the names of `bench/torch_policy.py`
//! (`rollout_step`, `ppo_update`, `episode_estimate`) plus `network_fwd_bwd`.
//! Library functions returning serialisable results; `uavmec bench` prints them.
//!
//! Synthetic data are shaped like torch_policy.py's `make_slots` / `make_buffer`.

use crate::algo::ppo::{
    ppo_loss_tape, ppo_update as ppo_update_fn, PpoBuffer, PpoConfig, SampleRef,
};
use crate::nn::{
    init::normal, ActorCritic, ActorCriticConfig, Adam, InferPre, InferWorkspace, ParamStore,
};
use crate::tensor::{fma_peak, Tape};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::time::Instant;

/// UAVs per slot.
pub const M_UAVS: usize = 10;
/// Slots per episode.
pub const T_SLOTS: usize = 80;
/// Samples per agent buffer (own 80 + 4 neighbours × 80).
pub const BUF: usize = 400;

/// How long to measure.
#[derive(Clone, Debug, Serialize)]
pub struct BenchOptions {
    /// Repeats (median reported) for rollout and fwd/bwd timings.
    pub repeats: usize,
    /// Slots per rollout repeat.
    pub rollout_inner: usize,
    /// PPO updates timed.
    pub ppo_repeats: usize,
    /// Threads for the 10-agent update.
    pub threads: usize,
    pub seed: u64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            repeats: 7,
            rollout_inner: 50,
            ppo_repeats: 5,
            threads: 2,
            seed: 0,
        }
    }
}

/// Median, min and max of `repeats` measurements of `inner` back-to-back calls, seconds per call.
pub fn time_call(
    mut f: impl FnMut(),
    warmup: usize,
    repeats: usize,
    inner: usize,
) -> (f64, f64, f64) {
    for _ in 0..warmup {
        f();
    }
    let mut ts: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..inner {
                f();
            }
            t0.elapsed().as_secs_f64() / inner as f64
        })
        .collect();
    ts.sort_by(|a, b| a.partial_cmp(b).expect("finite times"));
    (ts[ts.len() / 2], ts[0], ts[ts.len() - 1])
}

// ------------------------------------------------------------ synthetic data

/// One slot of the swarm: every UAV's observation and the communication graph.
#[derive(Clone, Debug)]
pub struct SyntheticSlot {
    /// `[M, 2*G*G]`.
    pub maps: Vec<f32>,
    /// `[M, n_feat]`.
    pub feats: Vec<f32>,
    /// `[M, n_cat]` (slot 0 always allowed).
    pub cat_mask: Vec<bool>,
    /// `[M, K]` neighbour indices (padded with self) and presence.
    pub nb_idx: Vec<usize>,
    pub nb_mask: Vec<bool>,
}

fn fill_obs(
    cfg: &ActorCriticConfig,
    rng: &mut SmallRng,
    map: &mut [f32],
    feats: &mut [f32],
    cat: &mut [bool],
) {
    let gg = cfg.grid * cfg.grid;
    map.fill(0.0);
    for v in map[..gg].iter_mut() {
        *v = if rng.random::<f64>() < 0.3 { 1.0 } else { 0.0 };
    }
    map[gg + rng.random_range(0..gg)] = 1.0;
    for f in feats.iter_mut() {
        *f = rng.random::<f32>() * 2.0 - 1.0;
    }
    cat[0] = true;
    for c in cat[1..].iter_mut() {
        *c = rng.random::<f64>() < 0.5;
    }
}

/// `make_slots`: random observations; graph = each UAV's `K` nearest others
/// within `R_com = 60` on a 150×150 square.
pub fn synthetic_slots(
    cfg: &ActorCriticConfig,
    m: usize,
    n_slots: usize,
    rng: &mut SmallRng,
) -> Vec<SyntheticSlot> {
    let k = cfg.k_nb;
    (0..n_slots)
        .map(|_| {
            let mut s = SyntheticSlot {
                maps: vec![0.0; m * cfg.map_len()],
                feats: vec![0.0; m * cfg.n_feat],
                cat_mask: vec![false; m * cfg.n_cat],
                nb_idx: vec![0; m * k],
                nb_mask: vec![false; m * k],
            };
            for i in 0..m {
                fill_obs(
                    cfg,
                    rng,
                    &mut s.maps[i * cfg.map_len()..(i + 1) * cfg.map_len()],
                    &mut s.feats[i * cfg.n_feat..(i + 1) * cfg.n_feat],
                    &mut s.cat_mask[i * cfg.n_cat..(i + 1) * cfg.n_cat],
                );
            }
            let pos: Vec<(f64, f64)> = (0..m)
                .map(|_| (rng.random::<f64>() * 150.0, rng.random::<f64>() * 150.0))
                .collect();
            for i in 0..m {
                let mut d: Vec<(f64, usize)> = (0..m)
                    .filter(|&j| j != i)
                    .map(|j| {
                        (
                            ((pos[i].0 - pos[j].0).powi(2) + (pos[i].1 - pos[j].1).powi(2)).sqrt(),
                            j,
                        )
                    })
                    .collect();
                d.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
                for slot in 0..k {
                    let (present, j) = match d.get(slot) {
                        Some(&(dist, j)) if dist <= 60.0 => (true, j),
                        _ => (false, i),
                    };
                    s.nb_idx[i * k + slot] = j;
                    s.nb_mask[i * k + slot] = present;
                }
            }
            s
        })
        .collect()
}

// ------------------------------------------------------------ rollout

/// Everything one decentralised slot needs, preallocated: `M` agents' stores
/// and factored-GAT precomputations, one workspace, message buffers.
pub struct SwarmRollout {
    pub net: ActorCritic,
    pub stores: Vec<ParamStore<f32>>,
    pub pres: Vec<InferPre<f32>>,
    ws: InferWorkspace<f32>,
    /// `[M, d_g]` round-1 messages, `[M, w]` round-2 messages, `[M, w]` GAT-2 outputs.
    pub g: Vec<f32>,
    pub h1: Vec<f32>,
    pub h2: Vec<f32>,
    nb: Vec<f32>,
    /// `[M, n_move]` sampled moves, `[M]` choices, log-probs, values.
    pub moves: Vec<f32>,
    pub choices: Vec<usize>,
    pub logps: Vec<f32>,
    pub values: Vec<f32>,
    pub rng: SmallRng,
}

impl SwarmRollout {
    /// `m` agents, each initialised from its own seed (`seed + i`).
    pub fn new(cfg: ActorCriticConfig, m: usize, seed: u64) -> Self {
        let net = ActorCritic::layout(cfg.clone());
        let stores: Vec<ParamStore<f32>> = (0..m)
            .map(|i| ActorCritic::new(cfg.clone(), seed + i as u64).1)
            .collect();
        let pres = stores.iter().map(|s| net.precompute(s)).collect();
        let ws = net.workspace();
        SwarmRollout {
            ws,
            g: vec![0.0; m * cfg.d_g()],
            h1: vec![0.0; m * cfg.gat_width],
            h2: vec![0.0; m * cfg.gat_width],
            nb: vec![0.0; cfg.k_nb * cfg.d_g().max(cfg.gat_width)],
            moves: vec![0.0; m * cfg.n_move],
            choices: vec![0; m],
            logps: vec![0.0; m],
            values: vec![0.0; m],
            rng: SmallRng::seed_from_u64(seed ^ 0x5eed),
            net,
            stores,
            pres,
        }
    }

    /// One slot: every agent's `g`; round-1 GAT on neighbours' `g`; round-2 on
    /// neighbours' layer-1 outputs; heads + sampling. Allocates nothing.
    pub fn step(&mut self, s: &SyntheticSlot) {
        let c = dims(&self.net.cfg);
        let m = self.stores.len();
        for i in 0..m {
            self.net.encode_infer(
                &self.stores[i],
                &mut self.ws,
                &s.maps[i * c.map_len..(i + 1) * c.map_len],
                &s.feats[i * c.n_feat..(i + 1) * c.n_feat],
                &mut self.g[i * c.d_g..(i + 1) * c.d_g],
            );
        }
        for (layer, d) in [(1usize, c.d_g), (2, c.gw)] {
            for i in 0..m {
                let (src, dst) = if layer == 1 {
                    (&self.g, &mut self.h1)
                } else {
                    (&self.h1, &mut self.h2)
                };
                for slot in 0..c.k {
                    let j = s.nb_idx[i * c.k + slot];
                    self.nb[slot * d..(slot + 1) * d].copy_from_slice(&src[j * d..(j + 1) * d]);
                }
                self.net.gat_infer(
                    layer,
                    &self.stores[i],
                    Some(&self.pres[i]),
                    &mut self.ws,
                    &src[i * d..(i + 1) * d],
                    &self.nb[..c.k * d],
                    &s.nb_mask[i * c.k..(i + 1) * c.k],
                    &mut dst[i * c.gw..(i + 1) * c.gw],
                );
            }
        }
        for i in 0..m {
            let out = self.net.act_infer(
                &self.stores[i],
                &mut self.ws,
                &self.g[i * c.d_g..(i + 1) * c.d_g],
                &self.h2[i * c.gw..(i + 1) * c.gw],
                &s.cat_mask[i * c.n_cat..(i + 1) * c.n_cat],
                &mut self.rng,
                &mut self.moves[i * c.n_move..(i + 1) * c.n_move],
            );
            self.choices[i] = out.choice;
            self.logps[i] = out.logp;
            self.values[i] = out.value;
        }
    }
}

/// Copy of the few widths a slot loop needs (keeps borrows short).
#[derive(Clone, Copy)]
struct Dims {
    map_len: usize,
    n_feat: usize,
    d_g: usize,
    gw: usize,
    k: usize,
    n_cat: usize,
    n_move: usize,
}

fn dims(c: &ActorCriticConfig) -> Dims {
    Dims {
        map_len: c.map_len(),
        n_feat: c.n_feat,
        d_g: c.d_g(),
        gw: c.gat_width,
        k: c.k_nb,
        n_cat: c.n_cat,
        n_move: c.n_move,
    }
}

/// `rollout_step` result (torch_policy.py field names).
#[derive(Clone, Debug, Serialize)]
pub struct RolloutResult {
    pub bench: &'static str,
    #[serde(rename = "impl")]
    pub impl_name: &'static str,
    pub threads: usize,
    pub agents: usize,
    pub us_per_slot: f64,
    pub us_min: f64,
    pub us_max: f64,
    pub repeats: usize,
    pub inner: usize,
}

/// One slot of decentralised inference for `M = 10` UAVs with their own weights
/// (factored GAT, precomputation outside the timed slot, as torch's `bmm_factored`).
pub fn rollout_step(opts: &BenchOptions) -> RolloutResult {
    let cfg = ActorCriticConfig::default();
    let mut rng = SmallRng::seed_from_u64(opts.seed);
    let slots = synthetic_slots(&cfg, M_UAVS, 16, &mut rng);
    let mut swarm = SwarmRollout::new(cfg, M_UAVS, opts.seed + 1);
    let mut it = 0usize;
    let (med, lo, hi) = time_call(
        || {
            it = (it + 1) % slots.len();
            swarm.step(&slots[it]);
        },
        opts.rollout_inner,
        opts.repeats,
        opts.rollout_inner,
    );
    RolloutResult {
        bench: "rollout_step",
        impl_name: "uavmec_factored",
        threads: 1,
        agents: M_UAVS,
        us_per_slot: round(med * 1e6, 1),
        us_min: round(lo * 1e6, 1),
        us_max: round(hi * 1e6, 1),
        repeats: opts.repeats,
        inner: opts.rollout_inner,
    }
}

// ------------------------------------------------------------ PPO

/// `make_buffer`: `n` synthetic samples for `store`'s network: random observations,
/// messages `relu(N(0,1))` / `elu(0.5 N(0,1))`, 75 % neighbours present, actions
/// sampled from the network itself, `A ~ N(0,1)`, `R = V + A`.
pub fn synthetic_buffer(
    net: &ActorCritic,
    store: &ParamStore<f32>,
    n: usize,
    rng: &mut SmallRng,
) -> PpoBuffer<f32> {
    let c = dims(&net.cfg);
    let pre = net.precompute(store);
    let mut ws = net.workspace();
    let mut buf = PpoBuffer::new(&net.cfg);
    let (mut map, mut feats, mut cat) = (
        vec![0.0; c.map_len],
        vec![0.0; c.n_feat],
        vec![false; c.n_cat],
    );
    let (mut msg1, mut msg2) = (vec![0.0f32; c.k * c.d_g], vec![0.0f32; c.k * c.gw]);
    let mut nbm = vec![false; c.k];
    let (mut g, mut h1, mut h2, mut mv) = (
        vec![0.0; c.d_g],
        vec![0.0; c.gw],
        vec![0.0; c.gw],
        vec![0.0; c.n_move],
    );
    for _ in 0..n {
        fill_obs(&net.cfg, rng, &mut map, &mut feats, &mut cat);
        for v in msg1.iter_mut() {
            *v = (normal(rng) as f32).max(0.0);
        }
        for v in msg2.iter_mut() {
            let x = 0.5 * normal(rng) as f32;
            *v = if x > 0.0 { x } else { x.exp() - 1.0 };
        }
        for b in nbm.iter_mut() {
            *b = rng.random::<f64>() < 0.75;
        }
        net.encode_infer(store, &mut ws, &map, &feats, &mut g);
        net.gat_infer(1, store, Some(&pre), &mut ws, &g, &msg1, &nbm, &mut h1);
        net.gat_infer(2, store, Some(&pre), &mut ws, &h1, &msg2, &nbm, &mut h2);
        let out = net.act_infer(store, &mut ws, &g, &h2, &cat, rng, &mut mv);
        let adv = normal(rng) as f32;
        buf.push(&SampleRef {
            map: &map,
            feats: &feats,
            cat_mask: &cat,
            msg1: &msg1,
            msg2: &msg2,
            nb_mask: &nbm,
            a_move: &mv,
            a_cat: out.choice,
            logp_old: out.logp,
            adv,
            ret: out.value + adv,
        });
    }
    buf
}

/// `ppo_update` result for one agent.
#[derive(Clone, Debug, Serialize)]
pub struct PpoResult {
    pub bench: &'static str,
    #[serde(rename = "impl")]
    pub impl_name: &'static str,
    pub threads: usize,
    pub samples: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub minibatch_size: usize,
    pub gat: &'static str,
    pub ms_per_update: f64,
    pub ms_min: f64,
    pub ms_max: f64,
    pub us_per_sample_epoch: f64,
    pub repeats: usize,
    /// FLOP rate of one update (`update_gflop` by the peer's count, [`update_gflop`]).
    #[serde(flatten)]
    pub rate: Throughput,
}

/// FLOP rate of a timed update against this machine's peak (the last four fields
/// of [`PpoResult`] and [`Ppo10Result`]).
#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    /// FLOPs of the timed call by the peer's count.
    pub update_gflop: f64,
    /// `update_gflop` / the median time.
    pub gflops: f64,
    /// This machine's f32 FMA peak on the bench's threads ([`fma_peak`]).
    pub peak_gflops: f64,
    /// `gflops / peak_gflops`.
    pub fraction_of_peak: f64,
}

impl Throughput {
    /// `gflop` FLOPs in `med` seconds, against [`fma_peak`] on `threads` threads.
    fn of(gflop: f64, med: f64, threads: usize) -> Self {
        let peak = fma_peak(threads, 0.2).gflops;
        Throughput {
            update_gflop: round(gflop, 4),
            gflops: round(gflop / med, 2),
            peak_gflops: round(peak, 1),
            fraction_of_peak: round(gflop / med / peak, 3),
        }
    }
}

/// `ppo_update` result for all 10 agents (torch's `stacked10` fields).
#[derive(Clone, Debug, Serialize)]
pub struct Ppo10Result {
    pub bench: &'static str,
    #[serde(rename = "impl")]
    pub impl_name: &'static str,
    pub threads: usize,
    pub agents: usize,
    pub samples: usize,
    pub gat: &'static str,
    pub ms_per_10_updates: f64,
    pub ms_per_agent_update: f64,
    pub us_per_sample_epoch: f64,
    pub repeats: usize,
    /// FLOP rate of the 10 updates (`update_gflop` = 10 × [`update_gflop`]).
    #[serde(flatten)]
    pub rate: Throughput,
}

/// Multiply-adds of one sample's forward pass, counted as the PyTorch peer
/// counts them (`torch_policy.py::forward_macs`: matmul and conv only, every
/// neighbour slot present; `factored` = the GAT as a·(Wx) = x·(Wᵀa) and
/// Σ_j α_j W x_j = W Σ_j α_j x_j).
pub fn forward_macs(c: &ActorCriticConfig, factored: bool) -> f64 {
    let g1 = c.grid.div_ceil(2);
    let g2 = g1.div_ceil(2);
    let conv1 = c.conv1 * g1 * g1 * c.map_channels * 9;
    let conv2 = c.conv2 * g2 * g2 * c.conv1 * 9;
    let fc = c.conv2 * g2 * g2 * c.cnn_out;
    let mlp = c.n_feat * c.mlp + c.mlp * c.mlp;
    let nodes = 1 + c.k_nb;
    let (h, w) = (c.gat_heads, c.gat_width);
    let gat = |d: usize| {
        if factored {
            nodes * d * h + h * nodes * d + h * d * w
        } else {
            nodes * d * h * w
        }
    };
    let d_g = c.cnn_out + c.mlp;
    let d_z = d_g + w;
    let heads =
        2 * d_z * c.hidden + 2 * c.hidden * c.hidden + c.hidden * (c.n_move + c.n_cat) + c.hidden;
    (conv1 + conv2 + fc + mlp + gat(d_g) + gat(w) + heads) as f64
}

/// GFLOP of one agent's PPO update by the peer's count (`update_gflop`):
/// epochs × samples × forward MACs × 2 FLOP × 3 (forward + backward ≈ 2 forwards).
pub fn update_gflop(c: &ActorCriticConfig, cfg: &PpoConfig, factored: bool) -> f64 {
    (cfg.epochs * BUF) as f64 * forward_macs(c, factored) * 2.0 * 3.0 / 1e9
}

/// One agent: its store, Adam state, buffer, rng and tape.
pub struct AgentLearner {
    pub store: ParamStore<f32>,
    pub adam: Adam<f32>,
    pub buf: PpoBuffer<f32>,
    pub rng: SmallRng,
    pub tape: Tape<f32>,
}

impl AgentLearner {
    fn synthetic(net: &ActorCritic, cfg: &PpoConfig, seed: u64) -> Self {
        let (_, store) = ActorCritic::new::<f32>(net.cfg.clone(), seed);
        let rng = SmallRng::seed_from_u64(seed ^ 0xb0ff);
        AgentLearner::with_synthetic_buffer(net, cfg, store, rng, BUF)
    }

    /// An agent on `store` with a fresh Adam and a [`synthetic_buffer`] of `n`
    /// samples drawn from `rng` (which it keeps for its updates).
    pub fn with_synthetic_buffer(
        net: &ActorCritic,
        cfg: &PpoConfig,
        store: ParamStore<f32>,
        mut rng: SmallRng,
        n: usize,
    ) -> Self {
        let buf = synthetic_buffer(net, &store, n, &mut rng);
        let adam = Adam::new(cfg.adam(), &store);
        AgentLearner {
            store,
            adam,
            buf,
            rng,
            tape: Tape::new(),
        }
    }

    fn update(&mut self, net: &ActorCritic, cfg: &PpoConfig) {
        ppo_update_fn(
            net,
            &mut self.store,
            &mut self.adam,
            &self.buf,
            cfg,
            &mut self.rng,
            &mut self.tape,
        );
    }
}

/// Runs every agent's update, agents split into `threads` contiguous chunks
/// (`std::thread::scope`). Each agent owns its rng, so the result does not depend
/// on `threads`.
pub fn update_all(net: &ActorCritic, cfg: &PpoConfig, agents: &mut [AgentLearner], threads: usize) {
    let threads = threads.clamp(1, agents.len().max(1));
    if threads == 1 {
        agents.iter_mut().for_each(|a| a.update(net, cfg));
        return;
    }
    let chunk = agents.len().div_ceil(threads);
    std::thread::scope(|sc| {
        for part in agents.chunks_mut(chunk) {
            sc.spawn(move || part.iter_mut().for_each(|a| a.update(net, cfg)));
        }
    });
}

/// One agent's PPO update on a 400-sample buffer (4 epochs × 4 minibatches of 100,
/// z recomputed every minibatch, grad clip, Adam), factored GAT, one thread.
pub fn ppo_update(opts: &BenchOptions) -> PpoResult {
    let cfg = PpoConfig::default();
    let net = ActorCritic::layout(ActorCriticConfig::default());
    let mut agent = AgentLearner::synthetic(&net, &cfg, opts.seed + 7);
    let (med, lo, hi) = time_call(|| agent.update(&net, &cfg), 1, opts.ppo_repeats, 1);
    let gflop = update_gflop(&ActorCriticConfig::default(), &cfg, true);
    PpoResult {
        bench: "ppo_update",
        impl_name: "uavmec_tape_factored",
        threads: 1,
        samples: BUF,
        epochs: cfg.epochs,
        minibatches: cfg.minibatches,
        minibatch_size: BUF / cfg.minibatches,
        gat: "factored",
        ms_per_update: round(med * 1e3, 2),
        ms_min: round(lo * 1e3, 2),
        ms_max: round(hi * 1e3, 2),
        us_per_sample_epoch: round(med * 1e6 / (BUF * cfg.epochs) as f64, 2),
        repeats: opts.ppo_repeats,
        rate: Throughput::of(gflop, med, 1),
    }
}

/// All 10 agents' updates on `opts.threads` threads.
pub fn ppo_update_10(opts: &BenchOptions) -> Ppo10Result {
    let cfg = PpoConfig::default();
    let net = ActorCritic::layout(ActorCriticConfig::default());
    let mut agents: Vec<AgentLearner> = (0..M_UAVS)
        .map(|i| AgentLearner::synthetic(&net, &cfg, opts.seed + 100 + i as u64))
        .collect();
    let reps = (opts.ppo_repeats / 2).max(2);
    let (med, _, _) = time_call(
        || update_all(&net, &cfg, &mut agents, opts.threads),
        1,
        reps,
        1,
    );
    let gflop = M_UAVS as f64 * update_gflop(&ActorCriticConfig::default(), &cfg, true);
    Ppo10Result {
        bench: "ppo_update",
        impl_name: "uavmec_10agents",
        threads: opts.threads,
        agents: M_UAVS,
        samples: BUF,
        gat: "factored",
        ms_per_10_updates: round(med * 1e3, 2),
        ms_per_agent_update: round(med * 1e3 / M_UAVS as f64, 2),
        us_per_sample_epoch: round(med * 1e6 / (M_UAVS * BUF * cfg.epochs) as f64, 2),
        repeats: reps,
        rate: Throughput::of(gflop, med, opts.threads),
    }
}

/// `episode_estimate` result.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeResult {
    pub bench: &'static str,
    #[serde(rename = "impl")]
    pub impl_name: String,
    pub threads: usize,
    pub slots: usize,
    pub agents: usize,
    pub rollout_s: f64,
    pub update_s: f64,
    pub episode_s: f64,
    pub episodes_900_s: f64,
    pub episodes_900_min: f64,
}

/// `80 × rollout_step + (10 agents' updates)` and the implied 900-episode time.
/// `update_10_s` is the time of all 10 updates (per-agent × 10 for one thread,
/// or the measured 10-agent figure).
pub fn episode_estimate(
    impl_name: &str,
    threads: usize,
    slot_s: f64,
    update_10_s: f64,
) -> EpisodeResult {
    let ep = T_SLOTS as f64 * slot_s + update_10_s;
    EpisodeResult {
        bench: "episode_estimate",
        impl_name: impl_name.to_string(),
        threads,
        slots: T_SLOTS,
        agents: M_UAVS,
        rollout_s: round(T_SLOTS as f64 * slot_s, 4),
        update_s: round(update_10_s, 4),
        episode_s: round(ep, 4),
        episodes_900_s: round(900.0 * ep, 1),
        episodes_900_min: round(900.0 * ep / 60.0, 2),
    }
}

/// `network_fwd_bwd` result.
#[derive(Clone, Debug, Serialize)]
pub struct FwdBwdResult {
    pub bench: &'static str,
    #[serde(rename = "impl")]
    pub impl_name: &'static str,
    pub batch: usize,
    pub gat: &'static str,
    pub us_per_sample: f64,
    pub us_min: f64,
    pub us_max: f64,
    pub repeats: usize,
}

/// Forward (PPO loss) + backward of the SPEC §3 network on a tape, µs per sample.
pub fn network_fwd_bwd(batch: usize, factored: bool, opts: &BenchOptions) -> FwdBwdResult {
    let cfg = PpoConfig {
        factored_gat: factored,
        ..PpoConfig::default()
    };
    let (net, store) = ActorCritic::new::<f32>(ActorCriticConfig::default(), opts.seed + 3);
    let mut rng = SmallRng::seed_from_u64(opts.seed + 4);
    let buf = synthetic_buffer(&net, &store, batch, &mut rng);
    let idx: Vec<usize> = (0..batch).collect();
    let mut tape = Tape::new();
    let inner = (400 / batch).max(1);
    let (med, lo, hi) = time_call(
        || {
            tape.clear();
            let vars = store.to_tape(&mut tape);
            let mb = buf.minibatch(&idx, true);
            let (loss, _) = ppo_loss_tape(&mut tape, &net, &vars, mb, &cfg);
            std::hint::black_box(tape.backward(loss));
        },
        inner,
        opts.repeats,
        inner,
    );
    let per = 1e6 / batch as f64;
    FwdBwdResult {
        bench: "network_fwd_bwd",
        impl_name: "uavmec_tape",
        batch,
        gat: if factored { "factored" } else { "direct" },
        us_per_sample: round(med * per, 2),
        us_min: round(lo * per, 2),
        us_max: round(hi * per, 2),
        repeats: opts.repeats,
    }
}

/// One product shape of the PPO update, timed alone through the same gemm.
#[derive(Clone, Debug, Serialize)]
pub struct ProductRow {
    /// Always `"update_product"`.
    pub bench: &'static str,
    /// `[m, k]·[k, n]`; `a`, `b`: `"row"`-major or `"col"`-major (a transposed view).
    pub m: usize,
    pub k: usize,
    pub n: usize,
    pub a: &'static str,
    pub b: &'static str,
    /// Calls of this shape in one update, and their GFLOP.
    pub calls: u64,
    pub gflop: f64,
    /// Best time of one call alone (µs), its rate and its fraction of the 1-thread peak.
    pub us_per_call: f64,
    pub gflops: f64,
    pub fraction_of_peak: f64,
}

/// What one agent's 400-sample update does and costs, counted ([`crate::tensor::flops`])
/// rather than estimated, next to its products timed alone: the products' time is a
/// floor for the update as long as they run on this gemm.
#[derive(Clone, Debug, Serialize)]
pub struct ProductsSummary {
    /// Always `"update_products"`.
    pub bench: &'static str,
    pub threads: usize,
    pub samples: usize,
    /// Counted GFLOP of one update: all of it, and the tape's gemms alone.
    pub counted_gflop: f64,
    pub gemm_gflop: f64,
    /// The update's median wall (ms) and its counted rate against the 1-thread peak.
    pub update_ms: f64,
    pub update_gflops: f64,
    pub update_fraction_of_peak: f64,
    /// Σ calls × best time alone of every gemm shape (ms), and that rate.
    pub gemm_alone_ms: f64,
    pub gemm_alone_gflops: f64,
    pub gemm_alone_fraction_of_peak: f64,
    /// `gemm_alone_ms / update_ms`.
    pub gemm_share_of_update: f64,
    pub peak_gflops: f64,
}

/// Records every gemm shape of one 400-sample update (one thread), times each
/// alone (best of 3 runs of ≥ 10 ms), and sums them.
pub fn update_products(opts: &BenchOptions) -> (Vec<ProductRow>, ProductsSummary) {
    use crate::tensor::flops;
    let cfg = PpoConfig::default();
    let net = ActorCritic::layout(ActorCriticConfig::default());
    let mut agent = AgentLearner::synthetic(&net, &cfg, opts.seed + 7);
    agent.update(&net, &cfg);
    let f0 = flops::counted();
    flops::start_recording();
    agent.update(&net, &cfg);
    let shapes = flops::stop_recording();
    let counted = (flops::counted() - f0) as f64 / 1e9;
    let (update_s, _, _) = time_call(|| agent.update(&net, &cfg), 0, opts.ppo_repeats, 1);
    let peak = fma_peak(1, 0.2).gflops;
    let mut rng = SmallRng::seed_from_u64(opts.seed + 11);
    let mut rows = Vec::with_capacity(shapes.len());
    for (sh, calls) in shapes {
        let (m, k, n) = (sh.m, sh.k, sh.n);
        let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
        let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut c = ndarray::Array2::<f32>::zeros((m, n));
        /// `[r, q]` over `v`: row-major, strides (q, 1), or column-major, (1, r).
        fn view(v: &[f32], col: bool, r: usize, q: usize) -> ndarray::ArrayView2<'_, f32> {
            use ndarray::ShapeBuilder;
            let st = if col { (1, r) } else { (q, 1) };
            ndarray::ArrayView2::from_shape((r, q).strides(st), v).expect("r·q values")
        }
        let (av, bv) = (
            view(&a, sh.a_col_major, m, k),
            view(&b, sh.b_col_major, k, n),
        );
        let mut call = || {
            crate::tensor::kernels::gemm(1.0, av, bv, 0.0, c.view_mut());
            std::hint::black_box(&mut c);
        };
        call();
        let best = (0..3)
            .map(|_| {
                let t = Instant::now();
                let mut iters = 0u32;
                while iters < 3 || t.elapsed().as_secs_f64() < 0.01 {
                    call();
                    iters += 1;
                }
                t.elapsed().as_secs_f64() / iters as f64
            })
            .fold(f64::INFINITY, f64::min);
        let flop = 2.0 * (m * k * n) as f64;
        rows.push(ProductRow {
            bench: "update_product",
            m,
            k,
            n,
            a: if sh.a_col_major { "col" } else { "row" },
            b: if sh.b_col_major { "col" } else { "row" },
            calls,
            gflop: round(flop * calls as f64 / 1e9, 5),
            us_per_call: round(best * 1e6, 3),
            gflops: round(flop / best / 1e9, 2),
            fraction_of_peak: round(flop / best / 1e9 / peak, 3),
        });
    }
    let gemm_gflop: f64 = rows
        .iter()
        .map(|r| 2.0 * (r.m * r.k * r.n) as f64 * r.calls as f64 / 1e9)
        .sum();
    let alone_s: f64 = rows
        .iter()
        .map(|r| r.us_per_call * 1e-6 * r.calls as f64)
        .sum();
    let summary = ProductsSummary {
        bench: "update_products",
        threads: 1,
        samples: BUF,
        counted_gflop: round(counted, 4),
        gemm_gflop: round(gemm_gflop, 4),
        update_ms: round(update_s * 1e3, 2),
        update_gflops: round(counted / update_s, 2),
        update_fraction_of_peak: round(counted / update_s / peak, 3),
        gemm_alone_ms: round(alone_s * 1e3, 2),
        gemm_alone_gflops: round(gemm_gflop / alone_s, 2),
        gemm_alone_fraction_of_peak: round(gemm_gflop / alone_s / peak, 3),
        gemm_share_of_update: round(alone_s / update_s, 3),
        peak_gflops: round(peak, 1),
    };
    (rows, summary)
}

/// Everything, in print order, as JSON values (one line each for `uavmec bench`).
pub fn run_all(opts: &BenchOptions) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    let j = |v: &dyn erased::Ser| v.to_value();
    let n_params = ActorCritic::new::<f32>(ActorCriticConfig::default(), 0)
        .1
        .num_scalars();
    out.push(serde_json::json!({"bench": "params", "impl": "uavmec", "total": n_params}));
    for (b, f) in [(10, false), (10, true), (100, false), (100, true)] {
        out.push(j(&network_fwd_bwd(b, f, opts)));
    }
    let ro = rollout_step(opts);
    out.push(j(&ro));
    let pp = ppo_update(opts);
    out.push(j(&pp));
    let pp10 = ppo_update_10(opts);
    out.push(j(&pp10));
    let slot_s = ro.us_per_slot * 1e-6;
    out.push(j(&episode_estimate(
        "uavmec_1thread",
        1,
        slot_s,
        10.0 * pp.ms_per_update * 1e-3,
    )));
    out.push(j(&episode_estimate(
        "uavmec_updates_on_threads",
        opts.threads,
        slot_s,
        pp10.ms_per_10_updates * 1e-3,
    )));
    out
}

mod erased {
    /// Object-safe "serialise to a JSON value".
    pub trait Ser {
        fn to_value(&self) -> serde_json::Value;
    }
    impl<T: serde::Serialize> Ser for T {
        fn to_value(&self) -> serde_json::Value {
            serde_json::to_value(self).expect("plain numbers and strings")
        }
    }
}

fn round(x: f64, digits: i32) -> f64 {
    let p = 10f64.powi(digits);
    (x * p).round() / p
}
