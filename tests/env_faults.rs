//! Faults (grounding, link drops), the communication graph, map sharing and the observation layout.

use uavmec::env::{Action, Env, EnvConfig, Grounding, MapFrame, MobilityModel, StateOverride};

fn chain_env(c: EnvConfig) -> Env {
    let mut env = Env::new(c).unwrap();
    env.reset(5);
    // A chain 0–1–2–3, 50 m apart (< R_com = 60 m); 0 and 2 are 100 m apart.
    env.set_state(&StateOverride {
        uavs: Some((&[20.0, 70.0, 120.0, 170.0], &[100.0; 4])),
        ..Default::default()
    });
    env
}

fn cfg4() -> EnvConfig {
    EnvConfig {
        num_uavs: 4,
        num_users: 20,
        ..EnvConfig::default()
    }
}

fn neighbours(env: &Env, m: usize) -> Vec<usize> {
    let g = env.graph();
    (0..g.neighbours.ncols())
        .filter(|&s| g.mask[[m, s]])
        .map(|s| g.neighbours[[m, s]])
        .collect()
}

#[test]
fn graph_is_k_nearest_within_r_com() {
    let env = chain_env(cfg4());
    assert_eq!(neighbours(&env, 0), vec![1]);
    assert_eq!(neighbours(&env, 1), vec![0, 2]);
    assert_eq!(neighbours(&env, 2), vec![1, 3]);
    // Padding is the UAV's own index.
    assert_eq!(env.graph().neighbours[[0, 3]], 0);
    // Neighbour block of UAV 1, slot 0 = UAV 0: dx/R_com, dy/R_com, d/R_com, b/b0, 1.
    let f = env.observations().feats.row(1).to_vec();
    let want = [-50.0 / 60.0, 0.0, 50.0 / 60.0, 1.0, 1.0];
    for (k, w) in want.iter().enumerate() {
        assert!((f[5 + k] - *w as f32).abs() < 1e-6, "feature {k}");
    }
    assert_eq!(&f[15..20], &[0.0; 5], "third neighbour slot is empty");
}

#[test]
fn grounding_at_a_listed_slot() {
    let mut c = cfg4();
    c.faults.grounded = vec![Grounding { uav: 1, slot: 2 }];
    c.mobility.model = MobilityModel::Static;
    let mut env = chain_env(c);
    let hold = [Action::default(); 4];
    env.step(&hold);
    assert!(env.active()[1]);
    env.step(&hold);
    // Slot 2 starts: UAV 1 is grounded, has left the graph and sees nobody.
    assert!(!env.active()[1]);
    assert_eq!(neighbours(&env, 0), Vec::<usize>::new());
    assert_eq!(neighbours(&env, 2), vec![3]);
    assert_eq!(neighbours(&env, 1), Vec::<usize>::new());
    let mask = env.observations().action_mask.row(1).to_vec();
    assert!(mask[0] && mask[1..].iter().all(|&b| !b));
    assert_eq!(env.observations().global_state[4 + 3], 0.0, "active bit");
    let b = env.battery()[1];
    let x = env.uav_x()[1];
    env.step(
        &[Action {
            mv: [1.0, 0.0],
            serve: 1,
        }; 4],
    );
    let i = env.infos()[1];
    assert!(!i.active && i.e_hover == 0.0 && i.e_fly == 0.0 && i.served.is_none());
    assert_eq!(
        (env.battery()[1], env.uav_x()[1]),
        (b, x),
        "grounded UAV stops"
    );
}

#[test]
fn random_grounding_rate_one_grounds_everyone() {
    let mut c = cfg4();
    c.faults.ground_rate = 1.0;
    let env = Env::new(c).unwrap();
    assert!(env.active().iter().all(|&a| !a));
}

#[test]
fn empty_battery_grounds() {
    let mut c = cfg4();
    c.battery_j = 30.0;
    let mut env = Env::new(c).unwrap();
    env.reset(1);
    let fly = [Action {
        mv: [0.0, 0.0],
        serve: 0,
    }; 4];
    for _ in 0..29 {
        env.step(&fly);
    }
    assert!(env.active().iter().all(|&a| a));
    env.step(&fly);
    assert!(env.active().iter().all(|&a| !a) && env.battery().iter().all(|&b| b == 0.0));
}

#[test]
fn link_drops_remove_edges_without_changing_user_motion() {
    let mut c = EnvConfig::default();
    c.faults.link_drop_prob = 1.0;
    let mut all = Env::new(c.clone()).unwrap();
    c.faults.link_drop_prob = 0.5;
    let mut half = Env::new(c.clone()).unwrap();
    c.faults.link_drop_prob = 0.0;
    let mut none = Env::new(c).unwrap();
    let hold = [Action::default(); 10];
    let (mut e_none, mut e_half) = (0, 0);
    for env in [&mut all, &mut half, &mut none] {
        env.reset(9);
    }
    for _ in 0..20 {
        assert!(all.graph().mask.iter().all(|&b| !b));
        e_none += none.graph().mask.iter().filter(|&&b| b).count();
        e_half += half.graph().mask.iter().filter(|&&b| b).count();
        for env in [&mut all, &mut half, &mut none] {
            env.step(&hold);
        }
        assert_eq!(all.user_x(), none.user_x());
        assert_eq!(half.user_y(), none.user_y());
    }
    assert!(
        e_none > 0 && e_half > 0 && e_half < e_none,
        "{e_half} of {e_none}"
    );
}

#[test]
fn maps_spread_one_hop_per_slot() {
    let mut c = cfg4();
    c.obs.map_frame = MapFrame::Absolute;
    c.mobility.model = MobilityModel::Static;
    let mut env = chain_env(c);
    // Cell size 15.625 m; UAV 0 at (20, 100) covers cell (1, 6) (centre 23.4, 101.6).
    let own0 = (1, 6);
    assert!(env.visited(0, own0.0, own0.1));
    assert!(env.visited(1, own0.0, own0.1), "one hop at reset");
    assert!(!env.visited(2, own0.0, own0.1));
    env.step(&[Action::default(); 4]);
    assert!(env.visited(2, own0.0, own0.1), "two hops after one slot");
    assert!(!env.visited(3, own0.0, own0.1));
    // Absolute frame: channel 0 = visited, channel 1 = own cell one-hot.
    let maps = &env.observations().maps;
    assert_eq!(maps[[0, 0, own0.1, own0.0]], 1.0);
    assert_eq!(maps[[0, 1, own0.1, own0.0]], 1.0);
    assert_eq!(maps.slice(ndarray::s![0, 1, .., ..]).sum(), 1.0);
}

/// `obs.map_memory_slots` = n: a mark made at map update s reads unvisited from
/// update s + n on. A shared mark keeps its stamp and moves one hop per update
/// (the first hop within the update that made it), so h ≥ 1 hops away it is h − 1
/// updates old and shows only while h − 1 < n; a cell the UAV stops covering
/// expires n updates after its last cover.
#[test]
fn map_memory_expires_marks_unless_refreshed() {
    let mut c = cfg4();
    c.obs.map_frame = MapFrame::Absolute;
    c.mobility.model = MobilityModel::Static;
    c.obs.map_memory_slots = Some(2);
    let mut env = chain_env(c.clone());
    let own0 = (1, 6); // covered by UAV 0 at (20, 100) only (as in the test above)
    for _ in 0..4 {
        env.step(&[Action::default(); 4]);
    }
    let sees = |e: &Env| {
        (0..4)
            .map(|m| e.visited(m, own0.0, own0.1))
            .collect::<Vec<_>>()
    };
    // Hovering refreshes the mark every update; ages 0, 0, 1 < n = 2 show, UAV 3's 2 not.
    assert_eq!(sees(&env), [true, true, true, false]);
    let mut forever = chain_env(EnvConfig {
        obs: uavmec::env::ObsConfig {
            map_memory_slots: None,
            ..c.obs.clone()
        },
        ..c.clone()
    });
    for _ in 0..4 {
        forever.step(&[Action::default(); 4]);
    }
    assert_eq!(
        sees(&forever),
        [true; 4],
        "without memory every hop keeps it"
    );

    // UAV 0 flies off in −y; the cell centre (23.44, 101.56) leaves its R_cov.
    let (cx, cy) = (1.5 * 250.0 / 16.0, 6.5 * 250.0 / 16.0);
    let mut fly = [Action::default(); 4];
    fly[0].mv = [0.0, -1.0];
    let mut last_cover = None;
    for k in 0..24 {
        env.step(&fly);
        let (dx, dy) = (env.uav_x()[0] - cx, env.uav_y()[0] - cy);
        if (dx * dx + dy * dy).sqrt() <= c.r_cov_m {
            last_cover = Some(k);
        }
        let shown = env.visited(0, own0.0, own0.1);
        match last_cover {
            Some(l) if k < l + 2 => assert!(shown, "step {k}: marked at step {l}"),
            Some(l) => assert!(!shown, "step {k}: mark of step {l} should have expired"),
            None => unreachable!("covered at the start"),
        }
    }
    assert!(last_cover.unwrap() < 20, "the UAV left the cell");
}

#[test]
fn ego_map_marks_outside_cells() {
    let mut env = Env::new(cfg4()).unwrap();
    env.reset(2);
    env.set_state(&StateOverride {
        uavs: Some((&[3.0, 100.0, 200.0, 240.0], &[3.0, 100.0, 100.0, 240.0])),
        ..Default::default()
    });
    let maps = &env.observations().maps;
    // UAV 0 in cell (0, 0): window rows/cols 0..8 lie outside the area (offsets −8…−1).
    for w in 0..16 {
        assert_eq!(maps[[0, 1, 7, w]], 1.0);
        assert_eq!(maps[[0, 1, w, 7]], 1.0);
        assert_eq!(maps[[0, 0, w, 7]], 1.0, "outside counts as visited");
    }
    assert_eq!(maps[[0, 1, 8, 8]], 0.0);
    assert_eq!(maps[[0, 0, 8, 8]], 1.0, "own cell is covered");
    assert_eq!(maps[[0, 0, 15, 15]], 0.0, "cell (7, 7) is unvisited");
    // UAV 3 in cell (15, 15): window cols/rows ≥ 9 are outside.
    assert_eq!(maps[[3, 1, 8, 8]], 0.0);
    assert_eq!(maps[[3, 1, 9, 3]], 1.0);
    assert_eq!(maps[[3, 1, 3, 9]], 1.0);
}

#[test]
fn observation_layout_at_defaults() {
    let env = Env::new(EnvConfig::default()).unwrap();
    let o = env.observations();
    // 57 (SPEC §2) + 4 navigation features (`obs.unvisited_direction`, default since docs/TUNING.md).
    assert_eq!(o.feats.dim(), (10, 61));
    assert_eq!(o.maps.dim(), (10, 2, 16, 16));
    assert_eq!(o.action_mask.dim(), (10, 9));
    assert_eq!(o.global_state.len(), 190);
    assert!(o.action_mask.column(0).iter().all(|&b| b));
    for m in 0..10 {
        let f = o.feats.row(m);
        assert!((f[0] as f64 - env.uav_x()[m] / 250.0).abs() < 1e-6);
        assert_eq!((f[2], f[3], f[4]), (1.0, 0.1, 0.24));
        // Every present user slot offers a real covered user with tasks.
        for s in 0..8 {
            let u = env.slot_users()[[m, s]];
            assert_eq!(o.action_mask[[m, s + 1]], u != uavmec::env::NO_USER);
            if u != uavmec::env::NO_USER {
                let (dx, dy) = (
                    env.user_x()[u] - env.uav_x()[m],
                    env.user_y()[u] - env.uav_y()[m],
                );
                assert!(dx * dx + dy * dy <= 625.0 && env.remaining()[u] > 0);
                let b = 25 + 4 * s;
                assert!(
                    (f[b] as f64 - dx / 25.0).abs() < 1e-5 && f[b + 2] == 1.0 && f[b + 3] == 1.0
                );
            }
        }
    }
    let mut c = EnvConfig::default();
    c.obs.neighbour_offset = false;
    assert_eq!(Env::new(c.clone()).unwrap().feature_dim(), 5 + 12 + 32 + 4);
    c.obs.unvisited_direction = false;
    assert_eq!(Env::new(c).unwrap().feature_dim(), 5 + 12 + 32);
}
