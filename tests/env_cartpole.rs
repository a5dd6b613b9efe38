//! CartPole-v1 dynamics, thresholds, time limit, determinism.

use uavmec::env::cartpole::*;

#[test]
fn one_step_by_hand() {
    let mut env = CartPole::new(0);
    let s0 = [0.01, -0.02, 0.03, 0.04];
    env.set_state(s0);
    let (obs, reward, term, trunc) = env.step(1);
    // Gym's formulas, written out.
    let (x, xd, th, thd) = (s0[0], s0[1], s0[2], s0[3]);
    let total = 1.1;
    let pml = 0.05;
    let temp = (10.0 + pml * thd * thd * th.sin()) / total;
    let thacc =
        (9.8 * th.sin() - th.cos() * temp) / (0.5 * (4.0 / 3.0 - 0.1 * th.cos().powi(2) / total));
    let xacc = temp - pml * thacc * th.cos() / total;
    let want = [
        x + 0.02 * xd,
        xd + 0.02 * xacc,
        th + 0.02 * thd,
        thd + 0.02 * thacc,
    ];
    for k in 0..4 {
        assert!((obs[k] - want[k]).abs() < 1e-15, "k={k}");
    }
    // Pushing right accelerates the cart right and tips the pole left.
    assert!(xacc > 0.0 && thacc < 0.0);
    assert_eq!(reward, 1.0);
    assert!(!term && !trunc);
}

#[test]
fn reset_is_uniform_small_and_seeded() {
    let mut a = CartPole::new(7);
    let mut b = CartPole::new(123);
    let s = a.reset(42);
    assert!(s.iter().all(|v| v.abs() < 0.05));
    assert_eq!(s, b.reset(42));
    assert_ne!(s, b.reset(43));
    // reset_next continues the stream deterministically.
    let (x, y) = (a.reset_next(), b.reset(42));
    assert_ne!(x, y);
    let mut c = CartPole::new(42);
    assert_eq!(c.reset_next(), x);
}

#[test]
fn terminates_beyond_thresholds_not_at_them() {
    let mut env = CartPole::new(0);
    // x moves by tau * x_dot = 0.02 * 1.0 (x_acc only changes x_dot).
    env.set_state([2.4 - 0.02, 1.0, 0.0, 0.0]);
    let (o, _, term, _) = env.step(1);
    assert!((o[0] - 2.4).abs() < 1e-12);
    assert_eq!(term, o[0] > X_THRESHOLD);
    let mut env = CartPole::new(0);
    env.set_state([2.39, 2.0, 0.0, 0.0]);
    assert!(env.step(1).2, "x = 2.43 > 2.4 must terminate");
    let mut env = CartPole::new(0);
    env.set_state([-2.39, -2.0, 0.0, 0.0]);
    assert!(env.step(0).2);
    let mut env = CartPole::new(0);
    env.set_state([0.0, 0.0, THETA_THRESHOLD - 0.001, 1.0]);
    assert!(env.step(1).2, "theta past 12 degrees must terminate");
    let mut env = CartPole::new(0);
    env.set_state([0.0, 0.0, -(THETA_THRESHOLD - 0.001), -1.0]);
    assert!(env.step(0).2);
    let mut env = CartPole::new(0);
    env.set_state([0.0, 0.0, THETA_THRESHOLD - 0.01, 0.0]);
    assert!(!env.step(0).2, "just inside the threshold");
    assert!((THETA_THRESHOLD - 12f64.to_radians()).abs() < 1e-15);
}

/// A balancing controller (PD on the pole) to reach the time limit.
fn balance(s: [f64; 4]) -> usize {
    usize::from(s[2] + 0.5 * s[3] + 0.05 * s[0] + 0.1 * s[1] > 0.0)
}

#[test]
fn truncates_at_500() {
    let mut env = CartPole::new(1);
    let mut s = env.reset(1);
    for t in 1..=MAX_STEPS {
        let (o, r, term, trunc) = env.step(balance(s));
        assert_eq!(r, 1.0);
        assert!(!term, "controller failed at step {t}");
        assert_eq!(trunc, t == MAX_STEPS);
        s = o;
    }
    assert_eq!(env.steps(), 500);
}

#[test]
#[should_panic(expected = "call reset")]
fn step_after_end_panics() {
    let mut env = CartPole::new(0);
    env.set_state([2.4, 5.0, 0.0, 0.0]);
    assert!(env.step(1).2);
    env.step(1);
}

#[test]
fn same_seed_same_trajectory() {
    let run = |seed: u64| {
        let mut env = CartPole::new(seed);
        let mut traj = vec![env.state()];
        for k in 0..3 {
            let mut s = env.reset_next();
            traj.push(s);
            loop {
                // Fixed, state-dependent action pattern.
                let a = usize::from((s[2] > 0.0) ^ (k == 1));
                let (o, _, term, trunc) = env.step(a);
                traj.push(o);
                s = o;
                if term || trunc {
                    break;
                }
            }
        }
        traj
    };
    let a = run(5);
    assert_eq!(a, run(5));
    assert_ne!(a, run(6));
    assert!(a.len() > 10);
}
