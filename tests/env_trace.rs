//! Traces: format, byte-for-byte determinism; heuristics' ordering.

use std::process::Command;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::{episode_seed, mean_metrics, run_episode, write_header};
use uavmec::env::{Env, EnvConfig};

fn trace(policy: Heuristic, seed: u64, cfg: &EnvConfig) -> Vec<u8> {
    let mut env = Env::new(cfg.clone()).unwrap();
    let mut p = policy.build();
    let mut out = Vec::new();
    env.reset(seed);
    write_header(&mut out, &env).unwrap();
    for k in 0..2 {
        run_episode(
            &mut env,
            p.as_mut(),
            episode_seed(seed, k),
            k as usize,
            Some(&mut out),
        )
        .unwrap();
    }
    out
}

#[test]
fn same_seed_same_trace_byte_for_byte() {
    let mut cfg = EnvConfig::default();
    cfg.faults.link_drop_prob = 0.2;
    cfg.faults.ground_rate = 0.002;
    for p in [Heuristic::Random, Heuristic::Greedy] {
        let a = trace(p, 42, &cfg);
        assert_eq!(a, trace(p, 42, &cfg));
        assert_ne!(a, trace(p, 43, &cfg));
    }
}

#[test]
fn trace_lines_carry_the_documented_fields() {
    let text = String::from_utf8(trace(Heuristic::Greedy, 1, &EnvConfig::default())).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let h = &lines[0];
    assert_eq!(h["kind"], "header");
    assert_eq!(h["config"]["num_uavs"], 10);
    let c = &h["constants"];
    for k in [
        "area_m",
        "altitude_m",
        "r_cov_m",
        "r_com_m",
        "d_min_m",
        "bandwidth_hz",
        "g0",
        "noise_w",
        "p_user_w",
        "p_rx_w",
        "kappa",
        "v_max_mps",
        "p_hover_w",
        "p_fly_w",
        "dt_s",
        "num_uavs",
        "num_users",
        "num_slots",
        "tasks_total",
        "lambda",
        "w1",
        "w2",
        "reward_scale",
        "reward_credit",
        "e_ref_j",
    ] {
        assert!(!c[k].is_null(), "constant {k}");
    }
    assert!((c["g0"].as_f64().unwrap() - 1e-5).abs() < 1e-18);
    assert!((c["noise_w"].as_f64().unwrap() - 1e-12).abs() < 1e-25);
    let slot = &lines[1];
    assert_eq!(slot["kind"], "slot");
    assert_eq!(slot["t"], 0);
    let u = &slot["uavs"][0];
    for k in [
        "id",
        "x",
        "y",
        "x_next",
        "y_next",
        "battery",
        "active",
        "serve",
        "served",
        "task_bits",
        "task_cycles",
        "rate_bps",
        "e_hover",
        "e_fly",
        "e_rx",
        "e_proc",
        "penalized",
        "reward",
    ] {
        assert!(u.get(k).is_some(), "uav field {k}");
    }
    assert_eq!(slot["users"].as_array().unwrap().len(), 50);
    assert_eq!(slot["users"][0]["remaining"], 3);
    // Slot lines chain: x_next of slot t is x of slot t+1.
    assert_eq!(lines[1]["uavs"][3]["x_next"], lines[2]["uavs"][3]["x"]);
    let summaries: Vec<_> = lines.iter().filter(|l| l["kind"] == "summary").collect();
    assert_eq!(summaries.len(), 2);
    let s = summaries[0];
    let processed: u64 = lines
        .iter()
        .filter(|l| l["kind"] == "slot" && l["episode"] == 0)
        .map(|l| l["processed"].as_u64().unwrap())
        .sum();
    assert_eq!(s["processed"].as_u64().unwrap(), processed);
    let pct = 100.0 * processed as f64 / s["tasks_total"].as_f64().unwrap();
    assert!((s["processed_pct"].as_f64().unwrap() - pct).abs() < 1e-9);
}

#[test]
fn cli_trace_is_deterministic() {
    let dir = std::env::temp_dir().join(format!("uavmec-env-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_uavmec");
    let run = |name: &str| {
        let path = dir.join(name);
        let st = Command::new(bin)
            .args([
                "simulate",
                "--policy",
                "oracle",
                "--seed",
                "5",
                "--episodes",
                "2",
                "--trace",
            ])
            .arg(&path)
            .output()
            .unwrap();
        assert!(st.status.success());
        std::fs::read(path).unwrap()
    };
    assert_eq!(run("a.jsonl"), run("b.jsonl"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn heuristics_rank_hover_below_greedy_below_oracle() {
    let cfg = EnvConfig::default();
    let mut env = Env::new(cfg).unwrap();
    let mut pct = Vec::new();
    for h in [Heuristic::Hover, Heuristic::Greedy, Heuristic::Oracle] {
        let mut p = h.build();
        let ms: Vec<_> = (0..8)
            .map(|k| run_episode(&mut env, p.as_mut(), 100 + k, k as usize, None).unwrap())
            .collect();
        pct.push(mean_metrics(&ms).processed_pct);
    }
    assert!(pct[0] < pct[1] && pct[1] < pct[2], "{pct:?}");
}

/// Local greedy with nobody left to serve flies where the navigation features
/// point: SPEC's greedy for the `nearest` target, `voronoi-greedy` for the
/// `voronoi` one (its own walk over its map window agrees with the env's walk
/// over the whole map; a Voronoi target outside the window is skipped).
#[test]
fn greedy_flies_where_the_navigation_features_point() {
    use uavmec::env::MapFrame;
    use uavmec::env::{Action, UnvisitedTarget};
    // (target, heuristic, unvisited_gain, frame). With a gain the window's edge changes
    // the counts, so that case uses the absolute map, where the window is the whole map.
    let cases = [
        (
            UnvisitedTarget::Nearest,
            Heuristic::Greedy,
            0.0,
            MapFrame::Ego,
        ),
        (
            UnvisitedTarget::Voronoi,
            Heuristic::VoronoiGreedy,
            0.0,
            MapFrame::Ego,
        ),
        (
            UnvisitedTarget::Voronoi,
            Heuristic::VoronoiGreedy,
            0.15,
            MapFrame::Absolute,
        ),
    ];
    for (target, heuristic, gain, frame) in cases {
        let mut cfg = EnvConfig::default();
        cfg.obs.unvisited_target = target;
        cfg.obs.unvisited_gain = gain;
        cfg.obs.map_frame = frame;
        let step = cfg.v_max_mps * cfg.dt_s;
        let (g, cell) = (
            cfg.obs.grid_size as i64,
            cfg.area_m / cfg.obs.grid_size as f64,
        );
        let mut env = Env::new(cfg.clone()).unwrap();
        let o = env.feature_dim() - 4;
        let mut greedy = heuristic.build();
        let mut actions = vec![Action::default(); env.num_uavs()];
        let mut checked = 0;
        for seed in 0..3 {
            env.reset(seed);
            greedy.reset(seed);
            while !env.is_done() {
                greedy.act(&env, &mut actions);
                for (m, a) in actions.iter().enumerate() {
                    let f = env.observations().feats.row(m);
                    // Only UAVs with no covered user: then greedy navigates.
                    if env.observations().action_mask[[m, 1]] || f[o + 3] == 0.0 {
                        continue;
                    }
                    let d = f[o + 2] as f64 * cfg.area_m;
                    let (x, y) = (env.uav_x()[m], env.uav_y()[m]);
                    let (tx, ty) = (x + f[o] as f64 * d, y + f[o + 1] as f64 * d);
                    let c = |v: f64| ((v / cell) as i64).clamp(0, g - 1);
                    let inside = |t: f64, v: f64| (-g / 2..g / 2).contains(&(c(t) - c(v)));
                    if !(inside(tx, x) && inside(ty, y)) {
                        assert_eq!(target, UnvisitedTarget::Voronoi, "uav {m}");
                        continue;
                    }
                    let s = (d / step).min(1.0);
                    let want = [f[o] as f64 * s, f[o + 1] as f64 * s];
                    let err = (a.mv[0] as f64 - want[0]).hypot(a.mv[1] as f64 - want[1]);
                    assert!(err < 1e-3, "{target:?} uav {m}: {:?} vs {want:?}", a.mv);
                    checked += 1;
                }
                env.step(&actions);
            }
        }
        assert!(
            checked > 100,
            "{target:?}: only {checked} navigating UAV-slots"
        );
    }
}
