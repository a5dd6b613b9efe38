//! The SPEC §3 per-UAV actor-critic (paper Fig. 5) as one module:
//! map CNN + feature MLP -> `g`, GAT×2 -> `z = [g ‖ gat2]`, tanh actor
//! (Gaussian mean, state-independent log-std, masked categorical logits) and tanh critic.
//!
//! Two paths: [`ActorCritic::forward_tape`] (training minibatch; received
//! messages are tape constants) and the no-tape inference pieces
//! ([`ActorCritic::encode_infer`], [`ActorCritic::gat_infer`], [`ActorCritic::heads_infer`],
//! [`ActorCritic::act_infer`]) that a rollout calls in the order of the
//! decentralised message passing.

use super::dist;
use super::encoder::{EncoderDims, EncoderNames, EncoderWorkspace, MapEncoder};
use super::gat::{GatForm, GatLayer, GatPre, GatScratch};
use super::layers::{Activation, Linear, Mlp};
use super::params::{ParamId, ParamStore};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::SeedableRng;

/// Widths of the network. [`Default`] is SPEC §3 (109,110 parameters);
/// tests use small widths.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActorCriticConfig {
    /// Map side `G` (input `[2, G, G]`).
    pub grid: usize,
    /// Map channels (visited cells, own cell).
    pub map_channels: usize,
    /// Channels of conv1 and conv2 (3×3, stride 2, pad 1).
    pub conv1: usize,
    pub conv2: usize,
    /// Width of the CNN's final linear layer.
    pub cnn_out: usize,
    /// Length of the non-map feature vector (57 with defaults).
    pub n_feat: usize,
    /// Width of both feature-MLP layers.
    pub mlp: usize,
    /// GAT heads and width.
    pub gat_heads: usize,
    pub gat_width: usize,
    /// Neighbour slots `K`.
    pub k_nb: usize,
    /// Hidden width of actor and critic.
    pub hidden: usize,
    /// Continuous action dims (movement).
    pub n_move: usize,
    /// Categorical choices `U_max + 1`.
    pub n_cat: usize,
}

impl Default for ActorCriticConfig {
    fn default() -> Self {
        ActorCriticConfig {
            grid: 16,
            map_channels: 2,
            conv1: 8,
            conv2: 16,
            cnn_out: 64,
            n_feat: 57,
            mlp: 64,
            gat_heads: 4,
            gat_width: 64,
            k_nb: 4,
            hidden: 64,
            n_move: 2,
            n_cat: 9,
        }
    }
}

impl ActorCriticConfig {
    /// Scalars [`ActorCritic::new`] allocates for this config, counted from the
    /// layer shapes without building it (the resource check of `algo::config`).
    pub fn num_params(&self) -> usize {
        let lin = |i: usize, o: usize| i * o + o;
        let (c1, c2) = (self.conv1, self.conv2);
        let (h, hw) = (self.hidden, self.gat_heads * self.gat_width);
        self.map_channels * c1 * 9
            + c1
            + c1 * c2 * 9
            + c2
            + lin(self.cnn_flat(), self.cnn_out)
            + lin(self.n_feat, self.mlp)
            + lin(self.mlp, self.mlp)
            + self.d_g() * hw
            + hw
            + self.gat_width * hw
            + hw
            + 2 * (lin(self.d_z(), h) + lin(h, h))
            + lin(h, self.n_move)
            + lin(h, self.n_cat)
            + self.n_move
            + lin(h, 1)
    }

    /// `g = [cnn ‖ mlp]` width (128).
    pub fn d_g(&self) -> usize {
        self.cnn_out + self.mlp
    }
    /// `z = [g ‖ gat2]` width (192).
    pub fn d_z(&self) -> usize {
        self.d_g() + self.gat_width
    }
    /// Map side after conv1 and conv2.
    pub fn conv_sides(&self) -> (usize, usize) {
        self.encoder_dims().conv_sides()
    }
    /// Flattened CNN feature length (256).
    pub fn cnn_flat(&self) -> usize {
        self.encoder_dims().cnn_flat()
    }
    /// The encoder's sizes.
    pub fn encoder_dims(&self) -> EncoderDims {
        EncoderDims {
            map_channels: self.map_channels,
            grid: self.grid,
            conv1: self.conv1,
            conv2: self.conv2,
            cnn_out: self.cnn_out,
            n_feat: self.n_feat,
            mlp: self.mlp,
        }
    }
    /// Length of one map `[channels, G, G]`.
    pub fn map_len(&self) -> usize {
        self.map_channels * self.grid * self.grid
    }
}

/// Tensor names of the encoder's layers.
const ENCODER_NAMES: EncoderNames = EncoderNames {
    conv1: "enc.conv1",
    conv2: "enc.conv2",
    cnn_fc: "enc.fc",
    feat: "feat",
};

/// Orthogonal gains (SPEC §3).
pub const GAIN_HIDDEN: f64 = std::f64::consts::SQRT_2;
pub const GAIN_POLICY: f64 = 0.01;
pub const GAIN_VALUE: f64 = 1.0;

/// The network's layers (ids into its [`ParamStore`]).
#[derive(Clone, Debug)]
pub struct ActorCritic {
    pub cfg: ActorCriticConfig,
    /// Map CNN + feature MLP (`enc.conv1`, `enc.conv2`, `enc.fc`, `feat.*`).
    pub enc: MapEncoder,
    pub gat1: GatLayer,
    pub gat2: GatLayer,
    pub actor: Mlp,
    pub mu: Linear,
    pub logits: Linear,
    pub log_std: ParamId,
    pub critic: Mlp,
    pub value: Linear,
}

/// Minibatch inputs of the tape path.
#[derive(Clone, Debug)]
pub struct PolicyInputs<F: Scalar> {
    /// `[B, 2, G, G]`.
    pub maps: Array<F>,
    /// `[B, n_feat]`.
    pub feats: Array<F>,
    /// Round-1 messages received `[B, K, d_g]` (neighbours' `g`).
    pub msg1: Array<F>,
    /// Round-2 messages received `[B, K, gat_width]` (neighbours' layer-1 outputs).
    pub msg2: Array<F>,
    /// `[B, K]`, true = neighbour slot present.
    pub nb_mask: ArrayD<bool>,
}

/// Outputs of the tape path.
#[derive(Clone, Copy, Debug)]
pub struct PolicyOutputs {
    /// Gaussian mean `[B, n_move]`.
    pub mu: Var,
    /// Categorical logits `[B, n_cat]` (unmasked).
    pub logits: Var,
    /// Critic `[B]`.
    pub value: Var,
    /// The log-std leaf `[n_move]`.
    pub log_std: Var,
    /// `g [B, d_g]` and `z [B, d_z]` (for tests and the `store = "z"` ablation).
    pub g: Var,
    pub z: Var,
}

impl ActorCritic {
    /// Builds the layers into a fresh store, initialised from `seed`
    /// (orthogonal √2 hidden / 0.01 policy / 1 value, zero biases, GAT `a ~ N(0, 0.1²)`,
    /// log-std 0).
    pub fn new<F: Scalar>(cfg: ActorCriticConfig, seed: u64) -> (Self, ParamStore<F>) {
        let mut rng = SmallRng::seed_from_u64(seed);
        let mut s = ParamStore::new();
        let r = &mut rng;
        let enc = MapEncoder::new(&mut s, ENCODER_NAMES, cfg.encoder_dims(), GAIN_HIDDEN, r);
        let gat1 = GatLayer::new(&mut s, "gat1", cfg.d_g(), cfg.gat_heads, cfg.gat_width, r);
        let gat2 = GatLayer::new(
            &mut s,
            "gat2",
            cfg.gat_width,
            cfg.gat_heads,
            cfg.gat_width,
            r,
        );
        let actor = Mlp::new(
            &mut s,
            "actor",
            &[cfg.d_z(), cfg.hidden, cfg.hidden],
            Activation::Tanh,
            GAIN_HIDDEN,
            r,
        );
        let mu = Linear::new(&mut s, "actor.mu", cfg.hidden, cfg.n_move, GAIN_POLICY, r);
        let logits = Linear::new(
            &mut s,
            "actor.logits",
            cfg.hidden,
            cfg.n_cat,
            GAIN_POLICY,
            r,
        );
        let log_std = s.add("actor.log_std", Array::zeros(IxDyn(&[cfg.n_move])));
        let critic = Mlp::new(
            &mut s,
            "critic",
            &[cfg.d_z(), cfg.hidden, cfg.hidden],
            Activation::Tanh,
            GAIN_HIDDEN,
            r,
        );
        let value = Linear::new(&mut s, "critic.v", cfg.hidden, 1, GAIN_VALUE, r);
        let net = ActorCritic {
            cfg,
            enc,
            gat1,
            gat2,
            actor,
            mu,
            logits,
            log_std,
            critic,
            value,
        };
        (net, s)
    }

    /// The layers only (ids are the same for every store built from `cfg`).
    pub fn layout(cfg: ActorCriticConfig) -> Self {
        Self::new::<f32>(cfg, 0).0
    }

    // ------------------------------------------------------------ tape path

    /// Encoder on the tape: `maps [B,2,G,G]`, `feats [B,n_feat]` -> `g [B, d_g]`.
    pub fn encode_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        maps: Var,
        feats: Var,
    ) -> Var {
        self.enc.forward_tape(tape, vars, maps, feats)
    }

    /// Actor and critic heads on the tape: `z [B, d_z]` -> `(mu [B,2], logits [B,9], value [B])`.
    pub fn heads_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        z: Var,
    ) -> (Var, Var, Var) {
        let b = tape.shape(z)[0];
        let ha = self.actor.forward_tape(tape, vars, z);
        let mu = self.mu.forward_tape(tape, vars, ha);
        let logits = self.logits.forward_tape(tape, vars, ha);
        let hc = self.critic.forward_tape(tape, vars, z);
        let v = self.value.forward_tape(tape, vars, hc);
        let v = tape.reshape(v, &[b]);
        (mu, logits, v)
    }

    /// The whole network on a minibatch (`vars` = [`ParamStore::to_tape`] of this
    /// network's store). Received messages go on the tape as constants, so the
    /// loss reaches only this agent's parameters (SPEC §3).
    pub fn forward_tape<F: Scalar>(
        &self,
        tape: &mut Tape<F>,
        vars: &[Var],
        inputs: PolicyInputs<F>,
        form: GatForm,
    ) -> PolicyOutputs {
        let PolicyInputs {
            maps,
            feats,
            msg1,
            msg2,
            nb_mask,
        } = inputs;
        let maps = tape.constant(maps);
        let feats = tape.constant(feats);
        let msg1 = tape.constant(msg1);
        let msg2 = tape.constant(msg2);
        let g = self.encode_tape(tape, vars, maps, feats);
        let h1 = self.gat1.forward_tape(tape, vars, g, msg1, &nb_mask, form);
        let h2 = self.gat2.forward_tape(tape, vars, h1, msg2, &nb_mask, form);
        let z = tape.concat(&[g, h2], 1);
        let (mu, logits, value) = self.heads_tape(tape, vars, z);
        PolicyOutputs {
            mu,
            logits,
            value,
            log_std: vars[self.log_std],
            g,
            z,
        }
    }

    // ------------------------------------------------------------ inference path

    /// Scratch buffers for every inference call of this network (allocate once, reuse).
    pub fn workspace<F: Scalar>(&self) -> InferWorkspace<F> {
        let c = &self.cfg;
        InferWorkspace {
            enc: self.enc.workspace(),
            gat: self.gat1.scratch(c.k_nb),
            gat2: self.gat2.scratch(c.k_nb),
            z: vec![F::zero(); c.d_z()],
            actor: self.actor.buffers(),
            critic: self.critic.buffers(),
            mu: vec![F::zero(); c.n_move],
            logits: vec![F::zero(); c.n_cat],
            log_probs: vec![F::zero(); c.n_cat],
        }
    }

    /// Factored-GAT precomputation for frozen weights (recompute after each update).
    pub fn precompute<F: Scalar>(&self, store: &ParamStore<F>) -> InferPre<F> {
        InferPre {
            gat1: self.gat1.precompute(store),
            gat2: self.gat2.precompute(store),
        }
    }

    /// Encoder of one sample: `map [2*G*G]`, `feats [n_feat]` -> `out_g [d_g]`
    /// (the round-1 message). No allocation.
    pub fn encode_infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut InferWorkspace<F>,
        map: &[F],
        feats: &[F],
        out_g: &mut [F],
    ) {
        self.enc.infer(store, &mut ws.enc, map, feats, out_g);
    }

    /// GAT layer `layer` (1 or 2) of one sample: `x_self [d]`, `x_nb [K*d]`,
    /// `nb_mask [K]` -> `out [gat_width]`. Factored form when `pre` is given, else direct.
    #[allow(clippy::too_many_arguments)]
    pub fn gat_infer<F: Scalar>(
        &self,
        layer: usize,
        store: &ParamStore<F>,
        pre: Option<&InferPre<F>>,
        ws: &mut InferWorkspace<F>,
        x_self: &[F],
        x_nb: &[F],
        nb_mask: &[bool],
        out: &mut [F],
    ) {
        let (gat, p, scratch) = match layer {
            1 => (&self.gat1, pre.map(|p| &p.gat1), &mut ws.gat),
            2 => (&self.gat2, pre.map(|p| &p.gat2), &mut ws.gat2),
            _ => panic!("GAT layer is 1 or 2, got {layer}"),
        };
        let form = if p.is_some() {
            GatForm::Factored
        } else {
            GatForm::Direct
        };
        gat.infer(store, p, form, x_self, x_nb, nb_mask, scratch, out);
    }

    /// Heads of one sample: `g [d_g]`, `h2 [gat_width]` -> `out_mu [n_move]`,
    /// `out_logits [n_cat]`; returns the value. No allocation.
    pub fn heads_infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut InferWorkspace<F>,
        g: &[F],
        h2: &[F],
        out_mu: &mut [F],
        out_logits: &mut [F],
    ) -> F {
        let dg = self.cfg.d_g();
        ws.z[..dg].copy_from_slice(&g[..dg]);
        ws.z[dg..].copy_from_slice(&h2[..self.cfg.gat_width]);
        let ha = self.actor.infer(store, &ws.z, &mut ws.actor);
        self.mu.infer(store, ha, out_mu);
        self.logits.infer(store, ha, out_logits);
        let hc = self.critic.infer(store, &ws.z, &mut ws.critic);
        let mut v = [F::zero()];
        self.value.infer(store, hc, &mut v);
        v[0]
    }

    /// Heads + sampling of one sample: Gaussian move into `out_move [n_move]` and a
    /// user choice from the masked categorical (`cat_mask [n_cat]`; a masked choice
    /// is never drawn). Returns choice, `log π(move) + log π(choice)` and the value;
    /// `ws.last_mu()` / `ws.last_log_probs()` hold the distribution afterwards.
    #[allow(clippy::too_many_arguments)]
    pub fn act_infer<F: Scalar>(
        &self,
        store: &ParamStore<F>,
        ws: &mut InferWorkspace<F>,
        g: &[F],
        h2: &[F],
        cat_mask: &[bool],
        rng: &mut SmallRng,
        out_move: &mut [F],
    ) -> ActOut<F> {
        let mut mu = std::mem::take(&mut ws.mu);
        let mut logits = std::mem::take(&mut ws.logits);
        let mut lp = std::mem::take(&mut ws.log_probs);
        let value = self.heads_infer(store, ws, g, h2, &mut mu, &mut logits);
        dist::masked_log_softmax(&logits, cat_mask, &mut lp);
        let log_std = store.slice(self.log_std);
        dist::gaussian_sample(&mu, log_std, rng, out_move);
        let choice = dist::categorical_sample(&lp, cat_mask, rng);
        let logp = dist::gaussian_log_prob(out_move, &mu, log_std) + lp[choice];
        ws.mu = mu;
        ws.logits = logits;
        ws.log_probs = lp;
        ActOut {
            choice,
            logp,
            value,
        }
    }
}

/// Result of [`ActorCritic::act_infer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActOut<F> {
    /// Categorical choice (0 = serve nobody).
    pub choice: usize,
    /// Joint log-probability of the move and the choice.
    pub logp: F,
    /// Critic value.
    pub value: F,
}

/// Preallocated scratch of the inference path (one per thread).
#[derive(Clone, Debug)]
pub struct InferWorkspace<F> {
    enc: EncoderWorkspace<F>,
    gat: GatScratch<F>,
    gat2: GatScratch<F>,
    z: Vec<F>,
    actor: Vec<Vec<F>>,
    critic: Vec<Vec<F>>,
    mu: Vec<F>,
    logits: Vec<F>,
    log_probs: Vec<F>,
}

impl<F: Scalar> InferWorkspace<F> {
    /// Gaussian mean of the last [`ActorCritic::act_infer`].
    pub fn last_mu(&self) -> &[F] {
        &self.mu
    }
    /// Raw logits of the last [`ActorCritic::act_infer`].
    pub fn last_logits(&self) -> &[F] {
        &self.logits
    }
    /// Masked log-probabilities of the last [`ActorCritic::act_infer`] (masked: −∞).
    pub fn last_log_probs(&self) -> &[F] {
        &self.log_probs
    }
}

/// Factored-GAT precomputation of both layers ([`ActorCritic::precompute`]).
#[derive(Clone, Debug)]
pub struct InferPre<F> {
    pub gat1: GatPre<F>,
    pub gat2: GatPre<F>,
}
