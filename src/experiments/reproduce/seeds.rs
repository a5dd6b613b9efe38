//! The seed protocol (docs/REPRODUCTION.md, "Seeds"): defaults are chosen on
//! the tuning seeds only; results are reported on the evaluation seeds, which
//! no choice has seen. Both sets are written here once.
//!
//! A base seed `s` trains with `train.seed = s` (episode k plays env seed
//! `episode_seed(s, k)`) and is tested from base `s + eval.seed_offset`
//! (1,000,000): the evaluation seeds sit far from every tuning seed and its
//! test base, so no evaluation episode is a tuning episode.

use super::plan::SEED_STRIDE;
use serde::{Deserialize, Serialize};

/// Base seeds every tuning experiment draws from: seed index i < 5 is
/// i · [`SEED_STRIDE`] (0, 10 000, …, 40 000; the committed figures and
/// `results/tuning`), plus 1 and 2 (session-5 tuning runs).
pub const TUNING_SEEDS: [u64; 7] = [0, 10_000, 20_000, 30_000, 40_000, 1, 2];

/// Evaluation seed index i is `EVAL_SEED_BASE + i · SEED_STRIDE`.
pub const EVAL_SEED_BASE: u64 = 5_000_000_000;

/// How many evaluation seeds exist (the headline series use all ten).
pub const NUM_EVAL_SEEDS: u64 = 10;

/// Largest offset between a base seed and any seed derived from it (its test
/// base, `eval.seed_offset` = 1,000,000, with room to spare).
const DERIVED_SPAN: u64 = 10_000_000;

/// Which seeds a reproduction runs on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeedSet {
    /// Seed index i → i · [`SEED_STRIDE`]: the seeds the defaults were chosen
    /// on (and every figure committed so far).
    #[default]
    Tuning,
    /// Seed index i → [`evaluation_seed`]`(i)`: never used for a choice.
    Evaluation,
}

impl SeedSet {
    /// The base seed of seed index `i`.
    pub fn seed(self, i: u64) -> u64 {
        match self {
            SeedSet::Tuning => i * SEED_STRIDE,
            SeedSet::Evaluation => evaluation_seed(i),
        }
    }

    /// `tuning` / `evaluation`.
    pub fn as_str(self) -> &'static str {
        match self {
            SeedSet::Tuning => "tuning",
            SeedSet::Evaluation => "evaluation",
        }
    }

    /// Parses `tuning` / `evaluation`.
    pub fn parse(s: &str) -> Result<SeedSet, String> {
        match s {
            "tuning" => Ok(SeedSet::Tuning),
            "evaluation" => Ok(SeedSet::Evaluation),
            _ => Err(format!("seed set must be tuning or evaluation, got `{s}`")),
        }
    }
}

/// Evaluation seed index `i` (`i` < [`NUM_EVAL_SEEDS`]).
pub fn evaluation_seed(i: u64) -> u64 {
    assert!(
        i < NUM_EVAL_SEEDS,
        "evaluation seed index {i} ≥ {NUM_EVAL_SEEDS}"
    );
    EVAL_SEED_BASE + i * SEED_STRIDE
}

/// Whether `seed` is an evaluation seed or derived from one (its test base):
/// a tuning run that names such a seed would see evaluation episodes.
pub fn touches_evaluation(seed: u64) -> bool {
    let last = EVAL_SEED_BASE + (NUM_EVAL_SEEDS - 1) * SEED_STRIDE;
    (EVAL_SEED_BASE..=last + DERIVED_SPAN).contains(&seed)
}
