//! Experiments: what is run *with* the learners, above [`crate::algo`] and
//! [`crate::report`] (nothing below depends on it).
//!
//! - [`reproduce`]: the paper's figures (Fig. 6–15, SPEC §5) and the extra
//!   ones (robustness, reward scale, paper-literal, trade-off, ablation) as
//!   plans of points, their job runner and their merge into CSV + SVG + PNG;
//! - [`bench`]: network, rollout and PPO-update benchmarks (`uavmec bench`),
//!   under the names of the PyTorch peer in `bench/`.

pub mod bench;
pub mod reproduce;
