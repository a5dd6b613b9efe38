//! Action distributions of the SPEC §3 actor: a diagonal Gaussian with a
//! state-independent log-std (movement) and a masked categorical (which user to
//! serve; slot 0 = serve nobody). Tape versions for the PPO loss, slice
//! versions for rollouts.

use super::init::normal;
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::Rng;

/// ln(2π).
pub const LOG_2PI: f64 = 1.837_877_066_409_345_5;

/// Gaussian log-density summed over action dims:
/// `Σ_d [-½((a_d − μ_d) e^{−σ_d})² − σ_d − ½ ln 2π]`, `σ = log_std`.
/// `mu [B, D]`, `log_std [D]`, `action [B, D]` -> `[B]`.
pub fn gaussian_log_prob_tape<F: Scalar>(
    tape: &mut Tape<F>,
    mu: Var,
    log_std: Var,
    action: Var,
) -> Var {
    let diff = tape.sub(action, mu);
    let nls = tape.neg(log_std);
    let inv_std = tape.exp(nls);
    let z = tape.mul(diff, inv_std);
    let z2 = tape.square(z);
    let q = tape.mul_scalar(z2, F::from_f64(-0.5));
    let t = tape.sub(q, log_std);
    let t = tape.add_scalar(t, F::from_f64(-0.5 * LOG_2PI));
    tape.sum_axis(t, 1, false)
}

/// Gaussian entropy `Σ_d (½ + ½ ln 2π + σ_d)` (state-independent): `log_std [D]` -> `[]`.
pub fn gaussian_entropy_tape<F: Scalar>(tape: &mut Tape<F>, log_std: Var) -> Var {
    let t = tape.add_scalar(log_std, F::from_f64(0.5 + 0.5 * LOG_2PI));
    tape.sum_all(t)
}

/// Masked categorical over `N` choices on the tape: holds masked log-softmax
/// `log π [B, N]`; a masked choice has probability exactly 0.
pub struct MaskedCategoricalTape {
    /// `log π [B, N]` (masked entries: the tape's finite large negative).
    pub log_probs: Var,
    /// The mask as 0/1 constant `[B, N]`.
    mask01: Var,
}

impl MaskedCategoricalTape {
    /// `logits [B, N]`, `mask [B, N]` (true = allowed; every row needs one true).
    pub fn new<F: Scalar>(tape: &mut Tape<F>, logits: Var, mask: &ArrayD<bool>) -> Self {
        let log_probs = tape.log_softmax(logits, 1, Some(mask));
        let m01: Array<F> = mask.mapv(|b| if b { F::one() } else { F::zero() });
        let mask01 = tape.constant(m01);
        MaskedCategoricalTape { log_probs, mask01 }
    }

    /// `log π(choice_b)` for each row: `choice [B]` -> `[B]`.
    pub fn log_prob<F: Scalar>(&self, tape: &mut Tape<F>, choice: &[usize]) -> Var {
        let b = choice.len();
        let idx = ArrayD::from_shape_vec(IxDyn(&[b, 1]), choice.to_vec()).expect("[B,1]");
        let g = tape.gather(self.log_probs, 1, &idx);
        tape.reshape(g, &[b])
    }

    /// Entropy `−Σ_n π_n log π_n` per row `[B]`; masked entries contribute exactly 0
    /// (their `log π` is multiplied by the 0/1 mask before the product).
    pub fn entropy<F: Scalar>(&self, tape: &mut Tape<F>) -> Var {
        let lp = tape.mul(self.log_probs, self.mask01);
        let p = tape.exp(self.log_probs);
        let plp = tape.mul(p, lp);
        let s = tape.sum_axis(plp, 1, false);
        tape.neg(s)
    }
}

// ------------------------------------------------------------- inference

/// Gaussian log-density of `a` (slices of length D).
pub fn gaussian_log_prob<F: Scalar>(a: &[F], mu: &[F], log_std: &[F]) -> F {
    let mut s = 0.0;
    for d in 0..a.len() {
        let ls = log_std[d].to_f64();
        let z = (a[d].to_f64() - mu[d].to_f64()) * (-ls).exp();
        s += -0.5 * z * z - ls - 0.5 * LOG_2PI;
    }
    F::from_f64(s)
}

/// Gaussian entropy of a diagonal Gaussian with `log_std`.
pub fn gaussian_entropy<F: Scalar>(log_std: &[F]) -> F {
    F::from_f64(
        log_std
            .iter()
            .map(|l| 0.5 + 0.5 * LOG_2PI + l.to_f64())
            .sum(),
    )
}

/// `out = μ + e^{σ} ε`, `ε ~ N(0, I)`.
pub fn gaussian_sample<F: Scalar>(mu: &[F], log_std: &[F], rng: &mut SmallRng, out: &mut [F]) {
    for d in 0..mu.len() {
        out[d] = mu[d] + log_std[d].exp() * F::from_f64(normal(rng));
    }
}

/// Masked log-softmax of one row: `out[n] = logits[n] − logsumexp(allowed)` for
/// allowed `n`, `−∞` for masked ones (probability exactly 0). Panics if no choice is allowed.
pub fn masked_log_softmax<F: Scalar>(logits: &[F], mask: &[bool], out: &mut [F]) {
    let mut m = F::NEG_INF;
    for (n, &l) in logits.iter().enumerate() {
        if mask[n] {
            m = m.max(l);
        }
    }
    assert!(
        m > F::NEG_INF,
        "masked categorical with every choice masked"
    );
    let mut sum = F::zero();
    for (n, &l) in logits.iter().enumerate() {
        if mask[n] {
            sum += (l - m).exp();
        }
    }
    let lse = m + sum.ln();
    for (n, &l) in logits.iter().enumerate() {
        out[n] = if mask[n] { l - lse } else { F::NEG_INF };
    }
}

/// Entropy of a row of masked log-probabilities (masked entries skipped).
pub fn categorical_entropy<F: Scalar>(log_probs: &[F], mask: &[bool]) -> F {
    let mut h = F::zero();
    for (n, &lp) in log_probs.iter().enumerate() {
        if mask[n] {
            h -= lp.exp() * lp;
        }
    }
    h
}

/// Draws a choice from a row of masked log-probabilities by inverting the CDF;
/// a masked choice is never returned.
pub fn categorical_sample<F: Scalar>(log_probs: &[F], mask: &[bool], rng: &mut SmallRng) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    let mut last = usize::MAX;
    for (n, &lp) in log_probs.iter().enumerate() {
        if mask[n] {
            acc += lp.to_f64().exp();
            last = n;
            if u < acc {
                return n;
            }
        }
    }
    assert!(
        last != usize::MAX,
        "masked categorical with every choice masked"
    );
    last // rounding left u just above the total: the last allowed choice
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Logits, a mask with choice 1 masked, and their masked log-softmax.
    fn example_row() -> ([f64; 4], [bool; 4], [f64; 4]) {
        let logits = [0.3f64, 2.0, -1.0, 0.5];
        let mask = [true, false, true, true];
        let mut lp = [0.0; 4];
        masked_log_softmax(&logits, &mask, &mut lp);
        (logits, mask, lp)
    }

    #[test]
    fn masked_choice_never_sampled_and_frequencies_match() {
        let (_, mask, lp) = example_row();
        assert_eq!(lp[1], f64::NEG_INFINITY);
        assert_eq!(lp[1].exp(), 0.0);
        let total: f64 = lp.iter().map(|l| l.exp()).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let mut rng = SmallRng::seed_from_u64(5);
        let mut counts = [0usize; 4];
        let n = 100_000;
        for _ in 0..n {
            counts[categorical_sample(&lp, &mask, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        for i in [0, 2, 3] {
            let p = lp[i].exp();
            let sd = (p * (1.0 - p) / n as f64).sqrt();
            let f = counts[i] as f64 / n as f64;
            assert!((f - p).abs() < 5.0 * sd, "choice {i}: freq {f} vs p {p}");
        }
    }

    #[test]
    fn gaussian_entropy_is_half_log_of_2_pi_e_variance() {
        let ls = [0.1f64, -0.7, 1.3];
        let want: f64 = ls
            .iter()
            .map(|&l| {
                0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E * (2.0 * l).exp()).ln()
            })
            .sum();
        assert!((gaussian_entropy(&ls) - want).abs() < 1e-12);
        let mut t = Tape::<f64>::new();
        let v = t.constant(ndarray::arr1(&ls).into_dyn());
        let h = gaussian_entropy_tape(&mut t, v);
        assert!((t.value(h).sum() - want).abs() < 1e-12);
    }

    #[test]
    fn categorical_entropy_is_minus_sum_p_log_p_over_allowed_choices() {
        let (logits, mask, lp) = example_row();
        // p over the allowed choices, from the logits directly
        let z: f64 = [0, 2, 3].iter().map(|&n| logits[n].exp()).sum();
        let want: f64 = [0, 2, 3]
            .iter()
            .map(|&n| {
                let p = logits[n].exp() / z;
                -p * p.ln()
            })
            .sum();
        assert!(want > 0.5);
        assert!((categorical_entropy(&lp, &mask) - want).abs() < 1e-12);
    }

    #[test]
    fn gaussian_sample_is_mean_plus_std_times_the_next_normal() {
        let (mu, ls) = ([0.5f64, -2.0, 0.0], [0.2, -1.0, 0.7]);
        let mut rng = SmallRng::seed_from_u64(11);
        let mut replay = rng.clone();
        let mut out = [f64::NAN; 3];
        for _ in 0..5 {
            gaussian_sample(&mu, &ls, &mut rng, &mut out);
            for d in 0..3 {
                let want = mu[d] + ls[d].exp() * normal(&mut replay);
                assert!(
                    (out[d] - want).abs() < 1e-15,
                    "dim {d}: {} vs {want}",
                    out[d]
                );
            }
        }
    }

    #[test]
    fn gaussian_logp_matches_closed_form() {
        let (a, mu, ls) = ([0.5f64, -1.0], [0.0, 0.2], [0.1, -0.3]);
        let want: f64 = (0..2)
            .map(|d| {
                let s = ls[d].exp();
                -((a[d] - mu[d]) * (a[d] - mu[d])) / (2.0 * s * s)
                    - (s * (2.0 * std::f64::consts::PI).sqrt()).ln()
            })
            .sum();
        assert!((gaussian_log_prob(&a, &mu, &ls) - want).abs() < 1e-12);
        assert!((LOG_2PI - (2.0 * std::f64::consts::PI).ln()).abs() < 1e-15);
    }
}
