//! `uavmec reproduce`: every figure of the paper (Fig. 6–15, SPEC §5) plus the
//! robustness, reward-scale, paper-literal and w1/w2 trade-off figures, as
//! declarative plans of independent *points* run by a job pool.
//!
//! - [`plan`]: which runs a figure needs — training points (algo × config
//!   overlay × seed) and evaluation points (a trained model or a heuristic ×
//!   env overlay × seed) — and how it is drawn ([`plan::Draw`]);
//! - [`exec`]: runs points in parallel (`--jobs`), one result file per point
//!   under `--out`, skips points already done, `--shard i/n`;
//! - [`merge`]: reads the point files of a figure and writes its CSV, SVG(s)
//!   and a table of mean, std, IQM and their intervals over seeds;
//! - [`evidence`]: the per-seed scores, paired differences and probability of
//!   improvement written beside each table.
//!
//! Layout of `--out` (docs/REPRODUCTION.md):
//! `runs/<train key>/` (a normal run directory, docs/RUNS.md),
//! `points/train/<key>.json`, `points/eval/<key>.json`, `fig<id>/…`.

pub mod evidence;
pub mod exec;
pub mod merge;
pub mod plan;
pub mod seeds;

use crate::algo::config::AlgoName;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Sizes of a reproduction: the paper's (`full`) or a smoke-test (`quick`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    /// Training episodes per run (paper: 900).
    pub episodes: usize,
    /// Seeds of every figure except the headline curves (issue 20: ≥ 5).
    pub seeds: usize,
    /// Seeds of the headline learning curves, Fig. 6–8, and of the GAT 2×2; the
    /// sweeps of the headline models evaluate them all (default 10, as issue 20 asks).
    pub headline_seeds: usize,
    /// Test episodes per evaluation point and seed (paper: 400).
    pub eval_episodes: usize,
    /// Trailing window of the learning curves and of the "final" score (SPEC: 20).
    pub window: usize,
    /// Train a model at every sweep value of Fig. 11/12 (true) or evaluate the
    /// headline models with the changed radius (false, default: ×10 cheaper).
    pub sweep_train: bool,
    /// True for `--quick` (the tables say QUICK; the point keys differ by size anyway).
    pub quick: bool,
    /// The seeds (`--seed-set`, [`seeds::SeedSet`]): tuning, on which every
    /// default was chosen (and the quick figures run), or evaluation, never used
    /// for a choice, on which `results/full` is made.
    pub seed_set: seeds::SeedSet,
}

impl Scale {
    /// The paper's sizes: 900 episodes, 5 seeds (10 for the headline), 400 test
    /// episodes, on the evaluation seeds (issue 20: what `results/full` holds).
    pub fn full() -> Scale {
        Scale {
            episodes: 900,
            seeds: 5,
            headline_seeds: 10,
            eval_episodes: 400,
            window: 20,
            sweep_train: false,
            quick: false,
            seed_set: seeds::SeedSet::Evaluation,
        }
    }

    /// `--quick`: 6 episodes, 2 seeds, 8 test episodes, window 3 (a smoke test,
    /// not a reproduction: learners have not learned anything after 6 episodes).
    pub fn quick() -> Scale {
        Scale {
            episodes: 6,
            seeds: 2,
            headline_seeds: 2,
            eval_episodes: 8,
            window: 3,
            sweep_train: false,
            quick: true,
            seed_set: seeds::SeedSet::Tuning,
        }
    }
}

/// One training run: `algo` with `overlay` (a config file's JSON, laid over the
/// algorithm's preset), `train.seed = seed`, `train.episodes = episodes`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainSpec {
    /// Unique, file-name-safe id: `<algo>__<tag>__s<seed>__e<episodes>`.
    pub key: String,
    /// The learner.
    pub algo: AlgoName,
    /// Short name of the overlay (`default`, `M7`, `paper-scale`, …).
    pub tag: String,
    /// Config overlay `{"env": {...}, "algo": {...}}`.
    pub overlay: Value,
    /// `train.seed`.
    pub seed: u64,
    /// `train.episodes`.
    pub episodes: usize,
}

impl TrainSpec {
    /// A spec with its key.
    pub fn new(algo: AlgoName, tag: &str, overlay: Value, seed: u64, episodes: usize) -> Self {
        TrainSpec {
            key: format!("{}__{tag}__s{seed}__e{episodes}", algo.as_str()),
            algo,
            tag: tag.to_string(),
            overlay,
            seed,
            episodes,
        }
    }
}

/// What an evaluation plays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum PlayerSpec {
    /// The final checkpoint of a training point (its key).
    Trained(String),
    /// A heuristic of `env::heuristics` by name (`hover`, `greedy`, `oracle`, `random`).
    Heuristic(String),
}

/// Kind of evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EvalKind {
    /// `episodes` test episodes; per-episode metrics and their means.
    Metrics,
    /// One test episode with every slot's positions and a coverage count (Fig. 9–10).
    Trace,
}

/// One evaluation: `player` on the env of its training run (or the defaults,
/// for a heuristic) with `overlay` laid over it; test seeds from `seed`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalSpec {
    /// Unique id: `<player>__<tag>__s<seed>__k<episodes>` (+ `__trace`).
    pub key: String,
    /// Trained model or heuristic.
    pub player: PlayerSpec,
    /// Short name of the overlay (`rcov15`, `ground3`, `default`, …).
    pub tag: String,
    /// Config overlay laid over the model's (or the default) config.
    pub overlay: Value,
    /// Training seed the test seeds derive from (`train.seed` for a heuristic;
    /// a trained model uses its own).
    pub seed: u64,
    /// Test episodes.
    pub episodes: usize,
    /// Metrics or trace.
    pub kind: EvalKind,
}

impl EvalSpec {
    /// A spec with its key.
    pub fn new(
        player: PlayerSpec,
        tag: &str,
        overlay: Value,
        seed: u64,
        episodes: usize,
        kind: EvalKind,
    ) -> Self {
        let who = match &player {
            PlayerSpec::Trained(k) => k.clone(),
            PlayerSpec::Heuristic(h) => format!("{h}__s{seed}"),
        };
        let suffix = match kind {
            EvalKind::Metrics => "",
            EvalKind::Trace => "__trace",
        };
        EvalSpec {
            key: format!("{who}__{tag}__k{episodes}{suffix}"),
            player,
            tag: tag.to_string(),
            overlay,
            seed,
            episodes,
            kind,
        }
    }

    /// The training point this evaluation needs, if any.
    pub fn needs(&self) -> Option<&str> {
        match &self.player {
            PlayerSpec::Trained(k) => Some(k),
            PlayerSpec::Heuristic(_) => None,
        }
    }
}

/// Laid-over JSON: `b`'s leaves over `a` (objects merged key by key,
/// [`overlay_json`](crate::env::config::overlay_json)).
pub fn merge_json(a: &Value, b: &Value) -> Value {
    let mut out = a.clone();
    crate::env::config::overlay_json(&mut out, b);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn merge_json_lays_leaves_over() {
        let a =
            json!({"env": {"r_cov_m": 25, "reward": {"w1": 0.2, "w2": 0.8}}, "train": {"seed": 1}});
        let b = json!({"env": {"reward": {"w1": 0.5}}, "algo": {"name": "ippo"}});
        let m = merge_json(&a, &b);
        assert_eq!(
            m,
            json!({"env": {"r_cov_m": 25, "reward": {"w1": 0.5, "w2": 0.8}},
                   "train": {"seed": 1}, "algo": {"name": "ippo"}})
        );
    }

    #[test]
    fn keys_name_algo_tag_seed_and_size() {
        let t = TrainSpec::new(AlgoName::Maddpg, "M7", json!({}), 20000, 900);
        assert_eq!(t.key, "maddpg__M7__s20000__e900");
        let e = EvalSpec::new(
            PlayerSpec::Heuristic("greedy".into()),
            "rcov5",
            json!({}),
            10000,
            400,
            EvalKind::Metrics,
        );
        assert_eq!(e.key, "greedy__s10000__rcov5__k400");
        assert_eq!(e.needs(), None);
        let e = EvalSpec::new(
            PlayerSpec::Trained(t.key.clone()),
            "default",
            json!({}),
            0,
            1,
            EvalKind::Trace,
        );
        assert_eq!(e.key, "maddpg__M7__s20000__e900__default__k1__trace");
        assert_eq!(e.needs(), Some("maddpg__M7__s20000__e900"));
    }
}
