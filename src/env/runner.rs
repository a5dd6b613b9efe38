//! Episode loop for a [`Policy`], episode seeds, mean metrics (the trace: [`super::trace`]).

use super::heuristics::Policy;
use super::physics::derive_seed;
use super::sim::Env;
pub use super::trace::Tracer;
use super::types::{Action, EnergySplit, EpisodeMetrics};
use serde::Serialize;

/// Seed of episode `k` of a run with base seed `seed`: a hash of (seed, k), so
/// runs with different seeds play independent episode streams (with `seed + k`,
/// seeds 0 and 1 would share all but one of their episodes).
pub fn episode_seed(seed: u64, k: u64) -> u64 {
    derive_seed(derive_seed(seed, 0x6570_6973_6F64), k)
}

/// Seed of the policy's own RNG for an episode seed.
pub fn policy_seed(episode_seed: u64) -> u64 {
    derive_seed(episode_seed, 0x706F_6C69_6379)
}

/// Plays one episode from `reset(seed)` as episode `episode` of a trace, if a
/// [`Tracer`] is given (I/O errors surface at [`Tracer::finish`]).
pub fn run_episode(
    env: &mut Env,
    policy: &mut dyn Policy,
    seed: u64,
    episode: usize,
    mut trace: Option<&mut Tracer<dyn std::io::Write + '_>>,
) -> EpisodeMetrics {
    env.reset(seed);
    policy.reset(policy_seed(seed));
    if let Some(t) = trace.as_deref_mut() {
        t.begin_episode(env, episode, seed);
    }
    let mut actions = vec![Action::default(); env.num_uavs()];
    loop {
        policy.act(env, &mut actions);
        if let Some(t) = trace.as_deref_mut() {
            t.before_step(env, &actions);
        }
        let out = env.step(&actions);
        if let Some(t) = trace.as_deref_mut() {
            t.after_step(env);
        }
        if out.done() {
            break;
        }
    }
    let metrics = env.metrics();
    if let Some(t) = trace {
        t.end_episode(env, &metrics);
    }
    metrics
}

/// Means of episode metrics over several episodes (fields as in [`EpisodeMetrics`]).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct MeanMetrics {
    pub episodes: usize,
    pub slots: f64,
    pub return_sum: f64,
    pub return_discounted: f64,
    pub return_eq19_discounted: f64,
    pub return_per_uav: f64,
    pub processed: f64,
    pub processed_pct: f64,
    /// Standard deviation of processed_pct over episodes.
    pub processed_pct_std: f64,
    pub collisions: f64,
    pub border_violations: f64,
    pub unreached_tasks: f64,
    pub energy_j: f64,
    /// Σ energy / Σ processed over all episodes (None if nothing was processed).
    pub energy_per_task_j: Option<f64>,
    pub energy_split: EnergySplit,
}

/// Means of `ms` (empty → all zeros).
pub fn mean_metrics(ms: &[EpisodeMetrics]) -> MeanMetrics {
    let k = ms.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeMetrics) -> f64| ms.iter().map(f).sum::<f64>() / k;
    let pct = mean(&|m| m.processed_pct);
    let var = ms
        .iter()
        .map(|m| (m.processed_pct - pct).powi(2))
        .sum::<f64>()
        / k;
    let processed: usize = ms.iter().map(|m| m.processed).sum();
    let energy: f64 = ms.iter().map(|m| m.energy_j).sum();
    MeanMetrics {
        episodes: ms.len(),
        slots: mean(&|m| m.slots as f64),
        return_sum: mean(&|m| m.return_sum),
        return_discounted: mean(&|m| m.return_discounted),
        return_eq19_discounted: mean(&|m| m.return_eq19_discounted),
        return_per_uav: mean(&|m| m.return_per_uav),
        processed: mean(&|m| m.processed as f64),
        processed_pct: pct,
        processed_pct_std: var.sqrt(),
        collisions: mean(&|m| m.collisions as f64),
        border_violations: mean(&|m| m.border_violations as f64),
        unreached_tasks: mean(&|m| m.unreached_tasks as f64),
        energy_j: mean(&|m| m.energy_j),
        energy_per_task_j: (processed > 0).then(|| energy / processed as f64),
        energy_split: EnergySplit {
            hover: mean(&|m| m.energy_split.hover),
            fly: mean(&|m| m.energy_split.fly),
            receive: mean(&|m| m.energy_split.receive),
            process: mean(&|m| m.energy_split.process),
        },
    }
}
