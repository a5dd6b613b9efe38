//! MADDPG (Lowe et al. 2017) as openai/maddpg implements it, on the UAV-MEC env
//! (SPEC §4 baseline): one deterministic actor per UAV on its local observation,
//! one centralised critic per UAV on the global state and every UAV's action,
//! a shared replay buffer ([`super::replay`]), target networks with soft update.
//!
//! Action of UAV m (width `A = 2 + (U_max + 1)`): out = μ_m(o_m) `[2 + n_cat]`
//! (64-64 ReLU MLP), move = tanh(out[..2] + σ·ε), ε ~ N(0, I) (σ = `move_noise_std`;
//! ε = 0 when not exploring), user choice = straight-through Gumbel-softmax:
//! forward the one-hot of argmax over allowed k of (logits_k + g_k)/τ_g,
//! g ~ Gumbel(0, 1), backward the gradient of the masked softmax
//! (`y = (y_soft − detach(y_soft)) + y_hard`).
//!
//! Critic m: Q_m(s, a_1..a_M), input `[4M + 3N + M·A]` → 64 → 64 ReLU → 1.
//! Losses (openai/maddpg `q_train`, `p_train`):
//! - critic: mean((Q_m(s, a) − y)²), y = r_m + γ(1 − d)·Q'_m(s', a'), a'_j = μ'_j(o'_j) sampled;
//! - actor: −mean(Q_m(s, a_1..μ_m(o_m)..a_M)) + `actor_reg`·mean(out²), the
//!   others' actions as stored.
//!
//! Hyper-parameter sources: docs/ALGORITHMS.md, "Centralised-critic baselines", its MADDPG table.

use super::ctde::{self, stream};
use super::learner::{Learner, TrainError, UpdateStats};
use super::replay::{ReplayBatch, ReplayBuffer, ReplayLayout, SlotRef};
use crate::env::config::{check_f64, check_usize};
use crate::env::physics::derive_seed;
use crate::env::{Action, ConfigError, Env, EnvConfig, StepOutcome};
use crate::nn::{clip_grad_norm, collect_grads, init::normal, Activation, Adam, AdamConfig};
use crate::nn::{Linear, Mlp, ParamStore};
use crate::tensor::sgemm::{self, sparse_rows_fma, SparseRows};
use crate::tensor::{kernels, Array, Scalar, Tape, Var};
use ndarray::{concatenate, s, Array2, ArrayD, Axis, IxDyn};
use rand::rngs::SmallRng;
use rand::Rng;
use std::path::Path;
use std::time::Instant;

/// Every MADDPG hyper-parameter once, with its default and its source.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaddpgConfig {
    /// Adam step size of actors and critics (openai/maddpg train.py `--lr` is
    /// 1e-2; 1e-3 with `reward_scale` 0.1 won on 3 seeds here, docs/TUNING.md session 6).
    pub lr: f64,
    /// Adam ε (TensorFlow `AdamOptimizer` default 1e-8, used by openai/maddpg).
    pub adam_eps: f64,
    /// Discount γ (Table II: 0.99; openai/maddpg's default is 0.95).
    pub gamma: f64,
    /// Minibatch size (train.py `--batch-size` 1024).
    pub batch_size: usize,
    /// Hidden width of actor and critic MLPs, two ReLU layers (train.py `--num-units` 64).
    pub num_units: usize,
    /// Soft-update rate τ: θ' ← τθ + (1−τ)θ' (maddpg.py `make_update_exp`: polyak = 1 − 1e-2).
    pub tau: f64,
    /// Global grad-norm clip of each optimiser step (maddpg.py `grad_norm_clipping=0.5`).
    pub max_grad_norm: f64,
    /// Env steps (slots) between updates (maddpg.py: update when `t % 100 == 0`).
    pub update_every: usize,
    /// Replay capacity in slots (maddpg.py `ReplayBuffer(1e6)`).
    pub buffer_capacity: usize,
    /// Slots stored before the first update. openai/maddpg waits for
    /// `batch_size · max_episode_len` = 25 600 transitions (25-step episodes);
    /// that would be 36 % of a 900 × 80-slot run, so ours waits for one batch (1024).
    pub learning_starts: usize,
    /// Weight of `mean(out²)` in the actor loss (maddpg.py `p_reg * 1e-3`).
    pub actor_reg: f64,
    /// Gumbel-softmax temperature τ_g (openai/maddpg: 1, `softmax(logits − log(−log u))`).
    pub gumbel_temperature: f64,
    /// σ of the Gaussian noise added to the pre-tanh move when exploring, in the
    /// target actions and in the actor loss (openai/maddpg samples its
    /// DiagGaussian there; its `p_reg` pulls log-std to 0, i.e. σ = 1).
    pub move_noise_std: f64,
    /// Write the replay buffer into checkpoints (resumed run = uninterrupted run).
    pub checkpoint_replay: bool,
    /// Multiplier on the rewards stored in the replay buffer (the critics learn Q
    /// in these units; as `ppo.reward_scale`); 1 = SPEC, 0.1 tuned (with `lr` 1e-3).
    pub reward_scale: f64,
    /// One minibatch per update for all UAVs, its target actions a' computed
    /// once, instead of openai/maddpg's own minibatch per UAV (which costs M
    /// gathers and M² target-actor passes per update). false = openai.
    pub shared_minibatch: bool,
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        MaddpgConfig {
            lr: 1e-3,
            adam_eps: 1e-8,
            gamma: 0.99,
            batch_size: 1024,
            num_units: 64,
            tau: 0.01,
            max_grad_norm: 0.5,
            update_every: 100,
            buffer_capacity: 1_000_000,
            learning_starts: 1024,
            actor_reg: 1e-3,
            gumbel_temperature: 1.0,
            move_noise_std: 1.0,
            checkpoint_replay: true,
            reward_scale: 0.1,
            shared_minibatch: false,
        }
    }
}

impl MaddpgConfig {
    /// Checks every field; the error names the field (full dotted path,
    /// `algo.maddpg.<field>`) and its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_f64("algo.maddpg.lr", self.lr, 0.0, 1.0, true)?;
        check_f64("algo.maddpg.adam_eps", self.adam_eps, 0.0, 1.0, true)?;
        check_f64(
            "algo.maddpg.reward_scale",
            self.reward_scale,
            0.0,
            1e6,
            true,
        )?;
        check_f64("algo.maddpg.gamma", self.gamma, 0.0, 1.0, false)?;
        check_usize("algo.maddpg.batch_size", self.batch_size, 1, 1 << 20)?;
        check_usize("algo.maddpg.num_units", self.num_units, 1, 4096)?;
        check_f64("algo.maddpg.tau", self.tau, 0.0, 1.0, true)?;
        check_f64(
            "algo.maddpg.max_grad_norm",
            self.max_grad_norm,
            0.0,
            1e9,
            true,
        )?;
        check_usize("algo.maddpg.update_every", self.update_every, 1, 1 << 30)?;
        check_usize(
            "algo.maddpg.buffer_capacity",
            self.buffer_capacity,
            2,
            100_000_000,
        )?;
        check_usize(
            "algo.maddpg.learning_starts",
            self.learning_starts,
            1,
            100_000_000,
        )?;
        check_f64("algo.maddpg.actor_reg", self.actor_reg, 0.0, 1e6, false)?;
        check_f64(
            "algo.maddpg.gumbel_temperature",
            self.gumbel_temperature,
            0.0,
            1e6,
            true,
        )?;
        check_f64(
            "algo.maddpg.move_noise_std",
            self.move_noise_std,
            0.0,
            1e3,
            false,
        )?;
        Ok(())
    }

    fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            eps: self.adam_eps,
            ..AdamConfig::default()
        }
    }
}

// ------------------------------------------------------------------ networks

/// Actor μ_m: `obs [B, n_feat + map_len]` → 64 → 64 ReLU → `out [B, n_move + n_cat]`
/// (pre-tanh move, then user logits). Glorot init as TF's `fully_connected`.
#[derive(Clone, Debug)]
pub struct MaddpgActor {
    pub mlp: Mlp,
    pub out: Linear,
    pub n_move: usize,
    pub n_cat: usize,
}

impl MaddpgActor {
    /// Adds `actor.fc1`, `actor.fc2`, `actor.out` to `store`.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        obs_dim: usize,
        hidden: usize,
        n_move: usize,
        n_cat: usize,
        rng: &mut SmallRng,
    ) -> Self {
        let l1 = ctde::glorot_linear(store, "actor.fc1", obs_dim, hidden, rng);
        let l2 = ctde::glorot_linear(store, "actor.fc2", hidden, hidden, rng);
        let out = ctde::glorot_linear(store, "actor.out", hidden, n_move + n_cat, rng);
        MaddpgActor {
            mlp: Mlp {
                layers: vec![l1, l2],
                act: Activation::Relu,
            },
            out,
            n_move,
            n_cat,
        }
    }

    /// `obs [B, O]` → raw outputs `[B, n_move + n_cat]`.
    pub fn forward_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], obs: Var) -> Var {
        let h = self.mlp.forward_tape(tape, vars, obs);
        self.out.forward_tape(tape, vars, h)
    }

    /// Raw outputs `[B, n_move + n_cat]` on UAV `a`'s observations of the replay
    /// slots `slots`, with no tape and no unpacking: the first layer is
    /// [`sparse_rows_fma`] over each row's features and set map bits
    /// ([`ReplayBuffer::push_obs_terms`]), the rest as in [`Self::forward_tape`]. With
    /// AVX2 + FMA ([`sgemm::cpu_has_fma`]) the values are `forward_tape`'s on the
    /// unpacked rows bit for bit (the ReLU makes the zeros' signs equal);
    /// `tests/algo_maddpg_replay.rs` checks it.
    pub fn forward_replay(
        &self,
        store: &ParamStore<f32>,
        replay: &ReplayBuffer,
        slots: &[usize],
        a: usize,
    ) -> Array2<f32> {
        let [l1, l2] = &self.mlp.layers[..] else {
            panic!("forward_replay: the actor has two hidden layers")
        };
        assert_eq!(
            self.mlp.act,
            Activation::Relu,
            "forward_replay: ReLU layers"
        );
        let (w1, b1, h) = (store.slice(l1.w), store.slice(l1.b), l1.d_out);
        let mut h1: Vec<f32> = Vec::with_capacity(slots.len() * h);
        let mut rows = SparseRows::new();
        // 16 rows at a time: their terms stay in cache for the kernel.
        for group in slots.chunks(16) {
            rows.clear();
            for &i in group {
                replay.push_obs_terms(i, a, &mut rows.terms);
                rows.end_row();
                h1.extend_from_slice(b1);
            }
            let n0 = h1.len() - group.len() * h;
            sparse_rows_fma(&rows, l1.d_in, w1, &mut h1[n0..]);
        }
        let mut h1 = Array2::from_shape_vec((slots.len(), h), h1).expect("[B, H]");
        kernels::relu_inplace(h1.view_mut());
        let dense = |l: &Linear, x: &Array2<f32>| {
            let mut y = Array2::zeros((x.nrows(), l.d_out));
            let w = store
                .get(l.w)
                .view()
                .into_dimensionality()
                .expect("[in, out]");
            let b = store.get(l.b).view().into_dimensionality().expect("[out]");
            kernels::linear_into(x.view(), w, Some(b), y.view_mut());
            y
        };
        let mut h2 = dense(l2, &h1);
        kernels::relu_inplace(h2.view_mut());
        dense(&self.out, &h2)
    }

    /// One sample: `obs [O]` → `out [n_move + n_cat]`; `bufs` from `self.mlp.buffers()`.
    pub fn infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        obs: &[F],
        bufs: &mut [Vec<F>],
        out: &mut [F],
    ) {
        let h = self.mlp.infer(store, obs, bufs);
        self.out.infer(store, h, out);
    }
}

/// Critic Q_m: `[B, state_dim + M·A]` → 64 → 64 ReLU → `[B]`.
#[derive(Clone, Debug)]
pub struct MaddpgCritic {
    pub mlp: Mlp,
    pub q: Linear,
}

impl MaddpgCritic {
    /// Adds `critic.fc1`, `critic.fc2`, `critic.q` to `store`.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        in_dim: usize,
        hidden: usize,
        rng: &mut SmallRng,
    ) -> Self {
        let l1 = ctde::glorot_linear(store, "critic.fc1", in_dim, hidden, rng);
        let l2 = ctde::glorot_linear(store, "critic.fc2", hidden, hidden, rng);
        let q = ctde::glorot_linear(store, "critic.q", hidden, 1, rng);
        MaddpgCritic {
            mlp: Mlp {
                layers: vec![l1, l2],
                act: Activation::Relu,
            },
            q,
        }
    }

    /// `x [B, in]` → `Q [B]`.
    pub fn forward_tape<F: Scalar>(&self, tape: &mut Tape<F>, vars: &[Var], x: Var) -> Var {
        let b = tape.shape(x)[0];
        let h = self.mlp.forward_tape(tape, vars, x);
        let q = self.q.forward_tape(tape, vars, h);
        tape.reshape(q, &[b])
    }
}

/// Exploration noise of a batch: `move_eps [B, n_move]` ~ N(0, 1) (scaled by σ
/// where used), `gumbel [B, n_cat]` ~ Gumbel(0, 1).
#[derive(Clone, Debug)]
pub struct ActorNoise<F: Scalar> {
    pub move_eps: Array<F>,
    pub gumbel: Array<F>,
}

/// A Gumbel(0, 1) draw `−ln(−ln u)`, u ∈ (0, 1).
pub fn gumbel(rng: &mut SmallRng) -> f64 {
    let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    -(-u.ln()).ln()
}

impl<F: Scalar> ActorNoise<F> {
    /// Draws `b` rows: all move normals first (row-major), then all Gumbels.
    pub fn draw(b: usize, n_move: usize, n_cat: usize, rng: &mut SmallRng) -> Self {
        let mv: Vec<F> = (0..b * n_move).map(|_| F::from_f64(normal(rng))).collect();
        let g: Vec<F> = (0..b * n_cat).map(|_| F::from_f64(gumbel(rng))).collect();
        ActorNoise {
            move_eps: Array::from_shape_vec(IxDyn(&[b, n_move]), mv).expect("shape"),
            gumbel: Array::from_shape_vec(IxDyn(&[b, n_cat]), g).expect("shape"),
        }
    }
}

/// One row's action from raw actor outputs `out [n_move + n_cat]`:
/// `move = tanh(pre + σ ε)` into `mv [n_move]`; returns the allowed choice
/// maximising `logits + g` (ε, g = 0 when `None`). Panics if nothing is allowed.
pub fn row_action<F: Scalar>(
    out: &[F],
    mask: &[bool],
    eps: Option<&[F]>,
    gumbel: Option<&[F]>,
    sigma: f64,
    mv: &mut [F],
) -> usize {
    let n_move = mv.len();
    let sigma = F::from_f64(sigma);
    for d in 0..n_move {
        let e = eps.map_or(F::zero(), |e| e[d]);
        mv[d] = (out[d] + sigma * e).tanh();
    }
    let mut best = usize::MAX;
    let mut best_v = F::NEG_INF;
    for (k, &allowed) in mask.iter().enumerate() {
        if allowed {
            let v = out[n_move + k] + gumbel.map_or(F::zero(), |g| g[k]);
            if best == usize::MAX || v > best_v {
                best = k;
                best_v = v;
            }
        }
    }
    assert!(best != usize::MAX, "no allowed choice");
    best
}

/// Joint-action block of a batch from raw outputs `out [B, n_move + n_cat]`:
/// `[B, n_move + n_cat]` = move, one-hot choice (the straight-through forward value).
pub fn batch_actions<F: Scalar>(
    out: &Array<F>,
    mask: &ArrayD<bool>,
    noise: Option<&ActorNoise<F>>,
    n_move: usize,
    sigma: f64,
) -> Array2<F> {
    let b = out.shape()[0];
    let w = out.shape()[1];
    let n_cat = w - n_move;
    let out = out.as_slice().expect("standard layout");
    let mask = mask.as_slice().expect("standard layout");
    let mut res = Array2::<F>::zeros((b, w));
    for r in 0..b {
        let row = res.row_mut(r).into_slice().expect("row");
        let (mv, oh) = row.split_at_mut(n_move);
        let eps = noise.map(|n| &n.move_eps.as_slice().expect("std")[r * n_move..(r + 1) * n_move]);
        let g = noise.map(|n| &n.gumbel.as_slice().expect("std")[r * n_cat..(r + 1) * n_cat]);
        let c = row_action(
            &out[r * w..(r + 1) * w],
            &mask[r * n_cat..(r + 1) * n_cat],
            eps,
            g,
            sigma,
            mv,
        );
        oh[c] = F::one();
    }
    res
}

/// Straight-through Gumbel-softmax on the tape: `logits [B, n_cat]`, `gumbel
/// [B, n_cat]` (or none), `mask [B, n_cat]` → `[B, n_cat]` whose value is the
/// one-hot of argmax over allowed k of `(logits + g)/τ` and whose gradient is
/// that of `softmax((logits + g)/τ)` masked: `(y_soft − detach(y_soft)) + y_hard`.
pub fn straight_through_gumbel_tape<F: Scalar>(
    tape: &mut Tape<F>,
    logits: Var,
    gumbel: Option<&Array<F>>,
    mask: &ArrayD<bool>,
    temperature: f64,
) -> Var {
    let z = match gumbel {
        Some(g) => {
            let g = tape.constant(g.clone());
            tape.add(logits, g)
        }
        None => logits,
    };
    let z = tape.mul_scalar(z, F::from_f64(1.0 / temperature));
    let soft = tape.softmax(z, 1, Some(mask));
    let zv = tape.value(z);
    let (b, n) = (zv.shape()[0], zv.shape()[1]);
    let mut hard = Array::<F>::zeros(IxDyn(&[b, n]));
    for r in 0..b {
        let mut best = usize::MAX;
        for k in 0..n {
            if mask[[r, k]] && (best == usize::MAX || zv[[r, k]] > zv[[r, best]]) {
                best = k;
            }
        }
        assert!(best != usize::MAX, "no allowed choice in row {r}");
        hard[[r, best]] = F::one();
    }
    let hard = tape.constant(hard);
    let det = tape.detach(soft);
    let zero_val = tape.sub(soft, det);
    tape.add(zero_val, hard)
}

/// The actor's action on the tape: `out [B, n_move + n_cat]` → `[B, A]` =
/// tanh(pre + σ ε) ‖ straight-through Gumbel-softmax of the logits.
pub fn actor_action_tape<F: Scalar>(
    tape: &mut Tape<F>,
    out: Var,
    mask: &ArrayD<bool>,
    noise: Option<&ActorNoise<F>>,
    n_move: usize,
    sigma: f64,
    temperature: f64,
) -> Var {
    let w = tape.shape(out)[1];
    let pre = tape.slice_axis(out, 1, 0, n_move);
    let logits = tape.slice_axis(out, 1, n_move, w);
    let pre = match noise {
        Some(n) => {
            let e = tape.constant(n.move_eps.mapv(|x| x * F::from_f64(sigma)));
            tape.add(pre, e)
        }
        None => pre,
    };
    let mv = tape.tanh(pre);
    let oh =
        straight_through_gumbel_tape(tape, logits, noise.map(|n| &n.gumbel), mask, temperature);
    tape.concat(&[mv, oh], 1)
}

/// TD target `y = r + γ(1 − d)·q_next` `[B]` (openai/maddpg `target_q`).
pub fn td_target<F: Scalar>(rewards: &[F], done: &[bool], q_next: &[F], gamma: f64) -> Array<F> {
    let y: Vec<F> = rewards
        .iter()
        .zip(done)
        .zip(q_next)
        .map(|((&r, &d), &q)| if d { r } else { r + F::from_f64(gamma) * q })
        .collect();
    Array::from_shape_vec(IxDyn(&[y.len()]), y).expect("shape")
}

/// Critic loss `mean((Q(x) − y)²)`: `x [B, state_dim + M·A]` and `y [B]` are constants.
pub fn critic_loss_tape<F: Scalar>(
    tape: &mut Tape<F>,
    critic: &MaddpgCritic,
    vars: &[Var],
    x: Array<F>,
    y: Array<F>,
) -> Var {
    let x = tape.constant(x);
    let y = tape.constant(y);
    let q = critic.forward_tape(tape, vars, x);
    let d = tape.sub(q, y);
    let d2 = tape.square(d);
    tape.mean_all(d2)
}

/// Inputs of agent m's actor loss (all `[B, ·]`).
#[derive(Clone, Debug)]
pub struct ActorLossInputs<F: Scalar> {
    /// Own observation `[B, O]`.
    pub obs: Array<F>,
    /// Own action mask `[B, n_cat]`.
    pub mask: ArrayD<bool>,
    /// Global state `[B, D]`.
    pub state: Array<F>,
    /// Stored joint action `[B, M·A]` (agent m's block is replaced by μ_m(o_m)).
    pub actions: Array<F>,
    /// Agent index m.
    pub agent: usize,
    /// Noise of μ_m's sample (none = noise-free).
    pub noise: Option<ActorNoise<F>>,
}

/// Actor loss of agent m: `−mean(Q_m(s, a_1..μ_m(o_m)..a_M)) + reg·mean(out²)`.
/// `actor_vars` are agent m's actor leaves; `critic_vars` should be constants
/// ([`ctde::params_as_constants`]) so only the actor gets gradients.
/// Returns `(loss, −mean(Q))`.
#[allow(clippy::too_many_arguments)]
pub fn actor_loss_tape<F: Scalar>(
    tape: &mut Tape<F>,
    actor: &MaddpgActor,
    actor_vars: &[Var],
    critic: &MaddpgCritic,
    critic_vars: &[Var],
    inp: ActorLossInputs<F>,
    cfg: &MaddpgConfig,
) -> (Var, Var) {
    let ActorLossInputs {
        obs,
        mask,
        state,
        actions,
        agent,
        noise,
    } = inp;
    let a_dim = actor.n_move + actor.n_cat;
    let obs = tape.constant(obs);
    let out = actor.forward_tape(tape, actor_vars, obs);
    let a = actor_action_tape(
        tape,
        out,
        &mask,
        noise.as_ref(),
        actor.n_move,
        cfg.move_noise_std,
        cfg.gumbel_temperature,
    );
    let total = actions.shape()[1];
    let mut parts = vec![tape.constant(state)];
    let acts = actions
        .into_dimensionality::<ndarray::Ix2>()
        .expect("[B, M·A]");
    if agent > 0 {
        let before = acts.slice(s![.., ..agent * a_dim]).to_owned().into_dyn();
        parts.push(tape.constant(before));
    }
    parts.push(a);
    if (agent + 1) * a_dim < total {
        let after = acts
            .slice(s![.., (agent + 1) * a_dim..])
            .to_owned()
            .into_dyn();
        parts.push(tape.constant(after));
    }
    let x = tape.concat(&parts, 1);
    let q = critic.forward_tape(tape, critic_vars, x);
    let mq = tape.mean_all(q);
    let pg = tape.neg(mq);
    let sq = tape.square(out);
    let reg = tape.mean_all(sq);
    let reg = tape.mul_scalar(reg, F::from_f64(cfg.actor_reg));
    (tape.add(pg, reg), pg)
}

// ------------------------------------------------------------------ learner

/// One UAV's trained networks and optimisers.
#[derive(Clone, Debug)]
struct Online {
    actor: ParamStore<f32>,
    critic: ParamStore<f32>,
    actor_adam: Adam<f32>,
    critic_adam: Adam<f32>,
}

/// One UAV's target networks.
#[derive(Clone, Debug)]
struct Target {
    actor: ParamStore<f32>,
    critic: ParamStore<f32>,
}

/// What one agent's update measured.
#[derive(Clone, Copy, Debug, Default)]
struct AgentLoss {
    critic: f64,
    actor: f64,
}

/// Checkpoint counters (`maddpg_state.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MaddpgState {
    format: String,
    steps: u64,
    updates: u64,
    adam_steps: Vec<[u64; 2]>,
    layout: ReplayLayout,
    replay_saved: bool,
}

/// The MADDPG learner (see the module doc).
pub struct Maddpg {
    cfg: MaddpgConfig,
    layout: ReplayLayout,
    actor: MaddpgActor,
    critic: MaddpgCritic,
    online: Vec<Online>,
    targets: Vec<Target>,
    replay: ReplayBuffer,
    seed: u64,
    threads: usize,
    /// Env steps (slots) recorded for training.
    steps: u64,
    /// Updates done.
    updates: u64,
    rngs: Vec<SmallRng>,
    // act scratch
    obs_buf: Vec<f32>,
    out_buf: Vec<f32>,
    g_buf: Vec<f32>,
    mlp_bufs: Vec<Vec<f32>>,
    // the slot being played (stored at `record`)
    explore_last: bool,
    pending: bool,
    p_state: Vec<f32>,
    p_feats: Vec<f32>,
    p_maps: Vec<f32>,
    p_masks: Vec<bool>,
    p_moves: Vec<f32>,
    p_choices: Vec<usize>,
    p_rewards: Vec<f32>,
    // episode accumulators
    ep_updates: usize,
    ep_critic: f64,
    ep_actor: f64,
    ep_update_s: f64,
    error: Option<TrainError>,
}

impl Maddpg {
    /// Builds actors, critics (init from `seed`, agent m from stream (INIT, m)),
    /// target copies and an empty replay buffer for an env of `env_cfg`.
    pub fn new(env_cfg: &EnvConfig, cfg: &MaddpgConfig, seed: u64) -> Result<Self, TrainError> {
        cfg.validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        env_cfg
            .validate()
            .map_err(|e| TrainError::Config(e.to_string()))?;
        let m = env_cfg.num_uavs;
        let g = env_cfg.obs.grid_size;
        let layout = ReplayLayout {
            num_agents: m,
            n_feat: env_cfg.feature_dim(),
            map_len: 2 * g * g,
            n_cat: env_cfg.obs.max_users + 1,
            n_move: 2,
            state_dim: env_cfg.global_state_dim(),
        };
        let critic_in = layout.state_dim + m * layout.action_dim();
        let mut online = Vec::with_capacity(m);
        let mut targets = Vec::with_capacity(m);
        let mut nets = None;
        for a in 0..m {
            let mut rng = ctde::rng_for(seed, stream::INIT, a as u64);
            let mut actor = ParamStore::<f32>::new();
            let an = MaddpgActor::new(
                &mut actor,
                layout.obs_dim(),
                cfg.num_units,
                layout.n_move,
                layout.n_cat,
                &mut rng,
            );
            let mut critic = ParamStore::<f32>::new();
            let cn = MaddpgCritic::new(&mut critic, critic_in, cfg.num_units, &mut rng);
            nets.get_or_insert((an, cn));
            targets.push(Target {
                actor: actor.clone(),
                critic: critic.clone(),
            });
            online.push(Online {
                actor_adam: Adam::new(cfg.adam(), &actor),
                critic_adam: Adam::new(cfg.adam(), &critic),
                actor,
                critic,
            });
        }
        let (actor, critic) = nets.expect("at least one UAV");
        let mlp_bufs = actor.mlp.buffers();
        Ok(Maddpg {
            replay: ReplayBuffer::new(layout.clone(), cfg.buffer_capacity),
            obs_buf: vec![0.0; layout.obs_dim()],
            out_buf: vec![0.0; layout.action_dim()],
            g_buf: vec![0.0; layout.n_cat],
            mlp_bufs,
            explore_last: false,
            pending: false,
            p_state: vec![0.0; layout.state_dim],
            p_feats: vec![0.0; m * layout.n_feat],
            p_maps: vec![0.0; m * layout.map_len],
            p_masks: vec![false; m * layout.n_cat],
            p_moves: vec![0.0; m * layout.n_move],
            p_choices: vec![0; m],
            p_rewards: vec![0.0; m],
            rngs: (0..m)
                .map(|a| ctde::rng_for(seed, stream::ACT, a as u64))
                .collect(),
            cfg: cfg.clone(),
            layout,
            actor,
            critic,
            online,
            targets,
            seed,
            threads: 1,
            steps: 0,
            updates: 0,
            ep_updates: 0,
            ep_critic: 0.0,
            ep_actor: 0.0,
            ep_update_s: 0.0,
            error: None,
        })
    }

    /// Threads for the per-agent updates (results do not depend on it).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// The config.
    pub fn config(&self) -> &MaddpgConfig {
        &self.cfg
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Env steps recorded and updates done so far.
    pub fn counters(&self) -> (u64, u64) {
        (self.steps, self.updates)
    }

    /// Agent m's online actor and critic parameters.
    pub fn params(&self, m: usize) -> (&ParamStore<f32>, &ParamStore<f32>) {
        (&self.online[m].actor, &self.online[m].critic)
    }

    /// Agent m's target actor and critic parameters.
    pub fn target_params(&self, m: usize) -> (&ParamStore<f32>, &ParamStore<f32>) {
        (&self.targets[m].actor, &self.targets[m].critic)
    }

    /// One update of every agent from the replay buffer (update index
    /// `self.updates`), then the soft update of every target. Agents use the
    /// targets as they were before this update, so their order does not matter.
    pub fn update(&mut self) -> Result<(f64, f64), TrainError> {
        let k = self.updates;
        let seed = self.seed;
        let m = self.layout.num_agents;
        let threads = self.threads.min(m).max(1);
        let (cfg, actor, critic, replay, targets) = (
            &self.cfg,
            &self.actor,
            &self.critic,
            &self.replay,
            &self.targets,
        );
        let mut results: Vec<Result<AgentLoss, TrainError>> = Vec::with_capacity(m);
        if cfg.shared_minibatch {
            // UAV 0's update stream draws the minibatch and the target noise,
            // then its own actor noise, so with M = 1 this equals the
            // per-UAV update bit for bit (tests/algo_maddpg.rs).
            let mut rng0 = ctde::rng_for(derive_seed(seed, k), stream::UPDATE, 0);
            // No sampleable slot: no step, as in the per-UAV path (targets still move).
            match replay.sample_index(cfg.batch_size, &mut rng0) {
                None => results.extend((0..m).map(|_| Ok(AgentLoss::default()))),
                Some(index) => {
                    let all: Vec<usize> = (0..m).collect();
                    let mut tape = Tape::new();
                    let batch = replay.gather_with(&index, &all, &next_obs_to_unpack(m));
                    let l = replay.layout();
                    let (parts, next_x) =
                        split_batch(batch, replay, cfg, actor, targets, &mut rng0, &mut tape);
                    let mut rngs = vec![rng0];
                    rngs.extend(
                        (1..m)
                            .map(|a| ctde::rng_for(derive_seed(seed, k), stream::UPDATE, a as u64)),
                    );
                    let work: Vec<(AgentBatch, SmallRng)> = parts.into_iter().zip(rngs).collect();
                    let step = |a: usize,
                                on: &mut Online,
                                (part, mut rng): (AgentBatch, SmallRng),
                                tape: &mut Tape<f32>| {
                        agent_step(
                            a,
                            cfg,
                            actor,
                            critic,
                            l,
                            &targets[a],
                            on,
                            part,
                            &next_x,
                            &mut rng,
                            k,
                            tape,
                        )
                    };
                    results = per_agent(&mut self.online, work, threads, &step);
                }
            }
        } else {
            let step = |a: usize, on: &mut Online, (): (), tape: &mut Tape<f32>| {
                update_agent(a, cfg, actor, critic, replay, targets, on, seed, k, tape)
            };
            results = per_agent(&mut self.online, vec![(); m], threads, &step);
        }
        let mut sum = AgentLoss::default();
        for r in results {
            let l = r?;
            sum.critic += l.critic;
            sum.actor += l.actor;
        }
        for (t, on) in self.targets.iter_mut().zip(&self.online) {
            ctde::soft_update(&mut t.actor, &on.actor, self.cfg.tau);
            ctde::soft_update(&mut t.critic, &on.critic, self.cfg.tau);
        }
        self.updates += 1;
        Ok((sum.critic / m as f64, sum.actor / m as f64))
    }

    fn state_file(&self) -> MaddpgState {
        MaddpgState {
            format: "uavmec-maddpg-1".into(),
            steps: self.steps,
            updates: self.updates,
            adam_steps: self
                .online
                .iter()
                .map(|o| [o.actor_adam.state().2, o.critic_adam.state().2])
                .collect(),
            layout: self.layout.clone(),
            replay_saved: self.cfg.checkpoint_replay,
        }
    }

    fn agent_bundle(&self, a: usize) -> ParamStore<f32> {
        let (o, t) = (&self.online[a], &self.targets[a]);
        ctde::bundle(
            &[
                ("online", &o.actor),
                ("online", &o.critic),
                ("target", &t.actor),
                ("target", &t.critic),
            ],
            &[
                ("online", &o.actor, &o.actor_adam),
                ("online", &o.critic, &o.critic_adam),
            ],
        )
    }
}

/// `step(a, online_a, work_a, tape)` for every UAV a, on `threads` threads
/// (contiguous chunks of UAVs, one tape per thread); results in UAV order.
fn per_agent<W: Send, F>(
    online: &mut [Online],
    work: Vec<W>,
    threads: usize,
    step: &F,
) -> Vec<Result<AgentLoss, TrainError>>
where
    F: Fn(usize, &mut Online, W, &mut Tape<f32>) -> Result<AgentLoss, TrainError> + Sync,
{
    let chunk = online.len().div_ceil(threads.max(1)).max(1);
    let mut work = work.into_iter();
    if threads <= 1 {
        let mut tape = Tape::new();
        return online
            .iter_mut()
            .zip(work)
            .enumerate()
            .map(|(a, (on, w))| step(a, on, w, &mut tape))
            .collect();
    }
    std::thread::scope(|sc| {
        let handles: Vec<_> = online
            .chunks_mut(chunk)
            .enumerate()
            .map(|(ci, ons)| {
                let mine: Vec<W> = work.by_ref().take(ons.len()).collect();
                sc.spawn(move || {
                    let mut tape = Tape::new();
                    ons.iter_mut()
                        .zip(mine)
                        .enumerate()
                        .map(|(j, (on, w))| step(ci * chunk + j, on, w, &mut tape))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("update thread panicked"))
            .collect()
    })
}

/// One UAV's share of a minibatch: what its critic and actor steps read.
struct AgentBatch {
    /// `[B, D]`.
    state: Array2<f32>,
    /// Own observation `[B, O]` and choice mask `[B, n_cat]`.
    obs: Array2<f32>,
    mask: ArrayD<bool>,
    /// Joint stored action `[B, M·A]`.
    actions: Array2<f32>,
    /// Own reward `[B]`.
    reward: Vec<f32>,
    done: Vec<bool>,
}

/// The UAVs whose next observations a gather unpacks: none where
/// [`MaddpgActor::forward_replay`] reads them from the packed buffer with the
/// same values (AVX2 + FMA), else all (the target actors then run on the tape).
fn next_obs_to_unpack(m: usize) -> Vec<usize> {
    if sgemm::cpu_has_fma() {
        Vec::new()
    } else {
        (0..m).collect()
    }
}

/// The critic input at s': `[B, D + M·A]` = (s', a'_1..a'_M) with
/// a'_j = μ'_j(o'_j) sampled from every UAV's target actor, for the slots
/// `index`; o'_j is `next_obs[j]` where it was unpacked, else read from `replay`.
#[allow(clippy::too_many_arguments)]
fn target_next_input(
    cfg: &MaddpgConfig,
    actor: &MaddpgActor,
    replay: &ReplayBuffer,
    index: &[usize],
    targets: &[Target],
    next_state: Array2<f32>,
    next_obs: Vec<Array2<f32>>,
    next_mask: &[ArrayD<bool>],
    rng: &mut SmallRng,
    tape: &mut Tape<f32>,
) -> Array2<f32> {
    let l = replay.layout();
    let b = next_state.nrows();
    let next_slots: Vec<usize> = index.iter().map(|&i| replay.next_of(i)).collect();
    let mut blocks = Vec::with_capacity(l.num_agents + 1);
    blocks.push(next_state);
    for (j, (nobs, nmask)) in next_obs.into_iter().zip(next_mask).enumerate() {
        let out = if nobs.nrows() == b {
            tape.clear();
            let vars = ctde::params_as_constants(&targets[j].actor, tape);
            let x = tape.constant(nobs.into_dyn());
            let out = actor.forward_tape(tape, &vars, x);
            tape.value(out).clone()
        } else {
            actor
                .forward_replay(&targets[j].actor, replay, &next_slots, j)
                .into_dyn()
        };
        let noise = ActorNoise::<f32>::draw(b, l.n_move, l.n_cat, rng);
        blocks.push(batch_actions(
            &out,
            nmask,
            Some(&noise),
            l.n_move,
            cfg.move_noise_std,
        ));
    }
    let views: Vec<_> = blocks.iter().map(|a| a.view()).collect();
    concatenate(Axis(1), &views).expect("same rows")
}

/// A minibatch gathered for every UAV, split into one [`AgentBatch`] per UAV,
/// with the shared critic input at s' ([`target_next_input`]).
fn split_batch(
    batch: ReplayBatch,
    replay: &ReplayBuffer,
    cfg: &MaddpgConfig,
    actor: &MaddpgActor,
    targets: &[Target],
    rng: &mut SmallRng,
    tape: &mut Tape<f32>,
) -> (Vec<AgentBatch>, Array2<f32>) {
    let next_x = target_next_input(
        cfg,
        actor,
        replay,
        &batch.index,
        targets,
        batch.next_state,
        batch.next_obs,
        &batch.next_mask,
        rng,
        tape,
    );
    let parts = batch
        .obs
        .into_iter()
        .zip(batch.mask)
        .enumerate()
        .map(|(m, (obs, mask))| AgentBatch {
            state: batch.state.clone(),
            obs,
            mask,
            actions: batch.actions.clone(),
            reward: batch.rewards.column(m).to_vec(),
            done: batch.done.clone(),
        })
        .collect();
    (parts, next_x)
}

/// Agent m's update on its own minibatch (openai/maddpg `update`): sample,
/// gather, target actions of every UAV, then [`agent_step`].
#[allow(clippy::too_many_arguments)]
fn update_agent(
    m: usize,
    cfg: &MaddpgConfig,
    actor: &MaddpgActor,
    critic: &MaddpgCritic,
    replay: &ReplayBuffer,
    targets: &[Target],
    on: &mut Online,
    seed: u64,
    k: u64,
    tape: &mut Tape<f32>,
) -> Result<AgentLoss, TrainError> {
    let mut rng = ctde::rng_for(derive_seed(seed, k), stream::UPDATE, m as u64);
    let Some(index) = replay.sample_index(cfg.batch_size, &mut rng) else {
        return Ok(AgentLoss::default());
    };
    let ReplayBatch {
        state,
        next_state,
        mut obs,
        next_obs,
        mut mask,
        next_mask,
        actions,
        rewards,
        done,
        ..
    } = replay.gather_with(
        &index,
        &[m],
        &next_obs_to_unpack(replay.layout().num_agents),
    );
    let next_x = target_next_input(
        cfg, actor, replay, &index, targets, next_state, next_obs, &next_mask, &mut rng, tape,
    );
    let part = AgentBatch {
        state,
        obs: std::mem::replace(&mut obs[m], Array2::zeros((0, 0))),
        mask: std::mem::replace(&mut mask[m], ArrayD::from_elem(IxDyn(&[0]), false)),
        actions,
        reward: rewards.column(m).to_vec(),
        done,
    };
    agent_step(
        m,
        cfg,
        actor,
        critic,
        replay.layout(),
        &targets[m],
        on,
        part,
        &next_x,
        &mut rng,
        k,
        tape,
    )
}

/// Agent m's critic step toward y = r_m + γ(1 − d)·Q'_m(s', a') (`next_x` =
/// (s', a')), then its actor step through the updated critic.
#[allow(clippy::too_many_arguments)]
fn agent_step(
    m: usize,
    cfg: &MaddpgConfig,
    actor: &MaddpgActor,
    critic: &MaddpgCritic,
    l: &ReplayLayout,
    target: &Target,
    on: &mut Online,
    part: AgentBatch,
    next_x: &Array2<f32>,
    rng: &mut SmallRng,
    k: u64,
    tape: &mut Tape<f32>,
) -> Result<AgentLoss, TrainError> {
    let AgentBatch {
        state,
        obs,
        mask,
        actions,
        reward,
        done,
    } = part;
    let b = state.nrows();
    tape.clear();
    let vars = ctde::params_as_constants(&target.critic, tape);
    let x = tape.constant(next_x.clone().into_dyn());
    let q_next = critic.forward_tape(tape, &vars, x);
    let q_next: Vec<f32> = tape.value(q_next).iter().copied().collect();
    let y = td_target(&reward, &done, &q_next, cfg.gamma);
    // critic step
    let x = concatenate(Axis(1), &[state.view(), actions.view()]).expect("same rows");
    tape.clear();
    let vars = on.critic.to_tape(tape);
    let loss = critic_loss_tape(tape, critic, &vars, x.into_dyn(), y);
    let c_loss = ctde::check_finite(tape.scalar(loss) as f64, || {
        format!("maddpg critic loss of UAV {m} at update {k}")
    })?;
    let mut grads = tape.backward(loss);
    let mut g = collect_grads(&mut grads, &vars, &on.critic);
    clip_grad_norm(&mut g, cfg.max_grad_norm);
    on.critic_adam.step(&mut on.critic, &g);
    // actor step through the updated critic
    let noise = ActorNoise::<f32>::draw(b, l.n_move, l.n_cat, rng);
    tape.clear();
    let avars = on.actor.to_tape(tape);
    let cvars = ctde::params_as_constants(&on.critic, tape);
    let inp = ActorLossInputs {
        obs: obs.into_dyn(),
        mask,
        state: state.into_dyn(),
        actions: actions.into_dyn(),
        agent: m,
        noise: Some(noise),
    };
    let (loss, _) = actor_loss_tape(tape, actor, &avars, critic, &cvars, inp, cfg);
    let a_loss = ctde::check_finite(tape.scalar(loss) as f64, || {
        format!("maddpg actor loss of UAV {m} at update {k}")
    })?;
    let mut grads = tape.backward(loss);
    let mut g = collect_grads(&mut grads, &avars, &on.actor);
    clip_grad_norm(&mut g, cfg.max_grad_norm);
    on.actor_adam.step(&mut on.actor, &g);
    Ok(AgentLoss {
        critic: c_loss,
        actor: a_loss,
    })
}

impl Learner for Maddpg {
    fn name(&self) -> &'static str {
        "maddpg"
    }

    fn begin_episode(&mut self, seed: u64) {
        for (a, r) in self.rngs.iter_mut().enumerate() {
            *r = ctde::rng_for(seed, stream::ACT, a as u64);
        }
        self.replay.end_episode();
        self.pending = false;
        self.ep_updates = 0;
        self.ep_critic = 0.0;
        self.ep_actor = 0.0;
        self.ep_update_s = 0.0;
    }

    fn act(&mut self, env: &Env, actions: &mut [Action], explore: bool) {
        let obs = env.observations();
        let l = &self.layout;
        let (nf, ml, nc, nm) = (l.n_feat, l.map_len, l.n_cat, l.n_move);
        let feats = obs.feats.as_slice().expect("standard layout");
        let maps = obs.maps.as_slice().expect("standard layout");
        let masks = obs.action_mask.as_slice().expect("standard layout");
        let sigma = self.cfg.move_noise_std;
        for (a, act) in actions.iter_mut().enumerate() {
            self.obs_buf[..nf].copy_from_slice(&feats[a * nf..(a + 1) * nf]);
            self.obs_buf[nf..].copy_from_slice(&maps[a * ml..(a + 1) * ml]);
            self.actor.infer(
                &self.online[a].actor,
                &self.obs_buf,
                &mut self.mlp_bufs,
                &mut self.out_buf,
            );
            let mask = &masks[a * nc..(a + 1) * nc];
            let mut mv = [0.0f32; 2];
            let choice = if explore {
                let rng = &mut self.rngs[a];
                let eps = [normal(rng) as f32, normal(rng) as f32];
                for x in self.g_buf.iter_mut() {
                    *x = gumbel(rng) as f32;
                }
                row_action(
                    &self.out_buf,
                    mask,
                    Some(&eps),
                    Some(&self.g_buf),
                    sigma,
                    &mut mv,
                )
            } else {
                row_action(&self.out_buf, mask, None, None, sigma, &mut mv)
            };
            *act = Action { mv, serve: choice };
            self.p_moves[a * nm..(a + 1) * nm].copy_from_slice(&mv);
            self.p_choices[a] = choice;
        }
        self.explore_last = explore;
        if explore {
            self.p_state
                .copy_from_slice(obs.global_state.as_slice().expect("contiguous"));
            self.p_feats.copy_from_slice(feats);
            self.p_maps.copy_from_slice(maps);
            self.p_masks.copy_from_slice(masks);
            self.pending = true;
        }
    }

    fn record(&mut self, env: &Env, outcome: StepOutcome) {
        if !self.explore_last || !self.pending {
            return;
        }
        self.pending = false;
        for (d, &r) in self.p_rewards.iter_mut().zip(env.rewards()) {
            *d = (r * self.cfg.reward_scale) as f32;
        }
        self.replay.push(&SlotRef {
            state: &self.p_state,
            feats: &self.p_feats,
            maps: &self.p_maps,
            masks: &self.p_masks,
            moves: &self.p_moves,
            choices: &self.p_choices,
            rewards: &self.p_rewards,
            done: outcome.done(),
        });
        self.steps += 1;
        if self.error.is_none()
            && self.steps.is_multiple_of(self.cfg.update_every as u64)
            && self.replay.len() >= self.cfg.learning_starts
        {
            let t0 = Instant::now();
            match self.update() {
                Ok((c, a)) => {
                    self.ep_critic += c;
                    self.ep_actor += a;
                    self.ep_updates += 1;
                }
                Err(e) => self.error = Some(e),
            }
            self.ep_update_s += t0.elapsed().as_secs_f64();
        }
    }

    fn end_episode(&mut self) -> Result<UpdateStats, TrainError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let n = self.ep_updates as f64;
        let mean = |s: f64| if n > 0.0 { s / n } else { f64::NAN };
        Ok(UpdateStats {
            policy_loss: mean(self.ep_actor),
            value_loss: mean(self.ep_critic),
            entropy: f64::NAN,
            approx_kl: f64::NAN,
            clip_frac: f64::NAN,
            update_s: self.ep_update_s,
        })
    }

    fn save(&self, dir: &Path) -> Result<(), TrainError> {
        let ck = |e: std::io::Error| TrainError::Checkpoint(format!("{}: {e}", dir.display()));
        std::fs::create_dir_all(dir).map_err(ck)?;
        for a in 0..self.layout.num_agents {
            ctde::save_store(&self.agent_bundle(a), dir, &format!("maddpg_agent_{a}"))?;
        }
        let st = serde_json::to_string_pretty(&self.state_file()).expect("serialises");
        std::fs::write(dir.join("maddpg_state.json"), st).map_err(ck)?;
        if self.cfg.checkpoint_replay {
            let f = std::fs::File::create(dir.join("maddpg_replay.bin")).map_err(ck)?;
            let mut w = std::io::BufWriter::new(f);
            self.replay.write_to(&mut w).map_err(ck)?;
            std::io::Write::flush(&mut w).map_err(ck)?;
        }
        Ok(())
    }

    fn load(&mut self, dir: &Path) -> Result<(), TrainError> {
        let ck = |e: String| TrainError::Checkpoint(format!("{}: {e}", dir.display()));
        let text = std::fs::read_to_string(dir.join("maddpg_state.json"))
            .map_err(|e| ck(e.to_string()))?;
        let st: MaddpgState = serde_json::from_str(&text).map_err(|e| ck(e.to_string()))?;
        if st.layout != self.layout || st.adam_steps.len() != self.layout.num_agents {
            return Err(ck("checkpoint is for another env layout".into()));
        }
        for a in 0..self.layout.num_agents {
            let mut file = self.agent_bundle(a);
            ctde::load_store(&mut file, dir, &format!("maddpg_agent_{a}"))?;
            let (o, t) = (&mut self.online[a], &mut self.targets[a]);
            let layout_a = o.actor.clone();
            let layout_c = o.critic.clone();
            ctde::unbundle(
                &file,
                &mut [
                    ("online", &mut o.actor),
                    ("online", &mut o.critic),
                    ("target", &mut t.actor),
                    ("target", &mut t.critic),
                ],
                &mut [
                    ("online", &layout_a, &mut o.actor_adam, st.adam_steps[a][0]),
                    ("online", &layout_c, &mut o.critic_adam, st.adam_steps[a][1]),
                ],
            )
            .map_err(ck)?;
        }
        self.steps = st.steps;
        self.updates = st.updates;
        if st.replay_saved && self.cfg.checkpoint_replay {
            let f = std::fs::File::open(dir.join("maddpg_replay.bin"))
                .map_err(|e| ck(e.to_string()))?;
            let mut r = std::io::BufReader::new(f);
            let mut buf = ReplayBuffer::read_from(&mut r, &self.layout).map_err(ck)?;
            if buf.capacity() != self.cfg.buffer_capacity {
                return Err(ck("replay capacity differs from the config".into()));
            }
            buf.end_episode();
            self.replay = buf;
        } else {
            self.replay = ReplayBuffer::new(self.layout.clone(), self.cfg.buffer_capacity);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_optimisers_take_the_configured_step_size_and_epsilon() {
        let cfg = MaddpgConfig {
            lr: 0.0123,
            adam_eps: 3e-7,
            ..MaddpgConfig::default()
        };
        let a = cfg.adam();
        assert_eq!((a.lr, a.eps), (0.0123, 3e-7));
        let d = AdamConfig::default();
        assert_eq!((a.beta1, a.beta2), (d.beta1, d.beta2));
    }
}
