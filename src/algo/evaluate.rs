//! One episode loop for everything that acts in the env — a [`Learner`]
//! (training or testing) or a heuristic [`Policy`] — and K-episode evaluation.
//!
//! Slot order (SPEC §1): `act` at q(t) → `env.step` → `record` (learners only),
//! until the episode ends. Test seeds: episode k of an evaluation plays
//! `episode_seed(train.seed + eval.seed_offset, k)` ([`eval_base_seed`];
//! default offset 1,000,000), so no test episode is a training episode
//! (training episode k plays `episode_seed(train.seed, k)`).

use super::learner::Learner;
use crate::env::heuristics::Policy;
use crate::env::runner::{episode_seed, mean_metrics, policy_seed, MeanMetrics};
use crate::env::trace::Tracer;
use crate::env::{Action, Env, EpisodeMetrics};
use std::time::Instant;

/// What plays an episode.
pub enum Player<'a> {
    /// A learner; `explore = true` samples actions (and, in training, stores them),
    /// `false` takes the Gaussian mean and the argmax of the masked logits.
    /// `record = true` (training) hands every slot's rewards to the learner;
    /// evaluation passes `false`, so nothing is learned.
    Learner {
        learner: &'a mut dyn Learner,
        explore: bool,
        record: bool,
    },
    /// A heuristic reference (random, hover, greedy, oracle).
    Policy(&'a mut dyn Policy),
}

/// Wall seconds of one episode, by phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeTimes {
    /// In `act` (message passing, heads, sampling, storing).
    pub act_s: f64,
    /// In `env.step` and `record`.
    pub env_s: f64,
}

/// Plays one episode from `env.reset(seed)` and returns its metrics (SPEC §1).
/// Learners get `begin_episode(seed)` first; their `end_episode` is the caller's.
pub fn play_episode(
    env: &mut Env,
    player: &mut Player<'_>,
    seed: u64,
) -> (EpisodeMetrics, EpisodeTimes) {
    play_traced(env, player, seed, None)
}

/// [`play_episode`], writing the episode to `trace` as its next episode if given
/// (`trace.0` = the episode's index in the trace).
pub fn play_traced(
    env: &mut Env,
    player: &mut Player<'_>,
    seed: u64,
    mut trace: Option<(&mut Tracer<dyn std::io::Write + '_>, usize)>,
) -> (EpisodeMetrics, EpisodeTimes) {
    env.reset(seed);
    if let Some((t, k)) = trace.as_mut() {
        t.begin_episode(env, *k, seed);
    }
    match player {
        Player::Learner { learner, .. } => learner.begin_episode(seed),
        Player::Policy(p) => p.reset(policy_seed(seed)),
    }
    let mut actions = vec![Action::default(); env.num_uavs()];
    let mut times = EpisodeTimes::default();
    loop {
        let t0 = Instant::now();
        match player {
            Player::Learner {
                learner, explore, ..
            } => learner.act(env, &mut actions, *explore),
            Player::Policy(p) => p.act(env, &mut actions),
        }
        let t1 = Instant::now();
        if let Some((t, _)) = trace.as_mut() {
            t.before_step(env, &actions);
        }
        let out = env.step(&actions);
        if let Some((t, _)) = trace.as_mut() {
            t.after_step(env);
        }
        if let Player::Learner {
            learner,
            record: true,
            ..
        } = player
        {
            learner.record(env, out);
        }
        times.act_s += (t1 - t0).as_secs_f64();
        times.env_s += t1.elapsed().as_secs_f64();
        if out.done() {
            break;
        }
    }
    let metrics = env.metrics();
    if let Some((t, _)) = trace {
        t.end_episode(env, &metrics);
    }
    (metrics, times)
}

/// The seed of test episode 0 for a run with training seed `train_seed`.
pub fn eval_base_seed(train_seed: u64, seed_offset: u64) -> u64 {
    train_seed.wrapping_add(seed_offset)
}

/// `episodes` test episodes, episode k on `episode_seed(base_seed, k)`.
#[derive(Clone, Debug)]
pub struct EvalResult {
    /// Env seed of every episode.
    pub seeds: Vec<u64>,
    /// Per-episode metrics.
    pub episodes: Vec<EpisodeMetrics>,
    /// Their means ([`mean_metrics`]).
    pub mean: MeanMetrics,
}

/// Runs `episodes` test episodes of `player` (a learner is not updated:
/// `end_episode` is never called). `on_episode(k, metrics)` after each.
pub fn evaluate(
    env: &mut Env,
    player: &mut Player<'_>,
    episodes: usize,
    base_seed: u64,
    on_episode: &mut dyn FnMut(usize, &EpisodeMetrics),
) -> EvalResult {
    let seeds = eval_seeds(base_seed, episodes);
    evaluate_seeds(env, player, &seeds, None, on_episode)
}

/// Env seeds of `episodes` test episodes from `base_seed`: `episode_seed(base_seed, k)`.
pub fn eval_seeds(base_seed: u64, episodes: usize) -> Vec<u64> {
    (0..episodes as u64)
        .map(|k| episode_seed(base_seed, k))
        .collect()
}

/// [`evaluate`] on the given env seeds, episode k written to `trace` (if given) as episode k.
pub fn evaluate_seeds(
    env: &mut Env,
    player: &mut Player<'_>,
    seeds: &[u64],
    mut trace: Option<&mut Tracer<dyn std::io::Write + '_>>,
    on_episode: &mut dyn FnMut(usize, &EpisodeMetrics),
) -> EvalResult {
    let mut all = Vec::with_capacity(seeds.len());
    for (k, &seed) in seeds.iter().enumerate() {
        let t = trace.as_deref_mut().map(|t| (t, k));
        let (m, _) = play_traced(env, player, seed, t);
        on_episode(k, &m);
        all.push(m);
    }
    EvalResult {
        seeds: seeds.to_vec(),
        mean: mean_metrics(&all),
        episodes: all,
    }
}
