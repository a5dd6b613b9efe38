//! Equations of paper §II recomputed by hand against the simulator.

use uavmec::env::{Action, Env, EnvConfig, MobilityModel, MoveClip, StateOverride};

/// Small world: static users, fixed 3 tasks each, Table II physics.
fn cfg(m: usize, n: usize) -> EnvConfig {
    let mut c = EnvConfig {
        num_uavs: m,
        num_users: n,
        ..EnvConfig::default()
    };
    c.mobility.model = MobilityModel::Static;
    c
}

fn place(env: &mut Env, uavs: &[(f64, f64)], users: &[(f64, f64)]) {
    let (ax, ay): (Vec<f64>, Vec<f64>) = uavs.iter().copied().unzip();
    let (ux, uy): (Vec<f64>, Vec<f64>) = users.iter().copied().unzip();
    env.set_state(&StateOverride {
        uavs: Some((&ax, &ay)),
        users: Some((&ux, &uy)),
        ..Default::default()
    });
}

fn act(mv: [f32; 2], serve: usize) -> Action {
    Action { mv, serve }
}

#[test]
fn rate_receive_and_processing_energy_at_a_known_distance() {
    let mut env = Env::new(cfg(1, 1)).unwrap();
    env.reset(3);
    place(&mut env, &[(100.0, 100.0)], &[(110.0, 100.0)]);
    let (bits, cpb) = env.next_task(0).unwrap();
    assert!((100e3..=200e3).contains(&bits) && (150.0..=200.0).contains(&cpb));
    env.step(&[act([0.0, 0.0], 1)]);
    let info = env.infos()[0];
    // d² = 10² + H² = 10 100 m²; G0 = 1e-5, σ² = 1e-12 W, P_n = 0.1 W, B = 10 MHz.
    let snr: f64 = 0.1 * 1e-5 / (10_100.0 * 1e-12);
    let rate = 10e6 * (1.0 + snr).ln() / 2f64.ln();
    assert!((info.rate_bps.unwrap() - rate).abs() < 1e-6 * rate);
    assert!((rate - 66.44e6).abs() < 0.01e6, "≈66.44 Mbit/s, got {rate}");
    assert!((info.e_rx - 0.1 * bits / rate).abs() < 1e-15);
    assert!((info.e_proc - 1e-27 * cpb * bits).abs() < 1e-30);
    assert!(info.e_proc < 1e-19, "E_p is ~1e-20 J at Table II values");
    assert_eq!(info.served, Some(0));
    assert_eq!(info.task_bits, Some(bits));
    assert!((info.task_cycles.unwrap() - cpb * bits).abs() < 1e-3);
    assert_eq!(env.remaining()[0], 2);
}

#[test]
fn flying_and_hovering_energy() {
    let mut env = Env::new(cfg(3, 1)).unwrap();
    env.reset(1);
    place(
        &mut env,
        &[(50.0, 50.0), (150.0, 50.0), (50.0, 150.0)],
        &[(240.0, 240.0)],
    );
    env.step(&[act([1.0, 0.0], 0), act([0.3, 0.4], 0), act([1.0, 1.0], 0)]);
    let i = env.infos();
    // E_h = P_h·Δt = 1 J for every active UAV; E_f = P_f·‖Δq‖.
    assert!(i.iter().all(|x| x.e_hover == 1.0));
    assert!((i[0].e_fly - 20.0).abs() < 1e-12);
    assert!((env.uav_x()[0] - 52.0).abs() < 1e-12);
    assert!(
        (i[1].e_fly - 10.0).abs() < 1e-6,
        "(0.6, 0.8) m → 1 m → 10 J"
    );
    // (2, 2) m clipped to norm V_max·Δt = 2 m.
    assert!((i[2].e_fly - 20.0).abs() < 1e-9);
    let s = 2f64.sqrt();
    assert!((env.uav_x()[2] - (50.0 + s)).abs() < 1e-9);
    assert!((env.uav_y()[2] - (150.0 + s)).abs() < 1e-9);
    let total: f64 = i
        .iter()
        .map(|x| x.e_hover + x.e_fly + x.e_rx + x.e_proc)
        .sum();
    assert!((env.slot_info().e_total - total).abs() < 1e-9);
    assert!((env.battery()[0] - (100e3 - 21.0)).abs() < 1e-9);
}

/// `move_clip = "norm"` keeps the direction of an action beyond the [−1, 1]² box;
/// SPEC's box clip flies it along the diagonal. Inside the box both are the same.
#[test]
fn norm_move_clip_keeps_the_direction() {
    let flown = |clip: MoveClip, mv: [f32; 2]| {
        let mut c = cfg(1, 1);
        c.move_clip = clip;
        let mut env = Env::new(c).unwrap();
        env.reset(1);
        place(&mut env, &[(100.0, 100.0)], &[(240.0, 240.0)]);
        env.step(&[act(mv, 0)]);
        (
            env.uav_x()[0] - 100.0,
            env.uav_y()[0] - 100.0,
            env.infos()[0].e_fly,
        )
    };
    let (bx, by, be) = flown(MoveClip::Box, [3.0, 1.0]);
    let (nx, ny, ne) = flown(MoveClip::Norm, [3.0, 1.0]);
    let s = 2f64.sqrt();
    assert!(
        (bx - s).abs() < 1e-9 && (by - s).abs() < 1e-9,
        "box: the diagonal"
    );
    // Norm: (3, 1)·2 m scaled to 2 m = (6, 2)/√10.
    let k = 2.0 / 10f64.sqrt();
    assert!((nx - 3.0 * k).abs() < 1e-9 && (ny - k).abs() < 1e-9);
    assert!(
        (be - 20.0).abs() < 1e-9 && (ne - 20.0).abs() < 1e-9,
        "both fly V_max·Δt"
    );
    assert_eq!(
        flown(MoveClip::Box, [0.3, -0.4]),
        flown(MoveClip::Norm, [0.3, -0.4])
    );
}

#[test]
fn coverage_uses_horizontal_distance() {
    let mut env = Env::new(cfg(1, 3)).unwrap();
    env.reset(0);
    // 24.9 m and 25.0 m horizontally: covered although the 3-D distance is > 100 m.
    place(
        &mut env,
        &[(100.0, 100.0)],
        &[(124.9, 100.0), (100.0, 75.0), (100.0, 125.1)],
    );
    let users = env.slot_users().row(0).to_vec();
    assert_eq!(&users[..3], &[0, 1, uavmec::env::NO_USER]);
    let mask = env.observations().action_mask.row(0).to_vec();
    assert_eq!(&mask[..4], &[true, true, true, false]);
}

#[test]
fn border_rule_stays_put_and_penalises() {
    let mut env = Env::new(cfg(2, 1)).unwrap();
    env.reset(0);
    place(&mut env, &[(249.5, 100.0), (0.5, 50.0)], &[(10.0, 240.0)]);
    env.step(&[act([1.0, 0.0], 0), act([-0.2, 0.0], 0)]);
    let i = env.infos();
    assert!(i[0].border && i[0].penalized && i[0].e_fly == 0.0);
    assert_eq!(env.uav_x()[0], 249.5);
    // 0.5 − 0.4 stays inside.
    assert!(
        !i[1].border && (env.uav_x()[1] - 0.1).abs() < 1e-6,
        "f32 action"
    );
    assert_eq!(env.slot_info().border_violations, 1);
    // Own credit, normalized: r = −M·w1·E/E_ref − λ/E_ref, E = 1 J, E_ref = 2·21 J.
    let e_ref = 42.0;
    let want = -2.0 * 0.2 * 1.0 / e_ref - 500.0 / e_ref;
    assert!(
        (env.rewards()[0] - want).abs() < 1e-12,
        "{} vs {want}",
        env.rewards()[0]
    );
}

#[test]
fn collisions_count_pairs_and_penalise_once() {
    let mut env = Env::new(cfg(5, 1)).unwrap();
    env.reset(0);
    // 0, 1, 2 pairwise < 10 m (3 pairs); 3 and 4 exactly 10 m apart (allowed).
    place(
        &mut env,
        &[
            (100.0, 100.0),
            (105.0, 100.0),
            (102.0, 104.0),
            (200.0, 200.0),
            (210.0, 200.0),
        ],
        &[(10.0, 10.0)],
    );
    env.step(&[act([0.0, 0.0], 0); 5]);
    assert_eq!(env.slot_info().collisions, 3);
    let pen: Vec<bool> = env.infos().iter().map(|i| i.penalized).collect();
    assert_eq!(pen, vec![true, true, true, false, false]);
    let e_ref = 5.0 * 21.0;
    let want = -5.0 * 0.2 * 1.0 / e_ref - 500.0 / e_ref;
    assert!((env.rewards()[0] - want).abs() < 1e-12);
    assert_eq!(env.metrics().collisions, 3);
}

#[test]
fn conflict_goes_to_the_best_rate_one_task_per_user_per_slot() {
    let mut env = Env::new(cfg(2, 1)).unwrap();
    env.reset(0);
    place(
        &mut env,
        &[(100.0, 100.0), (120.0, 100.0)],
        &[(115.0, 100.0)],
    );
    env.step(&[act([0.0, 0.0], 1), act([0.0, 0.0], 1)]);
    let i = env.infos();
    assert_eq!((i[0].serve, i[0].served), (Some(0), None));
    assert_eq!(
        (i[1].serve, i[1].served),
        (Some(0), Some(0)),
        "5 m beats 15 m"
    );
    assert_eq!(i[0].e_rx, 0.0);
    assert!(i[1].e_rx > 0.0);
    assert_eq!(env.remaining()[0], 2);
    assert_eq!(env.slot_info().processed, 1);
}

#[test]
fn one_task_per_uav_per_slot() {
    let mut env = Env::new(cfg(1, 2)).unwrap();
    env.reset(0);
    place(
        &mut env,
        &[(100.0, 100.0)],
        &[(101.0, 100.0), (102.0, 100.0)],
    );
    for _ in 0..3 {
        env.step(&[act([0.0, 0.0], 1)]);
        assert_eq!(env.slot_info().processed, 1);
    }
    assert_eq!(env.remaining(), &[0, 3]);
}

#[test]
fn users_bounce_off_the_border() {
    let mut c = cfg(1, 2);
    c.mobility.model = MobilityModel::Constant;
    let mut env = Env::new(c).unwrap();
    env.reset(0);
    env.set_state(&StateOverride {
        users: Some((&[0.5, 100.0], &[100.0, 249.8])),
        user_velocity: Some((&[-1.0, 0.3], &[0.0, 0.4])),
        ..Default::default()
    });
    env.step(&[act([0.0, 0.0], 0)]);
    let (vx, vy) = env.user_velocity();
    assert!((env.user_x()[0] - 0.5).abs() < 1e-12 && vx[0] == 1.0);
    // y: 249.8 + 0.4 = 250.2 → mirrored to 249.8, vy flipped.
    assert!((env.user_y()[1] - 249.8).abs() < 1e-9 && vy[1] == -0.4);
    assert!((env.user_x()[1] - 100.3).abs() < 1e-12 && vx[1] == 0.3);
}

#[test]
fn episode_ends_when_all_tasks_are_done_or_at_t() {
    let mut c = cfg(1, 1);
    c.tasks.per_user_min = 2;
    c.tasks.per_user_max = 2;
    let mut env = Env::new(c.clone()).unwrap();
    env.reset(0);
    place(&mut env, &[(100.0, 100.0)], &[(100.0, 100.0)]);
    assert!(!env.step(&[act([0.0, 0.0], 1)]).done());
    let out = env.step(&[act([0.0, 0.0], 1)]);
    assert!(out.terminated && !out.truncated);
    assert!(env.terminations()[0] && env.is_done());
    assert_eq!(env.metrics().processed_pct, 100.0);
    assert_eq!(env.metrics().slots, 2);

    c.num_slots = 3;
    let mut env = Env::new(c).unwrap();
    env.reset(0);
    place(&mut env, &[(10.0, 10.0)], &[(200.0, 200.0)]);
    let outs: Vec<_> = (0..3).map(|_| env.step(&[act([0.0, 0.0], 0)])).collect();
    assert!(!outs[1].done());
    assert!(outs[2].truncated && !outs[2].terminated);
}
