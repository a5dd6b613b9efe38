//! The MADDPG replay buffer: what goes in comes out (maps bit-packed), the next
//! slot respects episode ends, ring overwrite, sampling validity, binary round trip.

use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::algo::replay::{ReplayBuffer, ReplayLayout, SlotRef};

fn layout() -> ReplayLayout {
    ReplayLayout {
        num_agents: 2,
        n_feat: 3,
        map_len: 70, // more than one u64 word
        n_cat: 3,
        n_move: 2,
        state_dim: 4,
    }
}

/// Owned data of slot number `t` (distinct values per slot and agent).
struct Slot {
    state: Vec<f32>,
    feats: Vec<f32>,
    maps: Vec<f32>,
    masks: Vec<bool>,
    moves: Vec<f32>,
    choices: Vec<usize>,
    rewards: Vec<f32>,
    done: bool,
}

fn slot(t: usize, done: bool) -> Slot {
    let l = layout();
    let m = l.num_agents;
    Slot {
        state: (0..l.state_dim).map(|i| (100 * t + i) as f32).collect(),
        feats: (0..m * l.n_feat)
            .map(|i| (t as f32) + 0.01 * i as f32)
            .collect(),
        maps: (0..m * l.map_len)
            .map(|i| (i * 7 + t * 3).is_multiple_of(5) as u8 as f32)
            .collect(),
        masks: (0..m * l.n_cat)
            .map(|i| i % l.n_cat != 2 || t.is_multiple_of(2))
            .collect(),
        moves: (0..m * l.n_move)
            .map(|i| -0.5 + 0.1 * (t + i) as f32)
            .collect(),
        choices: (0..m).map(|a| (t + a) % 2).collect(),
        rewards: (0..m).map(|a| t as f32 - a as f32).collect(),
        done,
    }
}

fn push(buf: &mut ReplayBuffer, s: &Slot) -> usize {
    buf.push(&SlotRef {
        state: &s.state,
        feats: &s.feats,
        maps: &s.maps,
        masks: &s.masks,
        moves: &s.moves,
        choices: &s.choices,
        rewards: &s.rewards,
        done: s.done,
    })
}

fn check_obs(buf: &ReplayBuffer, i: usize, s: &Slot) {
    let l = layout();
    let mut o = vec![0.0; l.obs_dim()];
    for a in 0..l.num_agents {
        buf.obs_into(i, a, &mut o);
        assert_eq!(&o[..l.n_feat], &s.feats[a * l.n_feat..(a + 1) * l.n_feat]);
        assert_eq!(&o[l.n_feat..], &s.maps[a * l.map_len..(a + 1) * l.map_len]);
        assert_eq!(buf.choice(i, a), s.choices[a]);
    }
    assert_eq!(buf.state(i), &s.state[..]);
    assert_eq!(buf.masks(i), &s.masks[..]);
    assert_eq!(buf.moves(i), &s.moves[..]);
    assert_eq!(buf.rewards(i), &s.rewards[..]);
    assert_eq!(buf.done(i), s.done);
}

#[test]
fn what_goes_in_comes_out_and_next_respects_done() {
    let mut buf = ReplayBuffer::new(layout(), 100);
    // episode A: slots 0,1,2 (2 done); episode B: 3,4 (open)
    let slots: Vec<Slot> = (0..5).map(|t| slot(t, t == 2)).collect();
    for (t, s) in slots.iter().enumerate() {
        assert_eq!(push(&mut buf, s), t);
    }
    for (t, s) in slots.iter().enumerate() {
        check_obs(&buf, t, s);
    }
    assert!(buf.sampleable(0) && buf.sampleable(1) && buf.sampleable(2) && buf.sampleable(3));
    assert!(
        !buf.sampleable(4),
        "newest slot of a running episode has no successor"
    );
    assert_eq!(buf.next_of(1), 2);
    assert_eq!(
        buf.next_of(2),
        2,
        "a done slot does not chain into the next episode"
    );
    assert_eq!(buf.next_of(3), 4);
    // the batch: next state / next obs are the successor's, actions one-hot
    let batch = buf.gather(&[1, 2, 3], &[0, 1]);
    let l = layout();
    assert_eq!(batch.state.row(0).to_vec(), slots[1].state);
    assert_eq!(batch.next_state.row(0).to_vec(), slots[2].state);
    assert_eq!(batch.next_state.row(1).to_vec(), slots[2].state);
    assert_eq!(batch.next_state.row(2).to_vec(), slots[4].state);
    assert_eq!(batch.done, vec![false, true, false]);
    for a in 0..2 {
        let nf = l.n_feat;
        assert_eq!(
            batch.next_obs[a].row(2).to_vec()[..nf],
            slots[4].feats[a * nf..(a + 1) * nf]
        );
        assert_eq!(
            batch.obs[a].row(0).to_vec()[nf..],
            slots[1].maps[a * l.map_len..(a + 1) * l.map_len]
        );
        for k in 0..l.n_cat {
            assert_eq!(batch.next_mask[a][[0, k]], slots[2].masks[a * l.n_cat + k]);
        }
        let ad = l.action_dim();
        let row = batch.actions.row(0).to_vec();
        assert_eq!(row[a * ad..a * ad + 2], slots[1].moves[a * 2..a * 2 + 2]);
        let oh = &row[a * ad + 2..(a + 1) * ad];
        let mut want = vec![0.0; l.n_cat];
        want[slots[1].choices[a]] = 1.0;
        assert_eq!(oh, &want[..]);
        assert_eq!(batch.rewards[[0, a]], slots[1].rewards[a]);
    }
    // slot 4 gains its successor
    push(&mut buf, &slot(5, false));
    assert!(buf.sampleable(4));
    // an abandoned episode's last slot never gets a successor
    buf.end_episode();
    push(&mut buf, &slot(6, true));
    assert!(!buf.sampleable(5));
    assert!(buf.sampleable(6));
}

#[test]
fn ring_overwrites_the_oldest_and_never_links_across_the_head() {
    let mut buf = ReplayBuffer::new(layout(), 4);
    for t in 0..6 {
        push(&mut buf, &slot(t, false)); // one long episode
    }
    assert_eq!(buf.len(), 4);
    // ring now holds t = 4, 5, 2, 3 at indices 0..4; newest is index 1 (t = 5)
    check_obs(&buf, 0, &slot(4, false));
    check_obs(&buf, 1, &slot(5, false));
    check_obs(&buf, 2, &slot(2, false));
    assert!(
        !buf.sampleable(1),
        "newest slot's successor would be the oldest"
    );
    assert!(
        buf.sampleable(3) && buf.next_of(3) == 0,
        "t=3 -> t=4 across the wrap"
    );
    let mut rng = SmallRng::seed_from_u64(1);
    let idx = buf.sample_index(200, &mut rng).unwrap();
    assert!(idx.iter().all(|&i| i != 1));
    for i in [0, 2, 3] {
        assert!(idx.contains(&i));
    }
    let idx2 = buf
        .sample_index(200, &mut SmallRng::seed_from_u64(1))
        .unwrap();
    assert_eq!(idx, idx2);
    assert!(ReplayBuffer::new(layout(), 4)
        .sample_index(3, &mut rng)
        .is_none());
}

#[test]
fn binary_round_trip_and_memory_is_lean() {
    let mut buf = ReplayBuffer::new(layout(), 8);
    for t in 0..11 {
        push(&mut buf, &slot(t, t % 4 == 3));
    }
    let mut bytes = Vec::new();
    buf.write_to(&mut bytes).unwrap();
    let back = ReplayBuffer::read_from(&mut bytes.as_slice(), &layout()).unwrap();
    assert_eq!(back.len(), buf.len());
    for i in 0..buf.len() {
        assert_eq!(back.sampleable(i), buf.sampleable(i));
        let (a, b) = (back.gather(&[i], &[0, 1]), buf.gather(&[i], &[0, 1]));
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.next_obs, b.next_obs);
        assert_eq!(a.actions, b.actions);
        assert_eq!(a.rewards, b.rewards);
        assert_eq!(a.done, b.done);
    }
    let mut other = layout();
    other.n_feat = 4;
    assert!(ReplayBuffer::read_from(&mut bytes.as_slice(), &other).is_err());
    // memory: the map costs bits, not floats; estimate matches what is held
    let l = layout();
    assert_eq!(buf.heap_bytes(), 8 * l.bytes_per_slot());
    // Table II size: 72 000 slots (900 episodes x 80) stay well under 1 GiB
    let big = ReplayLayout {
        num_agents: 10,
        n_feat: 57,
        map_len: 512,
        n_cat: 9,
        n_move: 2,
        state_dim: 190,
    };
    assert!(72_000 * big.bytes_per_slot() < 400 << 20);
}

/// Every field of every row of a gathered batch (repeated slots, a done slot,
/// one UAV's current observations only) against the pushed slots themselves.
#[test]
fn gather_returns_each_drawn_slot_and_its_successor_field_by_field() {
    let l = layout();
    let (m, c, ad) = (l.num_agents, l.n_cat, l.action_dim());
    let mut buf = ReplayBuffer::new(l.clone(), 100);
    let slots: Vec<Slot> = (0..6).map(|t| slot(t, t == 2)).collect();
    for s in &slots {
        push(&mut buf, s);
    }
    let index = [3, 0, 2, 3, 1];
    let next = |i: usize| if slots[i].done { i } else { i + 1 };
    for obs_agents in [vec![1], vec![0, 1]] {
        let batch = buf.gather(&index, &obs_agents);
        assert_eq!(batch.index, index);
        for a in 0..m {
            let rows = if obs_agents.contains(&a) {
                index.len()
            } else {
                0
            };
            assert_eq!(batch.obs[a].dim(), (rows, l.obs_dim()), "UAV {a}'s obs");
            assert_eq!(batch.next_obs[a].dim(), (index.len(), l.obs_dim()));
            assert_eq!(batch.mask[a].shape(), &[index.len(), c]);
        }
        for (r, &i) in index.iter().enumerate() {
            let (s, n) = (&slots[i], &slots[next(i)]);
            assert_eq!(batch.state.row(r).to_vec(), s.state);
            assert_eq!(batch.next_state.row(r).to_vec(), n.state);
            assert_eq!(batch.done[r], s.done);
            assert_eq!(batch.rewards.row(r).to_vec(), s.rewards);
            for a in 0..m {
                let obs_of = |x: &Slot| -> Vec<f32> {
                    let f = &x.feats[a * l.n_feat..(a + 1) * l.n_feat];
                    let map = &x.maps[a * l.map_len..(a + 1) * l.map_len];
                    f.iter().chain(map).copied().collect()
                };
                if obs_agents.contains(&a) {
                    assert_eq!(batch.obs[a].row(r).to_vec(), obs_of(s), "obs {a} row {r}");
                }
                assert_eq!(
                    batch.next_obs[a].row(r).to_vec(),
                    obs_of(n),
                    "next obs {a} row {r}"
                );
                for k in 0..c {
                    assert_eq!(batch.mask[a][[r, k]], s.masks[a * c + k]);
                    assert_eq!(batch.next_mask[a][[r, k]], n.masks[a * c + k]);
                }
                let row = batch.actions.row(r).to_vec();
                assert_eq!(row[a * ad..a * ad + l.n_move], s.moves[a * 2..a * 2 + 2]);
                let mut one_hot = vec![0.0; c];
                one_hot[s.choices[a]] = 1.0;
                assert_eq!(row[a * ad + l.n_move..(a + 1) * ad], one_hot[..]);
            }
        }
    }
}

#[test]
fn obs_terms_are_the_features_and_the_set_map_bits_in_order() {
    let l = layout();
    let mut buf = ReplayBuffer::new(l.clone(), 10);
    let slots: Vec<Slot> = (0..4).map(|t| slot(t, t == 3)).collect();
    for s in &slots {
        push(&mut buf, s);
    }
    let mut dense = vec![0.0; l.obs_dim()];
    for i in 0..slots.len() {
        for a in 0..l.num_agents {
            buf.obs_into(i, a, &mut dense);
            let want: Vec<(u32, f32)> = dense
                .iter()
                .enumerate()
                .filter(|&(p, &x)| p < l.n_feat || x != 0.0)
                .map(|(p, &x)| (p as u32, x))
                .collect();
            let mut got = vec![(99, 9.0)];
            buf.push_obs_terms(i, a, &mut got);
            assert_eq!(got[0], (99, 9.0), "appends");
            assert_eq!(got[1..], want[..], "slot {i} UAV {a}");
        }
    }
}

#[test]
fn gather_with_unpacks_only_the_next_observations_asked_for() {
    let l = layout();
    let mut buf = ReplayBuffer::new(l.clone(), 10);
    for t in 0..5 {
        push(&mut buf, &slot(t, t == 4));
    }
    let index = [0, 2, 4];
    let full = buf.gather(&index, &[0]);
    let part = buf.gather_with(&index, &[0], &[1]);
    assert_eq!(part.next_obs[0].dim(), (0, l.obs_dim()));
    assert_eq!(part.next_obs[1], full.next_obs[1]);
    assert_eq!(
        (part.obs[0].clone(), part.next_state.clone()),
        (full.obs[0].clone(), full.next_state.clone())
    );
    let none = buf.gather_with(&index, &[], &[]);
    assert!(none.next_obs.iter().all(|o| o.nrows() == 0));
    assert_eq!(none.next_mask, full.next_mask);
}

/// The MADDPG target actors read the packed replay (`forward_replay`): the same
/// bits as the tape forward on the unpacked rows, at the default sizes (57
/// features, a 2×16×16 map: 569 inputs, across three of matrixmultiply's k-blocks).
#[test]
fn the_actor_on_the_packed_replay_equals_the_tape_forward_bit_for_bit() {
    use rand::Rng;
    use uavmec::algo::maddpg::MaddpgActor;
    use uavmec::nn::ParamStore;
    use uavmec::tensor::{sgemm, Tape};
    let l = ReplayLayout {
        num_agents: 3,
        n_feat: 57,
        map_len: 512,
        n_cat: 11,
        n_move: 2,
        state_dim: 5,
    };
    let mut r = SmallRng::seed_from_u64(5);
    let mut store = ParamStore::<f32>::new();
    let actor = MaddpgActor::new(&mut store, l.obs_dim(), 64, l.n_move, l.n_cat, &mut r);
    // Biases away from zero, so that they count.
    for arr in store.arrays_mut() {
        arr.mapv_inplace(|v| v + r.random_range(-0.1f32..0.1));
    }
    let mut buf = ReplayBuffer::new(l.clone(), 64);
    let m = l.num_agents;
    for t in 0..40 {
        let density = [0.0, 0.5, 0.95][t % 3];
        let maps: Vec<f32> = (0..m * l.map_len)
            .map(|_| r.random_bool(density) as u8 as f32)
            .collect();
        let feats: Vec<f32> = (0..m * l.n_feat)
            .map(|i| {
                if i % 9 == 0 {
                    0.0
                } else {
                    r.random_range(-1.0..1.0)
                }
            })
            .collect();
        buf.push(&SlotRef {
            state: &vec![0.0; l.state_dim],
            feats: &feats,
            maps: &maps,
            masks: &vec![true; m * l.n_cat],
            moves: &vec![0.0; m * l.n_move],
            choices: &vec![0; m],
            rewards: &vec![0.0; m],
            done: t % 10 == 9,
        });
    }
    let slots: Vec<usize> = (0..37).map(|i| (i * 7) % 40).collect();
    for a in 0..m {
        let got = actor.forward_replay(&store, &buf, &slots, a);
        let mut x = ndarray::Array2::<f32>::zeros((slots.len(), l.obs_dim()));
        for (row, &i) in slots.iter().enumerate() {
            buf.obs_into(i, a, x.row_mut(row).into_slice().unwrap());
        }
        let mut tape = Tape::new();
        let vars = store.to_tape(&mut tape);
        let xv = tape.constant(x.into_dyn());
        let out = actor.forward_tape(&mut tape, &vars, xv);
        let want = tape.value(out);
        assert_eq!(got.shape(), want.shape());
        for (g, w) in got.iter().zip(want.iter()) {
            if sgemm::cpu_has_fma() {
                assert_eq!(g.to_bits(), w.to_bits(), "UAV {a}: {g} vs {w}");
            } else {
                assert!(
                    (g - w).abs() <= 1e-4 * (1.0 + w.abs()),
                    "UAV {a}: {g} vs {w}"
                );
            }
        }
    }
}
