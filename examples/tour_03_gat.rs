//! Tour 3: the paper's GAT (`src/nn/gat.rs`, eqs. (23)–(25)) and the two message
//! rounds of Algorithm 1 (lines 6–8; `src/algo/eps_ppo.rs`, `message_passing`).
//!
//! Four UAVs. Each has K = 3 neighbour slots; a slot is either a neighbour's index
//! (nearest first) or padding (mask false: nobody there, or beyond R_com). UAV 0's
//! third slot holds UAV 3, masked: in the softmax of eq. (24) it gets weight exactly 0,
//! so whatever sits in that slot of the inbox cannot change UAV 0's output.
//! Per head k: `ζ_jk = LeakyReLU(a^k · W^k x_j)`, `α_·k = softmax_j ζ_·k` over
//! j ∈ {self} ∪ present neighbours, `out = ELU(mean_k Σ_j α_jk W^k x_j)`.
//! Here all UAVs share one set of weights (as at initialisation, SPEC §4), so UAVs 0 and
//! 1, which attend over the same node set {0, 1, 2}, compute the same h1 and h2; in
//! training each θ_m drifts on its own data and gossip pulls them back together.
//!
//! Run: `cargo run --release --example tour_03_gat`

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::nn::{GatForm, GatLayer, ParamStore};
use uavmec::tensor::Tape;

const M: usize = 4;
const K: usize = 3;
/// Width of g (round-1 messages) and of the GAT outputs h1, h2.
const D_G: usize = 6;
const HEADS: usize = 2;
const WIDTH: usize = 4;

/// `[M][K]` (neighbour, present): the communication graph of one slot.
const GRAPH: [[(usize, bool); K]; M] = [
    [(1, true), (2, true), (3, false)], // UAV 3 is in the table but masked
    [(0, true), (2, true), (1, false)], // padding = own index, masked
    [(1, true), (0, true), (3, true)],
    [(2, true), (3, false), (3, false)],
];

/// One round for every UAV: fill each inbox from the senders' vectors `x` (`[M][w]`),
/// print who sends what to whom, run `layer` and return the outputs `[M][WIDTH]`.
fn round(layer: &GatLayer, store: &ParamStore<f64>, x: &[Vec<f64>], name: &str) -> Vec<Vec<f64>> {
    let w = x[0].len();
    let pre = layer.precompute(store);
    let mut scratch = layer.scratch::<f64>(K);
    let mut outs = Vec::new();
    for m in 0..M {
        let mut inbox = vec![0.0; K * w]; // absent slots stay zero
        let mut mask = [false; K];
        for (s, &(j, present)) in GRAPH[m].iter().enumerate() {
            if present {
                inbox[s * w..(s + 1) * w].copy_from_slice(&x[j]);
                mask[s] = true;
                println!("  {name}: UAV {j} -> UAV {m} (slot {s}): {}", show(&x[j]));
            }
        }
        let mut out = vec![0.0; WIDTH];
        let form = GatForm::Factored;
        layer.infer(
            store,
            Some(&pre),
            form,
            &x[m],
            &inbox,
            &mask,
            &mut scratch,
            &mut out,
        );
        if m == 0 {
            println!("  UAV 0's attention weights α[j, head] (j = 0 is itself):");
            for j in 0..=K {
                let a: Vec<String> = (0..HEADS)
                    .map(|k| format!("{:.6}", scratch.alpha[j * HEADS + k]))
                    .collect();
                let who = if j == 0 {
                    "self".to_string()
                } else {
                    format!("slot {}", j - 1)
                };
                println!("    {who:7} {}", a.join("  "));
            }
        }
        outs.push(out);
    }
    outs
}

fn show(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:+.3}")).collect();
    format!("[{}]", s.join(", "))
}

fn main() {
    let mut rng = SmallRng::seed_from_u64(3);
    let mut store = ParamStore::<f64>::new();
    let gat1 = GatLayer::new(&mut store, "gat1", D_G, HEADS, WIDTH, &mut rng);
    let gat2 = GatLayer::new(&mut store, "gat2", WIDTH, HEADS, WIDTH, &mut rng);
    // g_m: each UAV's own encoding of its observation (here random numbers).
    let g: Vec<Vec<f64>> = (0..M)
        .map(|_| (0..D_G).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();

    println!("round 1: every UAV sends its g_j to the UAVs that hold it in a present slot");
    let h1 = round(&gat1, &store, &g, "g");
    println!("round 2: every UAV sends its h1_j the same way");
    let h2 = round(&gat2, &store, &h1, "h1");
    for m in 0..M {
        println!("UAV {m}: z = [g ‖ h2] = {} ‖ {}", show(&g[m]), show(&h2[m]));
    }

    // The masked slot: its weight, and UAV 0's output with garbage in that slot.
    let pre = gat1.precompute(&store);
    let mut s = gat1.scratch::<f64>(K);
    let mask = [true, true, false];
    let mut inbox: Vec<f64> = [g[1].as_slice(), &g[2], &g[3]].concat();
    // UAV 0's h1 from `inbox`, and the masked slot's weight per head.
    let mut h1_of_0 = |inbox: &[f64]| {
        let mut out = vec![0.0; WIDTH];
        let form = GatForm::Factored;
        gat1.infer(
            &store,
            Some(&pre),
            form,
            &g[0],
            inbox,
            &mask,
            &mut s,
            &mut out,
        );
        (
            out,
            (0..HEADS)
                .map(|k| s.alpha[3 * HEADS + k])
                .collect::<Vec<f64>>(),
        )
    };
    let (a, masked) = h1_of_0(&inbox);
    inbox[2 * D_G..].fill(1e6);
    let (b, _) = h1_of_0(&inbox);
    println!("masked slot's weight per head: {masked:?}");
    println!(
        "masked weight exactly 0: {}",
        masked.iter().all(|&w| w == 0.0)
    );
    println!(
        "UAV 0's h1 unchanged with 1e6 in the masked slot: {}",
        a == b
    );

    // The tape's direct form (training) on the same inputs gives the same h1.
    let mut tape = Tape::new();
    let vars = store.to_tape(&mut tape);
    let xs = tape.constant(ArrayD::from_shape_vec(IxDyn(&[1, D_G]), g[0].clone()).unwrap());
    let xn = tape.constant(ArrayD::from_shape_vec(IxDyn(&[1, K, D_G]), inbox).unwrap());
    let nb = ArrayD::from_shape_vec(IxDyn(&[1, K]), mask.to_vec()).unwrap();
    let y = gat1.forward_tape(&mut tape, &vars, xs, xn, &nb, GatForm::Direct);
    let diff = tape
        .value(y)
        .iter()
        .zip(&a)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max);
    println!("max |tape (direct form) - infer (factored form)| = {diff:.3e}");
}
