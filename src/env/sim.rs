//! The UAV-MEC world (paper §II, SPEC §1): a multi-agent parallel environment
//! with PettingZoo-shaped `reset(seed)` / `step(actions)`. All physics in f64;
//! observations written as f32 into buffers owned by the env (no per-slot allocation).
//! The slot's phases (`Env::step`) are `sim/step.rs`; the observation writer (maps,
//! feature rows, masks) is `sim/observe.rs`.

// The state is struct-of-arrays indexed by UAV/user id; index loops read best.
#![allow(clippy::needless_range_loop)]

use super::config::{EnvConfig, MobilityModel};
use super::grid::SpatialGrid;
use super::physics as ph;
use super::types::*;
use ndarray::{Array1, Array2, Array4};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

mod observe;
mod step;
#[cfg(test)]
use observe::unvisited_near;

/// RNG stream ids, so that e.g. enabling link drops leaves user motion unchanged.
mod stream {
    pub const UAV_PLACEMENT: u64 = 1;
    pub const USER_PLACEMENT: u64 = 2;
    pub const TASKS: u64 = 3;
    pub const MOBILITY: u64 = 4;
    pub const FAULTS: u64 = 5;
    pub const LINKS: u64 = 6;
}

const NONE: u32 = u32::MAX;

/// The environment. Read outputs by reference after `reset`/`step`:
/// [`Env::observations`], [`Env::graph`], [`Env::rewards`], [`Env::infos`].
pub struct Env {
    cfg: EnvConfig,
    // Derived constants.
    m: usize,
    n: usize,
    k: usize,
    umax: usize,
    g: usize,
    /// u64 words per map row (G.div_ceil(64)); a UAV's map is G·row_words words.
    row_words: usize,
    words: usize,
    cell_m: f64,
    g0: f64,
    noise_w: f64,
    e_ref: f64,
    // Episode state.
    t: usize,
    done: bool,
    uav_x: Vec<f64>,
    uav_y: Vec<f64>,
    battery: Vec<f64>,
    active: Vec<bool>,
    user_x: Vec<f64>,
    user_y: Vec<f64>,
    user_vx: Vec<f64>,
    user_vy: Vec<f64>,
    remaining: Vec<u32>,
    tasks_of: Vec<u32>,
    task_offset: Vec<usize>,
    task_bits: Vec<f64>,
    task_cpb: Vec<f64>,
    tasks_total: usize,
    tasks_left: usize,
    /// `[N]` whether the user has lain within R_cov of an active UAV at some
    /// slot of the episode while it still had tasks (for `unreached_tasks`).
    reached: Vec<bool>,
    /// `[M]` the user each UAV served last while it still had tasks, or
    /// `NO_USER` (for `reward.abandon_penalty`).
    ward: Vec<usize>,
    visited: Vec<u64>,
    visited_prev: Vec<u64>,
    /// `[M, G, G]` map update (1-based) at which each UAV's mark of a cell was made,
    /// 0 = never; kept only with `obs.map_memory_slots` (else empty).
    seen_at: Vec<u32>,
    seen_prev: Vec<u32>,
    /// Map updates since reset (the stamp of the next one).
    map_update: u32,
    /// `[M]` cells each UAV's own coverage newly marked at the last map update.
    new_cells: Vec<u32>,
    mobility_rng: SmallRng,
    fault_rng: SmallRng,
    link_seed: u64,
    // Spatial indices.
    user_grid: SpatialGrid,
    uav_grid: SpatialGrid,
    // Outputs.
    obs: Observations,
    graph: CommGraph,
    slot_users: Array2<usize>,
    slot_count: Vec<usize>,
    rewards: Vec<f64>,
    infos: Vec<UavInfo>,
    slot_info: SlotInfo,
    terminations: Vec<bool>,
    truncations: Vec<bool>,
    // Scratch.
    claim: Vec<u32>,
    claim_rate: Vec<f64>,
    touched: Vec<u32>,
    psi: Vec<f64>,
    best: Vec<(f64, usize)>,
    /// Scratch: offsets (m) of the UAV's graph neighbours, for the Voronoi target.
    nb_offsets: Vec<(f64, f64)>,
    // Episode accumulators.
    acc_return: f64,
    acc_disc: f64,
    /// Σ_t γ^t Σ_m of eq. 19's reward alone (no shaping terms).
    acc_disc_eq19: f64,
    acc_processed: usize,
    acc_collisions: usize,
    acc_border: usize,
    acc_energy: Vec<EnergySplit>,
}

impl Env {
    /// Builds an environment (validates the config). Call [`Env::reset`] before stepping.
    pub fn new(cfg: EnvConfig) -> Result<Env, super::ConfigError> {
        cfg.validate()?;
        let (m, n) = (cfg.num_uavs, cfg.num_users);
        let (k, umax, g) = (cfg.obs.num_neighbours, cfg.obs.max_users, cfg.obs.grid_size);
        let row_words = g.div_ceil(64);
        let words = g * row_words;
        let f = cfg.feature_dim();
        let uav_cell = cfg.r_com_m.max(cfg.d_min_m).max(cfg.area_m / 256.0);
        let cap_tasks = n * cfg.tasks.per_user_max as usize;
        let stamps = if cfg.obs.map_memory_slots.is_some() {
            m * g * g
        } else {
            0
        };
        let mut env = Env {
            m,
            n,
            k,
            umax,
            g,
            row_words,
            words,
            cell_m: cfg.area_m / g as f64,
            g0: ph::db_to_linear(cfg.g0_db),
            noise_w: ph::dbm_to_watts(cfg.noise_dbm),
            e_ref: cfg.e_ref_j(),
            t: 0,
            done: true,
            uav_x: vec![0.0; m],
            uav_y: vec![0.0; m],
            battery: vec![0.0; m],
            active: vec![false; m],
            user_x: vec![0.0; n],
            user_y: vec![0.0; n],
            user_vx: vec![0.0; n],
            user_vy: vec![0.0; n],
            remaining: vec![0; n],
            tasks_of: vec![0; n],
            task_offset: vec![0; n + 1],
            task_bits: Vec::with_capacity(cap_tasks),
            task_cpb: Vec::with_capacity(cap_tasks),
            tasks_total: 0,
            tasks_left: 0,
            visited: vec![0; m * words],
            visited_prev: vec![0; m * words],
            seen_at: vec![0; stamps],
            seen_prev: vec![0; stamps],
            map_update: 0,
            new_cells: vec![0; m],
            mobility_rng: SmallRng::seed_from_u64(0),
            fault_rng: SmallRng::seed_from_u64(0),
            link_seed: 0,
            user_grid: SpatialGrid::new(cfg.area_m, cfg.r_cov_m.max(cfg.area_m / 256.0), n),
            uav_grid: SpatialGrid::new(cfg.area_m, uav_cell, m),
            obs: Observations {
                feats: Array2::zeros((m, f)),
                maps: Array4::zeros((m, 2, g, g)),
                action_mask: Array2::from_elem((m, umax + 1), false),
                global_state: Array1::zeros(cfg.global_state_dim()),
            },
            graph: CommGraph {
                neighbours: Array2::zeros((m, k)),
                mask: Array2::from_elem((m, k), false),
            },
            slot_users: Array2::from_elem((m, umax), NO_USER),
            slot_count: vec![0; m],
            rewards: vec![0.0; m],
            infos: vec![UavInfo::default(); m],
            slot_info: SlotInfo::default(),
            terminations: vec![false; m],
            truncations: vec![false; m],
            reached: vec![false; n],
            ward: vec![NO_USER; m],
            claim: vec![NONE; n],
            claim_rate: vec![0.0; n],
            touched: Vec::with_capacity(m),
            psi: vec![0.0; m],
            best: Vec::with_capacity(k.max(umax).max(cfg.obs.sensed_users) + 1),
            nb_offsets: Vec::with_capacity(k),
            acc_return: 0.0,
            acc_disc: 0.0,
            acc_disc_eq19: 0.0,
            acc_processed: 0,
            acc_collisions: 0,
            acc_border: 0,
            acc_energy: vec![EnergySplit::default(); m],
            cfg,
        };
        env.reset(0);
        Ok(env)
    }

    /// Starts an episode (SPEC §1 "Episode start"): UAVs uniform with pairwise
    /// distance ≥ d_min (redrawn), users uniform with a first heading and speed,
    /// tasks drawn, batteries full, maps marked and shared once, faults of slot 0.
    pub fn reset(&mut self, seed: u64) {
        let cfg = &self.cfg;
        let l = cfg.area_m;
        self.t = 0;
        self.done = false;
        // UAVs: sequential rejection against those already placed.
        let mut rng = SmallRng::seed_from_u64(ph::derive_seed(seed, stream::UAV_PLACEMENT));
        let dmin2 = cfg.d_min_m * cfg.d_min_m;
        for i in 0..self.m {
            let mut tries = 0usize;
            loop {
                let (x, y) = (rng.random::<f64>() * l, rng.random::<f64>() * l);
                let ok = (0..i).all(|j| {
                    let (dx, dy) = (self.uav_x[j] - x, self.uav_y[j] - y);
                    dx * dx + dy * dy >= dmin2
                });
                if ok {
                    self.uav_x[i] = x;
                    self.uav_y[i] = y;
                    break;
                }
                tries += 1;
                assert!(tries < 10_000_000, "cannot place UAV {i} at ≥ d_min");
            }
        }
        self.battery.iter_mut().for_each(|b| *b = cfg.battery_j);
        self.active.iter_mut().for_each(|a| *a = true);
        // Users and their first velocity (a "turn").
        let mut rng = SmallRng::seed_from_u64(ph::derive_seed(seed, stream::USER_PLACEMENT));
        for u in 0..self.n {
            self.user_x[u] = rng.random::<f64>() * l;
            self.user_y[u] = rng.random::<f64>() * l;
            let (vx, vy) = draw_velocity(&mut rng, cfg);
            self.user_vx[u] = vx;
            self.user_vy[u] = vy;
        }
        // Tasks.
        let tc = &cfg.tasks;
        let mut rng = SmallRng::seed_from_u64(ph::derive_seed(seed, stream::TASKS));
        self.task_bits.clear();
        self.task_cpb.clear();
        for u in 0..self.n {
            let un = if tc.per_user_max > tc.per_user_min {
                rng.random_range(tc.per_user_min..=tc.per_user_max)
            } else {
                tc.per_user_min
            };
            self.task_offset[u] = self.task_bits.len();
            self.tasks_of[u] = un;
            self.remaining[u] = un;
            for _ in 0..un {
                self.task_bits
                    .push(uniform(&mut rng, tc.bits_min, tc.bits_max));
                self.task_cpb.push(uniform(
                    &mut rng,
                    tc.cycles_per_bit_min,
                    tc.cycles_per_bit_max,
                ));
            }
        }
        self.task_offset[self.n] = self.task_bits.len();
        self.tasks_total = self.task_bits.len();
        self.tasks_left = self.tasks_total;
        self.mobility_rng = SmallRng::seed_from_u64(ph::derive_seed(seed, stream::MOBILITY));
        self.fault_rng = SmallRng::seed_from_u64(ph::derive_seed(seed, stream::FAULTS));
        self.link_seed = ph::derive_seed(seed, stream::LINKS);
        self.visited.iter_mut().for_each(|w| *w = 0);
        self.seen_at.iter_mut().for_each(|w| *w = 0);
        self.map_update = 0;
        // Outputs and accumulators.
        self.rewards.iter_mut().for_each(|r| *r = 0.0);
        self.infos.iter_mut().for_each(|i| *i = UavInfo::default());
        self.slot_info = SlotInfo::default();
        self.terminations.iter_mut().for_each(|x| *x = false);
        self.truncations.iter_mut().for_each(|x| *x = false);
        self.acc_return = 0.0;
        self.acc_disc = 0.0;
        self.acc_disc_eq19 = 0.0;
        self.acc_processed = 0;
        self.acc_collisions = 0;
        self.acc_border = 0;
        self.reached.fill(false);
        self.ward.fill(NO_USER);
        self.acc_energy
            .iter_mut()
            .for_each(|e| *e = EnergySplit::default());
        self.apply_faults();
        self.uav_grid.rebuild(&self.uav_x, &self.uav_y, |_| true);
        self.refresh_view();
    }

    /// Grounds the UAVs listed for slot `t` and, at `faults.ground_rate`, random active ones.
    fn apply_faults(&mut self) {
        let f = &self.cfg.faults;
        for g in &f.grounded {
            if g.slot == self.t {
                self.active[g.uav] = false;
            }
        }
        if f.ground_rate > 0.0 {
            for m in 0..self.m {
                if self.active[m] && self.fault_rng.random::<f64>() < f.ground_rate {
                    self.active[m] = false;
                }
            }
        }
    }

    /// Graph, map marking and sharing, observations — all at the current positions.
    fn refresh_view(&mut self) {
        self.build_graph();
        self.update_maps();
        self.build_observations();
    }

    /// K nearest active neighbours within R_com whose link survived this slot's drops.
    fn build_graph(&mut self) {
        let rc = self.cfg.r_com_m;
        let rc2 = rc * rc;
        let p_drop = self.cfg.faults.link_drop_prob;
        let t = self.t as u64;
        for i in 0..self.m {
            self.best.clear();
            if self.active[i] && self.k > 0 {
                let (xi, yi) = (self.uav_x[i], self.uav_y[i]);
                let (ux, uy, act, seed, k) = (
                    &self.uav_x,
                    &self.uav_y,
                    &self.active,
                    self.link_seed,
                    self.k,
                );
                let best = &mut self.best;
                self.uav_grid.for_each_near(xi, yi, rc, |j| {
                    if j == i || !act[j] {
                        return;
                    }
                    let (dx, dy) = (ux[j] - xi, uy[j] - yi);
                    let d2 = dx * dx + dy * dy;
                    if d2 > rc2 {
                        return;
                    }
                    if p_drop > 0.0 {
                        let (a, b) = (i.min(j) as u64, i.max(j) as u64);
                        if ph::hash_uniform(seed, t, a, b) < p_drop {
                            return;
                        }
                    }
                    insert_top(best, k, (d2, j));
                });
            }
            for s in 0..self.k {
                if let Some(&(_, j)) = self.best.get(s) {
                    self.graph.neighbours[[i, s]] = j;
                    self.graph.mask[[i, s]] = true;
                } else {
                    self.graph.neighbours[[i, s]] = i;
                    self.graph.mask[[i, s]] = false;
                }
            }
        }
    }

    /// Map cell index (0..G) of a coordinate, m.
    pub fn cell_of(&self, v: f64) -> usize {
        ((v / self.cell_m) as isize).clamp(0, self.g as isize - 1) as usize
    }

    // ---- Accessors ----

    /// The resolved config.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    /// M.
    pub fn num_uavs(&self) -> usize {
        self.m
    }
    /// N.
    pub fn num_users(&self) -> usize {
        self.n
    }
    /// F, the feature length of one UAV (57 at defaults).
    pub fn feature_dim(&self) -> usize {
        self.obs.feats.ncols()
    }
    /// Index of the next slot to play (0 after reset).
    pub fn t(&self) -> usize {
        self.t
    }
    /// Whether the episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }
    /// Observations at q(t).
    pub fn observations(&self) -> &Observations {
        &self.obs
    }
    /// Communication graph at q(t) (the one used for messages in slot t).
    pub fn graph(&self) -> &CommGraph {
        &self.graph
    }
    /// `[M, U_max]` user id of each observation user slot (slot j of the action is column j−1); [`NO_USER`] when empty.
    pub fn slot_users(&self) -> &Array2<usize> {
        &self.slot_users
    }
    /// Rewards of the last slot, `[M]`.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }
    /// Per-UAV infos of the last slot, `[M]`.
    pub fn infos(&self) -> &[UavInfo] {
        &self.infos
    }
    /// Swarm totals of the last slot.
    pub fn slot_info(&self) -> &SlotInfo {
        &self.slot_info
    }
    /// `[M]` terminated flags of the last step (all equal).
    pub fn terminations(&self) -> &[bool] {
        &self.terminations
    }
    /// `[M]` truncated flags of the last step (all equal).
    pub fn truncations(&self) -> &[bool] {
        &self.truncations
    }
    /// UAV x positions, m, `[M]`.
    pub fn uav_x(&self) -> &[f64] {
        &self.uav_x
    }
    /// UAV y positions, m, `[M]`.
    pub fn uav_y(&self) -> &[f64] {
        &self.uav_y
    }
    /// Batteries, J, `[M]`.
    pub fn battery(&self) -> &[f64] {
        &self.battery
    }
    /// Active (not grounded) flags, `[M]`.
    pub fn active(&self) -> &[bool] {
        &self.active
    }
    /// User x positions, m, `[N]`.
    pub fn user_x(&self) -> &[f64] {
        &self.user_x
    }
    /// User y positions, m, `[N]`.
    pub fn user_y(&self) -> &[f64] {
        &self.user_y
    }
    /// User velocities (vx, vy), m/s, `[N]` each.
    pub fn user_velocity(&self) -> (&[f64], &[f64]) {
        (&self.user_vx, &self.user_vy)
    }
    /// Remaining tasks per user, `[N]`.
    pub fn remaining(&self) -> &[u32] {
        &self.remaining
    }
    /// U_n per user, `[N]`.
    pub fn tasks_per_user(&self) -> &[u32] {
        &self.tasks_of
    }
    /// (S bits, C cycles/bit) of the next task of user `u`, if any.
    pub fn next_task(&self, u: usize) -> Option<(f64, f64)> {
        (self.remaining[u] > 0).then(|| {
            let i = self.task_offset[u] + (self.tasks_of[u] - self.remaining[u]) as usize;
            (self.task_bits[i], self.task_cpb[i])
        })
    }
    /// L_total = Σ_n U_n of this episode.
    pub fn tasks_total(&self) -> usize {
        self.tasks_total
    }
    /// Tasks not yet processed.
    pub fn tasks_left(&self) -> usize {
        self.tasks_left
    }
    /// E_ref = M·(P_h + P_f·V_max)·Δt, J.
    pub fn e_ref_j(&self) -> f64 {
        self.e_ref
    }
    /// G0, linear.
    pub fn g0_linear(&self) -> f64 {
        self.g0
    }
    /// σ², W.
    pub fn noise_w(&self) -> f64 {
        self.noise_w
    }
    /// Whether UAV m's map marks absolute cell (ix, iy) visited (iy = row = y cell).
    pub fn visited(&self, m: usize, ix: usize, iy: usize) -> bool {
        let row = &self.visited[m * self.words + iy * self.row_words..];
        (row[ix / 64] >> (ix % 64)) & 1 == 1
    }

    /// Metrics of the episode so far (SPEC §1).
    pub fn metrics(&self) -> EpisodeMetrics {
        let mut split = EnergySplit::default();
        for e in &self.acc_energy {
            split.hover += e.hover;
            split.fly += e.fly;
            split.receive += e.receive;
            split.process += e.process;
        }
        let energy = split.total();
        EpisodeMetrics {
            slots: self.t,
            return_sum: self.acc_return,
            return_discounted: self.acc_disc,
            return_eq19_discounted: self.acc_disc_eq19,
            return_per_uav: self.acc_return / self.m as f64,
            processed: self.acc_processed,
            tasks_total: self.tasks_total,
            processed_pct: 100.0 * self.acc_processed as f64 / self.tasks_total.max(1) as f64,
            collisions: self.acc_collisions,
            border_violations: self.acc_border,
            unreached_tasks: (0..self.n)
                .filter(|&u| !self.reached[u])
                .map(|u| self.remaining[u] as usize)
                .sum(),
            energy_j: energy,
            energy_per_task_j: (self.acc_processed > 0).then(|| energy / self.acc_processed as f64),
            energy_split: split,
            uav_energy: self.acc_energy.clone(),
        }
    }

    /// Overrides positions, batteries and user state (for tests and replays);
    /// rebuilds the graph, maps and observations at the new state.
    pub fn set_state(&mut self, state: &StateOverride<'_>) {
        if let Some((x, y)) = state.uavs {
            self.uav_x.copy_from_slice(x);
            self.uav_y.copy_from_slice(y);
        }
        if let Some((x, y)) = state.users {
            self.user_x.copy_from_slice(x);
            self.user_y.copy_from_slice(y);
        }
        if let Some((vx, vy)) = state.user_velocity {
            self.user_vx.copy_from_slice(vx);
            self.user_vy.copy_from_slice(vy);
        }
        if let Some(b) = state.battery {
            self.battery.copy_from_slice(b);
        }
        self.uav_grid.rebuild(&self.uav_x, &self.uav_y, |_| true);
        self.refresh_view();
    }
}

/// Positions/velocities/batteries to impose with [`Env::set_state`]; `None` keeps the current ones.
#[derive(Debug, Clone, Copy, Default)]
pub struct StateOverride<'a> {
    /// UAV (x, y), m, `[M]` each.
    pub uavs: Option<(&'a [f64], &'a [f64])>,
    /// User (x, y), m, `[N]` each.
    pub users: Option<(&'a [f64], &'a [f64])>,
    /// User (vx, vy), m/s, `[N]` each.
    pub user_velocity: Option<(&'a [f64], &'a [f64])>,
    /// Batteries, J, `[M]`.
    pub battery: Option<&'a [f64]>,
}

/// Keeps the `k` smallest `(d², id)` in ascending order (ties by id).
#[inline]
fn insert_top(best: &mut Vec<(f64, usize)>, k: usize, item: (f64, usize)) {
    let less = |a: &(f64, usize), b: &(f64, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
    if best.len() == k {
        if k == 0 || !less(&item, &best[k - 1]) {
            return;
        }
        best.pop();
    }
    let mut i = best.len();
    best.push(item);
    while i > 0 && less(&item, &best[i - 1]) {
        best[i] = best[i - 1];
        i -= 1;
    }
    best[i] = item;
}

fn uniform(rng: &mut SmallRng, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        lo + rng.random::<f64>() * (hi - lo)
    } else {
        lo
    }
}

/// A "turn": heading U[0, 2π), speed U[speed_min, speed_max] (zero for `static`).
fn draw_velocity(rng: &mut SmallRng, cfg: &EnvConfig) -> (f64, f64) {
    let mo = &cfg.mobility;
    let heading = rng.random::<f64>() * std::f64::consts::TAU;
    let speed = uniform(rng, mo.speed_min_mps, mo.speed_max_mps);
    if mo.model == MobilityModel::Static {
        return (0.0, 0.0);
    }
    (speed * heading.cos(), speed * heading.sin())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::config::UnvisitedTarget;

    #[test]
    fn insert_top_keeps_k_smallest() {
        let mut b = Vec::new();
        for (i, d) in [5.0, 1.0, 3.0, 1.0, 0.5, 9.0].iter().enumerate() {
            insert_top(&mut b, 3, (*d, i));
        }
        assert_eq!(b, vec![(0.5, 4), (1.0, 1), (1.0, 3)]);
    }

    /// Plays `slots` slots of each episode `0..seeds` with every UAV flying (1, 0.5),
    /// calling `f(env, m)` for every UAV at each slot boundary, before the move.
    fn for_each_uav_slot(env: &mut Env, seeds: u64, slots: usize, mut f: impl FnMut(&Env, usize)) {
        for seed in 0..seeds {
            env.reset(seed);
            for _ in 0..slots {
                for m in 0..env.num_uavs() {
                    f(env, m);
                }
                let fly = Action {
                    mv: [1.0, 0.5],
                    serve: 0,
                };
                env.step(&vec![fly; env.num_uavs()]);
            }
        }
    }

    /// With `unvisited_target = "voronoi"` the features point at the nearest unvisited
    /// cell no graph neighbour is nearer to (brute force over cells and neighbours).
    #[test]
    fn voronoi_target_skips_cells_a_neighbour_is_nearer_to() {
        let mut cfg = EnvConfig::default();
        cfg.obs.unvisited_target = UnvisitedTarget::Voronoi;
        cfg.obs.unvisited_gain = 0.0;
        let (g, c, l) = (
            cfg.obs.grid_size,
            cfg.area_m / cfg.obs.grid_size as f64,
            cfg.area_m,
        );
        let mut env = Env::new(cfg).unwrap();
        let o = env.config().obs.layout().nav();
        let mut differs = 0;
        for_each_uav_slot(&mut env, 4, 6, |env, m| {
            let (x, y) = (env.uav_x()[m], env.uav_y()[m]);
            let nbs: Vec<(f64, f64)> = (0..env.graph().mask.ncols())
                .take_while(|&s| env.graph().mask[[m, s]])
                .map(|s| env.graph().neighbours[[m, s]])
                .map(|j| (env.uav_x()[j] - x, env.uav_y()[j] - y))
                .collect();
            let (mut any, mut own) = (f64::INFINITY, f64::INFINITY);
            for iy in 0..g {
                for ix in 0..g {
                    if env.visited(m, ix, iy) {
                        continue;
                    }
                    let (dx, dy) = ((ix as f64 + 0.5) * c - x, (iy as f64 + 0.5) * c - y);
                    let d = dx.hypot(dy);
                    any = any.min(d);
                    let theirs = nbs
                        .iter()
                        .any(|&(nx, ny)| (dx - nx).powi(2) + (dy - ny).powi(2) < dx * dx + dy * dy);
                    if !theirs {
                        own = own.min(d);
                    }
                }
            }
            let want = if own.is_finite() { own } else { any };
            let f = env.observations().feats.row(m).to_vec();
            assert!((f[o + 2] as f64 * l - want).abs() < 1e-3, "uav {m}");
            differs += usize::from((want - any).abs() > 1e-6);
        });
        assert!(differs > 0, "the Voronoi rule never changed a target");
    }

    /// `unvisited_near` counts clear bits in the clipped (2r+1)² block, across word edges.
    #[test]
    fn unvisited_near_counts_the_clipped_block() {
        let (g, rw) = (70, 2);
        let mut bits = vec![0u64; g * rw];
        // Visit every cell but a 3×3 hole at x 62..=64 (it spans both words), y 10..=12.
        for iy in 0..g {
            for ix in 0..g {
                if !((62..=64).contains(&ix) && (10..=12).contains(&iy)) {
                    bits[iy * rw + ix / 64] |= 1 << (ix % 64);
                }
            }
        }
        assert_eq!(unvisited_near(&bits, rw, g, 63, 11, 1), 9);
        assert_eq!(unvisited_near(&bits, rw, g, 63, 11, 0), 1);
        assert_eq!(unvisited_near(&bits, rw, g, 65, 13, 1), 1);
        assert_eq!(unvisited_near(&bits, rw, g, 66, 11, 1), 0);
        assert_eq!(unvisited_near(&bits, rw, g, 60, 9, 3), 2 * 3);
        // A blank map: the block is clipped at the corner (3×3 of the 5×5).
        let blank = vec![0u64; g * rw];
        assert_eq!(unvisited_near(&blank, rw, g, 0, 0, 2), 9);
        assert_eq!(unvisited_near(&blank, rw, g, g - 1, 5, 2), 3 * 5);
    }

    /// With `unvisited_gain` μ > 0 the features point at the unvisited cell with the
    /// least `d − μ·cell·n` (n by brute force), and that is not always the nearest.
    #[test]
    fn unvisited_gain_prefers_cells_with_unvisited_surroundings() {
        let mut cfg = EnvConfig::default();
        cfg.obs.unvisited_target = UnvisitedTarget::Nearest;
        cfg.obs.unvisited_gain = 0.15;
        cfg.obs.unvisited_gain_radius = 2;
        let (g, c, l, r) = (
            cfg.obs.grid_size as i64,
            cfg.area_m / cfg.obs.grid_size as f64,
            cfg.area_m,
            2i64,
        );
        let mut env = Env::new(cfg).unwrap();
        let o = env.config().obs.layout().nav();
        let (mut checked, mut differs) = (0, 0);
        for_each_uav_slot(&mut env, 4, 30, |env, m| {
            let (x, y) = (env.uav_x()[m], env.uav_y()[m]);
            let free = |ix: i64, iy: i64| {
                (0..g).contains(&ix)
                    && (0..g).contains(&iy)
                    && !env.visited(m, ix as usize, iy as usize)
            };
            let (mut best, mut best_d, mut nearest) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
            for iy in 0..g {
                for ix in 0..g {
                    if !free(ix, iy) {
                        continue;
                    }
                    let mut n = 0;
                    for qy in iy - r..=iy + r {
                        for qx in ix - r..=ix + r {
                            n += usize::from(free(qx, qy));
                        }
                    }
                    let (dx, dy) = ((ix as f64 + 0.5) * c - x, (iy as f64 + 0.5) * c - y);
                    let d = dx.hypot(dy);
                    nearest = nearest.min(d);
                    let key = d - 0.15 * c * n as f64;
                    if key < best {
                        (best, best_d) = (key, d);
                    }
                }
            }
            if !best.is_finite() {
                return;
            }
            let f = env.observations().feats.row(m).to_vec();
            assert!((f[o + 2] as f64 * l - best_d).abs() < 1e-3, "uav {m}");
            checked += 1;
            differs += usize::from((best_d - nearest).abs() > 1e-6);
        });
        assert!(checked > 1000, "only {checked} UAV-slots checked");
        assert!(differs > 0, "the gain never changed a target");
    }

    /// The 4 navigation features point at the nearest cell the UAV's map shows unvisited.
    #[test]
    fn unvisited_direction_points_at_the_nearest_unvisited_cell() {
        let mut cfg = EnvConfig::default();
        cfg.obs.unvisited_gain = 0.0;
        assert!(cfg.obs.unvisited_direction);
        let mut env = Env::new(cfg.clone()).unwrap();
        env.reset(5);
        let (g, c) = (cfg.obs.grid_size, cfg.area_m / cfg.obs.grid_size as f64);
        let o = env.config().obs.layout().nav();
        for m in 0..env.num_uavs() {
            let f = env.observations().feats.row(m).to_vec();
            let (x, y) = (env.uav_x()[m], env.uav_y()[m]);
            let mut best = f64::INFINITY;
            for iy in 0..g {
                for ix in 0..g {
                    if !env.visited(m, ix, iy) {
                        let (dx, dy) = ((ix as f64 + 0.5) * c - x, (iy as f64 + 0.5) * c - y);
                        best = best.min((dx * dx + dy * dy).sqrt());
                    }
                }
            }
            assert_eq!(f[o + 3], 1.0);
            assert!((f[o] as f64).hypot(f[o + 1] as f64) - 1.0 < 1e-5);
            assert!((f[o + 2] as f64 * cfg.area_m - best).abs() < 1e-3);
            // The cell at that offset is unvisited.
            let d = f[o + 2] as f64 * cfg.area_m;
            let (tx, ty) = (x + f[o] as f64 * d, y + f[o + 1] as f64 * d);
            assert!(!env.visited(m, env.cell_of(tx), env.cell_of(ty)));
        }
    }

    /// `reward.new_cell_bonus` adds exactly bonus × (cells newly marked by own coverage).
    #[test]
    fn new_cell_bonus_pays_per_newly_marked_cell() {
        let mut cfg = EnvConfig {
            num_uavs: 1,
            ..EnvConfig::default()
        };
        let bonus = cfg.reward.new_cell_bonus;
        assert!(bonus > 0.0, "the default pays a bonus");
        let mut a = Env::new(cfg.clone()).unwrap();
        cfg.reward.new_cell_bonus = 0.0;
        let mut b = Env::new(cfg).unwrap();
        a.reset(3);
        b.reset(3);
        let g = a.config().obs.grid_size;
        let count = |e: &Env| (0..g * g).filter(|&i| e.visited(0, i % g, i / g)).count();
        let mut paid = 0;
        for t in 0..20 {
            let before = count(&a);
            let act = [Action {
                mv: [if t % 10 < 5 { 1.0 } else { -1.0 }, 1.0],
                serve: 0,
            }];
            a.step(&act);
            b.step(&act);
            let fresh = count(&a) - before;
            paid += fresh;
            let want = b.rewards()[0] + bonus * fresh as f64;
            assert!((a.rewards()[0] - want).abs() < 1e-12, "slot {t}");
        }
        assert!(paid > 0, "the flight marked no new cell");
    }
}
