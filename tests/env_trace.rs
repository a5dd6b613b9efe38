//! Traces: format, byte-for-byte determinism; heuristics' ordering.

mod common;
use common::{s, uavmec};
use uavmec::env::heuristics::Heuristic;
use uavmec::env::runner::{episode_seed, mean_metrics, run_episode};
use uavmec::env::trace::{TraceMeta, TraceSource, Tracer};
use uavmec::env::{Env, EnvConfig};

fn trace(policy: Heuristic, seed: u64, cfg: &EnvConfig) -> Vec<u8> {
    let mut env = Env::new(cfg.clone()).unwrap();
    let mut p = policy.build();
    let seeds: Vec<u64> = (0..2).map(|k| episode_seed(seed, k)).collect();
    let meta = TraceMeta {
        source: TraceSource::heuristic(policy.name()),
        base_seed: Some(seed),
        episode_seeds: seeds.clone(),
    };
    let mut tr = Tracer::new(Vec::new(), &env, &meta);
    for (k, &s) in seeds.iter().enumerate() {
        run_episode(&mut env, p.as_mut(), s, k, Some(&mut tr));
    }
    tr.finish().unwrap()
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
        "grid_size",
        "battery_j",
        "lambda",
        "w1",
        "w2",
        "reward_scale",
        "reward_credit",
        "e_ref_j",
        "new_cell_bonus",
        "abandon_penalty",
    ] {
        assert!(!c[k].is_null(), "constant {k}");
    }
    assert!(c.get("tasks_total").is_none(), "L_total is per episode");
    assert_eq!(h["schema"], 2);
    assert_eq!(h["source"]["policy"], "greedy");
    assert_eq!(h["base_seed"], "1");
    assert_eq!(h["episodes"], 2);
    assert_eq!(h["episode_seeds"][1], episode_seed(1, 1).to_string());
    assert!((c["g0"].as_f64().unwrap() - 1e-5).abs() < 1e-18);
    assert!((c["noise_w"].as_f64().unwrap() - 1e-12).abs() < 1e-25);
    assert_eq!(lines[1]["kind"], "episode");
    assert_eq!(lines[1]["seed"], episode_seed(1, 0).to_string());
    assert_eq!(lines[1]["tasks_total"], 150);
    let lines = &lines[1..];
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
        "battery_next",
        "mv",
        "move_m",
        "serve_slot",
        "neighbours",
        "new_cells",
        "abandon_charge",
        "map_add",
        "map_del",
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
    let run = |name: &str| {
        let path = dir.join(name);
        let args = [
            "simulate",
            "--policy",
            "oracle",
            "--seed",
            "5",
            "--episodes",
            "2",
        ];
        let (code, _, _) = uavmec(&[&args[..], &["--trace", s(&path)]].concat());
        assert_eq!(code, 0);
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
            .map(|k| run_episode(&mut env, p.as_mut(), 100 + k, k as usize, None))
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

/// The auditor's check: every slot's energies, rate, move, battery, neighbours and reward
/// recomputed from the trace lines alone (eq. 10–19 and the shaping terms), with link
/// drops, groundings and the abandonment charge on.
#[test]
fn trace_alone_recomputes_every_reward() {
    let mut cfg = EnvConfig::default();
    cfg.faults.link_drop_prob = 0.3;
    cfg.faults.ground_rate = 0.003;
    cfg.reward.abandon_penalty = 0.5;
    let (mut charges, mut bonuses, mut borders, mut served, mut drops) = (0, 0, 0, 0, 0);
    for (policy, seed) in [(Heuristic::Greedy, 3), (Heuristic::Random, 4)] {
        let text = String::from_utf8(trace(policy, seed, &cfg)).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let c = &lines[0]["constants"];
        let f = |k: &str| c[k].as_f64().unwrap();
        let (m_all, k_max) = (10usize, cfg.obs.num_neighbours);
        let mut l_total = 0.0;
        let mut prev: Option<&serde_json::Value> = None;
        for line in &lines[1..] {
            match line["kind"].as_str().unwrap() {
                "episode" => {
                    l_total = line["tasks_total"].as_f64().unwrap();
                    prev = None;
                    continue;
                }
                "final" => {
                    let p = prev.unwrap();
                    for (m, u) in line["uavs"].as_array().unwrap().iter().enumerate() {
                        assert_eq!(u["battery"], p["uavs"][m]["battery_next"]);
                        assert_eq!(u["x"], p["uavs"][m]["x_next"]);
                    }
                    continue;
                }
                "summary" => continue,
                _ => {}
            }
            let users = line["users"].as_array().unwrap();
            let uavs = line["uavs"].as_array().unwrap();
            let mut e_sum = 0.0;
            let mut n_served = vec![0u64; users.len()];
            for (m, u) in uavs.iter().enumerate() {
                let g = |k: &str| u[k].as_f64().unwrap();
                let active = u["active"].as_bool().unwrap();
                let (x, y) = (g("x"), g("y"));
                if let Some(p) = prev {
                    assert_eq!(u["x"], p["uavs"][m]["x_next"], "positions chain");
                    assert_eq!(
                        u["battery"], p["uavs"][m]["battery_next"],
                        "batteries chain"
                    );
                }
                if !active {
                    assert!(u["mv"].is_null() && u["serve_slot"].is_null());
                    assert_eq!(g("e_hover") + g("e_fly") + g("e_rx"), 0.0);
                    assert_eq!(u["neighbours"].as_array().unwrap().len(), 0);
                    continue;
                }
                // Move (constraint a): the norm of V_max·Δt·mv clipped, refused at the border.
                let mv = u["mv"].as_array().unwrap();
                let (ax, ay) = (
                    mv[0].as_f64().unwrap() as f32 as f64,
                    mv[1].as_f64().unwrap() as f32 as f64,
                );
                let step = f("v_max_mps") * f("dt_s");
                let (mut dx, mut dy) = (ax * step, ay * step);
                let n = dx.hypot(dy);
                if n > step {
                    (dx, dy) = (dx * step / n, dy * step / n);
                }
                let mm = u["move_m"].as_array().unwrap();
                assert!((mm[0].as_f64().unwrap() - dx).abs() < 1e-9);
                assert!((mm[1].as_f64().unwrap() - dy).abs() < 1e-9);
                let border = u["border"].as_bool().unwrap();
                let area = f("area_m");
                assert_eq!(
                    border,
                    !(0.0..=area).contains(&(x + dx)) || !(0.0..=area).contains(&(y + dy))
                );
                let (fly, nx) = if border {
                    (0.0, x)
                } else {
                    (dx.hypot(dy), x + dx)
                };
                borders += border as usize;
                assert!((g("x_next") - nx).abs() < 1e-9);
                assert!((g("e_fly") - f("p_fly_w") * fly).abs() < 1e-9, "eq. 14");
                assert_eq!(g("e_hover"), f("p_hover_w") * f("dt_s"), "eq. 13");
                // Service: a covered user with tasks left, its rate (eq. 10) and energies (12, 15).
                let mut lm = 0.0;
                if let Some(uid) = u["served"].as_u64() {
                    let usr = &users[uid as usize];
                    let (px, py) = (usr["x"].as_f64().unwrap(), usr["y"].as_f64().unwrap());
                    assert!((px - x).hypot(py - y) <= f("r_cov_m") + 1e-9);
                    assert!(usr["remaining"].as_u64().unwrap() > 0);
                    assert_eq!(u["serve"], u["served"]);
                    let d2 = (px - x).powi(2) + (py - y).powi(2) + f("altitude_m").powi(2);
                    let rate = f("bandwidth_hz")
                        * (1.0 + f("p_user_w") * f("g0") / d2 / f("noise_w")).log2();
                    assert!((g("rate_bps") / rate - 1.0).abs() < 1e-12, "eq. 10");
                    let e_rx = f("p_rx_w") * g("task_bits") / rate;
                    assert!((g("e_rx") / e_rx - 1.0).abs() < 1e-12, "eq. 12");
                    assert!((g("e_proc") / (f("kappa") * g("task_cycles")) - 1.0).abs() < 1e-12);
                    n_served[uid as usize] += 1;
                    lm = 1.0;
                    served += 1;
                } else {
                    assert!(u["task_bits"].is_null() && u["rate_bps"].is_null());
                    assert_eq!(g("e_rx") + g("e_proc"), 0.0);
                }
                let e = g("e_hover") + g("e_fly") + g("e_rx") + g("e_proc");
                e_sum += e;
                let b = (g("battery") - e).max(0.0);
                assert!((g("battery_next") - b).abs() < 1e-9);
                // Neighbours: active, within R_com, at most K, nearest first.
                let nb = u["neighbours"].as_array().unwrap();
                assert!(nb.len() <= k_max);
                let mut last = 0.0;
                for j in nb {
                    let o = &uavs[j.as_u64().unwrap() as usize];
                    assert!(o["active"].as_bool().unwrap());
                    let d = (o["x"].as_f64().unwrap() - x).hypot(o["y"].as_f64().unwrap() - y);
                    assert!(d <= f("r_com_m") + 1e-9 && d >= last);
                    last = d;
                }
                let in_range = uavs
                    .iter()
                    .enumerate()
                    .filter(|&(j, o)| {
                        j != m
                            && o["active"].as_bool().unwrap()
                            && (o["x"].as_f64().unwrap() - x).hypot(o["y"].as_f64().unwrap() - y)
                                <= f("r_com_m")
                    })
                    .count();
                drops += in_range.min(k_max) - nb.len();
                // Reward (eq. 18-19, normalised, own credit) plus the shaping terms.
                let psi = f("w1") * e / f("e_ref_j") - f("w2") * lm * f("num_slots") / l_total;
                let pen = if u["penalized"].as_bool().unwrap() {
                    f("lambda") / f("e_ref_j")
                } else {
                    0.0
                };
                let bonus = f("new_cell_bonus") * g("new_cells");
                let charge = u["abandon_charge"].as_f64().unwrap_or(0.0);
                assert!(
                    u["abandon_charge"].is_null() || charge > 0.0,
                    "null = no charge"
                );
                bonuses += (bonus > 0.0) as usize;
                charges += (charge > 0.0) as usize;
                let r = -(m_all as f64) * psi - pen + bonus - charge;
                assert!((g("reward") - r).abs() < 1e-9, "slot {} uav {m}", line["t"]);
            }
            assert!((line["e_total"].as_f64().unwrap() - e_sum).abs() < 1e-9);
            assert_eq!(
                line["processed"].as_u64().unwrap(),
                n_served.iter().sum::<u64>()
            );
            if let Some(p) = prev {
                for (u, usr) in p["users"].as_array().unwrap().iter().enumerate() {
                    let left = usr["remaining"].as_u64().unwrap() - p_served(p, u);
                    assert_eq!(users[u]["remaining"].as_u64().unwrap(), left);
                }
            }
            prev = Some(line);
        }
    }
    // The check ran over every case it names.
    assert!(charges > 0 && bonuses > 0 && borders > 0 && served > 100 && drops > 0);
}

/// Tasks processed for user `u` in slot line `p`.
fn p_served(p: &serde_json::Value, u: usize) -> u64 {
    p["uavs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["served"].as_u64() == Some(u as u64))
        .count() as u64
}
