//! Shared helpers of the integration tests (tensor checks, tiny networks).
#![allow(dead_code)]

use ndarray::{ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use uavmec::tensor::{Tape, Var};

pub fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

/// Uniform values in `[lo, hi)`.
pub fn uniform(r: &mut SmallRng, shape: &[usize], lo: f64, hi: f64) -> ArrayD<f64> {
    ArrayD::from_shape_fn(IxDyn(shape), |_| r.random_range(lo..hi))
}

/// Uniform in `[-1, 1)` but at least `margin` away from every kink.
pub fn away_from(r: &mut SmallRng, shape: &[usize], kinks: &[f64], margin: f64) -> ArrayD<f64> {
    ArrayD::from_shape_fn(IxDyn(shape), |_| loop {
        let v: f64 = r.random_range(-1.0..1.0);
        if kinks.iter().all(|k| (v - k).abs() > margin) {
            return v;
        }
    })
}

/// A fixed, non-uniform weight tensor for `shape` (the same on every call).
pub fn weights(shape: &[usize]) -> ArrayD<f64> {
    let mut j = 0usize;
    ArrayD::from_shape_fn(IxDyn(shape), |_| {
        j += 1;
        (j as f64 * 0.37 + 0.11).sin() * 1.3 + 0.2
    })
}

/// `Σ R ⊙ y` with fixed weights `R`: a scalar loss whose gradient is not uniform.
pub fn wsum(t: &mut Tape<f64>, y: Var) -> Var {
    let r = t.constant(weights(t.shape(y)));
    let p = t.mul(y, r);
    t.sum_all(p)
}

/// A tiny actor-critic (6×6 map, 2 GAT heads of width 3, 2 neighbours, 3 choices)
/// for gradient checks and loss identities.
pub fn tiny_ac() -> uavmec::nn::actor_critic::ActorCriticConfig {
    uavmec::nn::actor_critic::ActorCriticConfig {
        grid: 6,
        conv1: 2,
        conv2: 2,
        cnn_out: 3,
        n_feat: 4,
        mlp: 3,
        gat_heads: 2,
        gat_width: 3,
        k_nb: 2,
        hidden: 4,
        n_cat: 3,
        ..Default::default()
    }
}

/// The small world of the learner-switch tests: 4 UAVs, 10 users, 8 slots, 100 m.
pub fn small_world() -> uavmec::env::EnvConfig {
    uavmec::env::EnvConfig {
        num_uavs: 4,
        num_users: 10,
        num_slots: 8,
        area_m: 100.0,
        ..uavmec::env::EnvConfig::default()
    }
}

/// A width-6 network for [`small_world`] learners.
pub fn small_net() -> uavmec::algo::config::NetConfig {
    uavmec::algo::config::NetConfig {
        conv1: 2,
        conv2: 2,
        cnn_out: 6,
        mlp: 6,
        gat_heads: 2,
        gat_width: 6,
        hidden: 6,
    }
}

/// `reproduce` / `merge` at tiny sizes: 1 training episode, 2 seeds, 1 test episode per point and seed.
pub const TINY: [&str; 9] = [
    "--quick",
    "--episodes",
    "1",
    "--seeds",
    "2",
    "--headline-seeds",
    "2",
    "--eval-episodes",
    "1",
];

/// Runs `uavmec reproduce --fig <figs> --out <out> --jobs 2` at [`TINY`] sizes; panics if it fails.
pub fn reproduce_tiny(figs: &str, out: &std::path::Path) {
    let mut args = vec!["reproduce", "--fig", figs, "--out", s(out), "--jobs", "2"];
    args.extend(TINY);
    let (c, so, se) = uavmec(&args);
    assert_eq!(c, 0, "{so}\n{se}");
}

/// Runs the `uavmec` binary: (exit code, stdout, stderr).
pub fn uavmec(args: &[&str]) -> (i32, String, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_uavmec"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A fresh, empty scratch directory `uavmec-<prefix>-<name>-<pid>` under the temp dir.
pub fn scratch(prefix: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("uavmec-{prefix}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A path as `&str` (for `uavmec` arguments).
pub fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

/// Plays episodes `first..first + n` of `learner`, exploring: episode k resets the env
/// with seed `seeds.0 + k` and the learner with `seeds.1 + k`; returns each update's stats.
pub fn play_episodes(
    learner: &mut dyn uavmec::algo::learner::Learner,
    env: &mut uavmec::env::Env,
    seeds: (u64, u64),
    first: u64,
    n: u64,
) -> Vec<uavmec::algo::learner::UpdateStats> {
    let mut actions = vec![uavmec::env::Action::default(); env.num_uavs()];
    let mut out = Vec::new();
    for k in first..first + n {
        env.reset(seeds.0 + k);
        learner.begin_episode(seeds.1 + k);
        loop {
            learner.act(env, &mut actions, true);
            let o = env.step(&actions);
            learner.record(env, o);
            if o.done() {
                break;
            }
        }
        out.push(learner.end_episode().unwrap());
    }
    out
}

/// [`tiny_ac`]'s network from init seed `net_seed`, every parameter moved by
/// U(−0.1, 0.1) from `SmallRng(r_seed)`; the rng is handed back for more draws.
pub fn perturbed_tiny_ac(
    net_seed: u64,
    r_seed: u64,
) -> (
    uavmec::nn::ActorCritic,
    uavmec::nn::ParamStore<f64>,
    SmallRng,
) {
    let (net, mut store) = uavmec::nn::ActorCritic::new::<f64>(tiny_ac(), net_seed);
    let mut r = SmallRng::seed_from_u64(r_seed);
    for a in store.arrays_mut() {
        a.mapv_inplace(|x| x + 0.2 * (r.random::<f64>() - 0.5));
    }
    (net, store, r)
}

/// `k` values U(−0.3, 0.7) from `r`.
pub fn offset_uniform(r: &mut SmallRng, k: usize) -> Vec<f64> {
    (0..k).map(|_| r.random::<f64>() - 0.3).collect()
}

/// One sample's observation `[map, feats, msg1, msg2]` for `cfg`, drawn in that
/// order by [`offset_uniform`].
pub fn random_observation(
    r: &mut SmallRng,
    cfg: &uavmec::nn::actor_critic::ActorCriticConfig,
) -> [Vec<f64>; 4] {
    [
        offset_uniform(r, cfg.map_len()),
        offset_uniform(r, cfg.n_feat),
        offset_uniform(r, cfg.k_nb * cfg.d_g()),
        offset_uniform(r, cfg.k_nb * cfg.gat_width),
    ]
}

/// The default run config on a world of `uavs` UAVs, `users` users, `slots` slots
/// and side `area_m`.
pub fn small_run(
    uavs: usize,
    users: usize,
    slots: usize,
    area_m: f64,
) -> uavmec::algo::config::RunConfig {
    let mut cfg = uavmec::algo::config::RunConfig::default();
    cfg.env.num_uavs = uavs;
    cfg.env.num_users = users;
    cfg.env.num_slots = slots;
    cfg.env.area_m = area_m;
    cfg
}

/// A [`tiny_ac`] sample on observation `obs` (as [`random_observation`]) with move
/// `a_move` and choice `a_cat` (choices 0, 1 allowed; neighbour 0 present), then
/// `logp_old`, `adv`, `ret` drawn from `r` in that order.
pub fn tiny_sample<'a>(
    obs: &'a [Vec<f64>; 4],
    a_move: &'a [f64],
    a_cat: usize,
    r: &mut SmallRng,
) -> uavmec::algo::ppo::SampleRef<'a, f64> {
    let (logp_old, adv, ret) = (
        -3.0 + r.random::<f64>(),
        r.random::<f64>() - 0.5,
        r.random::<f64>(),
    );
    uavmec::algo::ppo::SampleRef {
        map: &obs[0],
        feats: &obs[1],
        cat_mask: &[true, true, false],
        msg1: &obs[2],
        msg2: &obs[3],
        nb_mask: &[true, false],
        a_move,
        a_cat,
        logp_old,
        adv,
        ret,
    }
}

/// The small world of the CTDE learner tests: 3 UAVs, 8 users, 10 slots.
pub fn tiny_env() -> uavmec::env::EnvConfig {
    uavmec::env::EnvConfig {
        num_uavs: 3,
        num_users: 8,
        num_slots: 10,
        ..uavmec::env::EnvConfig::default()
    }
}

/// Checkpoint and resume equal an uninterrupted run on [`tiny_env`]: `make(seeds[0])`
/// plays episodes 0..3 (`play(l, env, first, n)`), `make(seeds[1])` plays 0..2 and is
/// saved to a scratch dir named after `algo` and loaded into `make(seeds[2])` (same
/// `params`), whose episode 2 then equals the first's, the stats and the parameters.
/// Returns the checkpoint dir (for the caller to remove).
pub fn check_resume<L: uavmec::algo::learner::Learner, S, P>(
    algo: &str,
    make: impl Fn(u64) -> L,
    seeds: [u64; 3],
    play: impl Fn(&mut L, &mut uavmec::env::Env, u64, u64) -> Vec<S>,
    params: impl Fn(&L) -> P,
) -> std::path::PathBuf
where
    S: PartialEq + std::fmt::Debug,
    P: PartialEq + std::fmt::Debug,
{
    let env = &mut uavmec::env::Env::new(tiny_env()).unwrap();
    let dir = std::env::temp_dir().join(format!("uavmec_{algo}_ck_{}", std::process::id()));
    let [mut full, mut first, mut resumed] = seeds.map(make);
    let s_full = play(&mut full, env, 0, 3);
    play(&mut first, env, 0, 2);
    first.save(&dir).unwrap();
    resumed.load(&dir).unwrap();
    assert_eq!(params(&first), params(&resumed));
    let s_res = play(&mut resumed, env, 2, 1);
    assert_eq!(s_res[0], s_full[2]);
    assert_eq!(params(&full), params(&resumed));
    dir
}
