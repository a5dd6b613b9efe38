//! A whole run's configuration: `{"env": {...}, "algo": {...}, "train": {...}, "eval": {...}}`.
//!
//! Every hyper-parameter is named once here (or in the section type it lives
//! beside: [`EnvConfig`], [`PpoConfig`]) with its default; every field is
//! optional in a file, unknown fields are errors, and [`RunConfig::validate`]
//! names the bad field and its allowed range.
//!
//! `--algo` presets ([`AlgoConfig::preset`]) only set fields, so the resolved
//! config (what `manifest.json` records) says everything about a run:
//!
//! | preset | `eps.gat` | `eps.share_experience` | `eps.gossip` |
//! |---|---|---|---|
//! | `gat-eps-ppo` (Algorithm 1) | true | true | uniform |
//! | `eps-ppo` | false | true | uniform |
//! | `ps-ppo` | false | false | uniform |
//! | `ippo` | false | false | none |
//!
//! Resolution order: defaults → preset of the algorithm (the `--algo` flag, else
//! the file's `algo.name`, else `gat-eps-ppo`) → the file's fields → flags.

use super::maddpg::MaddpgConfig;
use super::mappo::MappoConfig;
use super::ppo::PpoConfig;
use crate::env::config::{
    check_f64, check_usize, echo, from_value_named, overlay_json, MemoryError, MemoryEstimate,
};
use crate::env::{ConfigError, EnvConfig};
use crate::nn::ActorCriticConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value;

fn err(field: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        field: field.into(),
        message: message.into(),
    }
}

/// The `--algo` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlgoName {
    /// Algorithm 1: GAT, experience sharing, gossip.
    GatEpsPpo,
    /// EPS-PPO without the GAT.
    EpsPpo,
    /// Parameter sharing (gossip) only.
    PsPpo,
    /// Independent PPO.
    Ippo,
    /// Shared actor, centralised critic (other module).
    Mappo,
    /// MADDPG (other module).
    Maddpg,
}

impl AlgoName {
    /// The `algo.*` sections this learner reads; the others ride along in its
    /// config unused.
    pub fn sections(self) -> &'static [&'static str] {
        match self {
            AlgoName::GatEpsPpo | AlgoName::EpsPpo | AlgoName::PsPpo | AlgoName::Ippo => {
                &["eps", "ppo"]
            }
            AlgoName::Mappo => &["mappo"],
            AlgoName::Maddpg => &["maddpg"],
        }
    }

    /// All names, in `--help` order.
    pub const ALL: [AlgoName; 6] = [
        AlgoName::GatEpsPpo,
        AlgoName::EpsPpo,
        AlgoName::PsPpo,
        AlgoName::Ippo,
        AlgoName::Mappo,
        AlgoName::Maddpg,
    ];

    /// The `--algo` spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            AlgoName::GatEpsPpo => "gat-eps-ppo",
            AlgoName::EpsPpo => "eps-ppo",
            AlgoName::PsPpo => "ps-ppo",
            AlgoName::Ippo => "ippo",
            AlgoName::Mappo => "mappo",
            AlgoName::Maddpg => "maddpg",
        }
    }

    /// Parses an `--algo` value; the error lists the allowed names.
    pub fn parse(s: &str) -> Result<AlgoName, ConfigError> {
        Self::ALL
            .into_iter()
            .find(|a| a.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|a| a.as_str()).collect();
                err(
                    "algo.name",
                    format!("unknown algorithm `{s}`; allowed: {}", names.join(", ")),
                )
            })
    }

    /// True for the [`super::eps_ppo::EpsPpo`] family.
    pub fn is_eps_family(&self) -> bool {
        matches!(
            self,
            AlgoName::GatEpsPpo | AlgoName::EpsPpo | AlgoName::PsPpo | AlgoName::Ippo
        )
    }
}

/// Gossip after each update (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GossipMode {
    /// No averaging (IPPO).
    None,
    /// Algorithm 1: plain mean over {m} ∪ N_m.
    Uniform,
    /// Metropolis–Hastings weights on the symmetrised graph (mean-preserving).
    Metropolis,
}

impl GossipMode {
    /// The [`super::gossip::GossipWeights`] of this mode (`None` for no gossip).
    pub fn weights(&self) -> Option<super::gossip::GossipWeights> {
        match self {
            GossipMode::None => None,
            GossipMode::Uniform => Some(super::gossip::GossipWeights::Uniform),
            GossipMode::Metropolis => Some(super::gossip::GossipWeights::Metropolis),
        }
    }
}

/// How a sampled move `u ~ N(μ, σ²)` becomes the action the env gets (docs/ALGORITHMS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MoveDist {
    /// `a = u`; the env clips it to `[−1, 1]²` (SPEC). The mean action is `μ`.
    #[default]
    Clipped,
    /// `a = tanh(u)`, a bounded move. The buffer keeps `u`: `π(a) = N(u)·|det ∂a/∂u|⁻¹`
    /// and the Jacobian does not depend on the weights, so the PPO ratio of `a`
    /// is the Gaussian ratio of `u`. The mean action is `tanh(μ)`.
    Tanh,
}

impl MoveDist {
    /// The env action of one move component `u`.
    #[inline]
    pub fn action(self, u: f32) -> f32 {
        match self {
            MoveDist::Clipped => u,
            MoveDist::Tanh => u.tanh(),
        }
    }
}

/// What a buffer sample holds as the network input (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StoreMode {
    /// Raw observation + received messages; z recomputed with current weights (default).
    Inputs,
    /// z as computed when sampled (the paper's literal reading; freezes encoder and GAT).
    Z,
}

/// Network widths (SPEC §3). The input sizes (map side, features, neighbour
/// slots, user choices) come from the env config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    /// conv1 / conv2 channels (3×3, stride 2, pad 1).
    pub conv1: usize,
    pub conv2: usize,
    /// CNN output width.
    pub cnn_out: usize,
    /// Feature-MLP width (both layers).
    pub mlp: usize,
    /// GAT heads and width.
    pub gat_heads: usize,
    pub gat_width: usize,
    /// Actor / critic hidden width.
    pub hidden: usize,
}

impl Default for NetConfig {
    fn default() -> Self {
        let d = ActorCriticConfig::default();
        NetConfig {
            conv1: d.conv1,
            conv2: d.conv2,
            cnn_out: d.cnn_out,
            mlp: d.mlp,
            gat_heads: d.gat_heads,
            gat_width: d.gat_width,
            hidden: d.hidden,
        }
    }
}

impl NetConfig {
    /// The actor-critic for env `env`: map `[2, G, G]`, `F` features, `K` neighbour
    /// slots, `U_max + 1` user choices, 2 move dims.
    pub fn actor_critic(&self, env: &EnvConfig) -> ActorCriticConfig {
        ActorCriticConfig {
            grid: env.obs.grid_size,
            map_channels: 2,
            conv1: self.conv1,
            conv2: self.conv2,
            cnn_out: self.cnn_out,
            n_feat: env.feature_dim(),
            mlp: self.mlp,
            gat_heads: self.gat_heads,
            gat_width: self.gat_width,
            k_nb: env.obs.num_neighbours,
            hidden: self.hidden,
            n_move: 2,
            n_cat: env.obs.max_users + 1,
        }
    }
}

/// The EPS-PPO family's switches (SPEC §4, Algorithm 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpsConfig {
    /// Two GAT rounds of message passing (false: z = [g ‖ 0], messages unused).
    pub gat: bool,
    /// D_m also receives each slot's samples of m's current neighbours.
    pub share_experience: bool,
    /// Parameter averaging with the current neighbours after every update.
    pub gossip: GossipMode,
    /// Sample content: `inputs` (default) or `z` (paper-literal ablation).
    pub store: StoreMode,
    /// Update every n slots (bootstrapping the cut); `null` = at episode end (default).
    pub update_every_slots: Option<usize>,
    /// Seed of the one initialisation every UAV starts from (mixed with `train.seed`,
    /// so runs with different seeds start from different weights).
    pub init_seed: u64,
    /// Network widths.
    pub net: NetConfig,
    /// Initial value of the move distribution's state-independent log-std (SPEC: 0).
    pub init_log_std: f64,
    /// How the sampled move becomes the env action: `clipped` (SPEC) or `tanh`.
    pub move_dist: MoveDist,
    /// Scheduled move log-std (docs/TUNING.md): `null` = learned (SPEC); a value v =
    /// not learned, episode e of an E-episode run (`train.episodes`) explores with
    /// log-std `init_log_std + (v − init_log_std) · min(1, e / E)`; with
    /// `log_std_decay_start` S > 0, `… · clamp((e − S) / (E − S), 0, 1)`.
    pub final_log_std: Option<f64>,
    /// S, the episode the `final_log_std` schedule starts falling at (0 = from the
    /// start; docs/TUNING.md, session 7). Until then the log-std is `init_log_std`.
    pub log_std_decay_start: usize,
    /// Imitation warm start (docs/TUNING.md, reported apart from pure RL): the first
    /// this-many training episodes are flown by the local greedy heuristic (each UAV
    /// from its own observation) and the update is behaviour cloning of its actions
    /// ([`super::ppo::bc_loss_with`]) plus the value loss; PPO afterwards. 0 = pure RL.
    pub warm_start_episodes: usize,
    /// Weight β of the imitation anchor (docs/TUNING.md): after the warm start,
    /// the PPO loss gets `+ β · bc` against the local greedy heuristic's action on
    /// each sample's observation ([`super::ppo::anchored_ppo_loss_with`]). 0 = off.
    pub anchor_coef: f64,
    /// The anchor's β falls linearly to 0 over this many episodes after the warm
    /// start; 0 = constant β.
    pub anchor_decay_episodes: usize,
    /// The heuristic the warm start clones and the anchor pulls towards
    /// ([`super::distill::Teacher`]): `greedy` (default), `voronoi-greedy`, `oracle`.
    pub teacher: super::distill::Teacher,
    /// DAgger ([`super::distill`]): from warm-start episode k on, the student flies
    /// its deterministic action and the teacher only labels; `null` = the teacher
    /// flies the whole warm start (default).
    pub dagger_start: Option<usize>,
}

impl Default for EpsConfig {
    fn default() -> Self {
        EpsConfig {
            gat: true,
            share_experience: true,
            gossip: GossipMode::Uniform,
            store: StoreMode::Inputs,
            update_every_slots: None,
            init_seed: 0,
            net: NetConfig::default(),
            init_log_std: 0.0,
            move_dist: MoveDist::Clipped,
            final_log_std: None,
            log_std_decay_start: 0,
            warm_start_episodes: 0,
            anchor_coef: 0.0,
            anchor_decay_episodes: 0,
            teacher: super::distill::Teacher::Greedy,
            dagger_start: None,
        }
    }
}

/// The learner section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlgoConfig {
    /// Which learner (`--algo`).
    pub name: AlgoName,
    /// EPS-PPO family switches and network widths.
    pub eps: EpsConfig,
    /// PPO hyper-parameters (SPEC §4 defaults).
    pub ppo: PpoConfig,
    /// MAPPO's hyper-parameters (`--algo mappo`).
    pub mappo: MappoConfig,
    /// MADDPG's hyper-parameters (`--algo maddpg`; openai/maddpg defaults).
    pub maddpg: MaddpgConfig,
}

impl Default for AlgoConfig {
    fn default() -> Self {
        AlgoConfig::preset(AlgoName::GatEpsPpo)
    }
}

impl AlgoConfig {
    /// The defaults with the preset of `name` applied (see the module table).
    pub fn preset(name: AlgoName) -> AlgoConfig {
        let mut eps = EpsConfig::default();
        match name {
            AlgoName::GatEpsPpo | AlgoName::Mappo | AlgoName::Maddpg => {}
            AlgoName::EpsPpo => eps.gat = false,
            AlgoName::PsPpo => {
                eps.gat = false;
                eps.share_experience = false;
            }
            AlgoName::Ippo => {
                eps.gat = false;
                eps.share_experience = false;
                eps.gossip = GossipMode::None;
            }
        }
        AlgoConfig {
            name,
            eps,
            ppo: PpoConfig::default(),
            mappo: MappoConfig::default(),
            maddpg: MaddpgConfig::default(),
        }
    }
}

/// The training loop (`algo::train`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Episodes E_max (Table II: 900).
    pub episodes: usize,
    /// Master seed: episode k plays env seed `episode_seed(seed, k)`.
    pub seed: u64,
    /// Worker threads for the per-agent updates (and, EPS-PPO family, each slot's
    /// per-UAV inference); 0 = available cores. Results do not depend on it.
    pub threads: usize,
    /// Checkpoint every this many episodes (and at the end).
    pub checkpoint_every: usize,
    /// Plain progress line every this many episodes (when stderr is not a terminal).
    pub log_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 900,
            seed: 0,
            threads: 0,
            checkpoint_every: 50,
            log_every: 10,
        }
    }
}

impl TrainConfig {
    /// `threads`, with 0 resolved to the available cores.
    pub fn resolved_threads(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }
}

/// Testing a policy (`algo::evaluate`, `uavmec eval`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Test episodes (Fig. 11–13: 400).
    pub episodes: usize,
    /// Gaussian mean and argmax of the masked logits (true) or sampled actions.
    pub deterministic: bool,
    /// Eval episode k plays env seed `episode_seed(train.seed + seed_offset, k)`,
    /// so test episodes are never training episodes.
    pub seed_offset: u64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            episodes: 400,
            deterministic: true,
            seed_offset: 1_000_000,
        }
    }
}

/// A whole run's configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The environment (Table II, SPEC §1–2).
    pub env: EnvConfig,
    /// The learner.
    pub algo: AlgoConfig,
    /// The training loop.
    pub train: TrainConfig,
    /// Evaluation.
    pub eval: EvalConfig,
}

impl RunConfig {
    /// Parses a config file's text over the defaults (preset of the file's
    /// `algo.name`); every error names its field.
    pub fn from_json_str(text: &str) -> Result<RunConfig, ConfigError> {
        let v = parse_file(text)?;
        RunConfig::resolve(Some(&v), None)
    }

    /// Reads and parses a config file.
    pub fn load(path: &std::path::Path) -> Result<RunConfig, ConfigError> {
        RunConfig::resolve(Some(&read_file(path)?), None)
    }

    /// Defaults → preset of `algo` (else the file's `algo.name`, else
    /// `gat-eps-ppo`) → `file`'s fields; then `algo.name = algo`; validated.
    pub fn resolve(file: Option<&Value>, algo: Option<AlgoName>) -> Result<RunConfig, ConfigError> {
        let file_name = match file.and_then(|f| f.get("algo")).and_then(|a| a.get("name")) {
            None => None,
            Some(Value::String(s)) => Some(AlgoName::parse(s)?),
            Some(other) => {
                return Err(err(
                    "algo.name",
                    format!("must be a string, got {}", echo(other)),
                ))
            }
        };
        let name = algo.or(file_name).unwrap_or(AlgoName::GatEpsPpo);
        let base = RunConfig {
            algo: AlgoConfig::preset(name),
            ..RunConfig::default()
        };
        let mut cfg = match file {
            Some(f) => base.overlay(f)?,
            None => base,
        };
        cfg.algo.name = name;
        cfg.validate()?;
        Ok(cfg)
    }

    /// This config with `file`'s fields laid over it (objects merged key by key,
    /// [`overlay_json`]), deserialised once: an unknown field or a wrong type is
    /// named by its dotted path from serde's own ([`from_value_named`]); validated.
    pub fn overlay(&self, file: &Value) -> Result<RunConfig, ConfigError> {
        if !file.is_object() {
            return Err(err(
                "<file>",
                "must be a JSON object like {\"env\": {...}, \"algo\": {...}}",
            ));
        }
        let mut merged = self.to_value();
        overlay_json(&mut merged, file);
        let out: RunConfig = from_value_named(merged, "")?;
        out.validate()?;
        Ok(out)
    }

    /// Checks every field against its allowed range; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate()?;
        let a = &self.algo;
        a.mappo.validate()?;
        a.maddpg.validate()?;
        let e = &a.eps;
        if let Some(n) = e.update_every_slots {
            check_usize("algo.eps.update_every_slots", n, 1, 1_000_000)?;
        }
        check_f64("algo.eps.anchor_coef", e.anchor_coef, 0.0, 1e6, false)?;
        if e.move_dist == MoveDist::Tanh && (e.warm_start_episodes > 0 || e.anchor_coef > 0.0) {
            return Err(err(
                "algo.eps.move_dist",
                "must be \"clipped\" with a warm start or an anchor (the teacher's actions are clipped moves)",
            ));
        }
        check_f64("algo.eps.init_log_std", e.init_log_std, -10.0, 2.0, false)?;
        if let Some(v) = e.final_log_std {
            check_f64("algo.eps.final_log_std", v, -10.0, 2.0, false)?;
        }
        check_usize(
            "algo.eps.log_std_decay_start",
            e.log_std_decay_start,
            0,
            1_000_000_000,
        )?;
        check_usize(
            "algo.eps.anchor_decay_episodes",
            e.anchor_decay_episodes,
            0,
            100_000_000,
        )?;
        if let Some(k) = e.dagger_start {
            check_usize("algo.eps.dagger_start", k, 0, 100_000_000)?;
        }
        let n = &e.net;
        for (f, v) in [
            ("conv1", n.conv1),
            ("conv2", n.conv2),
            ("cnn_out", n.cnn_out),
            ("mlp", n.mlp),
            ("gat_heads", n.gat_heads),
            ("gat_width", n.gat_width),
            ("hidden", n.hidden),
        ] {
            check_usize(&format!("algo.eps.net.{f}"), v, 1, 65_536)?;
        }
        a.ppo.validate_in("algo.ppo")?;
        let t = &self.train;
        check_usize("train.episodes", t.episodes, 1, 100_000_000)?;
        check_usize("train.threads", t.threads, 0, 1024)?;
        check_usize("train.checkpoint_every", t.checkpoint_every, 1, 100_000_000)?;
        check_usize("train.log_every", t.log_every, 1, 100_000_000)?;
        check_usize("eval.episodes", self.eval.episodes, 1, 100_000_000)?;
        Ok(())
    }

    /// Estimated memory of this config (docs/RUNS.md, "Resource check"): the
    /// world, the learner's networks with their Adam state, and when `training`
    /// its rollout buffer, one update's tape per thread and MADDPG's replay.
    /// An estimate from the shapes, allocating nothing.
    pub fn memory_estimate(&self, training: bool) -> MemoryEstimate {
        let env = &self.env;
        let (m, t) = (env.num_uavs as f64, env.num_slots as f64);
        let (g, f) = (env.obs.grid_size as f64, env.feature_dim() as f64);
        let k = env.obs.num_neighbours as f64;
        let n_cat = (env.obs.max_users + 1) as f64;
        let obs = 2.0 * g * g + f;
        let threads = self.train.resolved_threads() as f64;
        let train = if training { 1.0 } else { 0.0 };
        let a = &self.algo;
        // weights, gradients, Adam's two moments; f32
        let copies = 4.0 * 4.0;
        let (buffers, replay) = match a.name {
            AlgoName::Mappo => {
                let c = &a.mappo;
                let ac = ActorCriticConfig {
                    conv1: c.conv1,
                    conv2: c.conv2,
                    cnn_out: c.cnn_out,
                    mlp: c.mlp,
                    gat_heads: 0,
                    gat_width: 0,
                    hidden: c.hidden,
                    ..a.eps.net.actor_critic(env)
                };
                let state = env.global_state_dim() as f64 + m;
                let h = c.hidden as f64;
                let params = ac.num_params() as f64 + state * h + h * h + 2.0 * h + 1.0;
                let samples = m * t * (4.0 * obs + n_cat + 64.0) + t * 4.0 * state;
                let batch = m * t / c.minibatches as f64;
                let tape = batch * 8.0 * (conv_act(&ac) + f + state + 8.0 * h);
                (params * copies + train * (samples + tape), 0.0)
            }
            AlgoName::Maddpg => {
                let c = &a.maddpg;
                let u = c.num_units as f64;
                let act = 2.0 + n_cat;
                let state = env.global_state_dim() as f64;
                let actor = obs * u + u * u + u * act + 2.0 * u + act;
                let critic = (state + m * act) * u + u * u + 2.0 * u + 1.0;
                // online and target networks, gradients, Adam's two moments
                let nets = m * (actor + critic) * 5.0 * 4.0;
                let batch = c.batch_size as f64;
                let tape = threads * batch * 16.0 * (state + m * (act + obs) + 4.0 * u);
                let layout = super::replay::ReplayLayout {
                    num_agents: env.num_uavs,
                    n_feat: env.feature_dim(),
                    map_len: 2 * env.obs.grid_size * env.obs.grid_size,
                    n_cat: env.obs.max_users + 1,
                    n_move: 2,
                    state_dim: env.global_state_dim(),
                };
                let slots = (c.buffer_capacity as f64).min(self.train.episodes as f64 * t);
                (
                    nets + train * tape,
                    train * slots * layout.bytes_per_slot() as f64,
                )
            }
            _ => {
                let e = &a.eps;
                let ac = e.net.actor_critic(env);
                let params = ac.num_params() as f64;
                let (d_g, d_z) = (ac.d_g() as f64, ac.d_z() as f64);
                let width = (ac.gat_heads * ac.gat_width) as f64;
                let share = if e.share_experience { k } else { 0.0 };
                let z = if e.store == StoreMode::Z { d_z } else { 0.0 };
                let seg = e.update_every_slots.map_or(t, |s| t.min(s as f64));
                let sample = 4.0 * (obs + k * (d_g + ac.gat_width as f64) + z) + k + 64.0;
                // each UAV's trajectory, and its update buffer of own + received samples
                let samples = m * seg * (sample + 16.0 * share) + m * (1.0 + share) * seg * sample;
                let batch = (1.0 + share) * seg / a.ppo.minibatches as f64;
                let act = conv_act(&ac)
                    + f
                    + 4.0 * ac.mlp as f64
                    + (1.0 + k) * 2.0 * (d_g + width)
                    + 8.0 * ac.hidden as f64
                    + 2.0 * d_z;
                // every UAV keeps its own tape arena (f32 values and gradients)
                let tape = m * batch * 8.0 * act;
                (m * params * copies + train * (samples + tape), 0.0)
            }
        };
        MemoryEstimate {
            world: env.world_bytes(),
            buffers,
            replay,
        }
    }

    /// [`RunConfig::memory_estimate`] of training against the machine's
    /// available memory; refuses with both numbers before anything is allocated.
    pub fn check_memory(&self) -> Result<(), MemoryError> {
        self.memory_estimate(true)
            .check(crate::env::config::available_memory_bytes())
    }

    /// The config as a JSON value (what the manifest records).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("plain numbers and strings")
    }

    /// A config read back from a manifest or checkpoint (all fields present; validated).
    pub fn from_value(v: &Value) -> Result<RunConfig, ConfigError> {
        let cfg: RunConfig = from_value_named(v.clone(), "")?;
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Activations of the map encoder per sample: the map, both convolutions'
/// patch matrices (3×3 im2col) and outputs before and after the ReLU.
fn conv_act(ac: &ActorCriticConfig) -> f64 {
    let (s1, s2) = ac.conv_sides();
    let (s1, s2) = ((s1 * s1) as f64, (s2 * s2) as f64);
    let (c1, c2) = (ac.conv1 as f64, ac.conv2 as f64);
    let g = ac.grid as f64;
    let ch = ac.map_channels as f64;
    ch * g * g
        + s1 * ch * 9.0
        + 2.0 * c1 * s1
        + s2 * c1 * 9.0
        + 2.0 * c2 * s2
        + 2.0 * ac.cnn_out as f64
}

/// Reads a config file as JSON (not yet merged).
pub fn read_file(path: &std::path::Path) -> Result<Value, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| err("<file>", format!("cannot read {}: {e}", path.display())))?;
    parse_file(&text)
}

fn parse_file(text: &str) -> Result<Value, ConfigError> {
    serde_json::from_str(text).map_err(|e| err("<file>", format!("not valid JSON: {e}")))
}

/// Fields that differ between two configs, one line each:
/// `train.seed: 0 -> 1` (dotted paths, leaves only, sorted by path).
pub fn diff(a: &RunConfig, b: &RunConfig) -> Vec<String> {
    let mut out = Vec::new();
    diff_values(&a.to_value(), &b.to_value(), &mut String::new(), &mut out);
    out
}

/// Config fields added after results were recorded whose default reproduces
/// the behaviour from before they existed. A recorded config (manifest,
/// checkpoint, reproduce point file) that lacks one is read as holding that
/// default ([`fill_neutral`]), so such a field neither makes older results
/// stale nor warns about them. A field whose default changes behaviour must not
/// be listed.
pub const NEUTRAL_FIELDS: &[&str] = &[
    "env.reward.abandon_penalty",
    "algo.maddpg.shared_minibatch",
    "env.obs.unvisited_gain_radius",
    "algo.eps.log_std_decay_start",
    "algo.ppo.ent_coef_move",
    "algo.mappo.ent_coef_move",
    "algo.eps.move_dist",
    "algo.mappo.move_dist",
    "env.obs.map_memory_slots",
    "env.obs.sensed_users",
    "env.obs.sensing_radius_m",
];

/// Inserts each [`NEUTRAL_FIELDS`] entry a recorded config lacks, with its
/// default (only where its parent object is present).
pub fn fill_neutral(recorded: &mut Value) {
    let defaults = RunConfig::default().to_value();
    for path in NEUTRAL_FIELDS {
        let (parent, last) = path.rsplit_once('.').expect("a dotted path");
        let parent = format!("/{}", parent.replace('.', "/"));
        let default = defaults.pointer(&format!("{parent}/{last}"));
        if let (Some(o), Some(d)) = (
            recorded.pointer_mut(&parent).and_then(Value::as_object_mut),
            default,
        ) {
            o.entry(last).or_insert_with(|| d.clone());
        }
    }
}

/// Fields of `cfg` that a recorded config (a manifest's or checkpoint's JSON, as
/// written) does not hold, as `path = value`: fields added after the run was
/// made, except [`NEUTRAL_FIELDS`] and the `algo.*` sections `cfg`'s learner
/// does not read ([`AlgoName::sections`]). Parsing the record gives them
/// today's defaults, which need not be what the run used. A missing object is
/// named once.
pub fn fields_newer_than(recorded: &Value, cfg: &RunConfig) -> Vec<String> {
    let mut rec = recorded.clone();
    fill_neutral(&mut rec);
    let mut out = Vec::new();
    missing_values(&rec, &cfg.to_value(), &mut String::new(), &mut out);
    let read = cfg.algo.name.sections();
    out.retain(|f| match f.strip_prefix("algo.") {
        Some(rest) => {
            let section = rest.split(['.', ' ']).next().unwrap_or("");
            section == "name" || read.contains(&section)
        }
        None => true,
    });
    out
}

fn missing_values(rec: &Value, full: &Value, path: &mut String, out: &mut Vec<String>) {
    let (Value::Object(r), Value::Object(f)) = (rec, full) else {
        return;
    };
    for (k, v) in f {
        let len = path.len();
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(k);
        match r.get(k) {
            None => out.push(format!("{path} = {v}")),
            Some(rv) => missing_values(rv, v, path, out),
        }
        path.truncate(len);
    }
}

fn diff_values(a: &Value, b: &Value, path: &mut String, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) if !x.is_empty() || !y.is_empty() => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                let null = Value::Null;
                diff_values(
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    path,
                    out,
                );
                path.truncate(len);
            }
        }
        _ if a != b => out.push(format!("{path}: {a} -> {b}")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_set_only_their_switches() {
        let i = AlgoConfig::preset(AlgoName::Ippo);
        assert!(!i.eps.gat && !i.eps.share_experience && i.eps.gossip == GossipMode::None);
        let g = AlgoConfig::preset(AlgoName::GatEpsPpo);
        assert!(g.eps.gat && g.eps.share_experience && g.eps.gossip == GossipMode::Uniform);
        assert_eq!(i.ppo, g.ppo);
    }

    #[test]
    fn file_overrides_preset_and_flag_wins_name() {
        let f: Value =
            serde_json::from_str(r#"{"algo": {"name": "ippo", "eps": {"gossip": "metropolis"}}}"#)
                .unwrap();
        let c = RunConfig::resolve(Some(&f), None).unwrap();
        assert_eq!(c.algo.name, AlgoName::Ippo);
        assert_eq!(c.algo.eps.gossip, GossipMode::Metropolis);
        assert!(!c.algo.eps.share_experience);
        let c = RunConfig::resolve(Some(&f), Some(AlgoName::GatEpsPpo)).unwrap();
        assert_eq!(c.algo.name, AlgoName::GatEpsPpo);
        assert!(c.algo.eps.gat && c.algo.eps.share_experience);
    }

    #[test]
    fn diff_names_leaves() {
        let a = RunConfig::default();
        let mut b = a.clone();
        b.train.seed = 3;
        b.env.obs.max_users = 4;
        assert_eq!(
            diff(&a, &b),
            vec![
                "env.obs.max_users: 8 -> 4".to_string(),
                "train.seed: 0 -> 3".to_string()
            ]
        );
        assert!(diff(&a, &a).is_empty());
    }

    #[test]
    fn errors_name_fields() {
        let e = RunConfig::from_json_str(r#"{"algo": {"ppo": {"epochs": 0}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.ppo.epochs");
        let e = RunConfig::from_json_str(r#"{"algo": {"eps": {"bogus": 1}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.eps.bogus");
        let e = RunConfig::from_json_str(r#"{"algo": {"maddpg": {"lr": 0}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.maddpg.lr");
        let e = RunConfig::from_json_str(r#"{"algo": {"mappo": {"bogus": 1}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.mappo.bogus");
        let e =
            RunConfig::from_json_str(r#"{"algo": {"ppo": {"ent_coef_move": -1}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.ppo.ent_coef_move");
        let e =
            RunConfig::from_json_str(r#"{"algo": {"mappo": {"ent_coef_move": -1}}}"#).unwrap_err();
        assert_eq!(e.field, "algo.mappo.ent_coef_move");
        let e = RunConfig::from_json_str(r#"{"nope": {}}"#).unwrap_err();
        assert_eq!(e.field, "nope");
        let e = RunConfig::from_json_str(r#"{"algo": {"name": "dqn"}}"#).unwrap_err();
        assert_eq!(e.field, "algo.name");
    }

    #[test]
    fn serde_paths_name_unknown_fields_and_wrong_types() {
        let field = |text: &str| RunConfig::from_json_str(text).unwrap_err().field;
        assert_eq!(
            field(r#"{"algo": {"ppo": {"bogus": 1}}}"#),
            "algo.ppo.bogus"
        );
        assert_eq!(field(r#"{"algo": {"ppo": {"lr": "fast"}}}"#), "algo.ppo.lr");
        assert_eq!(field(r#"{"algo": 3}"#), "algo");
        assert_eq!(field(r#"{"train": {"episodes": 2.5}}"#), "train.episodes");
        assert_eq!(
            field(r#"{"env": {"faults": {"grounded": [{"uav": 0, "slot": "x"}]}}}"#),
            "env.faults.grounded[0].slot"
        );
        let e = RunConfig::from_json_str(r#"{"env": {"obs": {"max_users": 1e20}}}"#).unwrap_err();
        assert_eq!(e.field, "env.obs.max_users");
        assert!(e.message.contains("expected usize"), "{e}");
        // A recorded config (manifest, checkpoint) is read the same way.
        let mut v = RunConfig::default().to_value();
        assert_eq!(RunConfig::from_value(&v).unwrap(), RunConfig::default());
        v["algo"]["mappo"]["clip"] = Value::from("wide");
        assert_eq!(
            RunConfig::from_value(&v).unwrap_err().field,
            "algo.mappo.clip"
        );
        assert_eq!(
            RunConfig::from_value(&Value::from(3)).unwrap_err().field,
            "<config>"
        );
    }
}
