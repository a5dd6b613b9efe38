//! placeholder

pub mod cartpole;
