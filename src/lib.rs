//! uavmec: a pure-Rust autodiff and multi-agent RL engine reproducing
//! "Energy Efficient Task Offloading in UAV-Enabled MEC Using a Fully
//! Decentralized Deep Reinforcement Learning Approach" (GAT-based EPS-PPO).
//!
//! Layers, bottom to top (dependencies run one way):
//! - [`tensor`]: n-d tensors and an arena tape for reverse-mode autodiff;
//! - [`nn`]: layers, heads, optimiser, parameter store (uses only `tensor`);
//! - [`env`]: the UAV-MEC simulator and its heuristic policies (plain numbers, no autodiff);
//! - [`algo`]: the learners joining `nn` and `env`, their training and evaluation loops;
//! - [`report`]: what a run writes (run dirs, CSV metrics, stats, SVG figures);
//! - [`experiments`]: the paper's figures and the benchmarks, built on `algo` and `report`.

pub mod algo;
pub mod env;
pub mod experiments;
pub mod nn;
pub mod report;
pub mod tensor;
