//! Environment throughput: UAV-slots per second of `step` (observations,
//! maps and graph included) under uniformly random actions, on one thread.

use super::config::EnvConfig;
use super::sim::Env;
use super::types::Action;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::time::Instant;

/// Result of [`bench_env`].
#[derive(Debug, Clone, Serialize)]
pub struct EnvBenchResult {
    /// M.
    pub num_uavs: usize,
    /// N.
    pub num_users: usize,
    /// L used, m.
    pub area_m: f64,
    /// Slots stepped (resets included in the time).
    pub slots: usize,
    /// Episodes started.
    pub episodes: usize,
    /// Wall time, s.
    pub seconds: f64,
    /// Slots per second.
    pub slots_per_s: f64,
    /// UAV-slots per second (M × slots per second): the headline figure.
    pub uav_slots_per_s: f64,
    /// Mean nanoseconds per UAV-slot.
    pub ns_per_uav_slot: f64,
}

/// Benchmarks Table II defaults with M and N replaced and the area scaled to
/// keep Table II's UAV density (L = 250 m · √(M/10)); runs at least `slots_min` slots.
pub fn bench_env(num_uavs: usize, num_users: usize, slots_min: usize, seed: u64) -> EnvBenchResult {
    let cfg = EnvConfig {
        num_uavs,
        num_users,
        area_m: 250.0 * (num_uavs as f64 / 10.0).sqrt(),
        ..EnvConfig::default()
    };
    bench_env_with(cfg, slots_min, seed)
}

/// Benchmarks an arbitrary config; runs whole episodes until at least `slots_min` slots.
/// Panics if the config is invalid.
pub fn bench_env_with(cfg: EnvConfig, slots_min: usize, seed: u64) -> EnvBenchResult {
    let area_m = cfg.area_m;
    let mut env = Env::new(cfg).expect("valid bench config");
    let m = env.num_uavs();
    let mut rng = SmallRng::seed_from_u64(seed ^ 0xBE9C);
    let mut actions = vec![Action::default(); m];
    let (mut slots, mut episodes) = (0usize, 0usize);
    let start = Instant::now();
    while slots < slots_min {
        env.reset(seed.wrapping_add(episodes as u64));
        episodes += 1;
        loop {
            for a in actions.iter_mut() {
                a.mv = [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)];
                a.serve = rng.random_range(0..3);
            }
            slots += 1;
            if env.step(&actions).done() {
                break;
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let sps = slots as f64 / seconds;
    EnvBenchResult {
        num_uavs: m,
        num_users: env.num_users(),
        area_m,
        slots,
        episodes,
        seconds,
        slots_per_s: sps,
        uav_slots_per_s: sps * m as f64,
        ns_per_uav_slot: 1e9 / (sps * m as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_whole_episodes() {
        let r = bench_env(4, 20, 100, 1);
        assert!(r.slots >= 100 && r.episodes >= 2);
        assert!(r.uav_slots_per_s > 0.0 && r.uav_slots_per_s.is_finite());
        assert!((r.area_m - 250.0 * 0.4f64.sqrt()).abs() < 1e-9);
    }
}
