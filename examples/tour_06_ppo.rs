//! Tour 6: GAE and PPO's clipped surrogate on a tiny buffer (`src/algo/gae.rs`,
//! `src/algo/ppo.rs` `clipped_surrogate`; SPEC §4: γ = 0.99, λ = 0.95, ε = 0.2).
//!
//! Six slots of one UAV: an episode ends after slot 2 (`dones[2]`), the second one is
//! cut after slot 5 and bootstrapped with V(s_6). The advantages are computed twice:
//! by the library's backward recursion `A_t = δ_t + γλ(1 − d_t)A_{t+1}` and here as the
//! explicit sum `A_t = Σ_l (γλ)^l δ_{t+l}` within the episode. Then each sample gets a
//! new-policy ratio r = π/π_old, and the surrogate `−mean(min(r·A, clip(r, 1−ε, 1+ε)·A))`
//! is taken on the tape. Where the clip binds (r > 1+ε with A > 0, or r < 1−ε with
//! A < 0) the sample's gradient is exactly 0: PPO stops pushing a ratio that has moved
//! far enough in the advantage's direction.
//!
//! Run: `cargo run --release --example tour_06_ppo`

use ndarray::{ArrayD, IxDyn};
use uavmec::algo::gae::gae;
use uavmec::algo::ppo::clipped_surrogate;
use uavmec::tensor::Tape;

const GAMMA: f64 = 0.99;
const LAMBDA: f64 = 0.95;
const CLIP: f64 = 0.2;

fn main() {
    let rewards = [1.0, -0.5, 2.0, 0.2, -1.0, 0.5];
    let values = [0.8, 0.6, 1.5, 0.4, 0.1, 0.3];
    let dones = [false, false, true, false, false, false];
    let last_value = 0.25; // V(s_6), the cut segment's bootstrap
    let n = rewards.len();
    let (mut adv, mut ret) = (vec![0.0; n], vec![0.0; n]);
    gae(
        &rewards, &values, &dones, last_value, GAMMA, LAMBDA, &mut adv, &mut ret,
    );

    // δ_t = r_t + γ(1 − d_t)V(s_{t+1}) − V(s_t)
    let next_v = |t: usize| if t + 1 < n { values[t + 1] } else { last_value };
    let delta: Vec<f64> = (0..n)
        .map(|t| rewards[t] + if dones[t] { 0.0 } else { GAMMA * next_v(t) } - values[t])
        .collect();
    println!("t  r_t    V(s_t)  done   δ_t        A_t = Σ_l (γλ)^l δ_t+l        library A_t   return R_t");
    let mut worst: f64 = 0.0;
    for t in 0..n {
        let (mut sum, mut w, mut terms) = (0.0, 1.0, Vec::new());
        for l in t..n {
            sum += w * delta[l];
            terms.push(format!("{w:.3}·{:.3}", delta[l]));
            if dones[l] {
                break; // the episode ended after slot l: nothing later belongs to it
            }
            w *= GAMMA * LAMBDA;
        }
        worst = worst.max((sum - adv[t]).abs());
        println!(
            "{t}  {:<5}  {:<6}  {:<5}  {:+.5}   {:+.5} ({} terms)            {:+.5}     {:+.5}",
            rewards[t],
            values[t],
            dones[t],
            delta[t],
            sum,
            terms.len(),
            adv[t],
            ret[t]
        );
    }
    println!("GAE: max |explicit sum - library| = {worst:.3e}");

    // PPO: ratios of a new policy to the sampler's, chosen to show both clip cases.
    let ratios = [1.35, 0.75, 1.1, 0.7, 1.3, 0.9];
    let logp_old = [-1.2, -0.8, -2.0, -1.5, -0.3, -1.1];
    let logp: Vec<f64> = (0..n).map(|i| logp_old[i] + f64::ln(ratios[i])).collect();
    let mut tape: Tape<f64> = Tape::new();
    let arr = |v: &[f64]| ArrayD::from_shape_vec(IxDyn(&[v.len()]), v.to_vec()).unwrap();
    let lp = tape.leaf(arr(&logp));
    let lp_old = tape.constant(arr(&logp_old));
    let a = tape.constant(arr(&adv));
    let (loss, _) = clipped_surrogate(&mut tape, lp, lp_old, a, CLIP);
    let grads = tape.backward(loss);
    let g = grads.get(lp).expect("logp is a leaf");

    println!("i  A_i       r_i    r·A       clip(r)·A  min       clip binds  dL/dlog π_i");
    let (mut hand_loss, mut bound, mut zero_grad) = (0.0, 0, 0);
    for i in 0..n {
        let (r, ai) = (ratios[i], adv[i]);
        let (s1, s2) = (r * ai, r.clamp(1.0 - CLIP, 1.0 + CLIP) * ai);
        let binds = s2 < s1; // the minimum picks the clipped term: no gradient through r
        hand_loss -= s1.min(s2) / n as f64;
        bound += usize::from(binds);
        zero_grad += usize::from(binds && g[[i]] == 0.0);
        // Unclipped: d(−r·A/n)/d log π = −r·A/n (r = e^{log π − log π_old}).
        let want = if binds { 0.0 } else { -r * ai / n as f64 };
        println!(
            "{i}  {ai:+.5}  {r:<5}  {s1:+.5}  {s2:+.5}   {:+.5}  {binds:<10}  {:+.6} (by hand {want:+.6})",
            s1.min(s2),
            g[[i]]
        );
    }
    println!(
        "surrogate loss: tape {:.9}, by hand {hand_loss:.9}",
        tape.scalar(loss)
    );
    println!("clipped samples: {bound}, with zero gradient: {zero_grad}");
}
