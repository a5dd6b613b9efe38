//! Heuristic reference policies of SPEC §4 (no learning): random, hover,
//! greedy (local: only the UAV's own observation and map) and oracle greedy
//! (global knowledge; an upper reference, not decentralised).

use super::physics;
use super::sim::Env;
use super::types::{Action, NO_USER};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// A policy that writes one action per UAV from the current env state.
pub trait Policy {
    /// Restarts the policy's own randomness for a new episode.
    fn reset(&mut self, seed: u64);
    /// Writes `actions[m]` for every UAV m (`actions` is `[M]`).
    fn act(&mut self, env: &Env, actions: &mut [Action]);
}

/// The heuristic policies by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heuristic {
    /// Uniform move in [−1,1]², uniform serve choice among the allowed slots.
    Random,
    /// Stay put, serve the best-rate covered user.
    Hover,
    /// Local greedy (SPEC §4).
    Greedy,
    /// Local greedy flying to its Voronoi share of the unvisited cells (beyond SPEC).
    VoronoiGreedy,
    /// Oracle greedy (SPEC §4), global knowledge.
    Oracle,
}

impl Heuristic {
    /// Parses `random|hover|greedy|voronoi-greedy|oracle`.
    pub fn parse(s: &str) -> Option<Heuristic> {
        match s {
            "random" => Some(Heuristic::Random),
            "hover" => Some(Heuristic::Hover),
            "greedy" => Some(Heuristic::Greedy),
            "voronoi-greedy" => Some(Heuristic::VoronoiGreedy),
            "oracle" => Some(Heuristic::Oracle),
            _ => None,
        }
    }
    /// The name `parse` accepts.
    pub fn name(&self) -> &'static str {
        match self {
            Heuristic::Random => "random",
            Heuristic::Hover => "hover",
            Heuristic::Greedy => "greedy",
            Heuristic::VoronoiGreedy => "voronoi-greedy",
            Heuristic::Oracle => "oracle",
        }
    }
    /// A fresh policy of this kind.
    pub fn build(&self) -> Box<dyn Policy + Send> {
        match self {
            Heuristic::Random => Box::new(RandomPolicy::new(0)),
            Heuristic::Hover => Box::new(HoverPolicy),
            Heuristic::Greedy => Box::new(GreedyPolicy::new(false)),
            Heuristic::VoronoiGreedy => Box::new(GreedyPolicy::new(true)),
            Heuristic::Oracle => Box::new(OraclePolicy::default()),
        }
    }
}

/// Number of filled user slots in UAV m's observation (from its action mask).
fn present_slots(env: &Env, m: usize) -> usize {
    let mask = env.observations().action_mask.row(m);
    mask.iter().skip(1).take_while(|&&b| b).count()
}

/// The move action that heads for offset (dx, dy) m, arriving if within one slot's reach.
fn move_toward(dx: f64, dy: f64, step_m: f64) -> [f32; 2] {
    if step_m <= 0.0 {
        return [0.0, 0.0];
    }
    let n = (dx * dx + dy * dy).sqrt();
    let s = if n > step_m { 1.0 / n } else { 1.0 / step_m };
    [(dx * s) as f32, (dy * s) as f32]
}

/// Random: move uniform in [−1,1]², serve uniform over {nobody} ∪ present users.
pub struct RandomPolicy {
    rng: SmallRng,
}

impl RandomPolicy {
    /// A random policy with its own RNG.
    pub fn new(seed: u64) -> Self {
        RandomPolicy {
            rng: SmallRng::seed_from_u64(seed),
        }
    }
}

impl Policy for RandomPolicy {
    fn reset(&mut self, seed: u64) {
        self.rng = SmallRng::seed_from_u64(seed);
    }
    fn act(&mut self, env: &Env, actions: &mut [Action]) {
        for (m, a) in actions.iter_mut().enumerate() {
            let mv = [
                self.rng.random_range(-1.0f32..=1.0),
                self.rng.random_range(-1.0f32..=1.0),
            ];
            let serve = self.rng.random_range(0..=present_slots(env, m));
            *a = Action { mv, serve };
        }
    }
}

/// Hover in place; serve the best-rate covered user (slot 1 = nearest = best rate).
pub struct HoverPolicy;

impl Policy for HoverPolicy {
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, env: &Env, actions: &mut [Action]) {
        for (m, a) in actions.iter_mut().enumerate() {
            let serve = usize::from(present_slots(env, m) > 0);
            *a = Action {
                mv: [0.0, 0.0],
                serve,
            };
        }
    }
}

/// Local greedy (SPEC §4), from the UAV's own observation only: serve the
/// best-rate covered user (the nearest: rate falls with distance); fly toward
/// the nearest covered user that still has tasks after this slot's service,
/// else toward the nearest unvisited cell of its map, else hover. `voronoi`
/// (the `voronoi-greedy` heuristic, beyond SPEC): toward the nearest unvisited
/// cell of its map window that no neighbour in its feats is nearer to, if any
/// (needs `obs.neighbour_offset`; the cell `obs.unvisited_target = "voronoi"`
/// points at, when that lies in the window).
pub struct GreedyPolicy {
    /// Aim at the UAV's Voronoi share of the unvisited cells.
    voronoi: bool,
    /// Scratch: one UAV's neighbour offsets (m), reused across UAVs and slots.
    nbs: Vec<(f64, f64)>,
}

impl GreedyPolicy {
    /// SPEC's greedy (`voronoi = false`) or `voronoi-greedy`.
    pub fn new(voronoi: bool) -> Self {
        GreedyPolicy {
            voronoi,
            nbs: Vec::new(),
        }
    }
}

impl Policy for GreedyPolicy {
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, env: &Env, actions: &mut [Action]) {
        let cfg = env.config();
        let (l, rcov, g) = (cfg.area_m, cfg.r_cov_m, cfg.obs.grid_size);
        let un_max = cfg.tasks.per_user_max as f64;
        let cell = l / g as f64;
        let step = cfg.v_max_mps * cfg.dt_s;
        let layout = cfg.obs.layout();
        let obs = env.observations();
        for (m, a) in actions.iter_mut().enumerate() {
            let f = obs.feats.row(m);
            let present = present_slots(env, m);
            let serve = usize::from(present > 0);
            // Nearest user slot still holding a task once slot 1 is served.
            let mut target = None;
            for s in 0..present {
                let o = layout.user(s);
                let rem = (f[o + 2] as f64 * un_max).round();
                let left = if s == 0 { rem - 1.0 } else { rem };
                if left >= 1.0 {
                    target = Some((f[o] as f64 * rcov, f[o + 1] as f64 * rcov));
                    break;
                }
            }
            if target.is_none() {
                // Neighbour blocks: dx/R_com, dy/R_com, d, battery, present (feats layout).
                self.nbs.clear();
                if self.voronoi && cfg.obs.neighbour_offset {
                    for s in 0..cfg.obs.num_neighbours {
                        let o = layout.neighbour(s);
                        if f[o + 4] == 0.0 {
                            break;
                        }
                        let r = cfg.r_com_m;
                        self.nbs.push((f[o] as f64 * r, f[o + 1] as f64 * r));
                    }
                }
                let (x, y) = (f[0] as f64 * l, f[1] as f64 * l);
                // SPEC's greedy aims at the plain nearest; voronoi-greedy scores cells
                // as the navigation features do (`obs.unvisited_gain`).
                let gain = if self.voronoi {
                    (cfg.obs.unvisited_gain, cfg.obs.unvisited_gain_radius)
                } else {
                    (0.0, 0)
                };
                target = nearest_unvisited(env, m, x, y, cell, &self.nbs, gain);
            }
            let mv = target.map_or([0.0, 0.0], |(dx, dy)| move_toward(dx, dy, step));
            *a = Action { mv, serve };
        }
    }
}

/// Offset (m) to the centre of the nearest cell that UAV m's observed map
/// (channel 0, in its frame) shows unvisited; with neighbour offsets `nbs`, the
/// nearest such cell none of them is nearer to, if there is one. None if every
/// cell is visited. With `gain = (μ, r)`, μ > 0, "nearest" is the least
/// `d − μ·cell·n`, n = unvisited window cells within r cells (`obs.unvisited_gain`).
fn nearest_unvisited(
    env: &Env,
    m: usize,
    x: f64,
    y: f64,
    cell: f64,
    nbs: &[(f64, f64)],
    gain: (f64, usize),
) -> Option<(f64, f64)> {
    let cfg = env.config();
    let g = cfg.obs.grid_size;
    let map = env.observations().maps.slice(ndarray::s![m, 0, .., ..]);
    let (ox, oy) = match cfg.obs.map_frame {
        super::MapFrame::Absolute => (0isize, 0isize),
        super::MapFrame::Ego => {
            let c = |v: f64| ((v / cell) as isize).clamp(0, g as isize - 1);
            (c(x) - (g / 2) as isize, c(y) - (g / 2) as isize)
        }
    };
    let mut any: Option<(f64, f64, f64)> = None;
    let mut own = any;
    for wy in 0..g {
        for wx in 0..g {
            if map[[wy, wx]] != 0.0 {
                continue;
            }
            let cx = ((ox + wx as isize) as f64 + 0.5) * cell - x;
            let cy = ((oy + wy as isize) as f64 + 0.5) * cell - y;
            let d2 = cx * cx + cy * cy;
            let key = if gain.0 == 0.0 {
                d2
            } else {
                let r = gain.1;
                let near = |a: usize| a.saturating_sub(r)..(a + r + 1).min(g);
                let n = near(wy)
                    .flat_map(|qy| near(wx).map(move |qx| (qy, qx)))
                    .filter(|&q| map[q] == 0.0)
                    .count();
                physics::unvisited_key(d2.sqrt(), gain.0 * cell, n as u32)
            };
            if any.is_none_or(|b| key < b.0) {
                any = Some((key, cx, cy));
            }
            if own.is_none_or(|b| key < b.0) && !physics::nearer_to_a_neighbour(cx, cy, nbs) {
                own = Some((key, cx, cy));
            }
        }
    }
    own.or(any).map(|(_, dx, dy)| (dx, dy))
}

/// Oracle greedy (SPEC §4), reading the full env state: serve by a global
/// best-rate matching (no two UAVs pick one user); fly toward the nearest user
/// with tasks left after this slot for which no other active UAV is nearer,
/// else toward the nearest user with tasks left, else hover.
#[derive(Default)]
pub struct OraclePolicy {
    pairs: Vec<(f64, usize, usize, usize)>,
    taken: Vec<bool>,
    left: Vec<u32>,
    nearest_uav: Vec<usize>,
}

impl Policy for OraclePolicy {
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, env: &Env, actions: &mut [Action]) {
        let cfg = env.config();
        let (mm, nn) = (env.num_uavs(), env.num_users());
        let (ux, uy, ax, ay) = (env.user_x(), env.user_y(), env.uav_x(), env.uav_y());
        let active = env.active();
        let slots = env.slot_users();
        // Global matching on distance (= rate order).
        self.pairs.clear();
        for m in 0..mm {
            for (s, &u) in slots.row(m).iter().enumerate() {
                if u == NO_USER {
                    break;
                }
                let d2 = (ux[u] - ax[m]).powi(2) + (uy[u] - ay[m]).powi(2);
                self.pairs.push((d2, m, s + 1, u));
            }
        }
        self.pairs
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.taken.clear();
        self.taken.resize(nn, false);
        self.left.clear();
        self.left.extend_from_slice(env.remaining());
        for a in actions.iter_mut() {
            *a = Action::default();
        }
        for &(_, m, s, u) in &self.pairs {
            if actions[m].serve == 0 && !self.taken[u] {
                actions[m].serve = s;
                self.taken[u] = true;
                self.left[u] -= 1;
            }
        }
        // Nearest active UAV of each user.
        self.nearest_uav.clear();
        for u in 0..nn {
            let mut best = (f64::INFINITY, usize::MAX);
            for m in 0..mm {
                if active[m] {
                    let d2 = (ux[u] - ax[m]).powi(2) + (uy[u] - ay[m]).powi(2);
                    if d2 < best.0 {
                        best = (d2, m);
                    }
                }
            }
            self.nearest_uav.push(best.1);
        }
        let step = cfg.v_max_mps * cfg.dt_s;
        for m in 0..mm {
            if !active[m] {
                continue;
            }
            let mut own = (f64::INFINITY, 0.0, 0.0);
            let mut any = (f64::INFINITY, 0.0, 0.0);
            for u in 0..nn {
                if self.left[u] == 0 {
                    continue;
                }
                let (dx, dy) = (ux[u] - ax[m], uy[u] - ay[m]);
                let d2 = dx * dx + dy * dy;
                if d2 < any.0 {
                    any = (d2, dx, dy);
                }
                if self.nearest_uav[u] == m && d2 < own.0 {
                    own = (d2, dx, dy);
                }
            }
            let t = if own.0.is_finite() { own } else { any };
            if t.0.is_finite() {
                actions[m].mv = move_toward(t.1, t.2, step);
            }
        }
    }
}
