//! The UAV-MEC simulator of paper §II as docs/MODEL.md §1–2 resolves it,
//! plus the heuristic reference policies of SPEC §4 (plain numbers: no autodiff).
//!
//! - [`config`]: [`EnvConfig`] (every Table II value and SPEC choice);
//! - [`physics`]: the equations (3)–(15) as functions;
//! - [`sim`]: [`Env`], the parallel multi-agent API (`reset(seed)`, `step(&[Action])`);
//! - [`types`]: actions, observations, graph, infos, metrics;
//! - [`heuristics`]: random, hover, greedy and voronoi-greedy (local), oracle (global);
//! - [`runner`]: episode loop, episode seeds, mean metrics;
//! - [`trace`]: the JSON-lines trace writer ([`trace::Tracer`]);
//! - [`bench`]: UAV-slots per second;
//! - [`cartpole`]: CartPole-v1, the sanity bed for PPO.

pub mod bench;
pub mod cartpole;
pub mod config;
pub mod grid;
pub mod heuristics;
pub mod physics;
pub mod runner;
pub mod sim;
pub mod trace;
pub mod types;

pub use config::{
    ConfigError, EnvConfig, FaultConfig, FeatureLayout, Grounding, MapFrame, MobilityConfig,
    MobilityModel, MoveClip, ObsConfig, RewardConfig, RewardCredit, RewardScale, TaskConfig,
    UnvisitedTarget,
};
pub use sim::{Env, StateOverride};
pub use types::*;
