//! Decentralisation (SPEC §3): in a slot, UAV m's action, value and own-sample PPO
//! loss depend only on observations within two hops of m on that slot's graph
//! (own row; round 1 brings neighbours' g; round 2 brings their layer-1 outputs,
//! which saw their neighbours' g).

use uavmec::algo::config::{AlgoConfig, AlgoName, NetConfig};
use uavmec::algo::eps_ppo::EpsPpo;
use uavmec::algo::learner::Learner;
use uavmec::algo::ppo::{ppo_loss_tape, PpoConfig};
use uavmec::env::{Action, Env, EnvConfig, StateOverride};
use uavmec::tensor::Tape;

const M: usize = 6;

fn env_cfg() -> EnvConfig {
    let mut e = EnvConfig {
        num_uavs: M,
        num_users: 8,
        num_slots: 10,
        ..EnvConfig::default()
    };
    e.mobility.model = uavmec::env::MobilityModel::Static;
    e
}

fn small_net() -> NetConfig {
    NetConfig {
        conv1: 2,
        conv2: 3,
        cnn_out: 8,
        mlp: 8,
        gat_heads: 2,
        gat_width: 8,
        hidden: 8,
    }
}

/// What UAV m did in the slot: move, choice, log-prob, value, own-sample loss.
#[derive(Debug, PartialEq, Clone)]
struct Slot {
    mv: [u32; 2],
    serve: usize,
    logp: u32,
    value: u32,
    loss: u64,
}

/// UAVs on a line 50 m apart (R_com = 60 m: a chain 0–1–2–3–4–5); one user
/// 3 m (or `shift` m) east of UAV 3, covered by UAV 3 only; the rest far away.
fn play(shift: f64, name: AlgoName) -> Vec<Slot> {
    let ecfg = env_cfg();
    let mut env = Env::new(ecfg.clone()).unwrap();
    env.reset(7);
    let ux: Vec<f64> = (0..M).map(|i| 20.0 + 50.0 * i as f64).collect();
    let uy = vec![125.0; M];
    let mut px = vec![240.0; 8];
    let mut py = vec![240.0; 8];
    px[0] = ux[3] + shift;
    py[0] = 126.0;
    px[1] = 10.0;
    py[1] = 10.0;
    env.set_state(&StateOverride {
        uavs: Some((&ux, &uy)),
        users: Some((&px, &py)),
        ..Default::default()
    });
    let g = env.graph();
    for m in 0..M {
        let nb: Vec<usize> = (0..4)
            .filter(|&s| g.mask[[m, s]])
            .map(|s| g.neighbours[[m, s]])
            .collect();
        let mut want: Vec<usize> = [m.wrapping_sub(1), m + 1]
            .into_iter()
            .filter(|&j| j < M)
            .collect();
        want.sort();
        let mut got = nb.clone();
        got.sort();
        assert_eq!(got, want, "UAV {m} neighbours (chain graph)");
    }
    let mut a = AlgoConfig::preset(name);
    a.eps.net = small_net();
    let mut l = EpsPpo::new(name, &ecfg, &a.eps, &a.ppo, 1).unwrap();
    l.begin_episode(99);
    let mut actions = vec![Action::default(); M];
    l.act(&env, &mut actions, true);
    let ppo = PpoConfig {
        norm_adv: false,
        ..PpoConfig::default()
    };
    (0..M)
        .map(|m| {
            let t = l.trajectory(m);
            assert_eq!(t.len(), 1);
            let s = t.samples.get(0);
            let mut buf = uavmec::algo::ppo::PpoBuffer::new(&l.net().cfg);
            buf.push(&uavmec::algo::ppo::SampleRef {
                adv: 1.0,
                ret: 0.5,
                ..s
            });
            let mut tape = Tape::<f32>::new();
            let vars = l.store(m).to_tape(&mut tape);
            let (_, parts) =
                ppo_loss_tape(&mut tape, l.net(), &vars, buf.minibatch(&[0], false), &ppo);
            Slot {
                mv: [actions[m].mv[0].to_bits(), actions[m].mv[1].to_bits()],
                serve: actions[m].serve,
                logp: s.logp_old.to_bits(),
                value: t.values[0].to_bits(),
                loss: parts.loss.to_bits(),
            }
        })
        .collect()
}

#[test]
fn a_change_three_hops_away_leaves_action_and_loss_unchanged_two_hops_changes_them() {
    let a = play(3.0, AlgoName::GatEpsPpo);
    let b = play(9.0, AlgoName::GatEpsPpo);
    // UAV 3 senses the user; 2 and 4 get its g (round 1); 1 and 5 get 2's / 4's
    // layer-1 output (round 2); 0 is three hops away.
    assert_eq!(a[0], b[0], "UAV 0 (3 hops from UAV 3) changed");
    for m in 1..M {
        assert_ne!(
            (a[m].value, a[m].loss),
            (b[m].value, b[m].loss),
            "UAV {m} (≤ 2 hops from UAV 3) did not react"
        );
    }
}

#[test]
fn without_gat_only_the_sensing_uav_reacts() {
    let a = play(3.0, AlgoName::EpsPpo);
    let b = play(9.0, AlgoName::EpsPpo);
    for m in 0..M {
        if m == 3 {
            assert_ne!(a[m], b[m], "UAV 3 sensed the user move");
        } else {
            assert_eq!(a[m], b[m], "UAV {m} has no messages without GAT");
        }
    }
}
