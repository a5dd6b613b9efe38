//! The clipped PPO loss and one PPO update of one agent (SPEC §4, Algorithm 1
//! lines "update θ_m, φ_m"; CleanRL's `ppo_continuous_action.py` conventions).
//!
//! `ratio = exp(log π(a|s) − log π_old(a|s))`,
//! `L = −mean(min(ratio·Â, clip(ratio, 1−ε, 1+ε)·Â)) − c_ent·mean(H) + c_v·½·mean((V − R)²)`,
//! `Â` normalised per minibatch. Samples hold raw observations and the received
//! messages, so `z` is recomputed with the current weights every minibatch.

use crate::env::config::{check_f64, check_usize};
use crate::env::ConfigError;
use crate::nn::{
    clip_grad_norm, collect_grads, dist, ActorCritic, ActorCriticConfig, Adam, AdamConfig, GatForm,
    ParamStore, PolicyInputs, PolicyOutputs,
};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::Rng;

/// Every PPO hyper-parameter once, with SPEC §4 defaults.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Passes over the buffer per update.
    pub epochs: usize,
    /// Minibatches per epoch.
    pub minibatches: usize,
    /// Clip range ε of the ratio.
    pub clip: f64,
    /// Entropy bonus coefficient.
    pub ent_coef: f64,
    /// Entropy bonus on the move Gaussian alone; `None` = `ent_coef` (SPEC: one
    /// coefficient on the joint entropy). 0 leaves the learned log-std to the
    /// policy gradient; the user head keeps `ent_coef`.
    pub ent_coef_move: Option<f64>,
    /// Value-loss coefficient (on top of the ½ in the value loss).
    pub vf_coef: f64,
    /// Global grad-norm clip.
    pub max_grad_norm: f64,
    /// Adam step size.
    pub lr: f64,
    /// Learning-rate annealing (CleanRL's `anneal_lr`): the update after e finished
    /// episodes of an E-episode run (`train.episodes`) steps with `lr · (1 − e / E)`;
    /// false = constant `lr` (SPEC).
    pub anneal_lr: bool,
    /// Adam epsilon.
    pub adam_eps: f64,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Multiplier on the rewards the learner stores for GAE and the critic (returns
    /// and values are learned in these units; the env's metrics are unaffected).
    /// 1 = SPEC. Keeps the critic's loss, which shares the encoder, from swamping
    /// the clipped global gradient norm.
    pub reward_scale: f64,
    /// Discount γ and GAE λ (used by the learners' GAE, kept here with the rest).
    pub gamma: f64,
    pub gae_lambda: f64,
    /// GAT form used in the update (same function either way).
    pub factored_gat: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            epochs: 4,
            minibatches: 4,
            clip: 0.2,
            ent_coef: 0.01,
            ent_coef_move: None,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            lr: 3e-4,
            anneal_lr: true,
            adam_eps: 1e-5,
            norm_adv: true,
            reward_scale: 0.1,
            gamma: 0.99,
            gae_lambda: 0.95,
            factored_gat: true,
        }
    }
}

impl PpoConfig {
    /// The Adam settings of this config.
    pub fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            eps: self.adam_eps,
            ..AdamConfig::default()
        }
    }
    /// The step size of the update after `episodes_done` of `horizon` episodes
    /// (`anneal_lr`; constant without it or with `horizon` = 0).
    pub fn lr_at(&self, episodes_done: usize, horizon: usize) -> f64 {
        annealed_lr(self.lr, self.anneal_lr, episodes_done, horizon)
    }
    /// The loss coefficients (c_m = c_e when `ent_coef_move` is unset).
    pub fn coefs(&self) -> PpoCoefs {
        PpoCoefs {
            clip: self.clip,
            ent_coef: self.ent_coef,
            ent_coef_move: self.ent_coef_move.unwrap_or(self.ent_coef),
            vf_coef: self.vf_coef,
        }
    }
    /// Checks the fields PPO and MAPPO share (all but `factored_gat`) against their
    /// allowed ranges; the error names `{section}.<field>` (`algo.ppo`, `algo.mappo`).
    pub fn validate_in(&self, section: &str) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{section}.{name}");
        check_usize(&f("epochs"), self.epochs, 1, 10_000)?;
        check_usize(&f("minibatches"), self.minibatches, 1, 1_000_000)?;
        check_f64(&f("clip"), self.clip, 0.0, 1.0, true)?;
        check_f64(&f("ent_coef"), self.ent_coef, 0.0, 1e6, false)?;
        if let Some(c) = self.ent_coef_move {
            check_f64(&f("ent_coef_move"), c, 0.0, 1e6, false)?;
        }
        check_f64(&f("vf_coef"), self.vf_coef, 0.0, 1e6, false)?;
        check_f64(&f("max_grad_norm"), self.max_grad_norm, 0.0, 1e6, true)?;
        check_f64(&f("lr"), self.lr, 0.0, 1.0, true)?;
        check_f64(&f("adam_eps"), self.adam_eps, 0.0, 1.0, true)?;
        check_f64(&f("reward_scale"), self.reward_scale, 0.0, 1e6, true)?;
        check_f64(&f("gamma"), self.gamma, 0.0, 1.0, false)?;
        check_f64(&f("gae_lambda"), self.gae_lambda, 0.0, 1.0, false)?;
        Ok(())
    }
    /// GAT form of the update.
    pub fn gat_form(&self) -> GatForm {
        if self.factored_gat {
            GatForm::Factored
        } else {
            GatForm::Direct
        }
    }
}

/// CleanRL's linear learning-rate annealing: `lr · (1 − e / E)` for the update after
/// `episodes_done` = e of `horizon` = E episodes; `lr` itself when `anneal` is false
/// or E = 0 (shared by the EPS family and MAPPO).
pub fn annealed_lr(lr: f64, anneal: bool, episodes_done: usize, horizon: usize) -> f64 {
    if !anneal || horizon == 0 {
        return lr;
    }
    lr * (1.0 - episodes_done as f64 / horizon as f64).max(0.0)
}

/// One sample as slices (what a rollout hands to [`PpoBuffer::push`]).
#[derive(Clone, Copy, Debug)]
pub struct SampleRef<'a, F> {
    /// Own map `[2*G*G]`.
    pub map: &'a [F],
    /// Own features `[n_feat]`.
    pub feats: &'a [F],
    /// Allowed categorical choices `[n_cat]`.
    pub cat_mask: &'a [bool],
    /// Round-1 messages received `[K*d_g]`, round-2 `[K*gat_width]`, slot mask `[K]`.
    pub msg1: &'a [F],
    pub msg2: &'a [F],
    pub nb_mask: &'a [bool],
    /// Move action `[n_move]` and user choice.
    pub a_move: &'a [F],
    pub a_cat: usize,
    /// Log-probability under the sampler's policy.
    pub logp_old: F,
    /// Advantage and return (from the sampler's critic).
    pub adv: F,
    pub ret: F,
}

/// Column-wise sample buffer of one agent (`D_m`).
#[derive(Clone, Debug)]
pub struct PpoBuffer<F> {
    cfg: ActorCriticConfig,
    maps: Vec<F>,
    feats: Vec<F>,
    cat_mask: Vec<bool>,
    msg1: Vec<F>,
    msg2: Vec<F>,
    nb_mask: Vec<bool>,
    a_move: Vec<F>,
    a_cat: Vec<usize>,
    logp_old: Vec<F>,
    adv: Vec<F>,
    ret: Vec<F>,
}

/// One minibatch gathered from a [`PpoBuffer`].
#[derive(Clone, Debug)]
pub struct Minibatch<F: Scalar> {
    pub inputs: PolicyInputs<F>,
    /// `[B, n_cat]`.
    pub cat_mask: ArrayD<bool>,
    /// `[B, n_move]`.
    pub a_move: Array<F>,
    /// `[B]`.
    pub a_cat: Vec<usize>,
    pub logp_old: Array<F>,
    pub adv: Array<F>,
    pub ret: Array<F>,
}

impl<F: Scalar> PpoBuffer<F> {
    /// Empty buffer for a network of widths `cfg`.
    pub fn new(cfg: &ActorCriticConfig) -> Self {
        PpoBuffer {
            cfg: cfg.clone(),
            maps: Vec::new(),
            feats: Vec::new(),
            cat_mask: Vec::new(),
            msg1: Vec::new(),
            msg2: Vec::new(),
            nb_mask: Vec::new(),
            a_move: Vec::new(),
            a_cat: Vec::new(),
            logp_old: Vec::new(),
            adv: Vec::new(),
            ret: Vec::new(),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.a_cat.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.a_cat.is_empty()
    }

    /// Drops all samples, keeps capacity.
    pub fn clear(&mut self) {
        self.maps.clear();
        self.feats.clear();
        self.cat_mask.clear();
        self.msg1.clear();
        self.msg2.clear();
        self.nb_mask.clear();
        self.a_move.clear();
        self.a_cat.clear();
        self.logp_old.clear();
        self.adv.clear();
        self.ret.clear();
    }

    /// Appends one sample (panics on a slice of the wrong length).
    pub fn push(&mut self, s: &SampleRef<'_, F>) {
        let c = &self.cfg;
        assert_eq!(s.map.len(), c.map_len(), "map length");
        assert_eq!(s.feats.len(), c.n_feat, "feats length");
        assert_eq!(s.cat_mask.len(), c.n_cat, "cat_mask length");
        assert_eq!(s.msg1.len(), c.k_nb * c.d_g(), "msg1 length");
        assert_eq!(s.msg2.len(), c.k_nb * c.gat_width, "msg2 length");
        assert_eq!(s.nb_mask.len(), c.k_nb, "nb_mask length");
        assert_eq!(s.a_move.len(), c.n_move, "a_move length");
        assert!(
            s.a_cat < c.n_cat && s.cat_mask[s.a_cat],
            "choice must be allowed"
        );
        self.maps.extend_from_slice(s.map);
        self.feats.extend_from_slice(s.feats);
        self.cat_mask.extend_from_slice(s.cat_mask);
        self.msg1.extend_from_slice(s.msg1);
        self.msg2.extend_from_slice(s.msg2);
        self.nb_mask.extend_from_slice(s.nb_mask);
        self.a_move.extend_from_slice(s.a_move);
        self.a_cat.push(s.a_cat);
        self.logp_old.push(s.logp_old);
        self.adv.push(s.adv);
        self.ret.push(s.ret);
    }

    /// Sample `i` as slices (advantage and return as stored).
    pub fn get(&self, i: usize) -> SampleRef<'_, F> {
        let c = &self.cfg;
        let w = |len: usize| i * len..(i + 1) * len;
        SampleRef {
            map: &self.maps[w(c.map_len())],
            feats: &self.feats[w(c.n_feat)],
            cat_mask: &self.cat_mask[w(c.n_cat)],
            msg1: &self.msg1[w(c.k_nb * c.d_g())],
            msg2: &self.msg2[w(c.k_nb * c.gat_width)],
            nb_mask: &self.nb_mask[w(c.k_nb)],
            a_move: &self.a_move[w(c.n_move)],
            a_cat: self.a_cat[i],
            logp_old: self.logp_old[i],
            adv: self.adv[i],
            ret: self.ret[i],
        }
    }

    /// Advantages, writable (set after GAE).
    pub fn adv_mut(&mut self) -> &mut [F] {
        &mut self.adv
    }

    /// Returns, writable (set after GAE).
    pub fn ret_mut(&mut self) -> &mut [F] {
        &mut self.ret
    }

    /// Gathers samples `idx`; advantages normalised over them when `norm_adv`
    /// (`(A − mean) / (std + 1e-8)`, unbiased std as torch).
    pub fn minibatch(&self, idx: &[usize], norm_adv: bool) -> Minibatch<F> {
        let c = &self.cfg;
        let b = idx.len();
        fn take<T: Copy>(src: &[T], w: usize, idx: &[usize]) -> Vec<T> {
            let mut out = Vec::with_capacity(w * idx.len());
            for &i in idx {
                out.extend_from_slice(&src[i * w..(i + 1) * w]);
            }
            out
        }
        let arr = |v: Vec<F>, shape: &[usize]| {
            Array::from_shape_vec(IxDyn(shape), v).expect("gathered shape")
        };
        let barr = |v: Vec<bool>, shape: &[usize]| {
            ArrayD::from_shape_vec(IxDyn(shape), v).expect("gathered shape")
        };
        let (g, kn) = (c.grid, c.k_nb);
        let inputs = PolicyInputs {
            maps: arr(
                take(&self.maps, c.map_len(), idx),
                &[b, c.map_channels, g, g],
            ),
            feats: arr(take(&self.feats, c.n_feat, idx), &[b, c.n_feat]),
            msg1: arr(take(&self.msg1, kn * c.d_g(), idx), &[b, kn, c.d_g()]),
            msg2: arr(
                take(&self.msg2, kn * c.gat_width, idx),
                &[b, kn, c.gat_width],
            ),
            nb_mask: barr(take(&self.nb_mask, kn, idx), &[b, kn]),
        };
        let mut adv = take(&self.adv, 1, idx);
        if norm_adv {
            let n = b as f64;
            let mean = adv.iter().map(|x| x.to_f64()).sum::<f64>() / n;
            let var = if b > 1 {
                adv.iter().map(|x| (x.to_f64() - mean).powi(2)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            let denom = var.sqrt() + 1e-8;
            for a in &mut adv {
                *a = F::from_f64((a.to_f64() - mean) / denom);
            }
        }
        Minibatch {
            inputs,
            cat_mask: barr(take(&self.cat_mask, c.n_cat, idx), &[b, c.n_cat]),
            a_move: arr(take(&self.a_move, c.n_move, idx), &[b, c.n_move]),
            a_cat: take(&self.a_cat, 1, idx),
            logp_old: arr(take(&self.logp_old, 1, idx), &[b]),
            adv: arr(adv, &[b]),
            ret: arr(take(&self.ret, 1, idx), &[b]),
        }
    }
}

/// Loss terms of one minibatch (values, for logging), or their sum or mean over
/// several ([`PpoStats::parts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PpoLossParts {
    /// The minimised total.
    pub loss: f64,
    /// The clipped surrogate term (eq. 7, negated).
    pub policy_loss: f64,
    /// `½ mean (V − R)²`.
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// CleanRL's `mean((ratio − 1) − log ratio)`.
    pub approx_kl: f64,
    /// Fraction of samples with `|ratio − 1| > ε`.
    pub clip_frac: f64,
}

impl PpoLossParts {
    /// Adds `o` term by term (`self.x += o.x`).
    pub fn add(&mut self, o: &PpoLossParts) {
        self.loss += o.loss;
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_frac += o.clip_frac;
    }

    /// Divides every term by `n` (a sum into a mean).
    pub fn div(&mut self, n: f64) {
        self.loss /= n;
        self.policy_loss /= n;
        self.value_loss /= n;
        self.entropy /= n;
        self.approx_kl /= n;
        self.clip_frac /= n;
    }
}

/// Builds the PPO loss of minibatch `mb` on `tape` (`vars` = the store's leaves).
/// Returns the scalar loss var and its parts.
pub fn ppo_loss_tape<F: Scalar>(
    tape: &mut Tape<F>,
    net: &ActorCritic,
    vars: &[Var],
    mb: Minibatch<F>,
    cfg: &PpoConfig,
) -> (Var, PpoLossParts) {
    ppo_loss_with(tape, vars, mb, cfg, |tape, vars, inputs| {
        net.forward_tape(tape, vars, inputs, cfg.gat_form())
    })
}

/// [`ppo_loss_tape`] with the network forward supplied by the caller
/// (`forward(tape, vars, inputs) -> outputs`), so variants of the network
/// (no GAT, stored `z`) share the loss. `log_std` of the outputs must be the leaf.
pub fn ppo_loss_with<F: Scalar>(
    tape: &mut Tape<F>,
    vars: &[Var],
    mb: Minibatch<F>,
    cfg: &PpoConfig,
    forward: impl FnOnce(&mut Tape<F>, &[Var], PolicyInputs<F>) -> PolicyOutputs,
) -> (Var, PpoLossParts) {
    let (loss, parts, _, _) = ppo_loss_and_outputs(tape, vars, mb, cfg, forward);
    (loss, parts)
}

/// [`ppo_loss_with`] that also hands back the network outputs and the mask, so a
/// caller can add terms on the same forward ([`anchored_ppo_loss_with`]).
fn ppo_loss_and_outputs<F: Scalar>(
    tape: &mut Tape<F>,
    vars: &[Var],
    mb: Minibatch<F>,
    cfg: &PpoConfig,
    forward: impl FnOnce(&mut Tape<F>, &[Var], PolicyInputs<F>) -> PolicyOutputs,
) -> (Var, PpoLossParts, PolicyOutputs, ArrayD<bool>) {
    let Minibatch {
        inputs,
        cat_mask,
        a_move,
        a_cat,
        logp_old,
        adv,
        ret,
    } = mb;
    let out = forward(tape, vars, inputs);
    let a_move = tape.constant(a_move);
    let logp_old = tape.constant(logp_old);
    let adv = tape.constant(adv);
    let ret = tape.constant(ret);
    let coefs = cfg.coefs();
    let policy = (out.mu, out.log_std, out.logits, out.value);
    let (loss, parts) = clipped_ppo_objective(
        tape, policy, &cat_mask, a_move, &a_cat, logp_old, adv, ret, coefs,
    );
    (loss, parts, out, cat_mask)
}

/// PPO's coefficients: clip ε, entropy c_e (c_m on the move Gaussian), value c_v.
#[derive(Clone, Copy, Debug)]
pub struct PpoCoefs {
    /// Ratio clip ε.
    pub clip: f64,
    /// Entropy bonus c_e (on the user head's entropy, and on the move's when c_m = c_e).
    pub ent_coef: f64,
    /// Entropy bonus c_m on the move Gaussian.
    pub ent_coef_move: f64,
    /// Value-loss weight c_v.
    pub vf_coef: f64,
}

/// The clipped PPO objective (Schulman et al. 2017, eq. 7 + 9; SPEC §4) from a
/// policy's outputs `(mu [B,2], log_std [2], logits [B,U+1], value [B])` and the
/// stored joint action (`a_move [B,2]`, `a_cat [B]`, `logp_old [B]`), with the
/// advantages `adv [B]` and returns `ret [B]` already on the tape:
/// L = −mean(min(r·Â, clip(r, 1−ε, 1+ε)·Â)) − c_m·H_move − c_e·mean(H_user) + c_v·½·mean((V − R)²),
/// r = exp(log π(a) − log π_old(a)) (the ratio is used twice); with c_m = c_e (SPEC) the
/// entropy term is computed as −c_e·H, H = H_move + mean(H_user).
#[allow(clippy::too_many_arguments)]
pub fn clipped_ppo_objective<F: Scalar>(
    tape: &mut Tape<F>,
    policy: (Var, Var, Var, Var),
    cat_mask: &ArrayD<bool>,
    a_move: Var,
    a_cat: &[usize],
    logp_old: Var,
    adv: Var,
    ret: Var,
    coefs: PpoCoefs,
) -> (Var, PpoLossParts) {
    let (mu, log_std, logits, value) = policy;
    // new log-probability of the stored joint action
    let lp_move = dist::gaussian_log_prob_tape(tape, mu, log_std, a_move);
    let cat = dist::MaskedCategoricalTape::new(tape, logits, cat_mask);
    let lp_cat = cat.log_prob(tape, a_cat);
    let logp = tape.add(lp_move, lp_cat);
    // entropy (Gaussian part is state-independent: a scalar)
    let ent_g = dist::gaussian_entropy_tape(tape, log_std);
    let ent_c = cat.entropy(tape);
    let ent_c = tape.mean_all(ent_c);
    let ent = tape.add(ent_g, ent_c);
    let (pg, log_ratio) = clipped_surrogate(tape, logp, logp_old, adv, coefs.clip);
    // value loss ½ (V − R)²
    let dv = tape.sub(value, ret);
    let dv2 = tape.square(dv);
    let vl = tape.mean_all(dv2);
    let vl = tape.mul_scalar(vl, F::from_f64(0.5));
    // total
    let ent_term = if coefs.ent_coef_move == coefs.ent_coef {
        tape.mul_scalar(ent, F::from_f64(-coefs.ent_coef))
    } else {
        let move_term = tape.mul_scalar(ent_g, F::from_f64(-coefs.ent_coef_move));
        let user_term = tape.mul_scalar(ent_c, F::from_f64(-coefs.ent_coef));
        tape.add(move_term, user_term)
    };
    let v_term = tape.mul_scalar(vl, F::from_f64(coefs.vf_coef));
    let l = tape.add(pg, ent_term);
    let loss = tape.add(l, v_term);
    let (approx_kl, clip_frac) = ratio_diagnostics(tape.value(log_ratio), coefs.clip);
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

/// PPO's clipped surrogate (Schulman et al. 2017, eq. 7), negated for descent:
/// `L_pg = −mean(min(r·Â, clip(r, 1−ε, 1+ε)·Â))`, `r = exp(log π − log π_old)`
/// (the ratio node is used by both terms). `logp`, `logp_old`, `adv` are `[B]`.
/// Returns `(L_pg, log r)`; `log r` feeds [`ratio_diagnostics`].
pub fn clipped_surrogate<F: Scalar>(
    tape: &mut Tape<F>,
    logp: Var,
    logp_old: Var,
    adv: Var,
    clip: f64,
) -> (Var, Var) {
    let log_ratio = tape.sub(logp, logp_old);
    let ratio = tape.exp(log_ratio);
    let surr1 = tape.mul(ratio, adv);
    let clipped = tape.clamp(ratio, F::from_f64(1.0 - clip), F::from_f64(1.0 + clip));
    let surr2 = tape.mul(clipped, adv);
    let surr = tape.minimum(surr1, surr2);
    let pg = tape.mean_all(surr);
    (tape.neg(pg), log_ratio)
}

/// CleanRL's `approx_kl = mean((r − 1) − log r)` and the clip fraction
/// `mean(|r − 1| > ε)` from the values of `log r` (any shape).
pub fn ratio_diagnostics<F: Scalar>(log_ratio: &Array<F>, clip: f64) -> (f64, f64) {
    let (mut kl, mut cf) = (0.0, 0.0);
    for &x in log_ratio.iter() {
        let x = x.to_f64();
        kl += x.exp() - 1.0 - x;
        if (x.exp() - 1.0).abs() > clip {
            cf += 1.0;
        }
    }
    let n = log_ratio.len().max(1) as f64;
    (kl / n, cf / n)
}

/// Which loss an update minimises.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LossKind {
    /// The clipped PPO loss ([`ppo_loss_with`]).
    Ppo,
    /// Behaviour cloning of the stored actions ([`bc_loss_with`]; warm start).
    Bc,
    /// PPO plus `beta` × behaviour cloning of a teacher's actions
    /// ([`anchored_ppo_loss_with`]; the anchor after the warm start).
    PpoAnchored {
        /// Weight β of the imitation term.
        beta: f64,
    },
}

/// A teacher's action for every sample of a buffer (the anchor's targets),
/// `a_move [n, n_move]`, `a_cat [n]`.
#[derive(Clone, Debug, Default)]
pub struct TeacherActions<F> {
    /// `[n * n_move]`.
    pub a_move: Vec<F>,
    /// `[n]`.
    pub a_cat: Vec<usize>,
}

impl<F: Scalar> TeacherActions<F> {
    /// Drops all actions, keeps capacity.
    pub fn clear(&mut self) {
        self.a_move.clear();
        self.a_cat.clear();
    }
    /// Appends one teacher action.
    pub fn push(&mut self, a_move: &[F], a_cat: usize) {
        self.a_move.extend_from_slice(a_move);
        self.a_cat.push(a_cat);
    }
    /// Number of actions.
    pub fn len(&self) -> usize {
        self.a_cat.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.a_cat.is_empty()
    }
    /// Teacher action `i` as (`[n_move]`, choice).
    pub fn get(&self, i: usize) -> (&[F], usize) {
        let w = self.a_move.len() / self.a_cat.len().max(1);
        (&self.a_move[i * w..(i + 1) * w], self.a_cat[i])
    }
    /// The actions of samples `idx`: (`[B, n_move]`, `[B]`).
    pub fn gather(&self, idx: &[usize]) -> (Array<F>, Vec<usize>) {
        let w = self.a_move.len() / self.a_cat.len().max(1);
        let mut mv = Vec::with_capacity(w * idx.len());
        let mut cat = Vec::with_capacity(idx.len());
        for &i in idx {
            mv.extend_from_slice(&self.a_move[i * w..(i + 1) * w]);
            cat.push(self.a_cat[i]);
        }
        let mv = Array::from_shape_vec(IxDyn(&[idx.len(), w]), mv).expect("gathered shape");
        (mv, cat)
    }
}

/// The imitation term of the anchor: `½·mean Σ_d (a_d − μ_d)² − mean log π_cat(a_cat)`
/// (Gaussian log-likelihood at unit std, so `log_std` gets no gradient).
fn imitation_term<F: Scalar>(
    tape: &mut Tape<F>,
    mu: Var,
    cat: &dist::MaskedCategoricalTape,
    a_move: Var,
    a_cat: &[usize],
) -> Var {
    let d = tape.sub(a_move, mu);
    let d2 = tape.square(d);
    let d2 = tape.sum_axis(d2, 1, false);
    let mv = tape.mean_all(d2);
    let mv = tape.mul_scalar(mv, F::from_f64(0.5));
    let lp_cat = cat.log_prob(tape, a_cat);
    let ce = tape.mean_all(lp_cat);
    let ce = tape.neg(ce);
    tape.add(mv, ce)
}

/// The anchored loss: the clipped PPO loss of [`ppo_loss_with`] on the sampled
/// actions plus `beta` × the imitation term on the teacher's actions
/// (`t_move [B, n_move]`, `t_cat [B]`), one forward for both. `policy_loss`
/// reports the PPO surrogate only.
pub fn anchored_ppo_loss_with<F: Scalar>(
    tape: &mut Tape<F>,
    vars: &[Var],
    mb: Minibatch<F>,
    teacher: (Array<F>, Vec<usize>),
    beta: f64,
    cfg: &PpoConfig,
    forward: impl FnOnce(&mut Tape<F>, &[Var], PolicyInputs<F>) -> PolicyOutputs,
) -> (Var, PpoLossParts) {
    let (ppo, mut parts, out, cat_mask) = ppo_loss_and_outputs(tape, vars, mb, cfg, forward);
    let t_move = tape.constant(teacher.0);
    let cat = dist::MaskedCategoricalTape::new(tape, out.logits, &cat_mask);
    let im = imitation_term(tape, out.mu, &cat, t_move, &teacher.1);
    let im = tape.mul_scalar(im, F::from_f64(beta));
    let loss = tape.add(ppo, im);
    parts.loss = tape.scalar(loss).to_f64();
    (loss, parts)
}

/// Behaviour-cloning loss of minibatch `mb` (the warm start of docs/TUNING.md):
/// `L = ½·mean Σ_d (a_d − μ_d)² − mean log π_cat(a_cat) + c_v·½·mean((V − R)²)`.
/// The move term is the Gaussian log-likelihood at unit std, so `log_std` gets no
/// gradient (a clone would otherwise shrink the exploration noise). `policy_loss`
/// reports the two imitation terms, `entropy` the policy's entropy.
pub fn bc_loss_with<F: Scalar>(
    tape: &mut Tape<F>,
    vars: &[Var],
    mb: Minibatch<F>,
    cfg: &PpoConfig,
    forward: impl FnOnce(&mut Tape<F>, &[Var], PolicyInputs<F>) -> PolicyOutputs,
) -> (Var, PpoLossParts) {
    let Minibatch {
        inputs,
        cat_mask,
        a_move,
        a_cat,
        ret,
        ..
    } = mb;
    let out = forward(tape, vars, inputs);
    let a_move = tape.constant(a_move);
    let ret = tape.constant(ret);
    let cat = dist::MaskedCategoricalTape::new(tape, out.logits, &cat_mask);
    let pl = imitation_term(tape, out.mu, &cat, a_move, &a_cat);
    let ent_g = dist::gaussian_entropy_tape(tape, out.log_std);
    let ent_c = cat.entropy(tape);
    let ent_c = tape.mean_all(ent_c);
    let dv = tape.sub(out.value, ret);
    let dv2 = tape.square(dv);
    let vl = tape.mean_all(dv2);
    let vl = tape.mul_scalar(vl, F::from_f64(0.5));
    let v_term = tape.mul_scalar(vl, F::from_f64(cfg.vf_coef));
    let loss = tape.add(pl, v_term);
    let parts = PpoLossParts {
        loss: tape.scalar(loss).to_f64(),
        policy_loss: tape.scalar(pl).to_f64(),
        value_loss: tape.scalar(vl).to_f64(),
        entropy: tape.scalar(ent_g).to_f64() + tape.scalar(ent_c).to_f64(),
        approx_kl: 0.0,
        clip_frac: 0.0,
    };
    (loss, parts)
}

/// Averages over all minibatches of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PpoStats {
    /// The loss terms' means.
    #[serde(flatten)]
    pub parts: PpoLossParts,
    /// Mean global grad norm before clipping.
    pub grad_norm: f64,
    /// Minibatches processed.
    pub steps: usize,
}

/// A uniformly random permutation of `0..n` (Fisher–Yates).
pub fn permutation(n: usize, rng: &mut SmallRng, out: &mut Vec<usize>) {
    out.clear();
    out.extend(0..n);
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        out.swap(i, j);
    }
}

/// One PPO update of one agent on `buf`: `cfg.epochs` passes, each over a fresh
/// permutation cut into `cfg.minibatches` near-equal minibatches; per minibatch:
/// forward on `tape` (cleared and reused), backward, grad-norm clip, Adam step.
/// Deterministic given `rng`'s state.
pub fn ppo_update<F: Scalar>(
    net: &ActorCritic,
    store: &mut ParamStore<F>,
    adam: &mut Adam<F>,
    buf: &PpoBuffer<F>,
    cfg: &PpoConfig,
    rng: &mut SmallRng,
    tape: &mut Tape<F>,
) -> PpoStats {
    ppo_update_with(
        store,
        adam,
        buf,
        cfg,
        rng,
        tape,
        |tape, vars, _idx, inputs| net.forward_tape(tape, vars, inputs, cfg.gat_form()),
    )
}

/// [`ppo_update`] with the network forward supplied by the caller:
/// `forward(tape, vars, idx, inputs)` gets the minibatch's sample indices `idx`
/// into `buf` as well (for inputs kept beside the buffer, e.g. stored `z`).
pub fn ppo_update_with<F: Scalar>(
    store: &mut ParamStore<F>,
    adam: &mut Adam<F>,
    buf: &PpoBuffer<F>,
    cfg: &PpoConfig,
    rng: &mut SmallRng,
    tape: &mut Tape<F>,
    forward: impl FnMut(&mut Tape<F>, &[Var], &[usize], PolicyInputs<F>) -> PolicyOutputs,
) -> PpoStats {
    update_with_loss(
        store,
        adam,
        buf,
        cfg,
        rng,
        tape,
        LossKind::Ppo,
        None,
        forward,
    )
}

/// [`ppo_update_with`] minimising the loss `kind` (same epochs, minibatches,
/// grad-norm clip and Adam step).
#[allow(clippy::too_many_arguments)]
pub fn update_with_loss<F: Scalar>(
    store: &mut ParamStore<F>,
    adam: &mut Adam<F>,
    buf: &PpoBuffer<F>,
    cfg: &PpoConfig,
    rng: &mut SmallRng,
    tape: &mut Tape<F>,
    kind: LossKind,
    teacher: Option<&TeacherActions<F>>,
    mut forward: impl FnMut(&mut Tape<F>, &[Var], &[usize], PolicyInputs<F>) -> PolicyOutputs,
) -> PpoStats {
    let n = buf.len();
    let mut st = PpoStats::default();
    if n == 0 {
        return st;
    }
    let mut perm = Vec::with_capacity(n);
    for _ in 0..cfg.epochs {
        permutation(n, rng, &mut perm);
        let nmb = cfg.minibatches.clamp(1, n);
        for k in 0..nmb {
            let idx = &perm[k * n / nmb..(k + 1) * n / nmb];
            let mb = buf.minibatch(idx, cfg.norm_adv);
            tape.clear();
            let vars = store.to_tape(tape);
            let fwd = |t: &mut Tape<F>, v: &[Var], inputs| forward(t, v, idx, inputs);
            let (loss, parts) = match kind {
                LossKind::Ppo => ppo_loss_with(tape, &vars, mb, cfg, fwd),
                LossKind::Bc => bc_loss_with(tape, &vars, mb, cfg, fwd),
                LossKind::PpoAnchored { beta } => {
                    let t = teacher.expect("the anchored loss needs the teacher's actions");
                    assert_eq!(t.len(), n, "one teacher action per sample");
                    anchored_ppo_loss_with(tape, &vars, mb, t.gather(idx), beta, cfg, fwd)
                }
            };
            let mut grads = tape.backward(loss);
            let mut g = collect_grads(&mut grads, &vars, store);
            st.grad_norm += clip_grad_norm(&mut g, cfg.max_grad_norm);
            adam.step(store, &g);
            st.parts.add(&parts);
            st.steps += 1;
        }
    }
    let s = st.steps as f64;
    st.parts.div(s);
    st.grad_norm /= s;
    st
}
