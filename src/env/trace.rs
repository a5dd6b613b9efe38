//! The JSON-lines trace (schema [`TRACE_SCHEMA`]): what every slot of an episode did,
//! enough to recompute each reward (eq. 10–19 and the shaping terms) without
//! re-simulating. Written by `uavmec simulate --trace` and `uavmec eval --trace` through
//! [`Tracer`], which any episode loop drives with plain numbers (no autodiff):
//! `Tracer::new` (header) → per episode `begin_episode` → per slot `before_step`
//! (actions as chosen) / `after_step` → `end_episode`; then `finish`.
//!
//! Lines (units in docs/ENVIRONMENT.md "Trace"): `header`, then per episode `episode`,
//! one `slot` per slot, `final`, `summary`. Seeds are decimal strings (a u64 does not
//! survive a JavaScript or jq reader). "Nothing" is always `null` (never 0 or −1).

use super::config::{EnvConfig, MoveClip};
use super::physics::uav_displacement;
use super::sim::Env;
use super::types::{Action, EpisodeMetrics};
use serde::Serialize;
use std::io::{self, Write};

/// Version of the trace schema; the header's `schema` field. 1 = the header had no
/// `schema` (sessions before issue 21).
pub const TRACE_SCHEMA: u32 = 2;

/// What played the traced episodes (header `source`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TraceSource {
    /// `"heuristic"` or `"checkpoint"`.
    pub kind: &'static str,
    /// The heuristic's name (`greedy`, ...) or the learner's `--algo` (`gat-eps-ppo`, ...).
    pub policy: String,
    /// The checkpoint directory as given (null for a heuristic).
    pub checkpoint: Option<String>,
    /// Learners: true = mean move and argmax choice, false = sampled (null for a heuristic).
    pub deterministic: Option<bool>,
}

impl TraceSource {
    /// A heuristic policy by name.
    pub fn heuristic(name: &str) -> Self {
        TraceSource {
            kind: "heuristic",
            policy: name.to_string(),
            checkpoint: None,
            deterministic: None,
        }
    }
}

/// Header fields beyond the config: the source and the episodes' seeds.
#[derive(Debug, Clone)]
pub struct TraceMeta {
    /// What acts.
    pub source: TraceSource,
    /// The base seed episode k's seed derives from (`episode_seed(base, k)`); None when
    /// the episodes were given by seed (`--episode-seed`).
    pub base_seed: Option<u64>,
    /// Env seed of every episode, in order.
    pub episode_seeds: Vec<u64>,
}

/// The physical constants of the trace header, linear SI units (fields named as in the config;
/// `g0`, `noise_w` converted from dB/dBm; `kappa` in J/cycle). L_total is per episode
/// (the `episode` line), not here.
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
    pub battery_j: f64,
    pub num_uavs: usize,
    pub num_users: usize,
    pub num_slots: usize,
    /// Map cells per side G (cell index = row·G + col, row = y cell).
    pub grid_size: usize,
    pub lambda: f64,
    pub w1: f64,
    pub w2: f64,
    pub reward_scale: super::RewardScale,
    pub reward_credit: super::RewardCredit,
    pub e_ref_j: f64,
    pub new_cell_bonus: f64,
    pub abandon_penalty: f64,
}

impl TraceConstants {
    /// Constants of `env`'s config.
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
            battery_j: c.battery_j,
            num_uavs: c.num_uavs,
            num_users: c.num_users,
            num_slots: c.num_slots,
            grid_size: c.obs.grid_size,
            lambda: c.reward.lambda,
            w1: c.reward.w1,
            w2: c.reward.w2,
            reward_scale: c.reward.scale,
            reward_credit: c.reward.credit,
            e_ref_j: env.e_ref_j(),
            new_cell_bonus: c.reward.new_cell_bonus,
            abandon_penalty: c.reward.abandon_penalty,
        }
    }
}

/// A seed as its decimal string.
fn seed_str(s: u64) -> String {
    s.to_string()
}

#[derive(Serialize)]
struct Header<'a> {
    kind: &'static str,
    schema: u32,
    source: &'a TraceSource,
    base_seed: Option<String>,
    episodes: usize,
    episode_seeds: Vec<String>,
    config: &'a EnvConfig,
    constants: TraceConstants,
}

/// Start-of-slot state and the actions of the slot, kept until `after_step`.
#[derive(Default)]
struct Snapshot {
    uav_x: Vec<f64>,
    uav_y: Vec<f64>,
    battery: Vec<f64>,
    active: Vec<bool>,
    user_x: Vec<f64>,
    user_y: Vec<f64>,
    remaining: Vec<u32>,
    actions: Vec<Action>,
    /// `[M]` graph neighbours at q(t), nearest first.
    neighbours: Vec<Vec<usize>>,
    /// `[M]` cells its map gained / lost since the previous slot's start.
    map_add: Vec<Vec<usize>>,
    map_del: Vec<Vec<usize>>,
    t: usize,
}

fn copy<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    dst.clear();
    dst.extend_from_slice(src);
}

#[derive(Serialize)]
struct TraceUav<'a> {
    id: usize,
    x: f64,
    y: f64,
    x_next: f64,
    y_next: f64,
    battery: f64,
    battery_next: f64,
    active: bool,
    mv: Option<[f32; 2]>,
    move_m: Option<[f64; 2]>,
    serve_slot: Option<usize>,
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
    neighbours: &'a [usize],
    new_cells: u32,
    abandon_charge: Option<f64>,
    map_add: &'a [usize],
    map_del: &'a [usize],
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
struct FinalUav {
    id: usize,
    x: f64,
    y: f64,
    battery: f64,
    active: bool,
}

fn users(x: &[f64], y: &[f64], remaining: &[u32]) -> Vec<TraceUser> {
    (0..x.len())
        .map(|u| TraceUser {
            id: u,
            x: x[u],
            y: y[u],
            remaining: remaining[u],
        })
        .collect()
}

/// Writes `v` and a newline unless an earlier write failed; keeps the first error.
fn emit<T: Serialize, W: Write + ?Sized>(w: &mut W, err: &mut Option<io::Error>, v: &T) {
    if err.is_some() {
        return;
    }
    let r = serde_json::to_writer(&mut *w, v)
        .map_err(io::Error::from)
        .and_then(|_| w.write_all(b"\n"));
    if let Err(e) = r {
        *err = Some(e);
    }
}

/// Writes a trace of schema [`TRACE_SCHEMA`] into the writer it owns (a file, a
/// `Vec<u8>`, ...). The first write error is kept (later writes are skipped) and returned
/// by [`Tracer::finish`], so episode loops need not handle I/O. Episode loops take
/// `&mut Tracer<dyn Write>`, to which `&mut Tracer<W>` coerces.
pub struct Tracer<W: Write + ?Sized> {
    err: Option<io::Error>,
    episode: usize,
    seed: u64,
    snap: Snapshot,
    /// `[M·G·G]` each UAV's map as of the last slot written.
    map: Vec<bool>,
    w: W,
}

impl<W: Write> Tracer<W> {
    /// Writes the header line of `env`'s config and `meta` into `w`.
    pub fn new(w: W, env: &Env, meta: &TraceMeta) -> Self {
        let mut t = Tracer {
            w,
            err: None,
            episode: 0,
            seed: 0,
            snap: Snapshot::default(),
            map: Vec::new(),
        };
        let h = Header {
            kind: "header",
            schema: TRACE_SCHEMA,
            source: &meta.source,
            base_seed: meta.base_seed.map(seed_str),
            episodes: meta.episode_seeds.len(),
            episode_seeds: meta.episode_seeds.iter().copied().map(seed_str).collect(),
            config: env.config(),
            constants: TraceConstants::of(env),
        };
        t.line(&h);
        t
    }

    /// Flushes; the writer back, or the first error of any write.
    pub fn finish(mut self) -> io::Result<W> {
        match self.err.take() {
            Some(e) => Err(e),
            None => self.w.flush().map(|_| self.w),
        }
    }
}

impl<W: Write + ?Sized> Tracer<W> {
    fn line<T: Serialize>(&mut self, v: &T) {
        emit(&mut self.w, &mut self.err, v);
    }

    /// After `env.reset(seed)`: writes `{kind:"episode", episode, seed, tasks_total}`.
    pub fn begin_episode(&mut self, env: &Env, episode: usize, seed: u64) {
        self.episode = episode;
        self.seed = seed;
        let g = env.config().obs.grid_size;
        self.map.clear();
        self.map.resize(env.num_uavs() * g * g, false);
        #[derive(Serialize)]
        struct Start {
            kind: &'static str,
            episode: usize,
            seed: String,
            tasks_total: usize,
        }
        self.line(&Start {
            kind: "episode",
            episode,
            seed: seed_str(seed),
            tasks_total: env.tasks_total(),
        });
    }

    /// At q(t), with the actions about to be passed to `env.step`.
    pub fn before_step(&mut self, env: &Env, actions: &[Action]) {
        let s = &mut self.snap;
        copy(&mut s.uav_x, env.uav_x());
        copy(&mut s.uav_y, env.uav_y());
        copy(&mut s.battery, env.battery());
        copy(&mut s.active, env.active());
        copy(&mut s.user_x, env.user_x());
        copy(&mut s.user_y, env.user_y());
        copy(&mut s.remaining, env.remaining());
        copy(&mut s.actions, actions);
        s.t = env.t();
        let m_all = env.num_uavs();
        let g = env.config().obs.grid_size;
        let graph = env.graph();
        s.neighbours.resize(m_all, Vec::new());
        s.map_add.resize(m_all, Vec::new());
        s.map_del.resize(m_all, Vec::new());
        for m in 0..m_all {
            let nb = &mut s.neighbours[m];
            nb.clear();
            for k in 0..graph.mask.ncols() {
                if graph.mask[[m, k]] {
                    nb.push(graph.neighbours[[m, k]]);
                }
            }
            let (add, del) = (&mut s.map_add[m], &mut s.map_del[m]);
            add.clear();
            del.clear();
            for iy in 0..g {
                for ix in 0..g {
                    let c = iy * g + ix;
                    let (now, was) = (env.visited(m, ix, iy), &mut self.map[m * g * g + c]);
                    if now && !*was {
                        add.push(c);
                    } else if !now && *was {
                        del.push(c);
                    }
                    *was = now;
                }
            }
        }
    }

    /// After `env.step`: writes the slot line.
    pub fn after_step(&mut self, env: &Env) {
        let s = &self.snap;
        let c = env.config();
        let box_clip = c.move_clip == MoveClip::Box;
        let uavs: Vec<TraceUav> = env
            .infos()
            .iter()
            .enumerate()
            .map(|(m, i)| {
                let a = s.active[m].then_some(s.actions[m]);
                TraceUav {
                    id: m,
                    x: s.uav_x[m],
                    y: s.uav_y[m],
                    x_next: env.uav_x()[m],
                    y_next: env.uav_y()[m],
                    battery: s.battery[m],
                    battery_next: env.battery()[m],
                    active: s.active[m],
                    mv: a.map(|a| a.mv),
                    move_m: a.map(|a| uav_displacement(a.mv, c.v_max_mps, c.dt_s, box_clip)),
                    serve_slot: a.map(|a| a.serve),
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
                    neighbours: &s.neighbours[m],
                    new_cells: i.new_cells,
                    abandon_charge: i.abandon_charge,
                    map_add: &s.map_add[m],
                    map_del: &s.map_del[m],
                    reward: i.reward,
                }
            })
            .collect();
        let si = env.slot_info();
        #[derive(Serialize)]
        struct Slot<'a> {
            kind: &'static str,
            episode: usize,
            t: usize,
            uavs: Vec<TraceUav<'a>>,
            users: Vec<TraceUser>,
            e_total: f64,
            processed: usize,
            collisions: usize,
            border_violations: usize,
        }
        let line = Slot {
            kind: "slot",
            episode: self.episode,
            t: s.t,
            uavs,
            users: users(&s.user_x, &s.user_y, &s.remaining),
            e_total: si.e_total,
            processed: si.processed,
            collisions: si.collisions,
            border_violations: si.border_violations,
        };
        emit(&mut self.w, &mut self.err, &line);
    }

    /// At the episode's end: writes the `final` state and the `summary` (`metrics`).
    pub fn end_episode(&mut self, env: &Env, metrics: &EpisodeMetrics) {
        let uavs: Vec<FinalUav> = (0..env.num_uavs())
            .map(|m| FinalUav {
                id: m,
                x: env.uav_x()[m],
                y: env.uav_y()[m],
                battery: env.battery()[m],
                active: env.active()[m],
            })
            .collect();
        #[derive(Serialize)]
        struct Final {
            kind: &'static str,
            episode: usize,
            t: usize,
            uavs: Vec<FinalUav>,
            users: Vec<TraceUser>,
        }
        self.line(&Final {
            kind: "final",
            episode: self.episode,
            t: env.t(),
            uavs,
            users: users(env.user_x(), env.user_y(), env.remaining()),
        });
        #[derive(Serialize)]
        struct Summary<'a> {
            kind: &'static str,
            episode: usize,
            seed: String,
            #[serde(flatten)]
            metrics: &'a EpisodeMetrics,
        }
        let sum = Summary {
            kind: "summary",
            episode: self.episode,
            seed: seed_str(self.seed),
            metrics,
        };
        self.line(&sum);
    }
}
