//! Episode loop for a [`Policy`], episode seeds, mean metrics, and the JSON-lines trace.

use super::heuristics::Policy;
use super::physics::derive_seed;
use super::sim::Env;
use super::types::{Action, EnergySplit, EpisodeMetrics, StepOutcome};
use serde::Serialize;
use std::io::{self, Write};

/// Seed of episode `k` of a run with base seed `seed`: a hash of (seed, k), so
/// runs with different seeds play independent episode streams (with `seed + k`,
/// seeds 0 and 1 would share all but one of their episodes).
pub fn episode_seed(seed: u64, k: u64) -> u64 {
    derive_seed(derive_seed(seed, 0x6570_6973_6F64), k)
}

/// Seed of the policy's own RNG for an episode seed.
pub fn policy_seed(episode_seed: u64) -> u64 {
    derive_seed(episode_seed, 0x706F_6C69_6379)
}

/// Plays one episode from `reset(seed)`; writes slot lines and a summary line to `trace` if given.
pub fn run_episode(
    env: &mut Env,
    policy: &mut dyn Policy,
    seed: u64,
    episode: usize,
    mut trace: Option<&mut dyn Write>,
) -> io::Result<EpisodeMetrics> {
    env.reset(seed);
    policy.reset(policy_seed(seed));
    let mut actions = vec![Action::default(); env.num_uavs()];
    let mut rec = TraceRecorder::default();
    loop {
        policy.act(env, &mut actions);
        let out = match trace.as_deref_mut() {
            Some(w) => rec.step(env, &actions, w, episode)?,
            None => env.step(&actions),
        };
        if out.done() {
            break;
        }
    }
    let metrics = env.metrics();
    if let Some(w) = trace {
        write_summary(w, episode, seed, &metrics)?;
    }
    Ok(metrics)
}

/// Steps an env driven from outside (e.g. the Python binding) and writes the same
/// slot lines as [`run_episode`], so a trace does not depend on who chose the actions.
#[derive(Default)]
pub struct TraceRecorder {
    snap: Snapshot,
}

impl TraceRecorder {
    /// Plays one slot with `actions` (`[M]`, as [`Env::step`]) and writes its slot line
    /// (state at the start of the slot, what happened, the positions after it).
    pub fn step(
        &mut self,
        env: &mut Env,
        actions: &[Action],
        w: &mut dyn Write,
        episode: usize,
    ) -> io::Result<StepOutcome> {
        self.snap.take(env);
        let out = env.step(actions);
        write_slot(w, env, &self.snap, episode)?;
        Ok(out)
    }
}

/// Writes the summary line `{"kind":"summary","episode":k,"seed":s,...metrics}` that
/// ends episode `episode` (played from `reset(seed)`) in a trace.
pub fn write_summary(
    w: &mut dyn Write,
    episode: usize,
    seed: u64,
    metrics: &EpisodeMetrics,
) -> io::Result<()> {
    let line = TraceSummary {
        kind: "summary",
        episode,
        seed,
        metrics,
    };
    serde_json::to_writer(&mut *w, &line)?;
    w.write_all(b"\n")
}

/// Start-of-slot state kept for the trace.
#[derive(Default)]
struct Snapshot {
    uav_x: Vec<f64>,
    uav_y: Vec<f64>,
    battery: Vec<f64>,
    active: Vec<bool>,
    user_x: Vec<f64>,
    user_y: Vec<f64>,
    remaining: Vec<u32>,
    t: usize,
}

impl Snapshot {
    fn take(&mut self, env: &Env) {
        let copy = |dst: &mut Vec<f64>, src: &[f64]| {
            dst.clear();
            dst.extend_from_slice(src);
        };
        copy(&mut self.uav_x, env.uav_x());
        copy(&mut self.uav_y, env.uav_y());
        copy(&mut self.battery, env.battery());
        copy(&mut self.user_x, env.user_x());
        copy(&mut self.user_y, env.user_y());
        self.active.clear();
        self.active.extend_from_slice(env.active());
        self.remaining.clear();
        self.remaining.extend_from_slice(env.remaining());
        self.t = env.t();
    }
}

#[derive(Serialize)]
struct TraceUav {
    id: usize,
    x: f64,
    y: f64,
    x_next: f64,
    y_next: f64,
    battery: f64,
    active: bool,
    serve: Option<usize>,
    served: Option<usize>,
    task_bits: Option<f64>,
    task_cycles: Option<f64>,
    rate_bps: Option<f64>,
    e_hover: f64,
    e_fly: f64,
    e_rx: f64,
    e_proc: f64,
    penalized: bool,
    border: bool,
    collision: bool,
    reward: f64,
}

#[derive(Serialize)]
struct TraceUser {
    id: usize,
    x: f64,
    y: f64,
    remaining: u32,
}

#[derive(Serialize)]
struct TraceSlot {
    kind: &'static str,
    episode: usize,
    t: usize,
    uavs: Vec<TraceUav>,
    users: Vec<TraceUser>,
    e_total: f64,
    processed: usize,
    collisions: usize,
    border_violations: usize,
}

#[derive(Serialize)]
struct TraceSummary<'a> {
    kind: &'static str,
    episode: usize,
    seed: u64,
    #[serde(flatten)]
    metrics: &'a EpisodeMetrics,
}

fn write_slot(w: &mut dyn Write, env: &Env, s: &Snapshot, episode: usize) -> io::Result<()> {
    let uavs = env
        .infos()
        .iter()
        .enumerate()
        .map(|(m, i)| TraceUav {
            id: m,
            x: s.uav_x[m],
            y: s.uav_y[m],
            x_next: env.uav_x()[m],
            y_next: env.uav_y()[m],
            battery: s.battery[m],
            active: s.active[m],
            serve: i.serve,
            served: i.served,
            task_bits: i.task_bits,
            task_cycles: i.task_cycles,
            rate_bps: i.rate_bps,
            e_hover: i.e_hover,
            e_fly: i.e_fly,
            e_rx: i.e_rx,
            e_proc: i.e_proc,
            penalized: i.penalized,
            border: i.border,
            collision: i.collision,
            reward: i.reward,
        })
        .collect();
    let users = (0..s.user_x.len())
        .map(|u| TraceUser {
            id: u,
            x: s.user_x[u],
            y: s.user_y[u],
            remaining: s.remaining[u],
        })
        .collect();
    let si = env.slot_info();
    let line = TraceSlot {
        kind: "slot",
        episode,
        t: s.t,
        uavs,
        users,
        e_total: si.e_total,
        processed: si.processed,
        collisions: si.collisions,
        border_violations: si.border_violations,
    };
    serde_json::to_writer(&mut *w, &line)?;
    w.write_all(b"\n")
}

/// The physical constants of the trace header, linear SI units (fields named as in the config;
/// `g0`, `noise_w` converted from dB/dBm; `kappa` in J/cycle).
#[derive(Debug, Clone, Serialize)]
pub struct TraceConstants {
    pub area_m: f64,
    pub altitude_m: f64,
    pub r_cov_m: f64,
    pub r_com_m: f64,
    pub d_min_m: f64,
    pub bandwidth_hz: f64,
    pub g0: f64,
    pub noise_w: f64,
    pub p_user_w: f64,
    pub p_rx_w: f64,
    pub kappa: f64,
    pub v_max_mps: f64,
    pub p_hover_w: f64,
    pub p_fly_w: f64,
    pub dt_s: f64,
    pub num_uavs: usize,
    pub num_users: usize,
    pub num_slots: usize,
    /// L_total of the episode the env was last reset to.
    pub tasks_total: usize,
    pub lambda: f64,
    pub w1: f64,
    pub w2: f64,
    pub reward_scale: super::RewardScale,
    pub reward_credit: super::RewardCredit,
    pub e_ref_j: f64,
}

impl TraceConstants {
    /// Constants of `env` (its config and current episode).
    pub fn of(env: &Env) -> Self {
        let c = env.config();
        TraceConstants {
            area_m: c.area_m,
            altitude_m: c.altitude_m,
            r_cov_m: c.r_cov_m,
            r_com_m: c.r_com_m,
            d_min_m: c.d_min_m,
            bandwidth_hz: c.bandwidth_hz,
            g0: env.g0_linear(),
            noise_w: env.noise_w(),
            p_user_w: c.p_user_w,
            p_rx_w: c.p_rx_w,
            kappa: c.kappa_j_per_cycle,
            v_max_mps: c.v_max_mps,
            p_hover_w: c.p_hover_w,
            p_fly_w: c.p_fly_w,
            dt_s: c.dt_s,
            num_uavs: c.num_uavs,
            num_users: c.num_users,
            num_slots: c.num_slots,
            tasks_total: env.tasks_total(),
            lambda: c.reward.lambda,
            w1: c.reward.w1,
            w2: c.reward.w2,
            reward_scale: c.reward.scale,
            reward_credit: c.reward.credit,
            e_ref_j: env.e_ref_j(),
        }
    }
}

/// Writes the trace header line `{"kind":"header","config":{...},"constants":{...}}`.
pub fn write_header(w: &mut dyn Write, env: &Env) -> io::Result<()> {
    #[derive(Serialize)]
    struct Header<'a> {
        kind: &'static str,
        config: &'a super::EnvConfig,
        constants: TraceConstants,
    }
    let h = Header {
        kind: "header",
        config: env.config(),
        constants: TraceConstants::of(env),
    };
    serde_json::to_writer(&mut *w, &h)?;
    w.write_all(b"\n")
}

/// Means of episode metrics over several episodes (fields as in [`EpisodeMetrics`]).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct MeanMetrics {
    pub episodes: usize,
    pub slots: f64,
    pub return_sum: f64,
    pub return_discounted: f64,
    pub return_per_uav: f64,
    pub processed: f64,
    pub processed_pct: f64,
    /// Standard deviation of processed_pct over episodes.
    pub processed_pct_std: f64,
    pub collisions: f64,
    pub border_violations: f64,
    pub unreached_tasks: f64,
    pub energy_j: f64,
    /// Σ energy / Σ processed over all episodes (None if nothing was processed).
    pub energy_per_task_j: Option<f64>,
    pub energy_split: EnergySplit,
}

/// Means of `ms` (empty → all zeros).
pub fn mean_metrics(ms: &[EpisodeMetrics]) -> MeanMetrics {
    let k = ms.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeMetrics) -> f64| ms.iter().map(f).sum::<f64>() / k;
    let pct = mean(&|m| m.processed_pct);
    let var = ms
        .iter()
        .map(|m| (m.processed_pct - pct).powi(2))
        .sum::<f64>()
        / k;
    let processed: usize = ms.iter().map(|m| m.processed).sum();
    let energy: f64 = ms.iter().map(|m| m.energy_j).sum();
    MeanMetrics {
        episodes: ms.len(),
        slots: mean(&|m| m.slots as f64),
        return_sum: mean(&|m| m.return_sum),
        return_discounted: mean(&|m| m.return_discounted),
        return_per_uav: mean(&|m| m.return_per_uav),
        processed: mean(&|m| m.processed as f64),
        processed_pct: pct,
        processed_pct_std: var.sqrt(),
        collisions: mean(&|m| m.collisions as f64),
        border_violations: mean(&|m| m.border_violations as f64),
        unreached_tasks: mean(&|m| m.unreached_tasks as f64),
        energy_j: mean(&|m| m.energy_j),
        energy_per_task_j: (processed > 0).then(|| energy / processed as f64),
        energy_split: EnergySplit {
            hover: mean(&|m| m.energy_split.hover),
            fly: mean(&|m| m.energy_split.fly),
            receive: mean(&|m| m.energy_split.receive),
            process: mean(&|m| m.energy_split.process),
        },
    }
}
