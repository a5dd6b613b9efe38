//! How far a heuristic's search gets (docs/TUNING.md, session 7).
//!
//! `cargo run --release --example search_coverage -- [heuristic] [episodes] [seed] [config.json]`
//!
//! Plays the test episodes `uavmec eval --policy <heuristic> --seed <seed>` plays and
//! prints, as per-episode means, the share of map cells the swarm has visited (the
//! union of the UAVs' maps) after 10 / 20 / 40 / 60 slots and at the end, and the
//! users no active UAV ever covered that still hold tasks at the end, with how many
//! of those stand in a cell the swarm has visited (they slipped past, rather than
//! being in ground nobody searched).

use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::eval_base_seed;
use uavmec::env::heuristics::Heuristic;
use uavmec::env::physics::covered;
use uavmec::env::runner::{episode_seed, policy_seed};
use uavmec::env::{Action, Env};

/// Marks every user an active UAV covers now.
fn mark_covered(env: &Env, r_cov: f64, reached: &mut [bool]) {
    let (ux, uy, ax, ay) = (env.user_x(), env.user_y(), env.uav_x(), env.uav_y());
    for (u, r) in reached.iter_mut().enumerate() {
        *r |= (0..env.num_uavs())
            .any(|m| env.active()[m] && covered(ux[u] - ax[m], uy[u] - ay[m], r_cov));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("voronoi-greedy");
    let episodes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let overlay: Option<serde_json::Value> = args.get(4).map(|p| {
        let text = std::fs::read_to_string(p).expect("readable config file");
        serde_json::from_str(&text).expect("a JSON config")
    });
    let mut cfg = RunConfig::resolve(overlay.as_ref(), None).expect("config");
    cfg.train.seed = seed;
    let mut policy = Heuristic::parse(what).expect("a heuristic name").build();
    let mut env = Env::new(cfg.env.clone()).expect("env");
    let (m_uavs, n_users, g) = (env.num_uavs(), env.num_users(), cfg.env.obs.grid_size);
    let r_cov = cfg.env.r_cov_m;
    let base = eval_base_seed(cfg.train.seed, cfg.eval.seed_offset);
    let mut actions = vec![Action::default(); m_uavs];
    let mut reached = vec![false; n_users];
    let marks = [10usize, 20, 40, 60];
    let (mut at_marks, mut at_end) = ([0.0f64; 4], 0.0f64);
    let (mut unreached, mut in_visited) = (0usize, 0usize);
    for k in 0..episodes {
        let s = episode_seed(base, k as u64);
        env.reset(s);
        policy.reset(policy_seed(s));
        reached.fill(false);
        mark_covered(&env, r_cov, &mut reached);
        let seen = |env: &Env, ix: usize, iy: usize| (0..m_uavs).any(|m| env.visited(m, ix, iy));
        let share = |env: &Env| {
            let cells = (0..g * g).filter(|&i| seen(env, i % g, i / g)).count();
            cells as f64 / (g * g) as f64
        };
        let mut t = 0;
        loop {
            policy.act(&env, &mut actions);
            let done = env.step(&actions).done();
            mark_covered(&env, r_cov, &mut reached);
            t += 1;
            if let Some(i) = marks.iter().position(|&x| x == t) {
                at_marks[i] += share(&env);
            }
            if done {
                break;
            }
        }
        at_end += share(&env);
        for u in (0..n_users).filter(|&u| !reached[u] && env.remaining()[u] > 0) {
            unreached += 1;
            let (ix, iy) = (env.cell_of(env.user_x()[u]), env.cell_of(env.user_y()[u]));
            in_visited += usize::from(seen(&env, ix, iy));
        }
    }
    let e = episodes as f64;
    println!(
        "{what}: {episodes} episodes; cells visited after 10/20/40/60 slots and at the end: \
         {:.3} {:.3} {:.3} {:.3} {:.3}; unreached users with tasks {:.2}, of them in a visited cell {:.2}",
        at_marks[0] / e,
        at_marks[1] / e,
        at_marks[2] / e,
        at_marks[3] / e,
        at_end / e,
        unreached as f64 / e,
        in_visited as f64 / e
    );
}
