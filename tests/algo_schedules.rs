//! Schedules of the EPS-PPO family (docs/TUNING.md). The imitation anchor
//! (`algo.eps.anchor_coef`): the anchored loss is the PPO loss plus β × the
//! behaviour-cloning term on the teacher's actions, its gradient passes an f64
//! finite-difference check, β follows its schedule, anchored training is
//! deterministic. Learning-rate annealing (`algo.ppo.lr_decay_episodes`): the step
//! size falls linearly, and at 0 the update leaves the parameters unchanged. Reward
//! scaling (`algo.ppo.reward_scale`) scales what the learner stores, nothing else.

mod common;
use common::{
    offset_uniform, perturbed_tiny_ac, random_observation, small_run, tiny_ac, tiny_sample,
};
use rand::rngs::SmallRng;
use rand::SeedableRng;
use uavmec::algo::config::{EpsConfig, RunConfig};
use uavmec::algo::eps_ppo::forward_variant;
use uavmec::algo::ppo::{
    anchored_ppo_loss_with, bc_loss_with, ppo_loss_with, PpoBuffer, PpoConfig, TeacherActions,
};
use uavmec::algo::train::build_learner;
use uavmec::nn::ActorCriticConfig;
use uavmec::tensor::gradcheck::check_full_gradients;
use uavmec::tensor::Tape;

/// Two buffers with the same observations: `sampled` holds the behaviour actions,
/// `taught` the teacher's (for `bc_loss_with`); `teacher` the same teacher actions.
fn buffers(
    cfg: &ActorCriticConfig,
    n: usize,
) -> (PpoBuffer<f64>, PpoBuffer<f64>, TeacherActions<f64>) {
    let mut r = SmallRng::seed_from_u64(11);
    let (mut sampled, mut taught) = (PpoBuffer::new(cfg), PpoBuffer::new(cfg));
    let mut teacher = TeacherActions::default();
    for i in 0..n {
        let obs = random_observation(&mut r, cfg);
        let (mv, tmv) = (offset_uniform(&mut r, 2), offset_uniform(&mut r, 2));
        let t_cat = i % 2;
        let mut s = tiny_sample(&obs, &mv, 1, &mut r);
        sampled.push(&s);
        s.a_move = &tmv;
        s.a_cat = t_cat;
        taught.push(&s);
        teacher.push(&tmv, t_cat);
    }
    (sampled, taught, teacher)
}

#[test]
fn anchored_loss_is_ppo_plus_beta_times_cloning_and_its_gradient_checks() {
    let cfg = tiny_ac();
    let (net, store, _) = perturbed_tiny_ac(5, 6);
    let n = 6;
    let (sampled, taught, teacher) = buffers(&cfg, n);
    let idx: Vec<usize> = (0..n).collect();
    let ppo = PpoConfig::default();
    let eps = EpsConfig::default();
    let fwd =
        |t: &mut Tape<f64>, v: &[_], inp| forward_variant(&net, &eps, &ppo, t, v, &idx, inp, &[]);
    let beta = 0.7;
    let value = |kind: u8| {
        let mut tape = Tape::new();
        let vars = store.to_tape(&mut tape);
        let (l, parts) = match kind {
            0 => ppo_loss_with(&mut tape, &vars, sampled.minibatch(&idx, true), &ppo, fwd),
            1 => bc_loss_with(&mut tape, &vars, taught.minibatch(&idx, true), &ppo, fwd),
            _ => anchored_ppo_loss_with(
                &mut tape,
                &vars,
                sampled.minibatch(&idx, true),
                teacher.gather(&idx),
                beta,
                &ppo,
                fwd,
            ),
        };
        assert_eq!(tape.scalar(l), parts.loss);
        parts
    };
    let (p, b, a) = (value(0), value(1), value(2));
    // bc's policy_loss is its imitation term alone (the value term is reported apart).
    let want = p.loss + beta * b.policy_loss;
    assert!(
        (a.loss - want).abs() < 1e-12,
        "anchored {} vs ppo + β·bc {want}",
        a.loss
    );
    assert_eq!(a.policy_loss, p.policy_loss);
    assert!(b.policy_loss > 0.0);
    check_full_gradients(
        |t, vars| {
            anchored_ppo_loss_with(
                t,
                vars,
                sampled.minibatch(&idx, true),
                teacher.gather(&idx),
                beta,
                &ppo,
                fwd,
            )
            .0
        },
        store.arrays(),
    )
    .unwrap();
}

fn small(warm: usize, coef: f64, decay: usize) -> RunConfig {
    let mut cfg = small_run(3, 12, 12, 120.0);
    cfg.algo.eps.warm_start_episodes = warm;
    cfg.algo.eps.anchor_coef = coef;
    cfg.algo.eps.anchor_decay_episodes = decay;
    cfg.validate().unwrap();
    cfg
}

#[test]
fn anchor_beta_is_zero_while_warming_then_decays_linearly() {
    use uavmec::algo::eps_ppo::EpsPpo;
    let cfg = small(2, 0.5, 4);
    let mut l = EpsPpo::new(cfg.algo.name, &cfg.env, &cfg.algo.eps, &cfg.algo.ppo, 1).unwrap();
    let mut env = uavmec::env::Env::new(cfg.env.clone()).unwrap();
    let mut betas = Vec::new();
    for k in 0..8u64 {
        betas.push(l.anchor_beta());
        let mut p = uavmec::algo::evaluate::Player::Learner {
            learner: &mut l,
            explore: true,
            record: true,
        };
        uavmec::algo::evaluate::play_episode(&mut env, &mut p, k);
        uavmec::algo::learner::Learner::end_episode(&mut l).unwrap();
    }
    assert_eq!(betas, vec![0.0, 0.0, 0.5, 0.375, 0.25, 0.125, 0.0, 0.0]);
    let off = small(0, 0.0, 0);
    let l = EpsPpo::new(off.algo.name, &off.env, &off.algo.eps, &off.algo.ppo, 1).unwrap();
    assert_eq!(l.anchor_beta(), 0.0);
}

#[test]
fn anchored_training_is_finite_and_deterministic() {
    let cfg = small(1, 1.0, 0);
    let run = || {
        let mut learner = build_learner(&cfg, 1).unwrap();
        let mut env = uavmec::env::Env::new(cfg.env.clone()).unwrap();
        let mut out = Vec::new();
        for k in 0..3u64 {
            let mut p = uavmec::algo::evaluate::Player::Learner {
                learner: learner.as_mut(),
                explore: true,
                record: true,
            };
            let (m, _) = uavmec::algo::evaluate::play_episode(&mut env, &mut p, k);
            let st = learner.end_episode().unwrap();
            assert!(st.policy_loss.is_finite() && st.value_loss.is_finite());
            out.push((
                m.processed,
                st.policy_loss.to_bits(),
                st.value_loss.to_bits(),
            ));
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn lr_falls_linearly_and_a_zero_step_leaves_the_parameters() {
    let mut cfg = small(0, 0.0, 0);
    cfg.algo.ppo.anneal_lr = true;
    let p = &cfg.algo.ppo;
    let lrs: Vec<f64> = (0..6).map(|e| p.lr_at(e, 4)).collect();
    assert_eq!(lrs, vec![3e-4, 2.25e-4, 1.5e-4, 0.75e-4, 0.0, 0.0]);
    assert_eq!(p.lr_at(3, 0), 3e-4, "no horizon, no annealing");
    let constant = PpoConfig {
        anneal_lr: false,
        ..PpoConfig::default()
    };
    assert_eq!(constant.lr_at(1000, 900), 3e-4);
    assert!(PpoConfig::default().anneal_lr, "annealing is the default");
    // IPPO (no gossip) and MAPPO in 1-episode runs: after episode 1 the step size is 0.
    use uavmec::algo::config::{AlgoConfig, AlgoName};
    for (algo, file) in [
        (AlgoName::Ippo, "agent_0.safetensors"),
        (AlgoName::Mappo, "mappo_params.safetensors"),
    ] {
        cfg.algo = AlgoConfig::preset(algo);
        cfg.algo.ppo.anneal_lr = true;
        cfg.algo.mappo.anneal_lr = true;
        cfg.train.episodes = 1;
        let mut l = build_learner(&cfg, 1).unwrap();
        let mut env = uavmec::env::Env::new(cfg.env.clone()).unwrap();
        let params = |l: &dyn uavmec::algo::learner::Learner| {
            let dir = std::env::temp_dir().join(format!("uavmec-lr-{}", std::process::id()));
            l.save(&dir).unwrap();
            let bytes = std::fs::read(dir.join(file)).unwrap();
            std::fs::remove_dir_all(&dir).ok();
            // The parameters only: Adam's moments move even at lr 0.
            let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
            let mut params: Vec<(String, Vec<u8>)> = st
                .iter()
                .filter(|(name, _)| !name.contains("adam_"))
                .map(|(name, t)| (name.to_string(), t.data().to_vec()))
                .collect();
            params.sort();
            assert!(!params.is_empty());
            params
        };
        let mut stores = vec![params(l.as_ref())];
        for k in 0..2u64 {
            let mut p = uavmec::algo::evaluate::Player::Learner {
                learner: l.as_mut(),
                explore: true,
                record: true,
            };
            uavmec::algo::evaluate::play_episode(&mut env, &mut p, k);
            l.end_episode().unwrap();
            stores.push(params(l.as_ref()));
        }
        assert!(stores[1] != stores[0], "{algo:?}: the first update moves");
        assert!(stores[2] == stores[1], "{algo:?}: lr 0 moves nothing");
    }
}

/// Plays one exploring, recording episode (env seed 3) of `cfg.env`; returns the
/// tasks processed.
fn play_exploring(l: &mut dyn uavmec::algo::learner::Learner, cfg: &RunConfig) -> usize {
    let mut env = uavmec::env::Env::new(cfg.env.clone()).unwrap();
    let mut p = uavmec::algo::evaluate::Player::Learner {
        learner: l,
        explore: true,
        record: true,
    };
    uavmec::algo::evaluate::play_episode(&mut env, &mut p, 3)
        .0
        .processed
}

/// `play(scale)` → (stored rewards, tasks processed): at scale 0.25 the actions are
/// those of scale 1 and every stored reward is exactly a quarter.
fn assert_quarter_scale_changes_only_the_rewards(play: impl Fn(f64) -> (Vec<f32>, usize)) {
    let (one, p1) = play(1.0);
    let (quarter, p4) = play(0.25);
    assert_eq!(p1, p4, "the scale changes no action before an update");
    assert!(one.iter().any(|&r| r != 0.0));
    assert_eq!(one.len(), quarter.len());
    for (a, b) in one.iter().zip(&quarter) {
        assert_eq!(*b, (*a as f64 * 0.25) as f32);
    }
}

#[test]
fn reward_scale_multiplies_the_stored_rewards_only() {
    use uavmec::algo::eps_ppo::EpsPpo;
    let play = |scale: f64| {
        let mut cfg = small(0, 0.0, 0);
        cfg.algo.ppo.reward_scale = scale;
        cfg.validate().unwrap();
        let mut l = EpsPpo::new(cfg.algo.name, &cfg.env, &cfg.algo.eps, &cfg.algo.ppo, 1).unwrap();
        let processed = play_exploring(&mut l, &cfg);
        (l.trajectory(0).rewards.clone(), processed)
    };
    assert_quarter_scale_changes_only_the_rewards(play);
    let mut bad = small(0, 0.0, 0);
    bad.algo.ppo.reward_scale = 0.0;
    let e = bad.validate().unwrap_err();
    assert_eq!(e.field, "algo.ppo.reward_scale");
}

#[test]
fn mappo_reward_scale_multiplies_the_stored_rewards_only() {
    use uavmec::algo::config::{AlgoConfig, AlgoName};
    use uavmec::algo::mappo::Mappo;
    let play = |scale: f64| {
        let mut cfg = small(0, 0.0, 0);
        cfg.algo = AlgoConfig::preset(AlgoName::Mappo);
        cfg.algo.mappo.reward_scale = scale;
        cfg.validate().unwrap();
        let mut l = Mappo::new(&cfg.env, &cfg.algo.mappo, 5).unwrap();
        let processed = play_exploring(&mut l, &cfg);
        (l.stored_rewards().to_vec(), processed)
    };
    assert_quarter_scale_changes_only_the_rewards(play);
}

#[test]
fn maddpg_reward_scale_multiplies_the_replayed_rewards_only() {
    use uavmec::algo::maddpg::{Maddpg, MaddpgConfig};
    let play = |scale: f64| {
        let cfg = small(0, 0.0, 0);
        let mc = MaddpgConfig {
            reward_scale: scale,
            learning_starts: 1 << 20, // no update: the actions stay comparable
            ..MaddpgConfig::default()
        };
        let mut l = Maddpg::new(&cfg.env, &mc, 5).unwrap();
        let processed = play_exploring(&mut l, &cfg);
        let r = l.replay();
        let rewards: Vec<f32> = (0..r.len()).flat_map(|i| r.rewards(i).to_vec()).collect();
        (rewards, processed)
    };
    assert_quarter_scale_changes_only_the_rewards(play);
}

#[test]
fn scheduled_log_std_falls_linearly_and_is_not_learned() {
    use uavmec::algo::eps_ppo::EpsPpo;
    use uavmec::algo::learner::Learner;
    let mut cfg = small(0, 0.0, 0);
    cfg.algo.eps.final_log_std = Some(-1.0);
    cfg.validate().unwrap();
    let mut l = EpsPpo::new(cfg.algo.name, &cfg.env, &cfg.algo.eps, &cfg.algo.ppo, 1).unwrap();
    l.set_lr_horizon(4);
    let mut env = uavmec::env::Env::new(cfg.env.clone()).unwrap();
    let id = l.net().log_std;
    let mut seen = Vec::new();
    let mut weights = Vec::new();
    for k in 0..3u64 {
        let want = l.scheduled_log_std().unwrap();
        let mut p = uavmec::algo::evaluate::Player::Learner {
            learner: &mut l,
            explore: true,
            record: true,
        };
        uavmec::algo::evaluate::play_episode(&mut env, &mut p, k);
        // The episode explored with the schedule's value, in every UAV.
        for m in 0..l.num_agents() {
            assert!(l.store(m).slice(id).iter().all(|&v| v == want as f32));
        }
        seen.push(want);
        l.end_episode().unwrap();
        // The update leaves the log-std where the schedule put it …
        for m in 0..l.num_agents() {
            assert!(l.store(m).slice(id).iter().all(|&v| v == want as f32));
        }
        // … and still trains the rest.
        weights.push(l.store(0).slice(l.net().mu.w).to_vec());
    }
    assert_eq!(seen, vec![0.0, -0.25, -0.5]);
    assert_ne!(weights[0], weights[1]);
    // With log_std_decay_start S = 2 of E = 6 it holds init until S, then falls to v at E.
    let mut late = cfg.clone();
    late.algo.eps.log_std_decay_start = 2;
    let mut l = EpsPpo::new(late.algo.name, &late.env, &late.algo.eps, &late.algo.ppo, 1).unwrap();
    l.set_lr_horizon(6);
    let mut seen = Vec::new();
    for k in 0..7u64 {
        seen.push(l.scheduled_log_std().unwrap());
        let mut p = uavmec::algo::evaluate::Player::Learner {
            learner: &mut l,
            explore: true,
            record: true,
        };
        uavmec::algo::evaluate::play_episode(&mut env, &mut p, k);
        l.end_episode().unwrap();
    }
    assert_eq!(seen, vec![0.0, 0.0, 0.0, -0.25, -0.5, -0.75, -1.0]);
    let mut bad = small(0, 0.0, 0);
    bad.algo.eps.final_log_std = Some(5.0);
    assert_eq!(bad.validate().unwrap_err().field, "algo.eps.final_log_std");
}
