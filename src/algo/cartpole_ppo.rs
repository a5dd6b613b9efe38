//! PPO on CartPole-v1: the sanity bed of our PPO pieces, following CleanRL's
//! `ppo.py` step by step (see `docs/CARTPOLE.md`).
//!
//! Reused: [`crate::algo::gae::gae`] (truncation at 500 steps treated as done,
//! as CleanRL with gym's `done = terminated or truncated`), [`permutation`],
//! [`Mlp`]/[`Linear`] with orthogonal init, the categorical of
//! [`crate::nn::dist`], [`Adam`] and [`clip_grad_norm`], and the clipped
//! surrogate [`clipped_surrogate`] with its diagnostics. The SPEC §4 loss
//! [`crate::algo::ppo::ppo_loss_tape`] is tied to the UAV actor-critic, so the
//! small categorical loss with CleanRL's clipped value loss is assembled here
//! ([`cartpole_ppo_loss_tape`]).

use super::gae::gae;
use super::ppo::{clipped_surrogate, permutation, ratio_diagnostics, PpoLossParts, PpoStats};
use crate::env::cartpole::{CartPole, NUM_ACTIONS, OBS_DIM};
use crate::nn::{
    clip_grad_norm, collect_grads, dist, Activation, Adam, AdamConfig, Linear,
    MaskedCategoricalTape, Mlp, ParamStore,
};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::SeedableRng;

/// Every hyper-parameter of the CartPole PPO run once; `Default` = CleanRL's
/// `ppo.py` defaults (CartPole-v1).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct CartPoleConfig {
    /// Parallel environments (stepped in a plain loop).
    pub num_envs: usize,
    /// Steps per environment per rollout; batch = `num_envs * num_steps`.
    pub num_steps: usize,
    /// Environment steps in total; updates = `total_timesteps / batch` (floor).
    pub total_timesteps: usize,
    /// Adam step size at the first update.
    pub learning_rate: f64,
    /// Anneal the step size linearly to 0: `lr·(1 − (u−1)/U)` at update `u` of `U`.
    pub anneal_lr: bool,
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Minibatches per epoch.
    pub num_minibatches: usize,
    /// Epochs (passes over the batch) per update.
    pub update_epochs: usize,
    /// Normalise advantages per minibatch (unbiased std + 1e-8).
    pub norm_adv: bool,
    /// Clip range ε of the ratio (and of the value change when `clip_vloss`).
    pub clip_coef: f64,
    /// CleanRL's clipped value loss: ½·mean(max((V−R)², (V_old + clip(V−V_old, ±ε) − R)²)).
    pub clip_vloss: bool,
    /// Entropy bonus coefficient.
    pub ent_coef: f64,
    /// Value-loss coefficient.
    pub vf_coef: f64,
    /// Global grad-norm clip.
    pub max_grad_norm: f64,
    /// Stop the epochs of an update once the last minibatch's approx KL exceeds this (`None` = off).
    pub target_kl: Option<f64>,
    /// Adam epsilon.
    pub adam_eps: f64,
    /// Hidden width of both MLPs (4 → h → h).
    pub hidden: usize,
    /// Orthogonal gain of the hidden layers.
    pub hidden_gain: f64,
    /// Orthogonal gain of the actor's logits layer.
    pub actor_out_gain: f64,
    /// Orthogonal gain of the critic's value layer.
    pub critic_out_gain: f64,
    /// Reporting: the mean return is over the last this many finished episodes.
    pub return_window: usize,
    /// Reporting: the mean return counted as solved.
    pub target_return: f64,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig {
            num_envs: 4,
            num_steps: 128,
            total_timesteps: 500_000,
            learning_rate: 2.5e-4,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            num_minibatches: 4,
            update_epochs: 4,
            norm_adv: true,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.01,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            adam_eps: 1e-5,
            hidden: 64,
            hidden_gain: std::f64::consts::SQRT_2,
            actor_out_gain: 0.01,
            critic_out_gain: 1.0,
            return_window: 20,
            target_return: 475.0,
        }
    }
}

impl CartPoleConfig {
    /// Samples per update, `num_envs * num_steps`.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    /// Number of updates, `total_timesteps / batch_size` (CleanRL's floor).
    pub fn num_updates(&self) -> usize {
        self.total_timesteps / self.batch_size()
    }
}

/// Separate actor and critic MLPs (CleanRL's `Agent`):
/// actor `obs [B,4] → 64 → 64 (tanh) → logits [B,2]`, critic `obs [B,4] → 64 → 64 (tanh) → V [B]`.
#[derive(Clone, Debug)]
pub struct CartPoleAgent {
    /// Actor trunk `actor.fc1, actor.fc2` (tanh after each).
    pub actor: Mlp,
    /// Logits layer `actor.out` (no activation).
    pub actor_out: Linear,
    /// Critic trunk `critic.fc1, critic.fc2`.
    pub critic: Mlp,
    /// Value layer `critic.out`.
    pub critic_out: Linear,
}

/// Scratch buffers of one [`CartPoleAgent::infer`] call.
#[derive(Clone, Debug)]
pub struct AgentWorkspace<F> {
    actor: Vec<Vec<F>>,
    critic: Vec<Vec<F>>,
    /// Logits `[2]` of the last call.
    pub logits: Vec<F>,
    value: Vec<F>,
}

impl CartPoleAgent {
    /// Adds the agent's tensors to `store`, orthogonal init with `cfg`'s gains, biases 0.
    pub fn new<F: Scalar>(
        store: &mut ParamStore<F>,
        cfg: &CartPoleConfig,
        rng: &mut SmallRng,
    ) -> Self {
        let h = cfg.hidden;
        let dims = [OBS_DIM, h, h];
        let critic = Mlp::new(
            store,
            "critic",
            &dims,
            Activation::Tanh,
            cfg.hidden_gain,
            rng,
        );
        let critic_out = Linear::new(store, "critic.out", h, 1, cfg.critic_out_gain, rng);
        let actor = Mlp::new(
            store,
            "actor",
            &dims,
            Activation::Tanh,
            cfg.hidden_gain,
            rng,
        );
        let actor_out = Linear::new(store, "actor.out", h, NUM_ACTIONS, cfg.actor_out_gain, rng);
        CartPoleAgent {
            actor,
            actor_out,
            critic,
            critic_out,
        }
    }

    /// `obs [B, 4]` → `(logits [B, 2], value [B])` on the tape.
    pub fn forward_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        obs: Var,
    ) -> (Var, Var) {
        let h = self.actor.forward_tape(tape, vars, obs);
        let logits = self.actor_out.forward_tape(tape, vars, h);
        let hc = self.critic.forward_tape(tape, vars, obs);
        let v = self.critic_out.forward_tape(tape, vars, hc);
        let b = tape.shape(obs)[0];
        (logits, tape.reshape(v, &[b]))
    }

    /// Zeroed scratch for [`CartPoleAgent::infer`].
    pub fn workspace<F: Scalar>(&self) -> AgentWorkspace<F> {
        AgentWorkspace {
            actor: self.actor.buffers(),
            critic: self.critic.buffers(),
            logits: vec![F::zero(); NUM_ACTIONS],
            value: vec![F::zero(); 1],
        }
    }

    /// One observation `[4]`, no tape: writes `ws.logits [2]`, returns V(obs).
    pub fn infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        obs: &[F],
        ws: &mut AgentWorkspace<F>,
    ) -> F {
        let h = self.actor.infer(store, obs, &mut ws.actor);
        self.actor_out.infer(store, h, &mut ws.logits);
        self.value(store, obs, ws)
    }

    /// V(obs) only.
    pub fn value<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        obs: &[F],
        ws: &mut AgentWorkspace<F>,
    ) -> F {
        let hc = self.critic.infer(store, obs, &mut ws.critic);
        self.critic_out.infer(store, hc, &mut ws.value);
        ws.value[0]
    }
}

/// One minibatch of the flattened rollout.
#[derive(Clone, Debug)]
pub struct CartPoleMinibatch<F: Scalar> {
    /// Observations `[B, 4]`.
    pub obs: Array<F>,
    /// Actions taken `[B]`.
    pub actions: Vec<usize>,
    /// log π_old(a|s) `[B]`.
    pub logp_old: Array<F>,
    /// Advantages `[B]` (already normalised if the config says so).
    pub adv: Array<F>,
    /// Value targets R = A + V_old `[B]`.
    pub ret: Array<F>,
    /// V_old(s) `[B]` (for the clipped value loss).
    pub v_old: Array<F>,
}

/// CleanRL's PPO loss of one minibatch on `tape` (`vars` = the store's leaves):
///
/// `r = exp(log π(a|s) − log π_old)` (built once, used by both surrogates),
/// `L_pg = mean(max(−A·r, −A·clip(r, 1±ε)))`,
/// `L_v = ½·mean(max((V−R)², (V_old + clip(V−V_old, ±ε) − R)²))` (or ½·mean((V−R)²)
/// without `clip_vloss`), `L = L_pg − c_ent·mean(H) + c_v·L_v`.
/// `mask` is the all-true `[B, 2]` action mask of the categorical.
pub fn cartpole_ppo_loss_tape<F: Scalar>(
    tape: &mut Tape<F>,
    agent: &CartPoleAgent,
    vars: &[Var],
    mb: &CartPoleMinibatch<F>,
    mask: &ArrayD<bool>,
    cfg: &CartPoleConfig,
) -> (Var, PpoLossParts) {
    let obs = tape.constant(mb.obs.clone());
    let (logits, value) = agent.forward_tape(tape, vars, obs);
    let cat = MaskedCategoricalTape::new(tape, logits, mask);
    let logp = cat.log_prob(tape, &mb.actions);
    let ent = cat.entropy(tape);
    let ent = tape.mean_all(ent);
    // clipped surrogate: −min(rA, clip(r)A) = max(−rA, −clip(r)A)
    let logp_old = tape.constant(mb.logp_old.clone());
    let adv = tape.constant(mb.adv.clone());
    let eps = cfg.clip_coef;
    let (pg, log_ratio) = clipped_surrogate(tape, logp, logp_old, adv, eps);
    // value loss
    let ret = tape.constant(mb.ret.clone());
    let du = tape.sub(value, ret);
    let mut sq = tape.square(du);
    if cfg.clip_vloss {
        let v_old = tape.constant(mb.v_old.clone());
        let dv = tape.sub(value, v_old);
        let dvc = tape.clamp(dv, F::from_f64(-eps), F::from_f64(eps));
        let v_clipped = tape.add(v_old, dvc);
        let dc = tape.sub(v_clipped, ret);
        let sq_c = tape.square(dc);
        sq = tape.maximum(sq, sq_c);
    }
    let vl = tape.mean_all(sq);
    let vl = tape.mul_scalar(vl, F::from_f64(0.5));
    // total
    let ent_term = tape.mul_scalar(ent, F::from_f64(-cfg.ent_coef));
    let v_term = tape.mul_scalar(vl, F::from_f64(cfg.vf_coef));
    let l = tape.add(pg, ent_term);
    let loss = tape.add(l, v_term);
    let (approx_kl, clip_frac) = ratio_diagnostics(tape.value(log_ratio), eps);
    let parts = PpoLossParts {
        loss: tape.scalar(loss).to_f64(),
        policy_loss: tape.scalar(pg).to_f64(),
        value_loss: tape.scalar(vl).to_f64(),
        entropy: tape.scalar(ent).to_f64(),
        approx_kl,
        clip_frac,
    };
    (loss, parts)
}

/// One finished episode.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct EpisodeRecord {
    /// Global environment steps (all envs) when it finished.
    pub global_step: usize,
    /// Undiscounted return (= its length on CartPole).
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Ended by the 500-step limit rather than by falling.
    pub truncated: bool,
}

/// What [`run_cartpole_ppo`] reports after every update.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CartPoleProgress {
    /// Update index, 1-based.
    pub update: usize,
    /// Updates in the run.
    pub num_updates: usize,
    /// Environment steps so far (all envs).
    pub global_step: usize,
    /// Step size used by this update.
    pub lr: f64,
    /// Episodes finished so far.
    pub episodes: usize,
    /// Mean return of the last `return_window` finished episodes (fewer early on; NaN if none).
    pub mean_return: f64,
    /// Loss terms averaged over the update's minibatches.
    pub stats: PpoStats,
}

/// The outcome of one run.
#[derive(Clone, Debug)]
pub struct CartPoleResult {
    /// Every finished episode, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// One point per update (after its rollout and update).
    pub curve: Vec<CartPoleProgress>,
    /// Mean return of the last `return_window` finished episodes at the end (NaN if none).
    pub final_mean_return: f64,
    /// First global step at which a full window of `return_window` episodes had mean ≥ `target_return`.
    pub steps_to_target: Option<usize>,
    /// Environment steps taken.
    pub total_steps: usize,
    /// The trained network and its parameters.
    pub agent: CartPoleAgent,
    pub params: ParamStore<f32>,
}

/// A per-purpose RNG seed from the run seed (splitmix64 of `seed` and `stream`).
fn stream_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Mean of the last `w` entries (all if fewer; NaN if none).
fn mean_last(eps: &[EpisodeRecord], w: usize) -> f64 {
    let tail = &eps[eps.len().saturating_sub(w.max(1))..];
    if tail.is_empty() {
        return f64::NAN;
    }
    tail.iter().map(|e| e.ret).sum::<f64>() / tail.len() as f64
}

/// `(A − mean) / (std + 1e-8)`, unbiased std as torch (std 0 for one sample).
fn normalise(adv: &mut [f32]) {
    let n = adv.len() as f64;
    let mean = adv.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = if adv.len() > 1 {
        adv.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    let d = var.sqrt() + 1e-8;
    for a in adv {
        *a = ((*a as f64 - mean) / d) as f32;
    }
}

/// Rollout storage, env-major: sample `e * num_steps + t`.
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<usize>,
    logp: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    adv: Vec<f32>,
    ret: Vec<f32>,
}

impl Rollout {
    fn new(n: usize) -> Self {
        Rollout {
            obs: vec![0.0; n * OBS_DIM],
            actions: vec![0; n],
            logp: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            adv: vec![0.0; n],
            ret: vec![0.0; n],
        }
    }

    fn minibatch(&self, idx: &[usize], norm_adv: bool) -> CartPoleMinibatch<f32> {
        let b = idx.len();
        let mut obs = Vec::with_capacity(b * OBS_DIM);
        for &i in idx {
            obs.extend_from_slice(&self.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
        }
        let col = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<f32>>();
        let arr = |v: Vec<f32>| Array::from_shape_vec(IxDyn(&[b]), v).expect("[B]");
        let mut adv = col(&self.adv);
        if norm_adv {
            normalise(&mut adv);
        }
        CartPoleMinibatch {
            obs: Array::from_shape_vec(IxDyn(&[b, OBS_DIM]), obs).expect("[B,4]"),
            actions: idx.iter().map(|&i| self.actions[i]).collect(),
            logp_old: arr(col(&self.logp)),
            adv: arr(adv),
            ret: arr(col(&self.ret)),
            v_old: arr(col(&self.values)),
        }
    }
}

fn to_f32(s: [f64; 4]) -> [f32; 4] {
    s.map(|x| x as f32)
}

/// PPO on CartPole-v1 as CleanRL's `ppo.py` (f32 network, f32 GAE):
/// per update, anneal lr; roll `num_envs` envs `num_steps` steps in a loop
/// (an env that ends is reset at once, as gym's vector env); GAE per env with
/// `done = terminated || truncated`; `update_epochs` × `num_minibatches`
/// Adam steps on [`cartpole_ppo_loss_tape`] with grad-norm clipping.
/// `progress` is called after every update. Deterministic for `seed`
/// (network init, env resets, action sampling and shuffles have their own
/// RNG streams derived from it).
pub fn run_cartpole_ppo(
    cfg: &CartPoleConfig,
    seed: u64,
    mut progress: impl FnMut(&CartPoleProgress),
) -> CartPoleResult {
    assert!(cfg.num_envs > 0 && cfg.num_steps > 0, "empty rollout");
    let mut init_rng = SmallRng::seed_from_u64(stream_seed(seed, 0));
    let mut act_rng = SmallRng::seed_from_u64(stream_seed(seed, 1));
    let mut shuffle_rng = SmallRng::seed_from_u64(stream_seed(seed, 2));
    let mut store = ParamStore::<f32>::new();
    let agent = CartPoleAgent::new(&mut store, cfg, &mut init_rng);
    let adam_cfg = AdamConfig {
        lr: cfg.learning_rate,
        eps: cfg.adam_eps,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(adam_cfg, &store);
    let mut ws = agent.workspace::<f32>();

    let (ne, nt) = (cfg.num_envs, cfg.num_steps);
    let batch = cfg.batch_size();
    let num_updates = cfg.num_updates();
    let mut envs: Vec<CartPole> = (0..ne)
        .map(|e| CartPole::new(stream_seed(seed, 100 + e as u64)))
        .collect();
    let mut next_obs: Vec<[f32; 4]> = envs.iter().map(|e| to_f32(e.state())).collect();
    let mut ep_ret = vec![0.0f64; ne];
    let mut ep_len = vec![0usize; ne];

    let mut ro = Rollout::new(batch);
    let mut episodes = Vec::new();
    let mut curve = Vec::with_capacity(num_updates);
    let mut steps_to_target = None;
    let mut global_step = 0usize;
    let mut tape = Tape::<f32>::new();
    let mut perm = Vec::with_capacity(batch);
    let nmb = cfg.num_minibatches.clamp(1, batch);
    let mask_for = |b: usize| ArrayD::from_elem(IxDyn(&[b, NUM_ACTIONS]), true);
    let mut mask = mask_for(batch / nmb);
    let all_allowed = [true; NUM_ACTIONS];
    let mut log_probs = [0.0f32; NUM_ACTIONS];

    for update in 1..=num_updates {
        let lr = if cfg.anneal_lr {
            (1.0 - (update as f64 - 1.0) / num_updates as f64) * cfg.learning_rate
        } else {
            cfg.learning_rate
        };
        adam.cfg.lr = lr;

        // ---- rollout
        for t in 0..nt {
            global_step += ne;
            for e in 0..ne {
                let i = e * nt + t;
                let o = next_obs[e];
                ro.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&o);
                let v = agent.infer(&store, &o, &mut ws);
                dist::masked_log_softmax(&ws.logits, &all_allowed, &mut log_probs);
                let a = dist::categorical_sample(&log_probs, &all_allowed, &mut act_rng);
                ro.values[i] = v;
                ro.actions[i] = a;
                ro.logp[i] = log_probs[a];
                let (obs, r, term, trunc) = envs[e].step(a);
                ro.rewards[i] = r as f32;
                ep_ret[e] += r;
                ep_len[e] += 1;
                let done = term || trunc;
                ro.dones[i] = done;
                if done {
                    episodes.push(EpisodeRecord {
                        global_step,
                        ret: ep_ret[e],
                        length: ep_len[e],
                        truncated: trunc && !term,
                    });
                    ep_ret[e] = 0.0;
                    ep_len[e] = 0;
                    next_obs[e] = to_f32(envs[e].reset_next());
                    if steps_to_target.is_none()
                        && episodes.len() >= cfg.return_window
                        && mean_last(&episodes, cfg.return_window) >= cfg.target_return
                    {
                        steps_to_target = Some(global_step);
                    }
                } else {
                    next_obs[e] = to_f32(obs);
                }
            }
        }

        // ---- GAE per env (done = terminated || truncated, as CleanRL)
        let (gamma, lambda) = (cfg.gamma as f32, cfg.gae_lambda as f32);
        for (e, o) in next_obs.iter().enumerate() {
            let last_value = agent.value(&store, o, &mut ws);
            let r = e * nt..(e + 1) * nt;
            gae(
                &ro.rewards[r.clone()],
                &ro.values[r.clone()],
                &ro.dones[r.clone()],
                last_value,
                gamma,
                lambda,
                &mut ro.adv[r.clone()],
                &mut ro.ret[r],
            );
        }

        // ---- update
        let mut st = PpoStats::default();
        'epochs: for _ in 0..cfg.update_epochs {
            permutation(batch, &mut shuffle_rng, &mut perm);
            let mut last_kl = 0.0;
            for k in 0..nmb {
                let idx = &perm[k * batch / nmb..(k + 1) * batch / nmb];
                if mask.shape()[0] != idx.len() {
                    mask = mask_for(idx.len());
                }
                let mb = ro.minibatch(idx, cfg.norm_adv);
                tape.clear();
                let vars = store.to_tape(&mut tape);
                let (loss, parts) =
                    cartpole_ppo_loss_tape(&mut tape, &agent, &vars, &mb, &mask, cfg);
                let mut grads = tape.backward(loss);
                let mut g = collect_grads(&mut grads, &vars, &store);
                st.grad_norm += clip_grad_norm(&mut g, cfg.max_grad_norm);
                adam.step(&mut store, &g);
                st.parts.add(&parts);
                st.steps += 1;
                last_kl = parts.approx_kl;
            }
            if let Some(tk) = cfg.target_kl {
                if last_kl > tk {
                    break 'epochs;
                }
            }
        }
        let s = st.steps.max(1) as f64;
        st.parts.div(s);
        st.grad_norm /= s;
        let p = CartPoleProgress {
            update,
            num_updates,
            global_step,
            lr,
            episodes: episodes.len(),
            mean_return: mean_last(&episodes, cfg.return_window),
            stats: st,
        };
        progress(&p);
        curve.push(p);
    }

    CartPoleResult {
        final_mean_return: mean_last(&episodes, cfg.return_window),
        episodes,
        curve,
        steps_to_target,
        total_steps: global_step,
        agent,
        params: store,
    }
}

/// Greedy (argmax) evaluation of a trained agent: returns of `n` fresh
/// episodes seeded from `seed`.
pub fn evaluate_greedy(
    agent: &CartPoleAgent,
    params: &ParamStore<f32>,
    n: usize,
    seed: u64,
) -> Vec<f64> {
    let mut ws = agent.workspace::<f32>();
    let mut env = CartPole::new(stream_seed(seed, 999));
    (0..n)
        .map(|_| {
            let mut o = to_f32(env.reset_next());
            let mut ret = 0.0;
            loop {
                agent.infer(params, &o, &mut ws);
                let a = usize::from(ws.logits[1] > ws.logits[0]);
                let (obs, r, term, trunc) = env.step(a);
                ret += r;
                if term || trunc {
                    break ret;
                }
                o = to_f32(obs);
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_cleanrl() {
        let c = CartPoleConfig::default();
        assert_eq!(c.batch_size(), 512);
        assert_eq!(c.num_updates(), 976);
        let back: CartPoleConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn normalise_has_zero_mean_unit_unbiased_std() {
        let mut a = [1.0f32, 2.0, 3.0, 6.0];
        normalise(&mut a);
        let m: f32 = a.iter().sum::<f32>() / 4.0;
        let v: f32 = a.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / 3.0;
        assert!(m.abs() < 1e-6 && (v - 1.0).abs() < 1e-5);
    }
}

/// One seed's outcome in [`cartpole_experiment`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct CartPoleSeedSummary {
    /// The run's seed.
    pub seed: u64,
    /// Mean return of the last `return_window` episodes at the end.
    pub final_mean_return_last20: f64,
    /// First step at which the window mean reached `target_return` (None: never).
    pub steps_to_475: Option<usize>,
    /// Episodes finished.
    pub episodes: usize,
    /// Environment steps taken.
    pub total_steps: usize,
    /// Mean return of 10 greedy (argmax) test episodes of the trained policy.
    pub greedy_eval_mean_10: f64,
    /// Wall seconds of the training run.
    pub wall_seconds: f64,
}

/// The CartPole sanity experiment (docs/CARTPOLE.md): trains every seed with
/// `cfg`, then writes `out/curves.csv` (one row per update, one column per
/// seed), `out/summary.json` and `out/learning_curve.svg` (mean ± std over seeds).
/// `on_seed` is called after each seed.
pub fn cartpole_experiment(
    cfg: &CartPoleConfig,
    seeds: &[u64],
    out: &std::path::Path,
    mut on_seed: impl FnMut(&CartPoleSeedSummary),
) -> std::io::Result<Vec<CartPoleSeedSummary>> {
    use crate::report::files::atomic_write;
    std::fs::create_dir_all(out)?;
    let (mut curves, mut steps_axis, mut summary) = (Vec::new(), Vec::new(), Vec::new());
    for &seed in seeds {
        let t0 = std::time::Instant::now();
        let r = run_cartpole_ppo(cfg, seed, |_| {});
        let wall_seconds = t0.elapsed().as_secs_f64();
        let greedy = evaluate_greedy(&r.agent, &r.params, 10, seed);
        let s = CartPoleSeedSummary {
            seed,
            final_mean_return_last20: r.final_mean_return,
            steps_to_475: r.steps_to_target,
            episodes: r.episodes.len(),
            total_steps: r.total_steps,
            greedy_eval_mean_10: greedy.iter().sum::<f64>() / greedy.len().max(1) as f64,
            wall_seconds,
        };
        on_seed(&s);
        summary.push(s);
        steps_axis = r.curve.iter().map(|p| p.global_step as f64).collect();
        curves.push(r.curve.iter().map(|p| p.mean_return).collect::<Vec<f64>>());
    }
    let mut csv = String::from("global_step");
    for s in seeds {
        csv.push_str(&format!(",seed{s}"));
    }
    csv.push('\n');
    for (k, x) in steps_axis.iter().enumerate() {
        csv.push_str(&format!("{x}"));
        for c in &curves {
            csv.push_str(&format!(",{}", c[k]));
        }
        csv.push('\n');
    }
    atomic_write(&out.join("curves.csv"), csv.as_bytes())?;
    let js = serde_json::json!({ "config": cfg, "seeds": summary });
    let text = serde_json::to_string_pretty(&js).expect("plain data");
    atomic_write(&out.join("summary.json"), text.as_bytes())?;
    draw_cartpole_curves(out, &steps_axis, &curves, cfg.target_return)?;
    Ok(summary)
}

/// `out/learning_curve.svg` (and PNG): the mean over seeds of `curves`
/// `[seeds][points]` (each the mean return of the last 20 episodes) over
/// `steps` `[points]`, ± 1 sd, and the target.
pub fn draw_cartpole_curves(
    out: &std::path::Path,
    steps: &[f64],
    curves: &[Vec<f64>],
    target: f64,
) -> std::io::Result<()> {
    use crate::report::stats::mean_std_across;
    use crate::report::svg::{line_chart, Chart, Series};
    let (m, sd) = mean_std_across(curves);
    let chart = Chart::new(
        format!(
            "PPO on CartPole-v1 ({} seeds, CleanRL defaults)",
            curves.len()
        ),
        "environment steps",
        "mean return of last 20 episodes",
    )
    .with_series(Series::new("mean over seeds", steps.to_vec(), m).with_spread(&sd))
    .with_series(Series::new(
        format!("target {target}"),
        steps.to_vec(),
        vec![target; steps.len()],
    ))
    .with_bounds(0.0, 500.0)
    .with_caption(format!(
        "line: mean over {} seeds of the mean return of the last 20 episodes; band: ± 1 sd over seeds (clipped to [0, 500])",
        curves.len()
    ));
    line_chart(&out.join("learning_curve.svg"), &chart)
}

/// Redraws `dir/learning_curve.svg` (and PNG) from `dir/curves.csv`
/// (`global_step`, one column per seed), with the target `target`.
pub fn redraw_cartpole_curves(dir: &std::path::Path, target: f64) -> std::io::Result<()> {
    let t = crate::report::csv::CsvTable::read(&dir.join("curves.csv"))?;
    let steps = t.column_f64("global_step")?;
    let curves = t
        .header
        .iter()
        .filter(|h| h.starts_with("seed"))
        .map(|h| t.column_f64(h))
        .collect::<std::io::Result<Vec<_>>>()?;
    draw_cartpole_curves(dir, &steps, &curves, target)
}
