//! MAPPO (Yu et al. 2022) on the UAV-MEC env (SPEC §4 baseline): ONE actor
//! shared by every UAV (parameter sharing) on its local observation — the SPEC §3
//! map CNN + feature MLP encoder, no GAT, tanh actor 64-64 → Gaussian mean
//! (state-independent log-std) and masked user logits — and a centralised
//! critic V(s, m) on the global state (`4M + 3N`) plus, by default, a one-hot of
//! the UAV's index (MAPPO's agent-specific input: with `reward.credit = "own"`
//! the UAVs' returns differ, so V(s) alone could not fit them), 64-64 tanh → 1.
//!
//! Update at the end of every episode: GAE per UAV (its own rewards, values of
//! the centralised critic, the last slot terminal), then PPO (SPEC §4: clip 0.2,
//! 4 epochs × 4 minibatches over the pooled samples of all UAVs, Adam 3e-4 /
//! 1e-5, entropy 0.01, value 0.5·½·MSE, grad clip 0.5, per-minibatch advantage
//! normalisation) — the loss of `algo::ppo::ppo_loss_tape` on this network.
//! Beyond SPEC, as for the EPS family (docs/TUNING.md): rewards are stored × 0.1
//! (`reward_scale`) and the step size anneals linearly over the run (`anneal_lr`).

use super::config::MoveDist;
use super::ctde::{self, stream};
use super::gae::gae;
use super::learner::{Learner, TrainError, UpdateStats};
use super::ppo::{annealed_lr, clipped_ppo_objective, permutation, PpoConfig, PpoLossParts};
use crate::env::config::check_usize;
use crate::env::{Action, ConfigError, Env, EnvConfig, StepOutcome};
use crate::nn::actor_critic::{GAIN_HIDDEN, GAIN_POLICY, GAIN_VALUE};
use crate::nn::encoder::{EncoderDims, EncoderNames, EncoderWorkspace, MapEncoder};
use crate::nn::{clip_grad_norm, collect_grads, dist, Activation, Adam};
use crate::nn::{Linear, Mlp, ParamId, ParamStore};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::path::Path;
use std::time::Instant;

/// Every MAPPO hyper-parameter once (SPEC §3 widths, SPEC §4 PPO values, plus the
/// reward scale and annealing the EPS family uses).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappoConfig {
    /// Passes over the episode's samples per update.
    pub epochs: usize,
    /// Minibatches per epoch.
    pub minibatches: usize,
    /// Ratio clip ε.
    pub clip: f64,
    /// Entropy bonus coefficient.
    pub ent_coef: f64,
    /// Entropy bonus on the move Gaussian alone; `None` = `ent_coef` (as
    /// `algo.ppo.ent_coef_move`).
    pub ent_coef_move: Option<f64>,
    /// Value-loss coefficient (on top of the ½ in the value loss).
    pub vf_coef: f64,
    /// Global grad-norm clip (actor and critic together).
    pub max_grad_norm: f64,
    /// Adam step size.
    pub lr: f64,
    /// Linear learning-rate annealing over `train.episodes` (as `ppo.anneal_lr`;
    /// default true, docs/TUNING.md); false = constant `lr` (SPEC).
    pub anneal_lr: bool,
    /// Multiplier on the rewards stored for GAE and the critic (as
    /// `ppo.reward_scale`; default 0.1, docs/TUNING.md); 1 = SPEC.
    pub reward_scale: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Hidden width of the actor and critic MLPs (two tanh layers).
    pub hidden: usize,
    /// Channels of the map CNN's conv1 and conv2 (3×3, stride 2, pad 1).
    pub conv1: usize,
    pub conv2: usize,
    /// Width of the CNN's final linear layer.
    pub cnn_out: usize,
    /// Width of both feature-MLP layers.
    pub mlp: usize,
    /// Append a one-hot of the UAV index to the critic's global state.
    pub critic_agent_id: bool,
    /// How the sampled move becomes the env action (as `algo.eps.move_dist`).
    pub move_dist: MoveDist,
}

impl Default for MappoConfig {
    /// The shared PPO fields from [`PpoConfig::default`] (written there once).
    fn default() -> Self {
        let p = PpoConfig::default();
        MappoConfig {
            epochs: p.epochs,
            minibatches: p.minibatches,
            clip: p.clip,
            ent_coef: p.ent_coef,
            ent_coef_move: p.ent_coef_move,
            vf_coef: p.vf_coef,
            max_grad_norm: p.max_grad_norm,
            lr: p.lr,
            anneal_lr: p.anneal_lr,
            reward_scale: p.reward_scale,
            adam_eps: p.adam_eps,
            norm_adv: p.norm_adv,
            gamma: p.gamma,
            gae_lambda: p.gae_lambda,
            hidden: 64,
            conv1: 8,
            conv2: 16,
            cnn_out: 64,
            mlp: 64,
            critic_agent_id: true,
            move_dist: MoveDist::Clipped,
        }
    }
}

impl MappoConfig {
    /// The PPO fields as a [`PpoConfig`] (`factored_gat` at its default: MAPPO has
    /// no GAT), so their range checks, Adam settings and loss coefficients are
    /// PPO's own.
    pub fn ppo(&self) -> PpoConfig {
        PpoConfig {
            epochs: self.epochs,
            minibatches: self.minibatches,
            clip: self.clip,
            ent_coef: self.ent_coef,
            ent_coef_move: self.ent_coef_move,
            vf_coef: self.vf_coef,
            max_grad_norm: self.max_grad_norm,
            lr: self.lr,
            anneal_lr: self.anneal_lr,
            adam_eps: self.adam_eps,
            norm_adv: self.norm_adv,
            reward_scale: self.reward_scale,
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            ..PpoConfig::default()
        }
    }

    /// Checks every field; the error names the field (full dotted path,
    /// `algo.mappo.<field>`) and its allowed range (the PPO fields' as `algo.ppo`'s).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.ppo().validate_in("algo.mappo")?;
        check_usize("algo.mappo.hidden", self.hidden, 1, 4096)?;
        check_usize("algo.mappo.conv1", self.conv1, 1, 1024)?;
        check_usize("algo.mappo.conv2", self.conv2, 1, 1024)?;
        check_usize("algo.mappo.cnn_out", self.cnn_out, 1, 4096)?;
        check_usize("algo.mappo.mlp", self.mlp, 1, 4096)?;
        Ok(())
    }
}

// ------------------------------------------------------------------ network

/// Input sizes of the MAPPO network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MappoDims {
    /// Map side G (map `[2, G, G]`).
    pub grid: usize,
    /// Feature length (57 at defaults).
    pub n_feat: usize,
    /// Categorical choices `U_max + 1`.
    pub n_cat: usize,
    /// Critic input: `4M + 3N` (+ M with `critic_agent_id`).
    pub critic_in: usize,
}

/// Shared actor (encoder → tanh MLP → μ, logits, log-std) and centralised
/// critic (tanh MLP → v), in one [`ParamStore`] (`actor.*`, `critic.*`).
#[derive(Clone, Debug)]
pub struct MappoNet {
    pub dims: MappoDims,
    /// Map CNN + feature MLP (`actor.conv1`, `actor.conv2`, `actor.cnn_fc`, `actor.feat.*`),
    /// the actor-critic's encoder with MAPPO's names.
    pub enc: MapEncoder,
    pub actor: Mlp,
    pub mu: Linear,
    pub logits: Linear,
    pub log_std: ParamId,
    pub critic: Mlp,
    pub value: Linear,
}

/// Tensor names of MAPPO's encoder layers.
const ENCODER_NAMES: EncoderNames = EncoderNames {
    conv1: "actor.conv1",
    conv2: "actor.conv2",
    cnn_fc: "actor.cnn_fc",
    feat: "actor.feat",
};

impl MappoNet {
    /// Builds the layers into a fresh store, orthogonal init from `seed`
    /// (gains √2 hidden, 0.01 policy outputs, 1 value; biases and log-std 0).
    pub fn new<F: Scalar>(dims: MappoDims, cfg: &MappoConfig, seed: u64) -> (Self, ParamStore<F>) {
        let mut rng = SmallRng::seed_from_u64(seed);
        let r = &mut rng;
        let mut s = ParamStore::new();
        let enc_dims = EncoderDims {
            map_channels: 2,
            grid: dims.grid,
            conv1: cfg.conv1,
            conv2: cfg.conv2,
            cnn_out: cfg.cnn_out,
            n_feat: dims.n_feat,
            mlp: cfg.mlp,
        };
        let enc = MapEncoder::new(&mut s, ENCODER_NAMES, enc_dims, GAIN_HIDDEN, r);
        let actor = Mlp::new(
            &mut s,
            "actor.pi",
            &[cfg.cnn_out + cfg.mlp, cfg.hidden, cfg.hidden],
            Activation::Tanh,
            GAIN_HIDDEN,
            r,
        );
        let mu = Linear::new(&mut s, "actor.mu", cfg.hidden, 2, GAIN_POLICY, r);
        let logits = Linear::new(
            &mut s,
            "actor.logits",
            cfg.hidden,
            dims.n_cat,
            GAIN_POLICY,
            r,
        );
        let log_std = s.add("actor.log_std", Array::zeros(IxDyn(&[2])));
        let critic = Mlp::new(
            &mut s,
            "critic",
            &[dims.critic_in, cfg.hidden, cfg.hidden],
            Activation::Tanh,
            GAIN_HIDDEN,
            r,
        );
        let value = Linear::new(&mut s, "critic.v", cfg.hidden, 1, GAIN_VALUE, r);
        let net = MappoNet {
            dims,
            enc,
            actor,
            mu,
            logits,
            log_std,
            critic,
            value,
        };
        (net, s)
    }

    /// Actor on the tape: `maps [B, 2, G, G]`, `feats [B, n_feat]` → `(mu [B, 2], logits [B, n_cat])`.
    pub fn policy_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        maps: Var,
        feats: Var,
    ) -> (Var, Var) {
        let g = self.enc.forward_tape(tape, vars, maps, feats);
        let h = self.actor.forward_tape(tape, vars, g);
        let mu = self.mu.forward_tape(tape, vars, h);
        let logits = self.logits.forward_tape(tape, vars, h);
        (mu, logits)
    }

    /// Critic on the tape: `x [B, critic_in]` → `v [B]`.
    pub fn value_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], x: Var) -> Var {
        let b = tape.shape(x)[0];
        let h = self.critic.forward_tape(tape, vars, x);
        let v = self.value.forward_tape(tape, vars, h);
        tape.reshape(v, &[b])
    }

    /// Inference scratch.
    pub fn workspace<F: Scalar>(&self) -> MappoWorkspace<F> {
        MappoWorkspace {
            enc: self.enc.workspace(),
            g: vec![F::zero(); self.enc.d_g()],
            actor: self.actor.buffers(),
            critic: self.critic.buffers(),
        }
    }

    /// Actor of one sample: `map [2·G·G]`, `feats [n_feat]` → `mu [2]`, `logits [n_cat]`. No allocation.
    pub fn policy_infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut MappoWorkspace<F>,
        map: &[F],
        feats: &[F],
        mu: &mut [F],
        logits: &mut [F],
    ) {
        self.enc.infer(store, &mut ws.enc, map, feats, &mut ws.g);
        let h = self.actor.infer(store, &ws.g, &mut ws.actor);
        self.mu.infer(store, h, mu);
        self.logits.infer(store, h, logits);
    }

    /// Critic of one sample: `x [critic_in]` → v.
    pub fn value_infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut MappoWorkspace<F>,
        x: &[F],
    ) -> F {
        let h = self.critic.infer(store, x, &mut ws.critic);
        let mut v = [F::zero()];
        self.value.infer(store, h, &mut v);
        v[0]
    }
}

/// Preallocated inference scratch of [`MappoNet`].
#[derive(Clone, Debug)]
pub struct MappoWorkspace<F> {
    enc: EncoderWorkspace<F>,
    g: Vec<F>,
    actor: Vec<Vec<F>>,
    critic: Vec<Vec<F>>,
}

/// One MAPPO minibatch (`B` samples).
#[derive(Clone, Debug)]
pub struct MappoMinibatch<F: Scalar> {
    /// `[B, 2, G, G]`.
    pub maps: Array<F>,
    /// `[B, n_feat]`.
    pub feats: Array<F>,
    /// `[B, n_cat]`.
    pub cat_mask: ArrayD<bool>,
    /// Critic input `[B, critic_in]`.
    pub critic_in: Array<F>,
    /// `[B, 2]`.
    pub a_move: Array<F>,
    /// `[B]`.
    pub a_cat: Vec<usize>,
    /// `[B]` each.
    pub logp_old: Array<F>,
    pub adv: Array<F>,
    pub ret: Array<F>,
}

/// The PPO loss of `algo::ppo::ppo_loss_tape` (same terms, same order) with the
/// MAPPO actor and the centralised critic. Returns the loss and its parts.
pub fn mappo_loss_tape<F: Scalar>(
    tape: &mut Tape<F>,
    net: &MappoNet,
    vars: &[Var],
    mb: MappoMinibatch<F>,
    cfg: &MappoConfig,
) -> (Var, PpoLossParts) {
    let maps = tape.constant(mb.maps);
    let feats = tape.constant(mb.feats);
    let critic_in = tape.constant(mb.critic_in);
    let (mu, logits) = net.policy_tape(tape, vars, maps, feats);
    let value = net.value_tape(tape, vars, critic_in);
    let log_std = vars[net.log_std];
    let a_move = tape.constant(mb.a_move);
    let logp_old = tape.constant(mb.logp_old);
    let adv = tape.constant(mb.adv);
    let ret = tape.constant(mb.ret);
    let coefs = cfg.ppo().coefs();
    let policy = (mu, log_std, logits, value);
    clipped_ppo_objective(
        tape,
        policy,
        &mb.cat_mask,
        a_move,
        &mb.a_cat,
        logp_old,
        adv,
        ret,
        coefs,
    )
}

// ------------------------------------------------------------------ buffer

/// The episode's samples of all UAVs, slot-major, column-wise.
#[derive(Clone, Debug, Default)]
struct Rollout {
    maps: Vec<f32>,
    feats: Vec<f32>,
    cat_mask: Vec<bool>,
    critic_in: Vec<f32>,
    a_move: Vec<f32>,
    a_cat: Vec<usize>,
    logp: Vec<f32>,
    value: Vec<f32>,
    reward: Vec<f32>,
    agent: Vec<usize>,
    adv: Vec<f32>,
    ret: Vec<f32>,
}

impl Rollout {
    fn clear(&mut self) {
        self.maps.clear();
        self.feats.clear();
        self.cat_mask.clear();
        self.critic_in.clear();
        self.a_move.clear();
        self.a_cat.clear();
        self.logp.clear();
        self.value.clear();
        self.reward.clear();
        self.agent.clear();
        self.adv.clear();
        self.ret.clear();
    }
    fn len(&self) -> usize {
        self.a_cat.len()
    }
}

fn take<T: Copy>(src: &[T], w: usize, idx: &[usize]) -> Vec<T> {
    let mut out = Vec::with_capacity(w * idx.len());
    for &i in idx {
        out.extend_from_slice(&src[i * w..(i + 1) * w]);
    }
    out
}

// ------------------------------------------------------------------ learner

/// Checkpoint counters (`mappo_state.json`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MappoState {
    format: String,
    adam_steps: u64,
    updates: u64,
}

/// The MAPPO learner (see the module doc).
pub struct Mappo {
    cfg: MappoConfig,
    net: MappoNet,
    store: ParamStore<f32>,
    adam: Adam<f32>,
    ws: MappoWorkspace<f32>,
    num_agents: usize,
    state_dim: usize,
    map_len: usize,
    rngs: Vec<SmallRng>,
    update_rng: SmallRng,
    buf: Rollout,
    /// Samples of the slot being played: (sample index, agent).
    slot_samples: Vec<(usize, usize)>,
    explore_last: bool,
    updates: u64,
    /// Run length E that `anneal_lr` anneals over (0 = constant lr).
    lr_horizon: usize,
    tape: Tape<f32>,
    mu: Vec<f32>,
    logits: Vec<f32>,
    log_probs: Vec<f32>,
    x_critic: Vec<f32>,
}

impl Mappo {
    /// Builds the shared actor and the centralised critic (init from `seed`).
    pub fn new(env_cfg: &EnvConfig, cfg: &MappoConfig, seed: u64) -> Result<Self, TrainError> {
        cfg.validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        env_cfg
            .validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        let m = env_cfg.num_uavs;
        let state_dim = env_cfg.global_state_dim();
        let dims = MappoDims {
            grid: env_cfg.obs.grid_size,
            n_feat: env_cfg.feature_dim(),
            n_cat: env_cfg.obs.max_users + 1,
            critic_in: state_dim + if cfg.critic_agent_id { m } else { 0 },
        };
        let init = crate::env::physics::derive_seed(seed, stream::INIT);
        let (net, store) = MappoNet::new::<f32>(dims, cfg, init);
        let g = dims.grid;
        Ok(Mappo {
            adam: Adam::new(cfg.ppo().adam(), &store),
            ws: net.workspace(),
            num_agents: m,
            state_dim,
            map_len: 2 * g * g,
            rngs: (0..m)
                .map(|a| ctde::rng_for(seed, stream::ACT, a as u64))
                .collect(),
            update_rng: ctde::rng_for(seed, stream::UPDATE, 0),
            buf: Rollout::default(),
            slot_samples: Vec::with_capacity(m),
            explore_last: false,
            updates: 0,
            lr_horizon: 0,
            tape: Tape::new(),
            mu: vec![0.0; 2],
            logits: vec![0.0; dims.n_cat],
            log_probs: vec![0.0; dims.n_cat],
            x_critic: vec![0.0; dims.critic_in],
            cfg: cfg.clone(),
            net,
            store,
        })
    }

    /// The network layout and its parameters.
    pub fn net(&self) -> (&MappoNet, &ParamStore<f32>) {
        (&self.net, &self.store)
    }

    /// Samples stored this episode.
    pub fn samples(&self) -> usize {
        self.buf.len()
    }

    fn minibatch(&self, idx: &[usize]) -> MappoMinibatch<f32> {
        let d = self.net.dims;
        let b = idx.len();
        let r = &self.buf;
        let arr = |v: Vec<f32>, shape: &[usize]| {
            Array::from_shape_vec(IxDyn(shape), v).expect("gathered shape")
        };
        let mut adv = take(&r.adv, 1, idx);
        if self.cfg.norm_adv {
            let n = b as f64;
            let mean = adv.iter().map(|&x| x as f64).sum::<f64>() / n;
            let var = if b > 1 {
                adv.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            let denom = var.sqrt() + 1e-8;
            for a in &mut adv {
                *a = ((*a as f64 - mean) / denom) as f32;
            }
        }
        MappoMinibatch {
            maps: arr(take(&r.maps, self.map_len, idx), &[b, 2, d.grid, d.grid]),
            feats: arr(take(&r.feats, d.n_feat, idx), &[b, d.n_feat]),
            cat_mask: ArrayD::from_shape_vec(IxDyn(&[b, d.n_cat]), take(&r.cat_mask, d.n_cat, idx))
                .expect("shape"),
            critic_in: arr(take(&r.critic_in, d.critic_in, idx), &[b, d.critic_in]),
            a_move: arr(take(&r.a_move, 2, idx), &[b, 2]),
            a_cat: take(&r.a_cat, 1, idx),
            logp_old: arr(take(&r.logp, 1, idx), &[b]),
            adv: arr(adv, &[b]),
            ret: arr(take(&r.ret, 1, idx), &[b]),
        }
    }

    /// Sets the run length E that `mappo.anneal_lr` anneals over (`algo::train`
    /// passes `train.episodes`).
    pub fn set_lr_horizon(&mut self, episodes: usize) {
        self.lr_horizon = episodes;
    }

    /// Rewards stored this episode (× `reward_scale`), one per sample in play order.
    pub fn stored_rewards(&self) -> &[f32] {
        &self.buf.reward
    }

    /// GAE per UAV over this episode's samples (last sample of each UAV terminal).
    fn advantages(&mut self) {
        let n = self.buf.len();
        self.buf.adv = vec![0.0; n];
        self.buf.ret = vec![0.0; n];
        let (g, l) = (self.cfg.gamma as f32, self.cfg.gae_lambda as f32);
        for a in 0..self.num_agents {
            let idx: Vec<usize> = (0..n).filter(|&i| self.buf.agent[i] == a).collect();
            if idx.is_empty() {
                continue;
            }
            let r: Vec<f32> = idx.iter().map(|&i| self.buf.reward[i]).collect();
            let v: Vec<f32> = idx.iter().map(|&i| self.buf.value[i]).collect();
            let mut d = vec![false; idx.len()];
            *d.last_mut().expect("non-empty") = true;
            let (mut adv, mut ret) = (vec![0.0; idx.len()], vec![0.0; idx.len()]);
            gae(&r, &v, &d, 0.0, g, l, &mut adv, &mut ret);
            for (k, &i) in idx.iter().enumerate() {
                self.buf.adv[i] = adv[k];
                self.buf.ret[i] = ret[k];
            }
        }
    }

    /// The PPO update on this episode's samples.
    fn update(&mut self) -> Result<UpdateStats, TrainError> {
        let t0 = Instant::now();
        let n = self.buf.len();
        let nan = f64::NAN;
        let mut st = UpdateStats {
            policy_loss: nan,
            value_loss: nan,
            entropy: nan,
            approx_kl: nan,
            clip_frac: nan,
            update_s: 0.0,
        };
        if n == 0 {
            return Ok(st);
        }
        self.advantages();
        // One update per episode, so `updates` = episodes done.
        self.adam.cfg.lr = annealed_lr(
            self.cfg.lr,
            self.cfg.anneal_lr,
            self.updates as usize,
            self.lr_horizon,
        );
        let mut perm = Vec::with_capacity(n);
        let mut acc = PpoLossParts::default();
        let mut steps = 0usize;
        let nmb = self.cfg.minibatches.clamp(1, n);
        for _ in 0..self.cfg.epochs {
            permutation(n, &mut self.update_rng, &mut perm);
            for k in 0..nmb {
                let idx = &perm[k * n / nmb..(k + 1) * n / nmb];
                let mb = self.minibatch(idx);
                let mut tape = std::mem::take(&mut self.tape);
                tape.clear();
                let vars = self.store.to_tape(&mut tape);
                let (loss, parts) = mappo_loss_tape(&mut tape, &self.net, &vars, mb, &self.cfg);
                let u = self.updates;
                ctde::check_finite(parts.loss, || {
                    format!("mappo loss at update {u}, minibatch {steps}")
                })?;
                let mut grads = tape.backward(loss);
                let mut g = collect_grads(&mut grads, &vars, &self.store);
                clip_grad_norm(&mut g, self.cfg.max_grad_norm);
                self.adam.step(&mut self.store, &g);
                self.tape = tape;
                acc.add(&parts);
                steps += 1;
            }
        }
        let s = steps as f64;
        acc.div(s);
        st.policy_loss = acc.policy_loss;
        st.value_loss = acc.value_loss;
        st.entropy = acc.entropy;
        st.approx_kl = acc.approx_kl;
        st.clip_frac = acc.clip_frac;
        self.updates += 1;
        st.update_s = t0.elapsed().as_secs_f64();
        Ok(st)
    }
}

impl Learner for Mappo {
    fn name(&self) -> &'static str {
        "mappo"
    }

    fn begin_episode(&mut self, seed: u64) {
        for (a, r) in self.rngs.iter_mut().enumerate() {
            *r = ctde::rng_for(seed, stream::ACT, a as u64);
        }
        self.update_rng = ctde::rng_for(seed, stream::UPDATE, 0);
        self.buf.clear();
        self.slot_samples.clear();
    }

    fn act(&mut self, env: &Env, actions: &mut [Action], explore: bool) {
        let obs = env.observations();
        let d = self.net.dims;
        let (nf, ml, nc) = (d.n_feat, self.map_len, d.n_cat);
        let feats = obs.feats.as_slice().expect("standard layout");
        let maps = obs.maps.as_slice().expect("standard layout");
        let masks = obs.action_mask.as_slice().expect("standard layout");
        let state = obs.global_state.as_slice().expect("contiguous");
        let active = env.active();
        self.explore_last = explore;
        self.slot_samples.clear();
        for (a, act) in actions.iter_mut().enumerate() {
            let (map, feat) = (&maps[a * ml..(a + 1) * ml], &feats[a * nf..(a + 1) * nf]);
            let mask = &masks[a * nc..(a + 1) * nc];
            self.net.policy_infer(
                &self.store,
                &mut self.ws,
                map,
                feat,
                &mut self.mu,
                &mut self.logits,
            );
            dist::masked_log_softmax(&self.logits, mask, &mut self.log_probs);
            if !explore {
                let mut best = 0;
                for (k, &allowed) in mask.iter().enumerate() {
                    if allowed && self.log_probs[k] > self.log_probs[best] {
                        best = k;
                    }
                }
                let sq = self.cfg.move_dist;
                *act = Action {
                    mv: [sq.action(self.mu[0]), sq.action(self.mu[1])],
                    serve: best,
                };
                continue;
            }
            let rng = &mut self.rngs[a];
            let mut mv = [0.0f32; 2];
            let log_std = self.store.slice(self.net.log_std);
            dist::gaussian_sample(&self.mu, log_std, rng, &mut mv);
            let choice = dist::categorical_sample(&self.log_probs, mask, rng);
            let logp = dist::gaussian_log_prob(&mv, &self.mu, log_std) + self.log_probs[choice];
            let sq = self.cfg.move_dist;
            *act = Action {
                mv: [sq.action(mv[0]), sq.action(mv[1])],
                serve: choice,
            };
            if !active[a] {
                continue; // a grounded UAV's action is ignored; it adds no sample
            }
            self.x_critic[..self.state_dim].copy_from_slice(state);
            if self.cfg.critic_agent_id {
                let ids = &mut self.x_critic[self.state_dim..];
                ids.fill(0.0);
                ids[a] = 1.0;
            }
            let v = self
                .net
                .value_infer(&self.store, &mut self.ws, &self.x_critic);
            let b = &mut self.buf;
            self.slot_samples.push((b.len(), a));
            b.maps.extend_from_slice(map);
            b.feats.extend_from_slice(feat);
            b.cat_mask.extend_from_slice(mask);
            b.critic_in.extend_from_slice(&self.x_critic);
            b.a_move.extend_from_slice(&mv);
            b.a_cat.push(choice);
            b.logp.push(logp);
            b.value.push(v);
            b.reward.push(0.0);
            b.agent.push(a);
        }
    }

    fn record(&mut self, env: &Env, _outcome: StepOutcome) {
        if !self.explore_last {
            return;
        }
        let rewards = env.rewards();
        for &(i, a) in &self.slot_samples {
            self.buf.reward[i] = (rewards[a] * self.cfg.reward_scale) as f32;
        }
        self.slot_samples.clear();
    }

    fn end_episode(&mut self) -> Result<UpdateStats, TrainError> {
        let st = self.update();
        self.buf.clear();
        st
    }

    fn save(&self, dir: &Path) -> Result<(), TrainError> {
        let file = ctde::bundle(
            &[("mappo", &self.store)],
            &[("mappo", &self.store, &self.adam)],
        );
        ctde::save_store(&file, dir, "mappo_params")?;
        let st = MappoState {
            format: "uavmec-mappo-1".into(),
            adam_steps: self.adam.state().2,
            updates: self.updates,
        };
        std::fs::write(
            dir.join("mappo_state.json"),
            serde_json::to_string_pretty(&st).expect("serialises"),
        )
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", dir.display())))
    }

    fn load(&mut self, dir: &Path) -> Result<(), TrainError> {
        let ck = |e: String| TrainError::Checkpoint(format!("{}: {e}", dir.display()));
        let text =
            std::fs::read_to_string(dir.join("mappo_state.json")).map_err(|e| ck(e.to_string()))?;
        let st: MappoState = serde_json::from_str(&text).map_err(|e| ck(e.to_string()))?;
        let mut file = ctde::bundle(
            &[("mappo", &self.store)],
            &[("mappo", &self.store, &self.adam)],
        );
        ctde::load_store(&mut file, dir, "mappo_params")?;
        let layout = self.store.clone();
        ctde::unbundle(
            &file,
            &mut [("mappo", &mut self.store)],
            &mut [("mappo", &layout, &mut self.adam, st.adam_steps)],
        )
        .map_err(ck)?;
        self.updates = st.updates;
        Ok(())
    }
}
