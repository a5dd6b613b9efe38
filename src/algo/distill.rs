//! Distillation of a heuristic teacher into the GAT-EPS-PPO actor (docs/TUNING.md,
//! session 12): the diagnostic upper bound of what a UAV's own observation and its
//! neighbours' messages can carry.
//!
//! The student is the unchanged SPEC §3 actor-critic of [`super::eps_ppo`]; only
//! the warm start's teacher and who flies change:
//! - `algo.eps.teacher` picks the heuristic whose per-UAV actions are the labels
//!   (`greedy`, SPEC's local greedy and the default; `voronoi-greedy`; `oracle`,
//!   which reads the full env state and so is no decentralised policy);
//! - `algo.eps.dagger_start` k: from warm-start episode k on, the student flies
//!   its own deterministic action (mean move, argmax user) and the teacher only
//!   labels the states the student visits (DAgger, Ross et al. 2011, with the
//!   mixing weight falling from 1 to 0 at episode k); `null` = the teacher flies
//!   every warm-start episode (plain behaviour cloning).
//!
//! The loss is the warm start's [`super::ppo::bc_loss_with`]:
//! `½·mean Σ_d (a_d − μ_d)² − mean log π_cat(a_cat)` plus the value loss.
//! The teacher's action fits the actor's action space exactly: its move is a
//! vector of norm ≤ 1 (inside the [−1, 1]² box, so both move clips leave it as it
//! is), its user is a slot index of the UAV's own observation (0 = nobody), which
//! is the categorical head's choice. A whole run of behaviour cloning is
//! `algo.eps.warm_start_episodes = train.episodes` (`configs/distill_oracle.json`,
//! `configs/distill_oracle_dagger.json`).

use crate::env::heuristics::Heuristic;
use serde::{Deserialize, Serialize};

/// The heuristic whose actions the warm start clones and the anchor pulls
/// towards (`algo.eps.teacher`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Teacher {
    /// SPEC §4's local greedy (the default).
    #[default]
    Greedy,
    /// Local greedy aiming at its Voronoi share of the unvisited cells.
    VoronoiGreedy,
    /// Oracle greedy: global knowledge of users (an upper reference).
    Oracle,
}

impl Teacher {
    /// The heuristic policy of this teacher.
    pub fn heuristic(self) -> Heuristic {
        match self {
            Teacher::Greedy => Heuristic::Greedy,
            Teacher::VoronoiGreedy => Heuristic::VoronoiGreedy,
            Teacher::Oracle => Heuristic::Oracle,
        }
    }
}

/// True when the student, not the teacher, flies warm-start episode `episode`
/// under `algo.eps.dagger_start` (`None`: the teacher always flies).
pub fn student_flies(episode: usize, dagger_start: Option<usize>) -> bool {
    dagger_start.is_some_and(|k| episode >= k)
}

/// Index of the largest `logits[c]` with `mask[c]`, the first on ties; 0 (nobody)
/// when no other choice is allowed. `logits`, `mask` are `[n_cat]`.
pub fn masked_argmax(logits: &[f32], mask: &[bool]) -> usize {
    let mut best = 0;
    for c in 1..logits.len() {
        if mask[c] && logits[c] > logits[best] {
            best = c;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dagger_schedule_and_argmax() {
        assert!(!student_flies(0, None));
        assert!(!student_flies(10_000, None));
        assert!(!student_flies(4, Some(5)));
        assert!(student_flies(5, Some(5)));
        assert!(student_flies(0, Some(0)));
        let mask = [true, true, false, true];
        assert_eq!(masked_argmax(&[0.0, 1.0, 9.0, 0.5], &mask), 1);
        assert_eq!(masked_argmax(&[2.0, 1.0, 9.0, 0.5], &mask), 0);
        assert_eq!(masked_argmax(&[0.0, 1.0, 9.0, 3.0], &mask), 3);
    }

    #[test]
    fn teacher_names_parse() {
        for (s, t) in [
            ("\"greedy\"", Teacher::Greedy),
            ("\"voronoi-greedy\"", Teacher::VoronoiGreedy),
            ("\"oracle\"", Teacher::Oracle),
        ] {
            assert_eq!(serde_json::from_str::<Teacher>(s).unwrap(), t);
            assert_eq!(t.heuristic().name(), &s[1..s.len() - 1]);
        }
        assert!(serde_json::from_str::<Teacher>("\"hover\"").is_err());
    }
}
