//! Tour 4: the policy heads (`src/nn/dist.rs`, SPEC §3): a diagonal Gaussian for the
//! move (Δx, Δy) and a masked categorical for the user to serve (slot 0 = nobody).
//!
//! A UAV's observation has U_max user slots; a slot with no user in coverage is masked
//! (`Observations::action_mask`). The masked log-softmax sets such a slot's log-prob to
//! −∞ (rollout) or −1e9 (tape), so its probability is exactly `exp(−∞) = 0`, sampling
//! by inverting the CDF skips it, and its logit gets exactly zero gradient: no logit
//! value, however large, can make the UAV pick an empty slot.
//!
//! Run: `cargo run --release --example tour_04_heads`

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::nn::dist::{
    categorical_entropy, categorical_sample, gaussian_entropy, gaussian_entropy_tape,
    gaussian_log_prob, gaussian_log_prob_tape, gaussian_sample, masked_log_softmax,
};
use uavmec::nn::MaskedCategoricalTape;
use uavmec::tensor::Tape;

const DRAWS: usize = 100_000;

fn main() {
    let mut rng = SmallRng::seed_from_u64(4);

    // --- Move: a ~ N(μ, diag(e^{2σ})), σ = log_std (state-independent, learned).
    let (mu, log_std) = ([0.3, -0.5], [-0.5, -0.5]);
    let mut a = [0.0; 2];
    gaussian_sample(&mu, &log_std, &mut rng, &mut a);
    let lp = gaussian_log_prob(&a, &mu, &log_std);
    let ent = gaussian_entropy(&log_std);
    let mut tape: Tape<f64> = Tape::new();
    let arr =
        |v: &[f64], shape: &[usize]| ArrayD::from_shape_vec(IxDyn(shape), v.to_vec()).unwrap();
    let (mu_v, ls_v, a_v) = (
        tape.leaf(arr(&mu[..], &[1, 2])),
        tape.leaf(arr(&log_std[..], &[2])),
        tape.constant(arr(&a[..], &[1, 2])),
    );
    let lp_t = gaussian_log_prob_tape(&mut tape, mu_v, ls_v, a_v);
    let ent_t = gaussian_entropy_tape(&mut tape, ls_v);
    println!(
        "move: μ = {mu:?}, log_std = {log_std:?}, sampled a = [{:.4}, {:.4}]",
        a[0], a[1]
    );
    println!(
        "  log π(a) = Σ_d −½((a−μ)/e^σ)² − σ − ½ln2π = {lp:.6} (tape: {:.6})",
        tape.scalar(lp_t)
    );
    println!(
        "  entropy = Σ_d ½ + ½ln2π + σ = {ent:.6} (tape: {:.6})",
        tape.scalar(ent_t)
    );
    println!("  the env clips the move to norm ≤ 1 and scales it by V_max·Δt (SPEC §1)");

    // --- User choice: slot 0 = serve nobody, slots 1–3 hold users, slot 4 is empty.
    // The empty slot gets the largest logit on purpose.
    let logits = [0.2f64, 1.0, -0.4, 0.6, 5.0];
    let mask = [true, true, true, true, false];
    let mut lps = [0.0f64; 5];
    masked_log_softmax(&logits, &mask, &mut lps);
    let probs: Vec<f64> = lps.iter().map(|l| l.exp()).collect();
    let mut counts = [0usize; 5];
    for _ in 0..DRAWS {
        counts[categorical_sample(&lps, &mask, &mut rng)] += 1;
    }
    println!("user choice: logits {logits:?}, mask {mask:?}");
    println!("  slot  log π       π          sampled / {DRAWS}");
    for n in 0..5 {
        println!(
            "  {n}     {:<10.5} {:<10.5} {:.5}",
            lps[n],
            probs[n],
            counts[n] as f64 / DRAWS as f64
        );
    }
    println!(
        "  entropy −Σ π log π over allowed slots = {:.6}",
        categorical_entropy(&lps, &mask)
    );

    // On the tape (the PPO loss): log-prob of the chosen slot and its gradient.
    let mut tape: Tape<f64> = Tape::new();
    let lg = tape.leaf(arr(&logits[..], &[1, 5]));
    let cat = MaskedCategoricalTape::new(&mut tape, lg, &arr_bool(&mask));
    let chosen = cat.log_prob(&mut tape, &[1]);
    let h = cat.entropy(&mut tape);
    println!(
        "  tape: log π(slot 1) = {:.6}, entropy = {:.6}, masked log π = {:e}",
        tape.scalar(chosen),
        tape.scalar(h),
        tape.value(cat.log_probs)[[0, 4]]
    );
    let grads = tape.backward(chosen);
    let g = grads.get(lg).expect("logits are a leaf");
    println!(
        "  d log π(slot 1) / d logits = {:?}",
        g.iter().map(|x| format!("{x:.5}")).collect::<Vec<_>>()
    );
    println!(
        "masked slot: probability {}, sampled {} times, gradient {}",
        probs[4],
        counts[4],
        g[[0, 4]]
    );
}

fn arr_bool(mask: &[bool]) -> ArrayD<bool> {
    ArrayD::from_shape_vec(IxDyn(&[1, mask.len()]), mask.to_vec()).unwrap()
}
