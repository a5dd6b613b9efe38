//! What would lift the distillation bound (docs/TUNING.md, session 12): the
//! oracle greedy heuristic with its knowledge of users cut to a sensing radius R.
//!
//! `cargo run --release --example sensing_bound -- [SEED] [EPISODES]` (defaults 0, 400)
//! plays the test episodes of training seed SEED (the ones `uavmec eval` scores a
//! model of that seed on) for R = R_cov, 40 m, R_com, 100 m, 150 m and ∞, and
//! prints processed % and collisions per episode. Serving is the oracle's
//! best-rate matching in every case (two UAVs covering one user are within
//! 2·R_cov < R_com of each other, so neighbours can agree on it). The move heads
//! for the nearest user with tasks left within R whose nearest active UAV is this
//! one, else the nearest user with tasks left within R, else it is voronoi-greedy's
//! move (search the UAV's share of the unvisited cells). At R = ∞ this is the oracle.

use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::{eval_base_seed, evaluate, Player};
use uavmec::env::heuristics::{GreedyPolicy, OraclePolicy, Policy};
use uavmec::env::{Action, Env, NO_USER};

/// The oracle with users known only within `r` metres of the UAV.
struct SensingOracle {
    r: f64,
    oracle: OraclePolicy,
    search: GreedyPolicy,
    searched: Vec<Action>,
}

impl Policy for SensingOracle {
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, env: &Env, actions: &mut [Action]) {
        let (mm, nn) = (env.num_uavs(), env.num_users());
        self.oracle.act(env, actions);
        self.searched.resize(mm, Action::default());
        self.search.act(env, &mut self.searched);
        let (ux, uy, ax, ay) = (env.user_x(), env.user_y(), env.uav_x(), env.uav_y());
        let active = env.active();
        // Tasks left after this slot's matching.
        let mut left: Vec<u32> = env.remaining().to_vec();
        for (m, a) in actions.iter().enumerate() {
            if a.serve > 0 {
                let u = env.slot_users()[[m, a.serve - 1]];
                if u != NO_USER {
                    left[u] = left[u].saturating_sub(1);
                }
            }
        }
        let d2 = |u: usize, m: usize| (ux[u] - ax[m]).powi(2) + (uy[u] - ay[m]).powi(2);
        let nearest: Vec<usize> = (0..nn)
            .map(|u| {
                (0..mm)
                    .filter(|&m| active[m])
                    .min_by(|&a, &b| d2(u, a).total_cmp(&d2(u, b)))
                    .unwrap_or(usize::MAX)
            })
            .collect();
        let cfg = env.config();
        let step = cfg.v_max_mps * cfg.dt_s;
        for m in 0..mm {
            if !active[m] {
                continue;
            }
            let seen = (0..nn).filter(|&u| left[u] > 0 && d2(u, m) <= self.r * self.r);
            let by = |a: &usize, b: &usize| d2(*a, m).total_cmp(&d2(*b, m));
            let own = seen.clone().filter(|&u| nearest[u] == m).min_by(by);
            match own.or_else(|| seen.min_by(by)) {
                Some(u) => {
                    let (dx, dy) = (ux[u] - ax[m], uy[u] - ay[m]);
                    let n = (dx * dx + dy * dy).sqrt();
                    let s = if n > step { 1.0 / n } else { 1.0 / step };
                    actions[m].mv = [(dx * s) as f32, (dy * s) as f32];
                }
                None => actions[m].mv = self.searched[m].mv,
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(0, |s| s.parse().expect("SEED"));
    let episodes: usize = args.get(2).map_or(400, |s| s.parse().expect("EPISODES"));
    let cfg = RunConfig::default();
    let base = eval_base_seed(seed, cfg.eval.seed_offset);
    let mut env = Env::new(cfg.env.clone()).expect("default env");
    let (rcov, rcom) = (cfg.env.r_cov_m, cfg.env.r_com_m);
    println!("R (m) | processed % | collisions / episode  (seed {seed}, {episodes} test episodes)");
    for r in [rcov, 40.0, rcom, 100.0, 150.0, f64::INFINITY] {
        let mut p = SensingOracle {
            r,
            oracle: OraclePolicy::default(),
            search: GreedyPolicy::new(true),
            searched: Vec::new(),
        };
        let res = evaluate(
            &mut env,
            &mut Player::Policy(&mut p),
            episodes,
            base,
            &mut |_, _| {},
        );
        println!(
            "{r} | {:.2} | {:.2}",
            res.mean.processed_pct, res.mean.collisions
        );
    }
}
