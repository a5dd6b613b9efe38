//! The seam between the training loop and the algorithms: every learner
//! (GAT-EPS-PPO and its variants, MAPPO, MADDPG) implements [`Learner`].
//!
//! One episode, as `algo::train` drives it (SPEC §1 slot order):
//! `begin_episode` → repeat { `act` at q(t) → `env.step` → `record` } → `end_episode`.

use crate::env::{Action, Env, StepOutcome};
use std::fmt;
use std::path::Path;

/// Per-episode statistics of a learner's update (whatever it measured; NaN = not applicable).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct UpdateStats {
    /// Mean policy (actor) loss over the update.
    pub policy_loss: f64,
    /// Mean value (critic) loss over the update.
    pub value_loss: f64,
    /// Mean policy entropy over the update.
    pub entropy: f64,
    /// Mean approximate KL between the old and new policy (PPO family).
    pub approx_kl: f64,
    /// Fraction of samples whose ratio was clipped (PPO family).
    pub clip_frac: f64,
    /// Seconds spent in the update (and gossip) of this episode.
    pub update_s: f64,
}

/// Why training cannot go on.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainError {
    /// A loss or parameter became NaN or infinite (which, where).
    NonFinite(String),
    /// A checkpoint could not be written or read (path, reason).
    Checkpoint(String),
    /// The configuration does not fit this learner.
    Config(String),
}

impl fmt::Display for TrainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrainError::NonFinite(s) => write!(f, "non-finite value: {s}"),
            TrainError::Checkpoint(s) => write!(f, "checkpoint: {s}"),
            TrainError::Config(s) => write!(f, "config: {s}"),
        }
    }
}

impl std::error::Error for TrainError {}

/// A multi-agent learner for the UAV-MEC env.
pub trait Learner: Send {
    /// The `--algo` name (`gat-eps-ppo`, `maddpg`, ...).
    fn name(&self) -> &'static str;
    /// Starts an episode; `seed` is the episode's seed (all of this episode's
    /// sampling derives from it, so a resumed run replays bit for bit).
    fn begin_episode(&mut self, seed: u64);
    /// Writes `actions[m]` for every UAV from `env.observations()` and
    /// `env.graph()`. A decentralised learner reads, for UAV m, only row m and
    /// messages from m's graph neighbours. `explore = false` for evaluation.
    fn act(&mut self, env: &Env, actions: &mut [Action], explore: bool);
    /// After `env.step`: stores the slot's rewards (`env.rewards()`) and ends.
    fn record(&mut self, env: &Env, outcome: StepOutcome);
    /// End of a training episode: update (PPO: GAE, epochs, gossip), return stats.
    fn end_episode(&mut self) -> Result<UpdateStats, TrainError>;
    /// Writes everything needed to resume (parameters, optimiser, buffers) into `dir`.
    fn save(&self, dir: &Path) -> Result<(), TrainError>;
    /// Restores what [`Learner::save`] wrote.
    fn load(&mut self, dir: &Path) -> Result<(), TrainError>;
    /// Seconds spent per phase so far, `(name, seconds)` (for performance reports).
    fn profile(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}
