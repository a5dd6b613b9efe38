//! Distillation of a teacher into the GAT-EPS-PPO actor (`algo::distill`,
//! docs/TUNING.md session 12): the behaviour-cloning loss by hand on a tiny case,
//! cloning the oracle lowers it, and who flies: the teacher (plain cloning) or,
//! with `algo.eps.dagger_start`, the student's own deterministic policy.

mod common;
use ndarray::{ArrayD, IxDyn};
use uavmec::algo::config::RunConfig;
use uavmec::algo::distill::Teacher;
use uavmec::algo::eps_ppo::EpsPpo;
use uavmec::algo::evaluate::{play_episode, Player};
use uavmec::algo::learner::Learner;
use uavmec::algo::ppo::{bc_loss_with, Minibatch, PpoConfig};
use uavmec::env::heuristics::Heuristic;
use uavmec::env::{Env, EpisodeMetrics};
use uavmec::nn::{PolicyInputs, PolicyOutputs};
use uavmec::tensor::Tape;

fn arr(shape: &[usize], v: &[f64]) -> ArrayD<f64> {
    ArrayD::from_shape_vec(IxDyn(shape), v.to_vec()).unwrap()
}

#[test]
fn cloning_loss_by_hand_on_two_samples() {
    // Two samples, 2-D move, 3 choices (choice 2 masked out in sample 0).
    let (mu, a_move) = ([0.5, -0.2, 0.0, 0.1], [1.0, 0.0, 0.0, -0.3]);
    let logits = [0.0, 1.0, 2.0, 1.0, 0.0, -1.0];
    let (value, ret) = ([0.5, -1.0], [1.0, 0.0]);
    let a_cat = vec![1, 2];
    let mask =
        ArrayD::from_shape_vec(IxDyn(&[2, 3]), vec![true, true, false, true, true, true]).unwrap();
    let z = |s: &[usize]| ArrayD::zeros(IxDyn(s));
    let mb = Minibatch {
        inputs: PolicyInputs {
            maps: z(&[2, 2, 1, 1]),
            feats: z(&[2, 1]),
            msg1: z(&[2, 1, 1]),
            msg2: z(&[2, 1, 1]),
            nb_mask: ArrayD::from_elem(IxDyn(&[2, 1]), false),
        },
        cat_mask: mask,
        a_move: arr(&[2, 2], &a_move),
        a_cat,
        logp_old: z(&[2]),
        adv: z(&[2]),
        ret: arr(&[2], &ret),
    };
    let cfg = PpoConfig::default();
    let mut tape = Tape::new();
    let (l, parts) = bc_loss_with(&mut tape, &[], mb, &cfg, |t, _, _| {
        let mu = t.constant(arr(&[2, 2], &mu));
        PolicyOutputs {
            mu,
            logits: t.constant(arr(&[2, 3], &logits)),
            value: t.constant(arr(&[2], &value)),
            log_std: t.leaf(arr(&[2], &[0.3, -0.4])),
            g: mu,
            z: mu,
        }
    });
    // ½·mean_b Σ_d (a − μ)²: (0.25 + 0.04 + 0 + 0.16) / 2 / 2.
    let mv = 0.5 * (0.25 + 0.04 + 0.16) / 2.0;
    // −mean log softmax over the allowed choices.
    let lp0 = 1.0 - (1.0f64.exp() + 1.0).ln();
    let lp1 = -1.0 - (1.0f64.exp() + 1.0 + (-1.0f64).exp()).ln();
    let pl = mv - (lp0 + lp1) / 2.0;
    let vl = 0.5 * (0.25 + 1.0) / 2.0;
    assert!(
        (parts.policy_loss - pl).abs() < 1e-12,
        "{} vs {pl}",
        parts.policy_loss
    );
    assert!((parts.value_loss - vl).abs() < 1e-12);
    let want = pl + cfg.vf_coef * vl;
    assert!((parts.loss - want).abs() < 1e-12);
    assert_eq!(tape.scalar(l), parts.loss);
    assert!((want - 1.629_183_8).abs() < 1e-6, "{want}");
}

/// The small world of `common::small_world`; a warm start of `warm` episodes from `teacher`.
fn small(warm: usize, teacher: Teacher, dagger_start: Option<usize>) -> RunConfig {
    let mut cfg = RunConfig {
        env: common::small_world(),
        ..RunConfig::default()
    };
    let e = &mut cfg.algo.eps;
    (e.warm_start_episodes, e.teacher, e.dagger_start) = (warm, teacher, dagger_start);
    cfg.validate().unwrap();
    cfg
}

fn learner(cfg: &RunConfig) -> EpsPpo {
    EpsPpo::new(cfg.algo.name, &cfg.env, &cfg.algo.eps, &cfg.algo.ppo, 1).unwrap()
}

/// One training (exploring, recording) episode of env seed `seed`.
fn train_episode(l: &mut EpsPpo, env: &mut Env, seed: u64) -> (EpisodeMetrics, f64) {
    let mut p = Player::Learner {
        learner: l,
        explore: true,
        record: true,
    };
    let (m, _) = play_episode(env, &mut p, seed);
    (m, l.end_episode().unwrap().policy_loss)
}

#[test]
fn cloning_the_oracle_lowers_the_imitation_loss() {
    // The oracle flies the same episode every time, so the states are fixed.
    let cfg = small(10, Teacher::Oracle, None);
    let mut l = learner(&cfg);
    let mut env = Env::new(cfg.env.clone()).unwrap();
    let losses: Vec<f64> = (0..10)
        .map(|_| train_episode(&mut l, &mut env, 3).1)
        .collect();
    assert!(losses.iter().all(|x| x.is_finite()));
    assert!(
        losses[9] < 0.8 * losses[0],
        "imitation loss did not fall: {losses:?}"
    );
}

#[test]
fn the_teacher_flies_plain_cloning_and_the_student_flies_dagger() {
    for teacher in [Teacher::Oracle, Teacher::VoronoiGreedy] {
        let cfg = small(2, teacher, None);
        let mut env = Env::new(cfg.env.clone()).unwrap();
        let (taught, _) = train_episode(&mut learner(&cfg), &mut env, 5);
        let mut h = teacher.heuristic().build();
        let (flown, _) = play_episode(&mut env, &mut Player::Policy(h.as_mut()), 5);
        assert_eq!(taught, flown, "{teacher:?} flies the warm start");
    }
    // DAgger from episode 0: the fresh student's deterministic policy flies.
    let cfg = small(2, Teacher::Oracle, Some(0));
    let mut env = Env::new(cfg.env.clone()).unwrap();
    let (dagger, _) = train_episode(&mut learner(&cfg), &mut env, 5);
    let mut fresh = learner(&cfg);
    let mut p = Player::Learner {
        learner: &mut fresh,
        explore: false,
        record: false,
    };
    let (student, _) = play_episode(&mut env, &mut p, 5);
    assert_eq!(dagger, student);
    let mut oracle = Heuristic::Oracle.build();
    let (flown, _) = play_episode(&mut env, &mut Player::Policy(oracle.as_mut()), 5);
    assert_ne!(
        dagger, flown,
        "a fresh student does not fly like the oracle"
    );
}

#[test]
fn dagger_start_is_checked_and_defaults_are_off() {
    let d = RunConfig::default();
    assert_eq!(d.algo.eps.teacher, Teacher::Greedy);
    assert_eq!(d.algo.eps.dagger_start, None);
    let bad = RunConfig::from_json_str(r#"{"algo": {"eps": {"dagger_start": 1000000000}}}"#);
    let e = bad.unwrap_err().to_string();
    assert!(e.contains("algo.eps.dagger_start"), "{e}");
    let bad = RunConfig::from_json_str(r#"{"algo": {"eps": {"teacher": "hover"}}}"#);
    assert!(bad.is_err());
}
