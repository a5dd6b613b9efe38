//! Learners joining `nn` and `env`, and the plain-number pieces they share.
//!
//! - [`learner`]: the [`learner::Learner`] trait the training loop drives;
//! - [`ppo`]: the clipped PPO loss and one agent's PPO update (SPEC §4);
//! - [`gae`]: generalised advantage estimation (PPO, EPS-PPO);
//! - [`gossip`]: parameter averaging across UAVs (Algorithm 1, SPEC §4);
//!   GAE and gossip are generic over [`crate::tensor::Scalar`] (f32 / f64);
//! - [`cartpole_ppo`]: PPO on CartPole-v1 as CleanRL's `ppo.py` (sanity bed of the PPO pieces);
//! - [`mappo`], [`maddpg`], [`replay`], [`ctde`]: the centralised-critic baselines
//!   (MAPPO; MADDPG with its replay buffer) and their shared pieces (SPEC §4);
//! - [`config`]: [`config::RunConfig`], every hyper-parameter of a run;
//! - [`eps_ppo`]: decentralised GAT-EPS-PPO (Algorithm 1) and its variants;
//! - [`distill`]: the warm start's teacher (local greedy, voronoi-greedy, oracle) and DAgger;
//! - [`train`]: the training loop, run directory, checkpoints;
//! - [`evaluate`]: test episodes of a learner or a heuristic through one loop.

pub mod cartpole_ppo;
pub mod config;
pub mod ctde;
pub mod distill;
pub mod eps_ppo;
pub mod evaluate;
pub mod gae;
pub mod gossip;
pub mod learner;
pub mod maddpg;
pub mod mappo;
pub mod ppo;
pub mod replay;
pub mod slot_pool;
pub mod train;
