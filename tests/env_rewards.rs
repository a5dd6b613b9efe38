//! Reward (eq. 18–19) under both scales and both credits.

use uavmec::env::{
    Action, Env, EnvConfig, MobilityModel, RewardCredit, RewardScale, StateOverride,
};

fn world(scale: RewardScale, credit: RewardCredit) -> Env {
    let mut c = EnvConfig {
        num_uavs: 3,
        num_users: 4,
        ..EnvConfig::default()
    };
    c.mobility.model = MobilityModel::Static;
    c.reward.scale = scale;
    c.reward.credit = credit;
    let mut env = Env::new(c).unwrap();
    env.reset(7);
    // UAV 0 serves user 0 and hovers; UAV 1 flies 2 m; UAVs 2 breaks the border.
    env.set_state(&StateOverride {
        uavs: Some((&[100.0, 50.0, 249.0], &[100.0, 50.0, 200.0])),
        users: Some((&[105.0, 200.0, 10.0, 20.0], &[100.0, 10.0, 240.0, 240.0])),
        ..Default::default()
    });
    env
}

/// An action: move `mv`, serve slot `serve`.
fn action(mv: [f32; 2], serve: usize) -> Action {
    Action { mv, serve }
}

fn actions() -> [Action; 3] {
    [
        action([0.0, 0.0], 1),
        action([0.0, 1.0], 0),
        action([1.0, 0.0], 0),
    ]
}

/// Per-UAV energies E_m of the slot, J.
fn energies(env: &Env) -> Vec<f64> {
    env.infos()
        .iter()
        .map(|i| i.e_hover + i.e_fly + i.e_rx + i.e_proc)
        .collect()
}

#[test]
fn normalized_own_credit_by_hand() {
    let mut env = world(RewardScale::Normalized, RewardCredit::Own);
    env.step(&actions());
    let e = energies(&env);
    assert!((e[1] - 21.0).abs() < 1e-9 && e[2] == 1.0 && e[0] > 1.0);
    let (e_ref, t, l_total, m) = (3.0 * 21.0, 80.0, 12.0, 3.0);
    let psi = |em: f64, lm: f64| 0.2 * em / e_ref - 0.8 * lm * t / l_total;
    let want = [
        -m * psi(e[0], 1.0),
        -m * psi(e[1], 0.0),
        -m * psi(e[2], 0.0) - 500.0 / e_ref,
    ];
    for (k, (got, w)) in env.rewards().iter().zip(want).enumerate() {
        assert!((got - w).abs() < 1e-12, "uav {k}");
    }
}

#[test]
fn paper_team_credit_by_hand() {
    let mut env = world(RewardScale::Paper, RewardCredit::Team);
    env.step(&actions());
    let e = energies(&env);
    let psi_total = 0.2 * (e[0] + e[1] + e[2]) - 0.8 * 1.0;
    assert!((env.rewards()[0] + psi_total).abs() < 1e-12);
    assert!((env.rewards()[1] + psi_total).abs() < 1e-12);
    assert!((env.rewards()[2] + psi_total + 500.0).abs() < 1e-12);
}

#[test]
fn own_rewards_sum_to_the_teams_for_both_scales() {
    for scale in [RewardScale::Normalized, RewardScale::Paper] {
        let mut own = world(scale, RewardCredit::Own);
        let mut team = world(scale, RewardCredit::Team);
        for _ in 0..5 {
            own.step(&actions());
            team.step(&actions());
            let (a, b): (f64, f64) = (own.rewards().iter().sum(), team.rewards().iter().sum());
            assert!(
                (a - b).abs() < 1e-9 * b.abs().max(1.0),
                "{scale:?}: {a} vs {b}"
            );
            assert_ne!(own.rewards(), team.rewards());
        }
        assert!((own.metrics().return_sum - team.metrics().return_sum).abs() < 1e-9);
    }
}

#[test]
fn episode_return_is_the_budget_identity() {
    // Normalized, no penalties: Σ_m Σ_t r / M = T·(w2·processed fraction − w1·E/(T·E_ref)).
    let mut c = EnvConfig::default();
    c.reward.credit = RewardCredit::Team;
    let mut env = Env::new(c).unwrap();
    env.reset(11);
    // Hover and serve the nearest user: no moves, so no penalties.
    loop {
        let a: Vec<Action> = (0..10)
            .map(|m| Action {
                mv: [0.0, 0.0],
                serve: usize::from(env.observations().action_mask[[m, 1]]),
            })
            .collect();
        if env.step(&a).done() {
            break;
        }
    }
    let mm = env.metrics();
    assert_eq!(mm.collisions + mm.border_violations, 0);
    let t = env.config().num_slots as f64;
    let want =
        t * (0.8 * mm.processed as f64 / mm.tasks_total as f64) - 0.2 * mm.energy_j / env.e_ref_j();
    assert!(
        (mm.return_per_uav - want).abs() < 1e-9,
        "{} vs {want}",
        mm.return_per_uav
    );
    assert!(mm.return_sum > 0.0 && mm.return_discounted < mm.return_sum);
}

/// `unreached_tasks` by hand: static users and hovering UAVs that never serve,
/// so a user's tasks count iff no UAV's start position covers it.
#[test]
fn unreached_tasks_counts_users_no_uav_ever_covered() {
    let mut c = EnvConfig {
        num_uavs: 4,
        num_users: 30,
        num_slots: 5,
        ..EnvConfig::default()
    };
    c.mobility.model = MobilityModel::Static;
    let r = c.r_cov_m;
    let mut env = Env::new(c).unwrap();
    env.reset(3);
    let hover = [action([0.0, 0.0], 0); 4];
    while !env.step(&hover).done() {}
    let (ux, uy, ax, ay) = (env.user_x(), env.user_y(), env.uav_x(), env.uav_y());
    let mut want = 0;
    let mut covered_users = 0;
    for u in 0..ux.len() {
        let covered =
            (0..ax.len()).any(|m| (ux[u] - ax[m]).powi(2) + (uy[u] - ay[m]).powi(2) <= r * r);
        if covered {
            covered_users += 1;
        } else {
            want += env.tasks_per_user()[u] as usize;
        }
    }
    assert!(
        covered_users > 0 && want > 0,
        "the seed must give both kinds"
    );
    let m = env.metrics();
    assert_eq!(m.processed, 0);
    assert_eq!(m.unreached_tasks, want);
}

/// A heuristic that flies and serves: unreached tasks are a part of the tasks left.
#[test]
fn unreached_tasks_are_among_the_tasks_left() {
    use uavmec::env::heuristics::{GreedyPolicy, Policy};
    let mut env = Env::new(EnvConfig::default()).unwrap();
    let mut p = GreedyPolicy::new(false);
    let mut acts = vec![Action::default(); env.num_uavs()];
    env.reset(11);
    loop {
        p.act(&env, &mut acts);
        if env.step(&acts).done() {
            break;
        }
    }
    let m = env.metrics();
    assert!(m.unreached_tasks <= m.tasks_total - m.processed);
    let left_with_unserved: usize = (0..env.num_users())
        .filter(|&u| env.remaining()[u] == env.tasks_per_user()[u])
        .map(|u| env.tasks_per_user()[u] as usize)
        .sum();
    // A never-covered user was never served, so it keeps all its tasks.
    assert!(m.unreached_tasks <= left_with_unserved);
    assert!(
        m.unreached_tasks > 0,
        "greedy misses some users in 80 slots"
    );
}

/// `reward.abandon_penalty` by hand: UAV 0 serves user 0 (24 m away, 3 tasks)
/// and flies 2 m away from it, so at q(t+1) the user (2 tasks left) is outside
/// R_cov: UAV 0 pays 2 × penalty, once. A UAV that stays with its user pays nothing.
#[test]
fn abandon_penalty_is_charged_once_per_walk_off() {
    let pen = 1.5;
    let build = |p: f64| {
        let mut c = EnvConfig {
            num_uavs: 2,
            num_users: 2,
            ..EnvConfig::default()
        };
        c.mobility.model = MobilityModel::Static;
        c.tasks.per_user_min = 3;
        c.tasks.per_user_max = 3;
        c.reward.abandon_penalty = p;
        let mut env = Env::new(c).unwrap();
        env.reset(5);
        env.set_state(&StateOverride {
            uavs: Some((&[100.0, 200.0], &[100.0, 200.0])),
            users: Some((&[124.0, 200.0], &[100.0, 210.0])),
            ..Default::default()
        });
        env
    };
    let (mut with, mut without) = (build(pen), build(0.0));
    // UAV 0 serves and leaves (−x); UAV 1 serves its user and stays.
    let leave = [action([-1.0, 0.0], 1), action([0.0, 0.0], 1)];
    let hover_serve = [action([0.0, 0.0], 0), action([0.0, 0.0], 1)];
    with.step(&leave);
    without.step(&leave);
    assert_eq!(with.remaining()[0], 2);
    let d0 = with.rewards()[0] - without.rewards()[0];
    assert!((d0 + 2.0 * pen).abs() < 1e-12, "{d0}");
    assert_eq!(with.rewards()[1], without.rewards()[1]);
    // Next slots: no second charge for the same walk-off; UAV 1 finishes its user.
    for _ in 0..3 {
        with.step(&hover_serve);
        without.step(&hover_serve);
        assert_eq!(with.rewards(), without.rewards());
    }
    assert_eq!(with.remaining()[1], 0);
    let (a, b) = (with.metrics(), without.metrics());
    assert!((a.return_sum - (b.return_sum - 2.0 * pen)).abs() < 1e-9);
}

/// `return_eq19_discounted` is Fig. 6's quantity in the paper's reward: the
/// discounted return with every shaping term taken out again, slot by slot
/// from the UAVs' infos (reward − bonus · new cells + abandon charge); with
/// both shaping terms off it is the discounted return itself.
#[test]
fn eq19_return_is_the_discounted_return_without_shaping() {
    for (bonus, abandon) in [(2.0, 0.5), (0.0, 0.0)] {
        let mut c = EnvConfig::default();
        c.reward.new_cell_bonus = bonus;
        c.reward.abandon_penalty = abandon;
        let gamma = c.gamma;
        let mut env = Env::new(c).unwrap();
        env.reset(5);
        let (mut shaped, mut eq19, mut paid) = (0.0, 0.0, 0.0);
        let mut t = 0;
        loop {
            // Fly outwards and serve when possible: new cells get marked.
            let a: Vec<Action> = (0..10)
                .map(|m| Action {
                    mv: [if m % 2 == 0 { 0.7 } else { -0.7 }, 0.3],
                    serve: usize::from(env.observations().action_mask[[m, 1]]),
                })
                .collect();
            let done = env.step(&a).done();
            let g = gamma.powi(t);
            for i in env.infos() {
                let shaping = bonus * i.new_cells as f64 - i.abandon_charge.unwrap_or(0.0);
                shaped += g * i.reward;
                eq19 += g * (i.reward - shaping);
                paid += shaping.abs();
            }
            t += 1;
            if done {
                break;
            }
        }
        let m = env.metrics();
        assert!((m.return_discounted - shaped).abs() < 1e-9 * shaped.abs().max(1.0));
        assert!((m.return_eq19_discounted - eq19).abs() < 1e-9 * eq19.abs().max(1.0));
        if bonus > 0.0 {
            assert!(paid > 1.0, "the episode paid shaping terms: {paid}");
            assert!(m.return_discounted - m.return_eq19_discounted > 1.0);
        } else {
            assert_eq!(m.return_eq19_discounted, m.return_discounted);
        }
    }
}
