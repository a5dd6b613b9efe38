//! Generalised Advantage Estimation (Schulman et al. 2016), as used by PPO and
//! EPS-PPO (SPEC §4: γ = 0.99, λ = 0.95).
//!
//! Convention (one rollout of `T` steps, index `t = 0..T`):
//! - `values[t]` = V(s_t), the critic on the observation the action of step `t`
//!   was taken from;
//! - `dones[t] = true` means the episode **ended after step `t`**: s_{t+1} is
//!   not a successor of s_t, so neither the value nor the advantage is carried
//!   back across it. This is CleanRL's `1 - nextnonterminal` at step `t`, i.e.
//!   CleanRL's `dones[t + 1]` (CleanRL stores "obs t starts a new episode"),
//!   and its `next_done` at `t = T - 1`;
//! - `last_value` = V(s_T), the observation after the final step, used only when
//!   `dones[T - 1]` is false (a rollout cut mid-episode).
//!
//! δ_t = r_t + γ·(1 − d_t)·V(s_{t+1}) − V(s_t);
//! A_t = δ_t + γλ·(1 − d_t)·A_{t+1} = Σ_l (γλ)^l δ_{t+l} (within the episode);
//! R_t = A_t + V(s_t) (the value target).
//!
//! Truncation: SPEC §1 treats the T-slot limit as terminal, so a truncated
//! episode simply sets `dones[t] = true` and [`gae`] is all that is needed.
//! [`gae_truncated`] keeps the alternative (bootstrap the value of the final
//! observation at a time limit, still cutting the advantage chain).

use crate::tensor::Scalar;

/// GAE over one rollout, truncation treated as terminal.
///
/// Shapes: `rewards`, `values`, `dones`, `advantages`, `returns` all `[T]`.
/// Writes `advantages[t] = A_t` and `returns[t] = A_t + values[t]`.
/// Panics if the lengths differ.
#[allow(clippy::too_many_arguments)]
pub fn gae<F: Scalar>(
    rewards: &[F],
    values: &[F],
    dones: &[bool],
    last_value: F,
    gamma: F,
    lambda: F,
    advantages: &mut [F],
    returns: &mut [F],
) {
    let n = rewards.len();
    assert!(
        values.len() == n && dones.len() == n && advantages.len() == n && returns.len() == n,
        "gae: all slices must have length T = {n}"
    );
    let carry = |t: usize, next_v: F, next_a: F| {
        if dones[t] {
            (F::zero(), F::zero())
        } else {
            (next_v, next_a)
        }
    };
    backward(
        rewards, values, last_value, gamma, lambda, carry, advantages, returns,
    );
}

/// The recursion of both GAE forms, `t = T−1 … 0`: `carry(t, V(s_{t+1}), A_{t+1})`
/// (the rollout's successor values, `last_value` at `t = T−1`) gives the value and
/// advantage carried back into step `t`; δ_t and A_t as in the module doc.
#[allow(clippy::too_many_arguments)]
fn backward<F: Scalar>(
    rewards: &[F],
    values: &[F],
    last_value: F,
    gamma: F,
    lambda: F,
    carry: impl Fn(usize, F, F) -> (F, F),
    advantages: &mut [F],
    returns: &mut [F],
) {
    let gl = gamma * lambda;
    let mut next_value = last_value;
    let mut next_adv = F::zero();
    for t in (0..rewards.len()).rev() {
        let (v_next, a_next) = carry(t, next_value, next_adv);
        let delta = rewards[t] + gamma * v_next - values[t];
        let adv = delta + gl * a_next;
        advantages[t] = adv;
        returns[t] = adv + values[t];
        next_value = values[t];
        next_adv = adv;
    }
}

/// GAE that distinguishes termination from truncation (time limit).
///
/// Shapes: all slices `[T]`. `terminated[t]`: s_{t+1} is terminal (value 0).
/// `truncated[t]`: the episode was cut after step `t`; the value of the real
/// final observation, `final_values[t]` = V(s_{t+1}), is bootstrapped, but the
/// advantage chain is still cut (the next sample belongs to a new episode).
/// `final_values[t]` is read only where `truncated[t] && !terminated[t]`.
/// With `final_values = 0` everywhere this equals [`gae`] with
/// `dones = terminated | truncated`.
#[allow(clippy::too_many_arguments)]
pub fn gae_truncated<F: Scalar>(
    rewards: &[F],
    values: &[F],
    terminated: &[bool],
    truncated: &[bool],
    final_values: &[F],
    last_value: F,
    gamma: F,
    lambda: F,
    advantages: &mut [F],
    returns: &mut [F],
) {
    let n = rewards.len();
    assert!(
        values.len() == n
            && terminated.len() == n
            && truncated.len() == n
            && final_values.len() == n
            && advantages.len() == n
            && returns.len() == n,
        "gae_truncated: all slices must have length T = {n}"
    );
    let carry = |t: usize, next_v: F, next_a: F| {
        let v_next = if terminated[t] {
            F::zero()
        } else if truncated[t] {
            final_values[t]
        } else {
            next_v
        };
        let a_next = if terminated[t] || truncated[t] {
            F::zero()
        } else {
            next_a
        };
        (v_next, a_next)
    };
    backward(
        rewards, values, last_value, gamma, lambda, carry, advantages, returns,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_terminal_step_is_reward_minus_value() {
        let (mut a, mut r) = ([0.0f64], [0.0f64]);
        gae(&[1.0], &[0.25], &[true], 100.0, 0.9, 0.5, &mut a, &mut r);
        assert_eq!(a[0], 0.75);
        assert_eq!(r[0], 1.0);
    }

    #[test]
    fn bootstraps_last_value_when_not_done() {
        let (mut a, mut r) = ([0.0f64], [0.0f64]);
        gae(&[1.0], &[0.25], &[false], 2.0, 0.5, 0.5, &mut a, &mut r);
        assert_eq!(a[0], 1.0 + 0.5 * 2.0 - 0.25);
        assert_eq!(r[0], 2.0);
    }
}
