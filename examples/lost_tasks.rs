//! Where a policy's lost tasks go (docs/TUNING.md, session 5).
//!
//! `cargo run --release --example lost_tasks -- <RUN_DIR | heuristic> [episodes] [seed]`
//!
//! Plays deterministic test episodes (the same ones `uavmec eval` plays for the
//! run's seed, or for `seed` with a heuristic) and splits the tasks left at the
//! end of each episode (per-episode means):
//! - `unreached`: users no active UAV ever covered (`EpisodeMetrics::unreached_tasks`);
//! - `never served`: users covered at some slot but never served;
//! - `abandoned`: users served at least once and left with tasks.
//!
//! It also counts *walk-offs*: slots where a UAV served a user that still had
//! tasks afterwards, and at the next slot boundary no UAV covered that user.

use std::path::Path;
use uavmec::algo::config::RunConfig;
use uavmec::algo::evaluate::eval_base_seed;
use uavmec::algo::learner::Learner;
use uavmec::algo::train;
use uavmec::env::heuristics::{Heuristic, Policy};
use uavmec::env::physics::covered;
use uavmec::env::runner::{episode_seed, policy_seed};
use uavmec::env::{Action, Env};

/// What acts: a trained learner (deterministic) or a heuristic.
enum Actor {
    Learner(Box<dyn Learner>),
    Policy(Box<dyn Policy>),
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("voronoi-greedy");
    let episodes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let (cfg, mut actor) = match Heuristic::parse(what) {
        Some(h) => {
            let mut cfg = RunConfig::resolve(None, None).expect("defaults");
            cfg.train.seed = seed;
            (cfg, Actor::Policy(h.build()))
        }
        None => {
            let ckpt = train::find_checkpoint(Path::new(what)).expect("a run directory");
            let (_, cfg) = train::read_checkpoint_state(&ckpt).expect("checkpoint");
            let mut l = train::build_learner(&cfg, 1).expect("learner");
            l.load(&ckpt).expect("parameters");
            (cfg, Actor::Learner(l))
        }
    };
    let mut env = Env::new(cfg.env.clone()).expect("env");
    let (m_uavs, n_users) = (env.num_uavs(), env.num_users());
    let r_cov = cfg.env.r_cov_m;
    let base = eval_base_seed(cfg.train.seed, cfg.eval.seed_offset);
    let mut actions = vec![Action::default(); m_uavs];
    let mut served = vec![false; n_users];
    let mut pending: Vec<usize> = Vec::new();
    let (mut lost, mut unreached, mut abandoned, mut walk_offs, mut unfinished_serves) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for k in 0..episodes {
        let s = episode_seed(base, k as u64);
        env.reset(s);
        match &mut actor {
            Actor::Learner(l) => l.begin_episode(s),
            Actor::Policy(p) => p.reset(policy_seed(s)),
        }
        served.fill(false);
        loop {
            match &mut actor {
                Actor::Learner(l) => l.act(&env, &mut actions, false),
                Actor::Policy(p) => p.act(&env, &mut actions),
            }
            let done = env.step(&actions).done();
            // Users served this slot with tasks left, then whether anyone still covers them.
            pending.clear();
            for info in env.infos() {
                if let Some(u) = info.served {
                    served[u] = true;
                    if env.remaining()[u] > 0 {
                        pending.push(u);
                    }
                }
            }
            let (ux, uy, ax, ay, act) = (
                env.user_x(),
                env.user_y(),
                env.uav_x(),
                env.uav_y(),
                env.active(),
            );
            for &u in &pending {
                unfinished_serves += 1;
                let covered =
                    (0..m_uavs).any(|m| act[m] && covered(ux[u] - ax[m], uy[u] - ay[m], r_cov));
                walk_offs += usize::from(!covered);
            }
            if done {
                break;
            }
        }
        let m = env.metrics();
        lost += m.tasks_total - m.processed;
        unreached += m.unreached_tasks;
        abandoned += (0..n_users)
            .filter(|&u| served[u])
            .map(|u| env.remaining()[u] as usize)
            .sum::<usize>();
    }
    let e = episodes as f64;
    let per = |v: usize| v as f64 / e;
    println!(
        "{what}: {episodes} episodes, per episode: lost {:.2} tasks = unreached {:.2} + never served {:.2} \
         + abandoned {:.2}; walk-offs {:.2} of {:.2} serves that left tasks ({:.1} %)",
        per(lost),
        per(unreached),
        per(lost - unreached - abandoned),
        per(abandoned),
        per(walk_offs),
        per(unfinished_serves),
        100.0 * walk_offs as f64 / unfinished_serves.max(1) as f64
    );
}
