//! GAE against the direct-sum definition A_t = Σ_l (γλ)^l δ_{t+l}.
#![allow(clippy::needless_range_loop)] // index loops mirror the maths

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::algo::gae::{gae, gae_truncated};

struct Rollout {
    rewards: Vec<f64>,
    values: Vec<f64>,
    dones: Vec<bool>,
    last_value: f64,
}

fn rollout(seed: u64, n: usize) -> Rollout {
    let mut rng = SmallRng::seed_from_u64(seed);
    let rewards = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let values = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
    let mut dones: Vec<bool> = (0..n).map(|_| rng.random_bool(0.08)).collect();
    // Episode ends in the middle, rollout cut mid-episode at the end.
    dones[n / 3] = true;
    dones[n / 3 + 1] = true; // a one-step episode
    dones[n - 1] = false;
    Rollout {
        rewards,
        values,
        dones,
        last_value: rng.random_range(-5.0..5.0),
    }
}

/// δ_s with the value of the next observation `next_v(s)` and a terminal flag.
fn naive(
    r: &Rollout,
    gamma: f64,
    lambda: f64,
    next_v: impl Fn(usize) -> f64,
    terminal: impl Fn(usize) -> bool,
    ends: impl Fn(usize) -> bool,
) -> Vec<f64> {
    let n = r.rewards.len();
    let delta = |s: usize| {
        let boot = if terminal(s) { 0.0 } else { next_v(s) };
        r.rewards[s] + gamma * boot - r.values[s]
    };
    (0..n)
        .map(|t| {
            let mut sum = 0.0;
            let mut l = 0;
            while t + l < n {
                sum += (gamma * lambda).powi(l as i32) * delta(t + l);
                if ends(t + l) {
                    break;
                }
                l += 1;
            }
            sum
        })
        .collect()
}

fn next_value(r: &Rollout, s: usize) -> f64 {
    if s + 1 < r.values.len() {
        r.values[s + 1]
    } else {
        r.last_value
    }
}

/// [`naive`] where every `done` ends the episode and bootstraps nothing.
fn naive_dones(r: &Rollout, gamma: f64, lambda: f64) -> Vec<f64> {
    naive(
        r,
        gamma,
        lambda,
        |s| next_value(r, s),
        |s| r.dones[s],
        |s| r.dones[s],
    )
}

#[test]
fn gae_matches_direct_sum_f64() {
    for seed in 0..5 {
        let r = rollout(seed, 97);
        let (g, l) = (0.99, 0.95);
        let want = naive_dones(&r, g, l);
        let mut adv = vec![0.0; 97];
        let mut ret = vec![0.0; 97];
        gae(
            &r.rewards,
            &r.values,
            &r.dones,
            r.last_value,
            g,
            l,
            &mut adv,
            &mut ret,
        );
        for t in 0..97 {
            assert!(
                (adv[t] - want[t]).abs() < 1e-12,
                "t={t}: {} vs {}",
                adv[t],
                want[t]
            );
            assert_eq!(ret[t], adv[t] + r.values[t]);
        }
    }
}

#[test]
fn gae_matches_direct_sum_f32() {
    let r = rollout(11, 200);
    let (g, l) = (0.99, 0.95);
    let want = naive_dones(&r, g, l);
    let rw: Vec<f32> = r.rewards.iter().map(|&x| x as f32).collect();
    let vv: Vec<f32> = r.values.iter().map(|&x| x as f32).collect();
    let mut adv = vec![0.0f32; 200];
    let mut ret = vec![0.0f32; 200];
    gae(
        &rw,
        &vv,
        &r.dones,
        r.last_value as f32,
        0.99f32,
        0.95f32,
        &mut adv,
        &mut ret,
    );
    for t in 0..200 {
        assert!(
            (adv[t] as f64 - want[t]).abs() < 1e-4 * (1.0 + want[t].abs()),
            "t={t}"
        );
        assert_eq!(ret[t], adv[t] + vv[t]);
    }
}

#[test]
fn lambda_one_gives_monte_carlo_returns_and_lambda_zero_gives_td() {
    let r = rollout(3, 60);
    let n = 60;
    let g = 0.9;
    let mut adv = vec![0.0; n];
    let mut ret = vec![0.0; n];
    gae(
        &r.rewards,
        &r.values,
        &r.dones,
        r.last_value,
        g,
        1.0,
        &mut adv,
        &mut ret,
    );
    // Discounted reward-to-go within each episode, bootstrapped at the cut end.
    let mut g_next = r.last_value;
    for t in (0..n).rev() {
        if r.dones[t] {
            g_next = 0.0;
        }
        g_next = r.rewards[t] + g * g_next;
        assert!((ret[t] - g_next).abs() < 1e-9, "t={t}");
    }
    gae(
        &r.rewards,
        &r.values,
        &r.dones,
        r.last_value,
        g,
        0.0,
        &mut adv,
        &mut ret,
    );
    for t in 0..n {
        let boot = if r.dones[t] { 0.0 } else { next_value(&r, t) };
        assert!((adv[t] - (r.rewards[t] + g * boot - r.values[t])).abs() < 1e-12);
    }
}

#[test]
fn truncation_bootstraps_final_value_but_cuts_the_chain() {
    let r = rollout(5, 80);
    let n = 80;
    let mut rng = SmallRng::seed_from_u64(99);
    let terminated: Vec<bool> = (0..n).map(|t| r.dones[t] && t % 2 == 0).collect();
    let truncated: Vec<bool> = (0..n).map(|t| r.dones[t] && t % 2 == 1).collect();
    assert!(terminated.iter().any(|&b| b) && truncated.iter().any(|&b| b));
    let finals: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let (g, l) = (0.97, 0.9);
    let want = naive(
        &r,
        g,
        l,
        |s| {
            if truncated[s] {
                finals[s]
            } else {
                next_value(&r, s)
            }
        },
        |s| terminated[s],
        |s| terminated[s] || truncated[s],
    );
    let mut adv = vec![0.0; n];
    let mut ret = vec![0.0; n];
    gae_truncated(
        &r.rewards,
        &r.values,
        &terminated,
        &truncated,
        &finals,
        r.last_value,
        g,
        l,
        &mut adv,
        &mut ret,
    );
    for t in 0..n {
        assert!((adv[t] - want[t]).abs() < 1e-12, "t={t}");
        assert_eq!(ret[t], adv[t] + r.values[t]);
    }
    // With zero final values it is exactly `gae` on dones = terminated | truncated.
    let zeros = vec![0.0; n];
    gae_truncated(
        &r.rewards,
        &r.values,
        &terminated,
        &truncated,
        &zeros,
        r.last_value,
        g,
        l,
        &mut adv,
        &mut ret,
    );
    let mut adv2 = vec![0.0; n];
    let mut ret2 = vec![0.0; n];
    gae(
        &r.rewards,
        &r.values,
        &r.dones,
        r.last_value,
        g,
        l,
        &mut adv2,
        &mut ret2,
    );
    assert_eq!(adv, adv2);
    assert_eq!(ret, ret2);
}
