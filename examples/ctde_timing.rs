//! Wall time per episode of the CTDE baselines at Table II defaults, driving
//! the env directly. `cargo run --release --example ctde_timing -- <mappo|maddpg> <episodes> [learning_starts]`
//! (peak RSS: wrap in `/usr/bin/time -v`).

use std::time::Instant;
use uavmec::algo::learner::Learner;
use uavmec::algo::maddpg::{Maddpg, MaddpgConfig};
use uavmec::algo::mappo::{Mappo, MappoConfig};
use uavmec::env::{runner::episode_seed, Action, Env, EnvConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let algo = args.get(1).map(String::as_str).unwrap_or("maddpg");
    let episodes: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let env_cfg = EnvConfig::default();
    let mut env = Env::new(env_cfg.clone()).expect("env");
    let mut learner: Box<dyn Learner> = match algo {
        "mappo" => Box::new(Mappo::new(&env_cfg, &MappoConfig::default(), 0).expect("mappo")),
        _ => {
            let mut cfg = MaddpgConfig::default();
            if let Some(ls) = args.get(3).and_then(|s| s.parse().ok()) {
                cfg.learning_starts = ls;
            }
            Box::new(Maddpg::new(&env_cfg, &cfg, 0).expect("maddpg"))
        }
    };
    let mut actions = vec![Action::default(); env.num_uavs()];
    let t0 = Instant::now();
    let mut upd = 0.0;
    for k in 0..episodes {
        let s = episode_seed(0, k);
        env.reset(s);
        learner.begin_episode(s);
        loop {
            learner.act(&env, &mut actions, true);
            let o = env.step(&actions);
            learner.record(&env, o);
            if o.done() {
                break;
            }
        }
        let st = learner.end_episode().expect("update");
        upd += st.update_s;
        if k + 1 == episodes || (k + 1) % 100 == 0 {
            let m = env.metrics();
            println!(
                "{algo} ep {} processed {:.1}% policy_loss {:.4} value_loss {:.4}",
                k + 1,
                m.processed_pct,
                st.policy_loss,
                st.value_loss
            );
        }
    }
    let total = t0.elapsed().as_secs_f64();
    println!(
        "{algo}: {episodes} episodes, {:.3} s/episode ({:.3} s/episode in updates)",
        total / episodes as f64,
        upd / episodes as f64
    );
}
