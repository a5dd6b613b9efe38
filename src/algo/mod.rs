//! Learners and the plain-number pieces they share.
//!
//! - [`gae`]: generalised advantage estimation (PPO, EPS-PPO);
//! - [`learner`]: the [`learner::Learner`] trait the training loop drives;
//! - [`gossip`]: parameter averaging across UAVs (Algorithm 1, SPEC §4);
//! - [`real`]: the small float trait both are generic over (f32 / f64).

pub mod gae;
pub mod learner;
pub mod gossip;
pub mod real;
