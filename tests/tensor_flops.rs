//! The FLOP counter (`tensor::flops`) that `uavmec train --compute-bound`
//! divides by the machine's peak: each product kernel counts 2 FLOP per
//! multiply-add it does, and a whole network forward counts what the PyTorch
//! peer's formula (`experiments::bench::forward_macs`) says, less the attention
//! terms of the absent neighbours.
//!
//! The counter is one process-wide number, so every test here holds `LOCK` and
//! reads the difference across its own calls (this binary runs nothing else);
//! a failed test leaves the lock poisoned, which the others ignore.

use ndarray::{ArrayD, IxDyn};
use rand::{rngs::SmallRng, Rng, SeedableRng};
use std::sync::Mutex;
use uavmec::experiments::bench::{forward_macs, synthetic_buffer};
use uavmec::nn::{kernels, ActorCritic, ActorCriticConfig, GatForm};
use uavmec::tensor::{flops, sgemm, Array, Tape};

static LOCK: Mutex<()> = Mutex::new(());

/// FLOPs `f` adds to the counter.
fn counted(f: impl FnOnce()) -> u64 {
    let before = flops::counted();
    f();
    flops::counted() - before
}

fn values(r: &mut SmallRng, shape: &[usize]) -> Array<f64> {
    Array::from_shape_fn(IxDyn(shape), |_| r.random_range(-1.0..1.0))
}

#[test]
fn a_tape_product_counts_two_flops_per_multiply_add_forward_and_backward() {
    let _g = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let mut r = SmallRng::seed_from_u64(1);
    let (m, k, n) = (7, 5, 3);
    let mut t = Tape::<f64>::new();
    let a = t.leaf(values(&mut r, &[m, k]));
    let b = t.leaf(values(&mut r, &[k, n]));
    let mut c = None;
    assert_eq!(counted(|| c = Some(t.matmul(a, b))), 2 * 7 * 5 * 3);
    let loss = t.sum_all(c.unwrap());
    // dA = G·Bᵀ and dB = Aᵀ·G: two products of the same size.
    assert_eq!(counted(|| drop(t.backward(loss))), 2 * 2 * 7 * 5 * 3);

    // Only A wanted: dA alone.
    let mut t = Tape::<f64>::new();
    let a = t.leaf(values(&mut r, &[m, k]));
    let b = t.constant(values(&mut r, &[k, n]));
    let c = t.matmul(a, b);
    let loss = t.sum_all(c);
    assert_eq!(counted(|| drop(t.backward(loss))), 2 * 7 * 5 * 3);
}

#[test]
fn the_rollout_gemv_and_the_sparse_rows_kernel_count_what_they_multiply() {
    let _g = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let (x, w) = (vec![0.5f32; 6], vec![0.25f32; 6 * 10]);
    let mut out = vec![0f32; 4];
    // Columns 3..7 of a [6, 10] matrix: 6 × 4 multiply-adds.
    assert_eq!(
        counted(|| kernels::gemv_acc(&x, &w, 10, 3, &mut out)),
        2 * 6 * 4
    );
    assert_eq!(counted(|| kernels::gemv_acc(&[], &w, 10, 3, &mut out)), 0);

    // Three rows of a 9-wide input with 2, 0 and 5 terms, times [9, 16]: 7 × 16.
    let mut rows = sgemm::SparseRows::new();
    for (i, p) in [(0u32, 1.0), (4, -2.0)] {
        rows.terms.push((i, p));
    }
    rows.end_row();
    rows.end_row();
    for p in [0u32, 2, 3, 7, 8] {
        rows.terms.push((p, 1.0));
    }
    rows.end_row();
    let w = vec![0.5f32; 9 * 16];
    let mut out = vec![0f32; 3 * 16];
    assert_eq!(
        counted(|| sgemm::sparse_rows_fma(&rows, 9, &w, &mut out)),
        2 * 7 * 16
    );
}

#[test]
fn gat_attention_counts_its_dots_and_sums_over_the_kept_nodes_only() {
    let _g = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let mut r = SmallRng::seed_from_u64(2);
    let (b, kn, d, h) = (3, 4, 5, 2);
    // 1 + 0 + 3 kept neighbours, plus every sample's self node: 7 kept nodes.
    let mask = ArrayD::from_shape_vec(
        IxDyn(&[b, kn]),
        vec![
            true, false, false, false, //
            false, false, false, false, //
            true, true, false, true,
        ],
    )
    .unwrap();
    let kept: u64 = 3 + 4;
    let mut t = Tape::<f64>::new();
    let xs = t.leaf(values(&mut r, &[b, d]));
    let xn = t.leaf(values(&mut r, &[b, kn, d]));
    let wa = t.leaf(values(&mut r, &[d, h]));
    let mut out = None;
    // Per kept node and head: a d-long dot (score) and a d-long axpy (sum).
    assert_eq!(
        counted(|| out = Some(t.gat_attend(xs, xn, wa, &mask, 0.2))),
        2 * kept * (h * 2 * d) as u64
    );
    let loss = t.sum_all(out.unwrap());
    // dα's dot, the two axpys into dx and one into dwa: 4 per kept node and head.
    assert_eq!(
        counted(|| drop(t.backward(loss))),
        2 * kept * (h * 4 * d) as u64
    );
}

/// One minibatch through the network on the tape, and one sample through the
/// rollout's kernels: the peer's count of multiply-adds per sample (every
/// neighbour present), less `2·H·(d_g + gat_width)` per absent neighbour (its
/// score and sum in both GAT layers), times 2 FLOP.
#[test]
fn a_network_forward_counts_the_peers_multiply_adds_less_the_absent_neighbours() {
    let _g = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let cfg = ActorCriticConfig::default();
    let (net, store) = ActorCritic::new::<f32>(cfg.clone(), 5);
    let mut rng = SmallRng::seed_from_u64(6);
    let batch = 37;
    let buf = synthetic_buffer(&net, &store, batch, &mut rng);
    let idx: Vec<usize> = (0..batch).collect();
    let mb = buf.minibatch(&idx, true);
    let absent = mb.inputs.nb_mask.iter().filter(|&&m| !m).count() as f64;
    assert!(absent > 0.0 && absent < (batch * cfg.k_nb) as f64);
    let per_absent = 2.0 * (cfg.gat_heads * (cfg.cnn_out + cfg.mlp + cfg.gat_width)) as f64;
    let want = 2.0 * (batch as f64 * forward_macs(&cfg, true) - absent * per_absent);

    let mut tape = Tape::<f32>::new();
    let vars = store.to_tape(&mut tape);
    let got = counted(|| {
        net.forward_tape(&mut tape, &vars, mb.inputs, GatForm::Factored);
    });
    assert_eq!(got as f64, want);

    // The rollout path, one sample at a time, for the first sample's inputs
    // with two neighbours present.
    let pre = net.precompute(&store);
    let mut ws = net.workspace();
    let g1 = cfg.grid;
    let map: Vec<f32> = (0..cfg.map_channels * g1 * g1)
        .map(|i| (i % 3 == 0) as u8 as f32)
        .collect();
    let feats = vec![0.1f32; cfg.n_feat];
    let d_g = cfg.cnn_out + cfg.mlp;
    let (msg1, msg2) = (
        vec![0.2f32; cfg.k_nb * d_g],
        vec![0.3f32; cfg.k_nb * cfg.gat_width],
    );
    let nbm: Vec<bool> = (0..cfg.k_nb).map(|j| j < 2).collect();
    let cat = vec![true; cfg.n_cat];
    let (mut g, mut h1, mut h2, mut mv) = (
        vec![0f32; d_g],
        vec![0f32; cfg.gat_width],
        vec![0f32; cfg.gat_width],
        vec![0f32; cfg.n_move],
    );
    let got = counted(|| {
        net.encode_infer(&store, &mut ws, &map, &feats, &mut g);
        net.gat_infer(1, &store, Some(&pre), &mut ws, &g, &msg1, &nbm, &mut h1);
        net.gat_infer(2, &store, Some(&pre), &mut ws, &h1, &msg2, &nbm, &mut h2);
        net.act_infer(&store, &mut ws, &g, &h2, &cat, &mut rng, &mut mv);
    });
    let absent = (cfg.k_nb - 2) as f64;
    assert_eq!(
        got as f64,
        2.0 * (forward_macs(&cfg, true) - absent * per_absent)
    );
}

/// The shape log behind `uavmec bench --sections products`: every tape gemm
/// between start and stop, distinct shapes sorted with their call counts, a
/// transposed operand marked column-major, nothing kept after the stop.
#[test]
fn the_shape_log_records_each_gemm_between_start_and_stop() {
    let _g = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let mut r = SmallRng::seed_from_u64(3);
    let mut t = Tape::<f64>::new();
    let a = t.leaf(values(&mut r, &[4, 3]));
    let b = t.leaf(values(&mut r, &[3, 2]));
    t.matmul(a, b); // before the start: not recorded
    flops::start_recording();
    let c = t.matmul(a, b);
    t.matmul(a, b);
    let loss = t.sum_all(c);
    drop(t.backward(loss)); // dA = G·Bᵀ [4,2]·[2,3], dB = Aᵀ·G [3,4]·[4,2]
    let log = flops::stop_recording();
    t.matmul(a, b); // after the stop: not recorded
    let shape = |m, k, n, a_col_major, b_col_major| flops::ProductShape {
        m,
        k,
        n,
        a_col_major,
        b_col_major,
    };
    assert_eq!(
        log,
        vec![
            (shape(3, 4, 2, true, false), 1),
            (shape(4, 2, 3, false, true), 1),
            (shape(4, 3, 2, false, false), 2),
        ]
    );
    assert!(flops::stop_recording().is_empty());
}
