//! Decentralised GAT-EPS-PPO (paper Algorithm 1, SPEC §3–4) and, from the same
//! code, EPS-PPO without GAT, PS-PPO and IPPO ([`super::config::AlgoConfig::preset`]).
//!
//! Every UAV m owns θ_m/φ_m (one [`ParamStore`]: encoder, GAT, actor and critic),
//! an Adam state and a buffer D_m. One slot ([`EpsPpo::act`], Algorithm 1 lines 6–10):
//! 1. `g_m = encode(o_m)` with m's own weights (CNN on the map ‖ MLP on the features);
//! 2. round 1: m receives `g_j` from j ∈ N_m(t), `h1_m = GAT1(g_m, {g_j})`;
//! 3. round 2: m receives `h1_j`, `h2_m = GAT2(h1_m, {h1_j})`;
//! 4. `z_m = [g_m ‖ h2_m]` (skip connection), `a_m ~ π_θm(·|z_m)`, `V_φm(z_m)`.
//!
//! The sample (own raw observation, received msg1/msg2 + neighbour mask, action,
//! log-prob, value) goes to m's trajectory. After `env.step` ([`EpsPpo::record`])
//! rewards and dones are added. At the update (episode end, or every
//! `update_every_slots`; [`EpsPpo::update`]):
//! - GAE on each sampler's own trajectory with the sampler's values;
//! - experience sharing: D_m = m's samples ∪ the samples of every j that was in
//!   N_m(t) at their slot t, with j's log-prob (ratio π_m/π_j,old), advantage and return;
//! - clipped PPO on D_m for every m (threads over agents; received messages are
//!   tape constants, so m's loss reaches only θ_m/φ_m);
//! - gossip: θ_m ← Σ_j W_mj θ̃_j over the graph of that moment ([`gossip_stores`]).
//!
//! Variant switches ([`EpsConfig`]): `gat = false` keeps the GAT parameters but
//! bypasses them (z = [g ‖ 0]; the unused weights get exactly zero gradient and never
//! change); `store = z` keeps z as sampled (the paper's literal reading) and trains
//! the heads on it.
//!
//! Determinism: UAV m's sampling RNG derives from (episode seed, m), its minibatch
//! shuffles from (episode seed, update index, m); nothing depends on the thread count.

// Per-UAV state lives in parallel arrays indexed by UAV id; index loops read best.
#![allow(clippy::needless_range_loop)]

use super::config::{AlgoName, EpsConfig, MoveDist, StoreMode};
use super::distill;
use super::gae::gae;
use super::gossip::{Gossip, GossipWeights, NeighbourLists};
use super::learner::{Learner, TrainError, UpdateStats};
use super::ppo::{
    update_with_loss, LossKind, PpoBuffer, PpoConfig, PpoLossParts, PpoStats, SampleRef,
    TeacherActions,
};
use super::slot_pool::SlotPool;
use crate::env::heuristics::Policy;
use crate::env::physics::derive_seed;
use crate::env::{Action, Env, EnvConfig, StepOutcome};
use crate::nn::tensor_file::{load_safetensors, save_safetensors, store_like};
use crate::nn::{
    ActOut, ActorCritic, ActorCriticConfig, Adam, InferPre, InferWorkspace, ParamStore,
    PolicyInputs, PolicyOutputs,
};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::IxDyn;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// RNG stream ids (derived from the episode seed).
const STREAM_ACT: u64 = 0xAC7;
const STREAM_UPDATE: u64 = 0x0BDA7E;

/// One sampler's experience since the last update, in slot order.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Samples (advantage and return filled in by GAE at the update).
    pub samples: PpoBuffer<f32>,
    /// `[n]` critic values V_φj(z_j(t)) at sampling time.
    pub values: Vec<f32>,
    /// `[n]` rewards r_j(t).
    pub rewards: Vec<f32>,
    /// `[n]` episode (or this UAV's flight) ended after the slot.
    pub dones: Vec<bool>,
    /// `[n, d_z]` z as sampled (only for `store = z`).
    pub z: Vec<f32>,
    /// `(sample index, receiver m)`: m had this sampler in N_m at that slot.
    pub receivers: Vec<(usize, usize)>,
    /// V(s_{t+1}) after the last sample when the segment is cut mid-episode.
    pub last_value: f32,
    /// The greedy teacher's action per sample (only with `eps.anchor_coef > 0`).
    pub teacher: TeacherActions<f32>,
}

impl Trajectory {
    fn new(cfg: &ActorCriticConfig) -> Self {
        Trajectory {
            samples: PpoBuffer::new(cfg),
            values: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            z: Vec::new(),
            receivers: Vec::new(),
            last_value: 0.0,
            teacher: TeacherActions::default(),
        }
    }
    fn clear(&mut self) {
        self.samples.clear();
        self.values.clear();
        self.rewards.clear();
        self.dones.clear();
        self.z.clear();
        self.receivers.clear();
        self.teacher.clear();
        self.last_value = 0.0;
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

/// One UAV's learning state.
struct Agent {
    store: ParamStore<f32>,
    adam: Adam<f32>,
    pre: InferPre<f32>,
    buf: PpoBuffer<f32>,
    zbuf: Vec<f32>,
    /// Teacher actions of `buf`'s samples (anchor only).
    tbuf: TeacherActions<f32>,
    tape: Tape<f32>,
}

/// Widths a slot loop needs.
#[derive(Clone, Copy, Debug)]
struct Dims {
    map_len: usize,
    n_feat: usize,
    d_g: usize,
    gw: usize,
    k: usize,
    n_cat: usize,
    n_move: usize,
}

/// Seconds spent in each phase since construction (for `docs/PERFORMANCE.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Profile {
    /// CNN + MLP encoder at act time.
    pub encode_s: f64,
    /// Both GAT rounds (message gathering + attention) at act time.
    pub message_passing_s: f64,
    /// Heads + sampling + storing samples.
    pub heads_s: f64,
    /// GAE + building buffers + PPO epochs.
    pub update_s: f64,
    /// Gossip averaging + factored-GAT precomputation.
    pub gossip_s: f64,
}

/// The EPS-PPO family learner (one per run; all UAVs inside).
pub struct EpsPpo {
    name: AlgoName,
    cfg: EpsConfig,
    ppo: PpoConfig,
    net: ActorCritic,
    d: Dims,
    agents: Vec<Agent>,
    trajs: Vec<Trajectory>,
    ws: InferWorkspace<f32>,
    /// The rollout's and the update's threads (steps 1–4 of a slot share the fleet out).
    slots: SlotPool,
    g: Vec<f32>,
    h1: Vec<f32>,
    h2: Vec<f32>,
    msg1: Vec<f32>,
    msg2: Vec<f32>,
    nbm: Vec<bool>,
    zeros: Vec<f32>,
    mu: Vec<f32>,
    logits: Vec<f32>,
    /// Step 4 of the slot, per UAV (sampling RNG and head outputs).
    heads: Vec<UavHeads>,
    stored: Vec<bool>,
    episode_seed: u64,
    update_index: u64,
    seg_slots: usize,
    graph: NeighbourLists,
    active: Vec<bool>,
    gossip: Gossip<f32>,
    flat: Vec<Vec<f32>>,
    pending_error: Option<TrainError>,
    acc: PpoLossParts,
    acc_n: usize,
    acc_update_s: f64,
    profile: Profile,
    /// Training episodes finished (for the warm start).
    episodes_done: usize,
    /// The teacher's actions of the slot (warm start, anchor).
    teacher: Vec<Action>,
    /// `cfg.teacher`'s heuristic, built once (its buffers are reused).
    teacher_policy: Box<dyn Policy + Send>,
    /// A training (exploring) slot was played since the last `end_episode`.
    explored: bool,
    /// `[n_cat]` scratch: masked log-probs of the teacher's choice.
    teacher_lp: Vec<f32>,
    /// Episodes of the run, for `ppo.anneal_lr` (0 = no annealing).
    lr_horizon: usize,
}

/// `learner.json` of a checkpoint.
#[derive(Serialize, Deserialize)]
struct LearnerFile {
    algo: AlgoName,
    num_agents: usize,
    adam_steps: Vec<u64>,
    network: ActorCriticConfig,
    /// Training episodes finished (warm-start bookkeeping; 0 in older checkpoints).
    #[serde(default)]
    episodes_done: usize,
}

impl EpsPpo {
    /// `env.num_uavs` agents, all initialised from `cfg.init_seed` (SPEC §4), network
    /// widths `cfg.net` on the inputs of `env`; updates on `threads` threads.
    pub fn new(
        name: AlgoName,
        env: &EnvConfig,
        cfg: &EpsConfig,
        ppo: &PpoConfig,
        threads: usize,
    ) -> Result<Self, TrainError> {
        if !name.is_eps_family() {
            return Err(TrainError::Config(format!(
                "`{}` is not an EPS-PPO variant",
                name.as_str()
            )));
        }
        let ac = cfg.net.actor_critic(env);
        let (net, mut init) = ActorCritic::new::<f32>(ac.clone(), cfg.init_seed);
        init.get_mut(net.log_std).fill(cfg.init_log_std as f32);
        let m = env.num_uavs;
        let d = Dims {
            map_len: ac.map_len(),
            n_feat: ac.n_feat,
            d_g: ac.d_g(),
            gw: ac.gat_width,
            k: ac.k_nb,
            n_cat: ac.n_cat,
            n_move: ac.n_move,
        };
        let pre = net.precompute(&init);
        let agents = (0..m)
            .map(|_| Agent {
                adam: Adam::new(ppo.adam(), &init),
                store: init.clone(),
                pre: pre.clone(),
                buf: PpoBuffer::new(&ac),
                zbuf: Vec::new(),
                tbuf: TeacherActions::default(),
                tape: Tape::new(),
            })
            .collect();
        Ok(EpsPpo {
            name,
            cfg: cfg.clone(),
            ppo: ppo.clone(),
            ws: net.workspace(),
            slots: SlotPool::new(threads.clamp(1, m.max(1)), || net.workspace()),
            g: vec![0.0; m * d.d_g],
            h1: vec![0.0; m * d.gw],
            h2: vec![0.0; m * d.gw],
            msg1: vec![0.0; m * d.k * d.d_g],
            msg2: vec![0.0; m * d.k * d.gw],
            nbm: vec![false; m * d.k],
            zeros: vec![0.0; d.gw],
            mu: vec![0.0; d.n_move],
            logits: vec![0.0; d.n_cat],
            heads: (0..m)
                .map(|i| UavHeads {
                    rng: SmallRng::seed_from_u64(i as u64),
                    mv: vec![0.0; d.n_move],
                    mu: vec![0.0; d.n_move],
                    logits: vec![0.0; d.n_cat],
                    out: ActOut {
                        choice: 0,
                        logp: 0.0,
                        value: 0.0,
                    },
                })
                .collect(),
            stored: vec![false; m],
            episode_seed: 0,
            update_index: 0,
            seg_slots: 0,
            graph: NeighbourLists::from_lists(vec![Vec::new(); m]),
            active: vec![true; m],
            gossip: Gossip::new(m),
            flat: vec![Vec::new(); m],
            pending_error: None,
            acc: PpoLossParts::default(),
            acc_n: 0,
            acc_update_s: 0.0,
            profile: Profile::default(),
            episodes_done: 0,
            teacher: vec![Action::default(); m],
            teacher_policy: cfg.teacher.heuristic().build(),
            explored: false,
            teacher_lp: vec![0.0; d.n_cat],
            lr_horizon: 0,
            trajs: (0..m).map(|_| Trajectory::new(&ac)).collect(),
            agents,
            net,
            d,
        })
    }

    /// The network layout (ids shared by every agent's store).
    pub fn net(&self) -> &ActorCritic {
        &self.net
    }
    /// Number of agents M.
    pub fn num_agents(&self) -> usize {
        self.agents.len()
    }
    /// UAV m's parameters θ_m/φ_m.
    pub fn store(&self, m: usize) -> &ParamStore<f32> {
        &self.agents[m].store
    }
    /// Size of D_m at UAV m's last update (own samples + shared ones).
    pub fn buffer_len(&self, m: usize) -> usize {
        self.agents[m].buf.len()
    }
    /// UAV m's trajectory since the last update.
    pub fn trajectory(&self, m: usize) -> &Trajectory {
        &self.trajs[m]
    }
    /// Seconds per phase so far.
    pub fn phase_profile(&self) -> Profile {
        self.profile
    }

    /// Sets the run length E that `ppo.anneal_lr` anneals over (`algo::train` passes
    /// `train.episodes`).
    pub fn set_lr_horizon(&mut self, episodes: usize) {
        self.lr_horizon = episodes;
    }

    /// True while the imitation warm start runs (`eps.warm_start_episodes`).
    pub fn warming(&self) -> bool {
        self.episodes_done < self.cfg.warm_start_episodes
    }

    /// The anchor's weight β for the current episode (`eps.anchor_coef`, falling
    /// linearly to 0 over `eps.anchor_decay_episodes` after the warm start); 0 while
    /// warming or when the anchor is off.
    pub fn anchor_beta(&self) -> f64 {
        let c = &self.cfg;
        if c.anchor_coef <= 0.0 || self.warming() {
            return 0.0;
        }
        if c.anchor_decay_episodes == 0 {
            return c.anchor_coef;
        }
        let k = (self.episodes_done - c.warm_start_episodes) as f64;
        c.anchor_coef * (1.0 - k / c.anchor_decay_episodes as f64).max(0.0)
    }

    /// The move log-std episode `episodes_done` explores with under
    /// `eps.final_log_std` (linear from `init_log_std` between episode
    /// `log_std_decay_start` and the run's end); `None` = learned, or no run length
    /// set (then the stored value stays, e.g. in `eval`).
    pub fn scheduled_log_std(&self) -> Option<f64> {
        let c = &self.cfg;
        let v = c.final_log_std?;
        if self.lr_horizon == 0 {
            return None;
        }
        let s = c.log_std_decay_start;
        let frac = if self.episodes_done <= s {
            0.0
        } else if self.lr_horizon <= s {
            1.0
        } else {
            ((self.episodes_done - s) as f64 / (self.lr_horizon - s) as f64).min(1.0)
        };
        Some(c.init_log_std + (v - c.init_log_std) * frac)
    }

    /// Steps 1–3 of a slot for every active UAV: `g`, and (with GAT) the two
    /// rounds of messages and `h1`, `h2`. UAV m reads only its own observation
    /// row and what its graph neighbours send. Each step splits the fleet over
    /// the rollout's threads ([`SlotPool`]).
    fn message_passing(&mut self, env: &Env) {
        let d = self.d;
        let active = env.active();
        let graph = env.graph();
        let t0 = Instant::now();
        let (net, agents, slots) = (&self.net, &self.agents, &self.slots);
        slots.rows(&mut self.g, d.d_g, |m, ws, g| {
            if active[m] {
                let (map, feats, _) = obs_row(d, env, m);
                net.encode_infer(&agents[m].store, ws, map, feats, g);
            }
        });
        let t1 = Instant::now();
        self.profile.encode_s += (t1 - t0).as_secs_f64();
        if !self.cfg.gat {
            self.msg1.fill(0.0);
            self.msg2.fill(0.0);
            self.nbm.fill(false);
            return;
        }
        for layer in [1usize, 2] {
            let (w, src, msgs) = if layer == 1 {
                (d.d_g, &self.g, &mut self.msg1)
            } else {
                (d.gw, &self.h1, &mut self.msg2)
            };
            // Receive: slot s of m's inbox holds neighbour N_m[s]'s message (zeros if absent).
            for m in 0..self.agents.len() {
                if !active[m] {
                    continue;
                }
                let inbox = &mut msgs[m * d.k * w..(m + 1) * d.k * w];
                for s in 0..d.k {
                    let present = graph.mask[[m, s]];
                    self.nbm[m * d.k + s] = present;
                    let dst = &mut inbox[s * w..(s + 1) * w];
                    if present {
                        let j = graph.neighbours[[m, s]];
                        dst.copy_from_slice(&src[j * w..(j + 1) * w]);
                    } else {
                        dst.fill(0.0);
                    }
                }
            }
            let (x, inbox, out) = if layer == 1 {
                (&self.g, &self.msg1, &mut self.h1)
            } else {
                (&self.h1, &self.msg2, &mut self.h2)
            };
            let nbm = &self.nbm;
            slots.rows(out, d.gw, |m, ws, out_m| {
                if !active[m] {
                    return;
                }
                let a = &agents[m];
                net.gat_infer(
                    layer,
                    &a.store,
                    Some(&a.pre),
                    ws,
                    &x[m * w..(m + 1) * w],
                    &inbox[m * d.k * w..(m + 1) * d.k * w],
                    &nbm[m * d.k..(m + 1) * d.k],
                    out_m,
                );
            });
        }
        self.profile.message_passing_s += t1.elapsed().as_secs_f64();
    }

    /// [`Learner::act`]: Algorithm 1 lines 6–10, steps 1–4 split over the rollout's threads.
    fn act_slot(&mut self, env: &Env, actions: &mut [Action], explore: bool) {
        let d = self.d;
        let m_all = self.agents.len();
        assert_eq!(actions.len(), m_all, "one action per UAV");
        assert_eq!(env.num_uavs(), m_all, "env has a different number of UAVs");
        self.message_passing(env);
        let t0 = Instant::now();
        let active = env.active();
        self.explored |= explore;
        let warm = explore && self.warming();
        let anchor = explore && !warm && self.cfg.anchor_coef > 0.0;
        if warm || anchor {
            self.teacher_policy.act(env, &mut self.teacher);
        }
        // DAgger: the student flies its deterministic action, the teacher labels.
        let student = warm && distill::student_flies(self.episodes_done, self.cfg.dagger_start);
        // Step 4 for every active UAV, over the rollout's threads: a sample of the
        // policy when exploring, else the heads' mean move and logits.
        let sample = explore && !warm;
        let (net, agents, gat) = (&self.net, &self.agents, self.cfg.gat);
        let (g_all, h2_all, zeros) = (&self.g, &self.h2, &self.zeros);
        self.slots.items(&mut self.heads, |m, ws, h| {
            if !active[m] {
                return;
            }
            let (_, _, cat_mask) = obs_row(d, env, m);
            let g = &g_all[m * d.d_g..(m + 1) * d.d_g];
            let h2 = if gat {
                &h2_all[m * d.gw..(m + 1) * d.gw]
            } else {
                &zeros[..]
            };
            let store = &agents[m].store;
            if sample {
                h.out = net.act_infer(store, ws, g, h2, cat_mask, &mut h.rng, &mut h.mv);
            } else {
                h.out.value = net.heads_infer(store, ws, g, h2, &mut h.mu, &mut h.logits);
            }
        });
        for m in 0..m_all {
            self.stored[m] = false;
            if !active[m] {
                actions[m] = Action::default();
                continue;
            }
            let (map, feats, cat_mask) = obs_row(d, env, m);
            let g = &self.g[m * d.d_g..(m + 1) * d.d_g];
            let h2 = if self.cfg.gat {
                &self.h2[m * d.gw..(m + 1) * d.gw]
            } else {
                &self.zeros[..]
            };
            let store = &self.agents[m].store;
            let h = &mut self.heads[m];
            let value = h.out.value;
            let (choice, logp) = if sample {
                (h.out.choice, h.out.logp)
            } else if warm {
                // The sample keeps the teacher's action and our log-prob of it (the
                // teacher flies it, or with DAgger only labels the student's state).
                let a = self.teacher[m];
                h.mv.copy_from_slice(&a.mv);
                let lp = &mut self.teacher_lp;
                crate::nn::dist::masked_log_softmax(&h.logits, cat_mask, lp);
                let log_std = store.slice(self.net.log_std);
                let logp = crate::nn::dist::gaussian_log_prob(&h.mv, &h.mu, log_std) + lp[a.serve];
                (a.serve, logp)
            } else {
                h.mv.copy_from_slice(&h.mu);
                (distill::masked_argmax(&h.logits, cat_mask), 0.0)
            };
            let mv = &h.mv;
            // The buffer keeps the Gaussian sample u; the env gets a(u) (`eps.move_dist`).
            let sq = if warm {
                MoveDist::Clipped
            } else {
                self.cfg.move_dist
            };
            actions[m] = if student {
                Action {
                    mv: [sq.action(h.mu[0]), sq.action(h.mu[1])],
                    serve: distill::masked_argmax(&h.logits, cat_mask),
                }
            } else {
                Action {
                    mv: [sq.action(mv[0]), sq.action(mv[1])],
                    serve: choice,
                }
            };
            if explore {
                let t = &mut self.trajs[m];
                t.samples.push(&SampleRef {
                    map,
                    feats,
                    cat_mask,
                    msg1: &self.msg1[m * d.k * d.d_g..(m + 1) * d.k * d.d_g],
                    msg2: &self.msg2[m * d.k * d.gw..(m + 1) * d.k * d.gw],
                    nb_mask: &self.nbm[m * d.k..(m + 1) * d.k],
                    a_move: mv,
                    a_cat: choice,
                    logp_old: logp,
                    adv: 0.0,
                    ret: 0.0,
                });
                t.values.push(value);
                if anchor {
                    let a = self.teacher[m];
                    t.teacher.push(&a.mv, a.serve);
                }
                if self.cfg.store == StoreMode::Z {
                    t.z.extend_from_slice(g);
                    t.z.extend_from_slice(h2);
                }
                self.stored[m] = true;
            }
        }
        if explore && self.cfg.share_experience {
            let graph = env.graph();
            for m in 0..m_all {
                if !self.stored[m] {
                    continue;
                }
                for s in 0..d.k {
                    let j = graph.neighbours[[m, s]];
                    if graph.mask[[m, s]] && j != m && self.stored[j] {
                        let i = self.trajs[j].len() - 1;
                        self.trajs[j].receivers.push((i, m));
                    }
                }
            }
        }
        self.profile.heads_s += t0.elapsed().as_secs_f64();
    }

    /// `h2_m`, or zeros without GAT.
    fn h2_of(&self, m: usize) -> &[f32] {
        if self.cfg.gat {
            &self.h2[m * self.d.gw..(m + 1) * self.d.gw]
        } else {
            &self.zeros
        }
    }

    /// Critic values at the current env state (bootstrap of a cut segment) into the trajectories.
    fn bootstrap_values(&mut self, env: &Env) {
        self.message_passing(env);
        let d = self.d;
        for m in 0..self.agents.len() {
            let t = &self.trajs[m];
            if t.dones.last().is_none_or(|&done| done) || !env.active()[m] {
                continue;
            }
            let h2 = self.h2_of(m).to_vec();
            let v = self.net.heads_infer(
                &self.agents[m].store,
                &mut self.ws,
                &self.g[m * d.d_g..(m + 1) * d.d_g],
                &h2,
                &mut self.mu,
                &mut self.logits,
            );
            self.trajs[m].last_value = v;
        }
    }

    /// Algorithm 1 lines 12–15 for every UAV: GAE per sampler, shared buffers,
    /// PPO (threads over agents), gossip, finiteness check; clears the trajectories.
    pub fn update(&mut self) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let (gamma, lambda) = (self.ppo.gamma as f32, self.ppo.gae_lambda as f32);
        for t in &mut self.trajs {
            let n = t.len();
            if n == 0 {
                continue;
            }
            let mut adv = vec![0.0f32; n];
            let mut ret = vec![0.0f32; n];
            gae(
                &t.rewards,
                &t.values,
                &t.dones,
                t.last_value,
                gamma,
                lambda,
                &mut adv,
                &mut ret,
            );
            t.samples.adv_mut().copy_from_slice(&adv);
            t.samples.ret_mut().copy_from_slice(&ret);
        }
        let m_all = self.agents.len();
        let lr = self.ppo.lr_at(self.episodes_done, self.lr_horizon);
        for a in &mut self.agents {
            a.adam.cfg.lr = lr;
        }
        let mut results = vec![PpoStats::default(); m_all];
        let seed_base = derive_seed(self.episode_seed, STREAM_UPDATE ^ self.update_index);
        {
            let (trajs, net, ppo, cfg) = (&self.trajs, &self.net, &self.ppo, &self.cfg);
            let beta = self.anchor_beta();
            let kind = if self.warming() {
                LossKind::Bc
            } else if beta > 0.0 {
                LossKind::PpoAnchored { beta }
            } else {
                LossKind::Ppo
            };
            let sizes = shared_buffer_sizes(trajs, cfg.share_experience);
            let one = |m: usize, a: &mut Agent| {
                let seed = derive_seed(seed_base, m as u64);
                let stats = update_agent(a, m, trajs, net, ppo, cfg, seed, kind);
                assert_eq!(a.buf.len(), sizes[m], "|D_{m}| is not the size scheduled");
                stats
            };
            if self.slots.threads() == 1 {
                for (m, (a, r)) in self.agents.iter_mut().zip(&mut results).enumerate() {
                    *r = one(m, a);
                }
            } else {
                // Longest D_m first, each thread taking the next agent when it is free
                // (an agent's result depends on its index and inputs only, not on the thread).
                let mut queue: Vec<_> = self
                    .agents
                    .iter_mut()
                    .zip(&mut results)
                    .enumerate()
                    .collect();
                queue.sort_by_key(|(m, _)| (std::cmp::Reverse(sizes[*m]), *m));
                // On the rollout's threads: they stay busy (so warm) from the slots into
                // the update and back.
                let queue = std::sync::Mutex::new(queue.into_iter());
                self.slots.run(&|_| loop {
                    let next = queue.lock().expect("no panic holds the queue").next();
                    let Some((m, (a, r))) = next else { break };
                    *r = one(m, a);
                });
            }
        }
        let t1 = Instant::now();
        self.profile.update_s += (t1 - t0).as_secs_f64();
        for (m, st) in results.iter().enumerate() {
            if st.steps == 0 {
                continue;
            }
            let p = &st.parts;
            if !p.loss.is_finite() {
                return Err(TrainError::NonFinite(format!(
                    "UAV {m}: PPO loss {} (policy {}, value {}) in update {} of episode seed {}",
                    p.loss, p.policy_loss, p.value_loss, self.update_index, self.episode_seed
                )));
            }
            self.acc.add(p);
            self.acc_n += 1;
        }
        if let Some(w) = self.cfg.gossip.weights() {
            let mut stores: Vec<&mut ParamStore<f32>> =
                self.agents.iter_mut().map(|a| &mut a.store).collect();
            gossip_stores(
                &mut stores,
                &self.graph,
                &self.active,
                w,
                &mut self.gossip,
                &mut self.flat,
            );
        }
        for (m, a) in self.agents.iter_mut().enumerate() {
            if let Some((name, _)) = a
                .store
                .iter()
                .find(|(_, arr)| arr.iter().any(|x| !x.is_finite()))
            {
                return Err(TrainError::NonFinite(format!(
                    "UAV {m}: parameter `{name}` after update {} of episode seed {}",
                    self.update_index, self.episode_seed
                )));
            }
            a.pre = self.net.precompute(&a.store);
        }
        self.profile.gossip_s += t1.elapsed().as_secs_f64();
        self.acc_update_s += t0.elapsed().as_secs_f64();
        for t in &mut self.trajs {
            t.clear();
        }
        self.seg_slots = 0;
        self.update_index += 1;
        Ok(())
    }
}

/// Slices of UAV m's observation row: map `[map_len]`, features `[n_feat]`, serve mask `[n_cat]`.
fn obs_row(d: Dims, env: &Env, m: usize) -> (&[f32], &[f32], &[bool]) {
    let o = env.observations();
    let maps = o.maps.as_slice().expect("standard layout");
    let feats = o.feats.as_slice().expect("standard layout");
    let mask = o.action_mask.as_slice().expect("standard layout");
    (
        &maps[m * d.map_len..(m + 1) * d.map_len],
        &feats[m * d.n_feat..(m + 1) * d.n_feat],
        &mask[m * d.n_cat..(m + 1) * d.n_cat],
    )
}

/// Step 4 of a slot for one UAV, computed on any rollout thread and read in UAV order.
struct UavHeads {
    /// UAV m's sampling RNG (from the episode seed and m).
    rng: SmallRng,
    /// `[n_move]` the move sample u (or the teacher's / the mean move).
    mv: Vec<f32>,
    /// `[n_move]` Gaussian mean (deterministic heads only).
    mu: Vec<f32>,
    /// `[n_cat]` serve logits (deterministic heads only).
    logits: Vec<f32>,
    /// Choice, log-prob (sampled heads) and critic value.
    out: ActOut<f32>,
}

/// `|D_m|` of every UAV m (Algorithm 1 line 13): its own samples plus, with
/// experience sharing, those its neighbours sent it. The PPO update's cost is
/// proportional to it.
fn shared_buffer_sizes(trajs: &[Trajectory], share_experience: bool) -> Vec<usize> {
    let mut sizes: Vec<usize> = trajs.iter().map(Trajectory::len).collect();
    if share_experience {
        for (j, t) in trajs.iter().enumerate() {
            for &(_, r) in &t.receivers {
                if r != j {
                    sizes[r] += 1;
                }
            }
        }
    }
    sizes
}

/// Builds D_m (own samples, then — with sharing — every neighbour's samples of the
/// slots where it was in N_m, sampler by sampler) and runs PPO (or, in the warm
/// start, behaviour cloning) on it.
#[allow(clippy::too_many_arguments)]
fn update_agent(
    a: &mut Agent,
    m: usize,
    trajs: &[Trajectory],
    net: &ActorCritic,
    ppo: &PpoConfig,
    cfg: &EpsConfig,
    seed: u64,
    kind: LossKind,
) -> PpoStats {
    let store_z = cfg.store == StoreMode::Z;
    let d_z = net.cfg.d_z();
    let anchored = matches!(kind, LossKind::PpoAnchored { .. });
    let Agent {
        store,
        adam,
        buf,
        zbuf,
        tbuf,
        tape,
        ..
    } = a;
    buf.clear();
    zbuf.clear();
    tbuf.clear();
    let mut push = |t: &Trajectory, i: usize| {
        buf.push(&t.samples.get(i));
        if store_z {
            zbuf.extend_from_slice(&t.z[i * d_z..(i + 1) * d_z]);
        }
        if anchored {
            let (mv, c) = t.teacher.get(i);
            tbuf.push(mv, c);
        }
    };
    let own = &trajs[m];
    for i in 0..own.len() {
        push(own, i);
    }
    if cfg.share_experience {
        for (j, t) in trajs.iter().enumerate() {
            if j == m {
                continue;
            }
            for &(i, r) in &t.receivers {
                if r == m {
                    push(t, i);
                }
            }
        }
    }
    let mut rng = SmallRng::seed_from_u64(seed);
    let zbuf = &*zbuf;
    update_with_loss(
        store,
        adam,
        buf,
        ppo,
        &mut rng,
        tape,
        kind,
        anchored.then_some(&*tbuf),
        |tape, vars, idx, inputs| forward_variant(net, cfg, ppo, tape, vars, idx, inputs, zbuf),
    )
}

/// The network forward of the configured variant on a minibatch:
/// GAT (`z = [g ‖ GAT2(GAT1(g, msg1), msg2)]`), no GAT (`z = [g ‖ 0]`) or stored z
/// (`zbuf` rows `idx`, `[B, d_z]`, a constant).
#[allow(clippy::too_many_arguments)]
pub fn forward_variant<F: Scalar>(
    net: &ActorCritic,
    cfg: &EpsConfig,
    ppo: &PpoConfig,
    tape: &mut Tape<F>,
    vars: &[Var],
    idx: &[usize],
    inputs: PolicyInputs<F>,
    zbuf: &[F],
) -> PolicyOutputs {
    let (b, d_z, gw) = (idx.len(), net.cfg.d_z(), net.cfg.gat_width);
    // A scheduled log-std (`eps.final_log_std`) is a constant of the loss.
    let log_std = |tape: &mut Tape<F>| {
        if cfg.final_log_std.is_some() {
            let v = tape.value(vars[net.log_std]).clone();
            tape.constant(v)
        } else {
            vars[net.log_std]
        }
    };
    let (g, z) = match (cfg.store, cfg.gat) {
        (StoreMode::Inputs, true) => {
            let mut out = net.forward_tape(tape, vars, inputs, ppo.gat_form());
            out.log_std = log_std(tape);
            return out;
        }
        (StoreMode::Inputs, false) => {
            let maps = tape.constant(inputs.maps);
            let feats = tape.constant(inputs.feats);
            let g = net.encode_tape(tape, vars, maps, feats);
            let zero = tape.constant(Array::from_elem(IxDyn(&[b, gw]), F::zero()));
            (g, tape.concat(&[g, zero], 1))
        }
        (StoreMode::Z, _) => {
            let mut rows = Vec::with_capacity(b * d_z);
            for &i in idx {
                rows.extend_from_slice(&zbuf[i * d_z..(i + 1) * d_z]);
            }
            let z = tape.constant(Array::from_shape_vec(IxDyn(&[b, d_z]), rows).expect("z rows"));
            (z, z)
        }
    };
    let (mu, logits, value) = net.heads_tape(tape, vars, z);
    PolicyOutputs {
        mu,
        logits,
        value,
        log_std: log_std(tape),
        g,
        z,
    }
}

/// One gossip round over actor-critic stores (SPEC §4): θ_m ← Σ_j W_mj θ̃_j for
/// every parameter tensor, W from `graph`, `active` `[M]` and `weights`
/// ([`super::gossip::gossip_average`] on the flattened stores; `flat` is reused scratch).
pub fn gossip_stores(
    stores: &mut [&mut ParamStore<f32>],
    graph: &NeighbourLists,
    active: &[bool],
    weights: GossipWeights,
    scratch: &mut Gossip<f32>,
    flat: &mut Vec<Vec<f32>>,
) {
    flat.resize_with(stores.len(), Vec::new);
    for (f, s) in flat.iter_mut().zip(stores.iter()) {
        f.clear();
        for a in s.arrays() {
            f.extend_from_slice(a.as_slice().expect("contiguous"));
        }
    }
    super::gossip::gossip_average(flat, graph, active, weights, scratch);
    for (f, s) in flat.iter().zip(stores.iter_mut()) {
        let mut off = 0;
        for a in s.arrays_mut() {
            let dst = a.as_slice_mut().expect("contiguous");
            dst.copy_from_slice(&f[off..off + dst.len()]);
            off += dst.len();
        }
    }
}

fn ckpt_err(what: &str, e: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint(format!("{what}: {e}"))
}

/// Name prefix of Adam's first moments in an agent's tensor file.
pub const ADAM_M: &str = "adam_m.";
/// Name prefix of Adam's second moments in an agent's tensor file.
pub const ADAM_V: &str = "adam_v.";

/// Agent `m`'s tensor file in a checkpoint: its parameters (names as in
/// `docs/PARAMS_SCHEMA.md`) and Adam's moments ([`ADAM_M`], [`ADAM_V`]).
pub fn agent_file(m: usize) -> String {
    format!("agent_{m}.safetensors")
}

/// Agent `src`'s parameters and Adam moments `[m, v]` from `dir`, in `layout`'s
/// names: its safetensors file, or the JSON files of checkpoints written before
/// safetensors (`agent_{src}.params.json`, `.adam_m.json`, `.adam_v.json`).
fn load_agent(
    dir: &Path,
    src: usize,
    layout: &ParamStore<f32>,
) -> Result<(ParamStore<f32>, Vec<ParamStore<f32>>), TrainError> {
    let (mut store, mut ms, mut vs) = (layout.clone(), layout.zeros_like(), layout.zeros_like());
    let p = dir.join(agent_file(src));
    let legacy = dir.join(format!("agent_{src}.params.json"));
    if p.exists() || !legacy.exists() {
        load_safetensors(
            &p,
            &mut [("", &mut store), (ADAM_M, &mut ms), (ADAM_V, &mut vs)],
        )
        .map_err(|e| ckpt_err(&p.display().to_string(), e))?;
    } else {
        for (s, name) in [
            (&mut store, legacy),
            (&mut ms, dir.join(format!("agent_{src}.adam_m.json"))),
            (&mut vs, dir.join(format!("agent_{src}.adam_v.json"))),
        ] {
            s.load(&name)
                .map_err(|e| ckpt_err(&name.display().to_string(), e))?;
        }
    }
    Ok((store, vec![ms, vs]))
}

impl Learner for EpsPpo {
    fn name(&self) -> &'static str {
        self.name.as_str()
    }

    fn begin_episode(&mut self, seed: u64) {
        self.episode_seed = seed;
        if let Some(v) = self.scheduled_log_std() {
            for a in &mut self.agents {
                a.store.get_mut(self.net.log_std).fill(v as f32);
            }
        }
        let base = derive_seed(seed, STREAM_ACT);
        for (m, h) in self.heads.iter_mut().enumerate() {
            h.rng = SmallRng::seed_from_u64(derive_seed(base, m as u64));
        }
        for t in &mut self.trajs {
            t.clear();
        }
        self.stored.fill(false);
        self.update_index = 0;
        self.seg_slots = 0;
        self.pending_error = None;
    }

    fn act(&mut self, env: &Env, actions: &mut [Action], explore: bool) {
        self.act_slot(env, actions, explore);
    }

    fn record(&mut self, env: &Env, outcome: StepOutcome) {
        if !self.stored.iter().any(|&s| s) {
            return;
        }
        let r = env.rewards();
        for m in 0..self.agents.len() {
            if self.stored[m] {
                self.trajs[m]
                    .rewards
                    .push((r[m] * self.ppo.reward_scale) as f32);
                self.trajs[m].dones.push(outcome.done() || !env.active()[m]);
                self.stored[m] = false;
            }
        }
        let g = env.graph();
        self.graph.set_from_padded(&g.neighbours, &g.mask);
        self.active.copy_from_slice(env.active());
        self.seg_slots += 1;
        if let Some(n) = self.cfg.update_every_slots {
            if self.seg_slots >= n && !outcome.done() && self.pending_error.is_none() {
                self.bootstrap_values(env);
                if let Err(e) = self.update() {
                    self.pending_error = Some(e);
                }
            }
        }
    }

    fn end_episode(&mut self) -> Result<UpdateStats, TrainError> {
        if let Some(e) = self.pending_error.take() {
            return Err(e);
        }
        if self.trajs.iter().any(|t| !t.is_empty()) {
            self.update()?;
        }
        if self.explored {
            self.episodes_done += 1;
            self.explored = false;
        }
        let n = self.acc_n.max(1) as f64;
        let nan_if_none = |x: f64| if self.acc_n == 0 { f64::NAN } else { x / n };
        let st = UpdateStats {
            policy_loss: nan_if_none(self.acc.policy_loss),
            value_loss: nan_if_none(self.acc.value_loss),
            entropy: nan_if_none(self.acc.entropy),
            approx_kl: nan_if_none(self.acc.approx_kl),
            clip_frac: nan_if_none(self.acc.clip_frac),
            update_s: self.acc_update_s,
        };
        self.acc = PpoLossParts::default();
        self.acc_n = 0;
        self.acc_update_s = 0.0;
        Ok(st)
    }

    fn save(&self, dir: &Path) -> Result<(), TrainError> {
        std::fs::create_dir_all(dir).map_err(|e| ckpt_err(&dir.display().to_string(), e))?;
        for (m, a) in self.agents.iter().enumerate() {
            let (mm, vv, _) = a.adam.state();
            let (ms, vs) = (store_like(&a.store, mm), store_like(&a.store, vv));
            let p = dir.join(agent_file(m));
            save_safetensors(&p, &[("", &a.store), (ADAM_M, &ms), (ADAM_V, &vs)])
                .map_err(|e| ckpt_err(&p.display().to_string(), e))?;
        }
        let file = LearnerFile {
            algo: self.name,
            num_agents: self.agents.len(),
            adam_steps: self.agents.iter().map(|a| a.adam.state().2).collect(),
            network: self.net.cfg.clone(),
            episodes_done: self.episodes_done,
        };
        let text = serde_json::to_string_pretty(&file).expect("plain data");
        crate::report::files::atomic_write(&dir.join("learner.json"), text.as_bytes())
            .map_err(|e| ckpt_err("learner.json", e))
    }

    /// Loads a checkpoint of `n` agents; with a different M (evaluation across swarm
    /// sizes) UAV m takes agent `m mod n`'s weights.
    fn load(&mut self, dir: &Path) -> Result<(), TrainError> {
        let lf = dir.join("learner.json");
        let text = std::fs::read_to_string(&lf)
            .map_err(|e| ckpt_err(&format!("cannot read {}", lf.display()), e))?;
        let file: LearnerFile = serde_json::from_str(&text)
            .map_err(|e| ckpt_err(&format!("{} is corrupt", lf.display()), e))?;
        if file.network != self.net.cfg {
            return Err(TrainError::Checkpoint(format!(
                "the checkpoint's network ({:?}) differs from this config's ({:?}); \
                 map size, features, neighbour slots and user slots must match",
                file.network, self.net.cfg
            )));
        }
        if file.num_agents == 0 || file.adam_steps.len() != file.num_agents {
            return Err(TrainError::Checkpoint(format!(
                "{} is corrupt: {} agents, {} Adam step counts",
                lf.display(),
                file.num_agents,
                file.adam_steps.len()
            )));
        }
        self.episodes_done = file.episodes_done;
        let mut loaded = Vec::with_capacity(self.agents.len());
        for m in 0..self.agents.len() {
            let src = m % file.num_agents;
            let (store, moments) = load_agent(dir, src, &self.agents[m].store)?;
            loaded.push((store, moments, file.adam_steps[src]));
        }
        for (a, (store, mom, t)) in self.agents.iter_mut().zip(loaded) {
            a.store = store;
            a.adam
                .set_state(mom[0].arrays().to_vec(), mom[1].arrays().to_vec(), t)
                .map_err(|e| TrainError::Checkpoint(format!("Adam state: {e}")))?;
            a.pre = self.net.precompute(&a.store);
        }
        Ok(())
    }

    fn profile(&self) -> Vec<(&'static str, f64)> {
        let p = self.profile;
        vec![
            ("encode_s", p.encode_s),
            ("message_passing_s", p.message_passing_s),
            ("heads_s", p.heads_s),
            ("update_s", p.update_s),
            ("gossip_s", p.gossip_s),
        ]
    }
}
