//! CartPole-v1 (Barto, Sutton & Anderson 1983; Gym's constants and Euler
//! integrator): a small, well-known task to check the learners end to end.
//!
//! State `[x, x_dot, theta, theta_dot]` (m, m/s, rad, rad/s); action 0 pushes
//! left, 1 pushes right (±10 N); reward 1 every step, including the one that
//! terminates; terminated when |x| > 2.4 or |theta| > 12°; truncated after
//! 500 steps (Gym's TimeLimit).

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// Gravity, m/s².
pub const GRAVITY: f64 = 9.8;
/// Cart mass, kg.
pub const MASS_CART: f64 = 1.0;
/// Pole mass, kg.
pub const MASS_POLE: f64 = 0.1;
/// Half the pole length, m (Gym's `length`).
pub const HALF_LENGTH: f64 = 0.5;
/// Push force magnitude, N.
pub const FORCE_MAG: f64 = 10.0;
/// Integration step, s.
pub const TAU: f64 = 0.02;
/// Termination angle, rad (12°).
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// Termination cart position, m.
pub const X_THRESHOLD: f64 = 2.4;
/// Episode length limit (truncation).
pub const MAX_STEPS: usize = 500;
/// Observation size.
pub const OBS_DIM: usize = 4;
/// Number of discrete actions.
pub const NUM_ACTIONS: usize = 2;

/// CartPole-v1 environment with its own seeded RNG.
#[derive(Clone, Debug)]
pub struct CartPole {
    state: [f64; 4],
    steps: usize,
    done: bool,
    rng: SmallRng,
}

impl CartPole {
    /// A new environment, already reset with `seed`.
    pub fn new(seed: u64) -> Self {
        let mut env = Self {
            state: [0.0; 4],
            steps: 0,
            done: false,
            rng: SmallRng::seed_from_u64(seed),
        };
        env.reset(seed);
        env
    }

    /// Reseed the RNG and start an episode: each state entry ~ U(−0.05, 0.05).
    pub fn reset(&mut self, seed: u64) -> [f64; 4] {
        self.rng = SmallRng::seed_from_u64(seed);
        self.reset_next()
    }

    /// Start a new episode continuing the current RNG stream (Gym's
    /// `reset(seed=None)`), so a sequence of episodes is seeded once.
    pub fn reset_next(&mut self) -> [f64; 4] {
        for s in &mut self.state {
            *s = self.rng.random_range(-0.05..0.05);
        }
        self.steps = 0;
        self.done = false;
        self.state
    }

    /// The current state `[x, x_dot, theta, theta_dot]`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    /// Overwrite the state (for tests and hand-built scenarios).
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// One Euler step with `action` ∈ {0, 1}; returns
    /// `(obs, reward, terminated, truncated)`. Panics on a bad action or when
    /// called after the episode ended (call a reset first).
    pub fn step(&mut self, action: usize) -> ([f64; 4], f64, bool, bool) {
        assert!(
            action < NUM_ACTIONS,
            "CartPole: action {action} not in {{0, 1}}"
        );
        assert!(
            !self.done,
            "CartPole: step after the episode ended; call reset"
        );
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if action == 1 { FORCE_MAG } else { -FORCE_MAG };
        let (sin, cos) = theta.sin_cos();
        let total_mass = MASS_CART + MASS_POLE;
        let polemass_length = MASS_POLE * HALF_LENGTH;
        let temp = (force + polemass_length * theta_dot * theta_dot * sin) / total_mass;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * cos * cos / total_mass));
        let x_acc = temp - polemass_length * theta_acc * cos / total_mass;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
        self.steps += 1;
        let [x, _, theta, _] = self.state;
        let terminated = !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta);
        let truncated = self.steps >= MAX_STEPS;
        self.done = terminated || truncated;
        (self.state, 1.0, terminated, truncated)
    }
}
