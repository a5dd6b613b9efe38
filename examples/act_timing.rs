use std::time::Instant;
use uavmec::algo::config::RunConfig;
use uavmec::algo::train::build_learner;
use uavmec::env::{Action, Env};
fn main() {
    let threads: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1);
    let explore = std::env::args().nth(2).map(|s| s == "1").unwrap_or(false);
    let cfg = RunConfig::default();
    let mut l = build_learner(&cfg, threads).unwrap();
    let mut env = Env::new(cfg.env.clone()).unwrap();
    let mut actions = vec![Action::default(); cfg.env.num_uavs];
    let (mut t_act, mut t_upd) = (0.0, 0.0);
    let mut n = 0;
    let mut per = vec![0.0f64; cfg.env.num_slots];
    let t = Instant::now();
    for ep in 0..20u64 {
        env.reset(ep);
        l.begin_episode(ep);
        for k in 0..cfg.env.num_slots {
            let t0 = Instant::now();
            l.act(&env, &mut actions, explore);
            let dt = t0.elapsed().as_secs_f64();
            t_act += dt;
            if ep > 0 {
                per[k] += dt / 19.0 * 1e6;
            }
            n += 1;
            let o = env.step(&actions);
            if explore {
                l.record(&env, o);
            }
        }
        let t0 = Instant::now();
        if explore {
            if std::env::var("SLEEP").is_ok() {
                std::thread::sleep(std::time::Duration::from_millis(130));
            } else if std::env::var("BUSY").is_ok() {
                std::thread::scope(|s| {
                    s.spawn(|| {
                        let t = Instant::now();
                        while t.elapsed().as_millis() < 130 {}
                    });
                    let t = Instant::now();
                    while t.elapsed().as_millis() < 130 {}
                });
            } else {
                l.end_episode().unwrap();
            }
        }
        t_upd += t0.elapsed().as_secs_f64();
    }
    println!("{:?}", l.profile());
    println!(
        "per slot: {:?}",
        per.iter().step_by(8).map(|x| *x as i64).collect::<Vec<_>>()
    );
    println!(
        "threads {threads}: act {:.1} us/slot, update {:.1} ms/ep, total {:.2} s",
        t_act / n as f64 * 1e6,
        t_upd / 20.0 * 1e3,
        t.elapsed().as_secs_f64()
    );
}
