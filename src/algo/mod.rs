//! Learners joining `nn` and `env`. So far: the PPO loss/update and the network benchmarks.

pub mod bench;
pub mod ppo;
