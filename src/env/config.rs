//! Environment configuration: every Table II value and every SPEC §1–2 choice
//! as a field, in SI-named units, with range checks and field-naming errors.
//!
//! A config file is `{"env": {...}, "algo": {...}, ...}` (`algo::config::RunConfig`);
//! every field is optional and defaults to Table II / SPEC. Unknown fields are errors.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;

/// A bad config value: which field, and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `env.obs.max_users`.
    pub field: String,
    /// What is wrong and the allowed range.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "config field `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

fn err(field: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        field: format!("env.{field}"),
        message: message.into(),
    }
}

/// Tasks per user and task sizes (SPEC §1 "Tasks per user").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// U_n is drawn uniformly from `per_user_min..=per_user_max` (default 3..=3).
    pub per_user_min: u32,
    /// Upper end of U_n; also U_n_max, the observation's normaliser.
    pub per_user_max: u32,
    /// S ∈ U[bits_min, bits_max] bits (Table II: 100–200 kbit).
    pub bits_min: f64,
    /// Upper end of S, bits.
    pub bits_max: f64,
    /// C ∈ U[min, max] CPU cycles per bit (Table II: 150–200); a task needs C·S cycles.
    pub cycles_per_bit_min: f64,
    /// Upper end of C, cycles/bit.
    pub cycles_per_bit_max: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            per_user_min: 3,
            per_user_max: 3,
            bits_min: 100e3,
            bits_max: 200e3,
            cycles_per_bit_min: 150.0,
            cycles_per_bit_max: 200.0,
        }
    }
}

/// How users move (eq. 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MobilityModel {
    /// Each slot, with probability `turn_prob`, draw a new heading U[0,2π) and speed (SPEC default).
    RandomTurn,
    /// Keep the first heading and speed all episode (only bounces change them).
    Constant,
    /// Users never move.
    Static,
}

/// User mobility (SPEC §1 "User mobility").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MobilityConfig {
    /// Mobility model.
    pub model: MobilityModel,
    /// Per-slot probability of a turn (`random_turn`).
    pub turn_prob: f64,
    /// Speed ∈ U[speed_min_mps, speed_max_mps], m/s.
    pub speed_min_mps: f64,
    /// Upper end of the user speed, m/s.
    pub speed_max_mps: f64,
}

impl Default for MobilityConfig {
    fn default() -> Self {
        MobilityConfig {
            model: MobilityModel::RandomTurn,
            turn_prob: 0.1,
            speed_min_mps: 0.0,
            speed_max_mps: 1.0,
        }
    }
}

/// Units of the reward (SPEC §1 "Reward").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardScale {
    /// Ψ = w1·E/E_ref − w2·L_pt·T/L_total, penalty λ/E_ref (default).
    Normalized,
    /// Eq. (18)–(19) literally: Ψ = w1·E − w2·L_pt, penalty λ.
    Paper,
}

/// Who gets which share of Ψ (SPEC §1 "Credit").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardCredit {
    /// UAV m gets −M·ψ_m plus its own penalty (default).
    Own,
    /// Every UAV gets −Ψ plus its own penalty (eq. 19 as printed).
    Team,
}

/// Reward (eq. 18–19).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Units: `normalized` or `paper`.
    pub scale: RewardScale,
    /// Credit: `own` or `team`.
    pub credit: RewardCredit,
    /// Energy weight w1 (default 0.2; the paper's 0.5 is available).
    pub w1: f64,
    /// Task weight w2 (default 0.8).
    pub w2: f64,
    /// Penalty λ for a border or distance violation (paper units; normalized divides by E_ref).
    pub lambda: f64,
    /// Exploration shaping beyond eq. 19 (docs/TUNING.md): UAV m gets this much
    /// (reward units) per map cell its own coverage marks that its map did not
    /// show visited yet. 0 = the paper's reward.
    pub new_cell_bonus: f64,
    /// Service shaping beyond eq. 19 (docs/TUNING.md, session 5): UAV m pays
    /// this much (reward units) per task left with the user it served last,
    /// when at q(t+1) that user still has tasks and lies outside m's R_cov
    /// (m walked off it, or let it walk off). 0 = the paper's reward.
    pub abandon_penalty: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            scale: RewardScale::Normalized,
            credit: RewardCredit::Own,
            w1: 0.2,
            w2: 0.8,
            lambda: 500.0,
            new_cell_bonus: 2.0,
            abandon_penalty: 0.0,
        }
    }
}

/// Frame of the G×G map (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapFrame {
    /// Window around the UAV's cell: ch 0 visited (outside = visited), ch 1 outside-the-area (default).
    Ego,
    /// Whole area: ch 0 visited, ch 1 own cell one-hot (the paper's).
    Absolute,
}

/// How an action `(ax, ay)` becomes the displacement (constraint a; docs/ENVIRONMENT.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoveClip {
    /// SPEC: each component clipped to [−1, 1], times V_max·Δt, the norm clipped to
    /// V_max·Δt. An action beyond the box flies one of 8 directions.
    Box,
    /// Only the norm clipped: `(ax, ay)·V_max·Δt` scaled down to V_max·Δt when longer, so
    /// an action of any length keeps its direction (default since docs/TUNING.md,
    /// session 10).
    #[default]
    Norm,
}

/// Which unvisited cell the navigation features (and local greedy) aim at (docs/TUNING.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnvisitedTarget {
    /// The nearest unvisited cell of the UAV's own map.
    Nearest,
    /// The nearest unvisited cell nearer to this UAV than to any of its K graph
    /// neighbours (its Voronoi share among them); the plain nearest if it has
    /// none (default).
    Voronoi,
}

/// Observation layout (SPEC §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsConfig {
    /// K: neighbour slots (Table II: 4).
    pub num_neighbours: usize,
    /// U_max: user slots (SPEC: 8).
    pub max_users: usize,
    /// Include dx, dy of each neighbour (5 features per neighbour) or not (3).
    pub neighbour_offset: bool,
    /// `ego` or `absolute`.
    pub map_frame: MapFrame,
    /// G: the map is G×G cells of size L/G (even).
    pub grid_size: usize,
    /// Append 4 navigation features (docs/TUNING.md): unit offset (dx/d, dy/d) to the
    /// centre of the nearest cell that UAV's own (shared) map shows unvisited, d/L,
    /// present-bit (0 once every cell is visited). Decentralised: from its own map only.
    pub unvisited_direction: bool,
    /// `voronoi` (default) or `nearest`: the cell the navigation features point at
    /// (`voronoi-greedy` resp. SPEC's greedy fly to the same cell).
    pub unvisited_target: UnvisitedTarget,
    /// μ ≥ 0, how much an unvisited cell's unvisited surroundings count (docs/TUNING.md,
    /// session 7): the target is the unvisited cell with the least `d − μ·(L/G)·n`, where
    /// `d` is its distance and `n` the unvisited cells of the map within
    /// `unvisited_gain_radius` cells of it (Chebyshev, itself included). 0 = the nearest
    /// (sessions 1–6); default 0.15. `voronoi-greedy` uses the same score, SPEC's greedy never.
    pub unvisited_gain: f64,
    /// r, the half-side (cells) of the block `unvisited_gain` counts: `(2r+1)²` cells.
    pub unvisited_gain_radius: usize,
    /// How many slots a visited mark lasts (docs/TUNING.md, session 10): a cell last
    /// marked at map update s (own coverage, or a neighbour's mark shared with its
    /// stamp) reads unvisited again from update s + n on, so users that walk into
    /// searched ground get searched for again. `null` = the whole episode (SPEC).
    pub map_memory_slots: Option<usize>,
    /// S, sensed-user slots (docs/TUNING.md, session 13; 0 = SPEC, none): the S
    /// nearest users with tasks left that lie outside R_cov but within
    /// `sensing_radius_m`, each as (dx, dy)/R_sense, tasks left/U_n,max, present,
    /// appended last. Seen, not servable: the action's user slots stay the covered ones.
    pub sensed_users: usize,
    /// R_sense, m (≥ R_cov): how far a UAV sees users when `sensed_users` > 0.
    pub sensing_radius_m: f64,
}

/// Where each block sits in one UAV's feature vector `[F]` (SPEC §2): the own block
/// (x/L, y/L, battery/B₀, R_cov/L, R_com/L), K neighbour blocks of (dx/R_com,
/// dy/R_com when `neighbour_offset`,) d/R_com, battery/B₀, present, U_max user slots
/// of dx/R_cov, dy/R_cov, tasks left/U_n,max, present, and with
/// `unvisited_direction` the 4 navigation features, then `sensed_users` slots of
/// dx/R_sense, dy/R_sense, tasks left/U_n,max, present. The one place these offsets
/// live: the simulator writes by it, the heuristics read by it, the config sizes by it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureLayout {
    /// Features per neighbour block: 5 with `neighbour_offset`, else 3.
    pub per_neighbour: usize,
    /// K, neighbour blocks.
    pub num_neighbours: usize,
    /// U_max, user slots.
    pub max_users: usize,
    /// The 4 navigation features are appended.
    pub navigation: bool,
    /// S, sensed-user slots after them.
    pub sensed_users: usize,
}

impl FeatureLayout {
    /// Length of the own block (first in the vector).
    pub const OWN: usize = 5;
    /// Features per user slot.
    pub const PER_USER: usize = 4;
    /// Navigation features (last in the vector, when present).
    pub const NAV: usize = 4;

    /// Offset of neighbour block `s` (`s < K`).
    pub fn neighbour(&self, s: usize) -> usize {
        Self::OWN + self.per_neighbour * s
    }

    /// Offset of user slot `s` (`s < U_max`).
    pub fn user(&self, s: usize) -> usize {
        self.neighbour(self.num_neighbours) + Self::PER_USER * s
    }

    /// Offset of the navigation features (meaningful with `navigation`).
    pub fn nav(&self) -> usize {
        self.user(self.max_users)
    }

    /// Offset of sensed-user slot `s` (`s < S`).
    pub fn sensed(&self, s: usize) -> usize {
        self.nav() + if self.navigation { Self::NAV } else { 0 } + Self::PER_USER * s
    }

    /// F, the vector's length: 5 + (5 or 3)·K + 4·U_max (+ 4) + 4·S.
    pub fn dim(&self) -> usize {
        self.sensed(self.sensed_users)
    }
}

impl ObsConfig {
    /// The feature vector's layout under these settings.
    pub fn layout(&self) -> FeatureLayout {
        FeatureLayout {
            per_neighbour: if self.neighbour_offset { 5 } else { 3 },
            num_neighbours: self.num_neighbours,
            max_users: self.max_users,
            navigation: self.unvisited_direction,
            sensed_users: self.sensed_users,
        }
    }
}

impl Default for ObsConfig {
    fn default() -> Self {
        ObsConfig {
            num_neighbours: 4,
            max_users: 8,
            neighbour_offset: true,
            map_frame: MapFrame::Ego,
            grid_size: 16,
            unvisited_direction: true,
            unvisited_target: UnvisitedTarget::Voronoi,
            unvisited_gain: 0.15,
            unvisited_gain_radius: 2,
            map_memory_slots: None,
            sensed_users: 0,
            sensing_radius_m: 40.0,
        }
    }
}

/// Ground UAV `uav` at the start of slot `slot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grounding {
    /// UAV index, 0-based.
    pub uav: usize,
    /// Slot index, 0-based (0 = grounded from the start).
    pub slot: usize,
}

/// Faults for the robustness experiments (SPEC §1 "Faults").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Listed groundings.
    pub grounded: Vec<Grounding>,
    /// Per-slot probability that each active UAV is grounded (for good).
    pub ground_rate: f64,
    /// Per-slot probability that each communication link (unordered pair) is dropped.
    pub link_drop_prob: f64,
}

/// The environment: Table II values (SI units) and SPEC choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// M, number of UAVs.
    pub num_uavs: usize,
    /// N, number of users.
    pub num_users: usize,
    /// T, slots per episode.
    pub num_slots: usize,
    /// Δt, s.
    pub dt_s: f64,
    /// L, side of the square area, m.
    pub area_m: f64,
    /// H, UAV altitude, m.
    pub altitude_m: f64,
    /// d_min, minimum UAV separation, m.
    pub d_min_m: f64,
    /// R_cov, coverage radius (horizontal), m.
    pub r_cov_m: f64,
    /// R_com, communication radius, m.
    pub r_com_m: f64,
    /// B, bandwidth, Hz.
    pub bandwidth_hz: f64,
    /// G0, channel gain at 1 m, dB.
    pub g0_db: f64,
    /// σ², noise power, dBm.
    pub noise_dbm: f64,
    /// P_n, user transmit power, W.
    pub p_user_w: f64,
    /// P_r, UAV receive power, W.
    pub p_rx_w: f64,
    /// κ, energy per CPU cycle, J.
    pub kappa_j_per_cycle: f64,
    /// V_max, m/s.
    pub v_max_mps: f64,
    /// `norm` (default) or `box` (SPEC): how the action is clipped to a move of at most
    /// V_max·Δt.
    pub move_clip: MoveClip,
    /// P_h, hovering power, W.
    pub p_hover_w: f64,
    /// P_f, flying power; eq. (14) literally: E_f = P_f·‖Δq‖ (J per m).
    pub p_fly_w: f64,
    /// b(0), initial battery, J.
    pub battery_j: f64,
    /// γ for the discounted-return metric.
    pub gamma: f64,
    /// Tasks.
    pub tasks: TaskConfig,
    /// User mobility.
    pub mobility: MobilityConfig,
    /// Reward.
    pub reward: RewardConfig,
    /// Observation layout.
    pub obs: ObsConfig,
    /// Faults.
    pub faults: FaultConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            num_uavs: 10,
            num_users: 50,
            num_slots: 80,
            dt_s: 1.0,
            area_m: 250.0,
            altitude_m: 100.0,
            d_min_m: 10.0,
            r_cov_m: 25.0,
            r_com_m: 60.0,
            bandwidth_hz: 10e6,
            g0_db: -50.0,
            noise_dbm: -90.0,
            p_user_w: 0.1,
            p_rx_w: 0.1,
            kappa_j_per_cycle: 1e-27,
            v_max_mps: 2.0,
            move_clip: MoveClip::Norm,
            p_hover_w: 1.0,
            p_fly_w: 10.0,
            battery_j: 100e3,
            gamma: 0.99,
            tasks: TaskConfig::default(),
            mobility: MobilityConfig::default(),
            reward: RewardConfig::default(),
            obs: ObsConfig::default(),
            faults: FaultConfig::default(),
        }
    }
}

/// A number in short form for messages: at most 9 significant digits, and
/// scientific notation outside [1e-4, 1e6) (`1e308`, not 309 digits).
pub fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let r: f64 = format!("{v:.8e}").parse().unwrap_or(v);
    if (1e-4..1e6).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

/// `text` with every number longer than 12 characters (as serde echoes a
/// value, e.g. `100000000000000000000.0`) rewritten by [`short`].
pub fn shorten_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut num = String::new();
    let flush = |num: &mut String, out: &mut String| {
        match num.parse::<f64>() {
            Ok(v) if num.len() > 12 => out.push_str(&short(v)),
            _ => out.push_str(num),
        }
        num.clear();
    };
    for c in text.chars() {
        let continues = c.is_ascii_digit()
            || (!num.is_empty() && (c == '.' || c == 'e' || c == 'E'))
            || ((c == '-' || c == '+') && (num.is_empty() || num.ends_with(['e', 'E'])));
        if continues {
            num.push(c);
        } else {
            flush(&mut num, &mut out);
            out.push(c);
        }
    }
    flush(&mut num, &mut out);
    out
}

/// A user's JSON value as messages echo it: numbers short, at most 60 characters.
pub fn echo(v: &Value) -> String {
    let s = shorten_numbers(&v.to_string());
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s,
    }
}

/// Checks that `v` is finite and in `[lo, hi]` (`(lo, hi]` with `lo_open`);
/// the error names `field` (a full dotted path) and the range, in short form.
pub fn check_f64(field: &str, v: f64, lo: f64, hi: f64, lo_open: bool) -> Result<(), ConfigError> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        Ok(())
    } else {
        let l = if lo_open { "(" } else { "[" };
        Err(ConfigError {
            field: field.into(),
            message: format!(
                "must be in {l}{}, {}], got {}",
                short(lo),
                short(hi),
                short(v)
            ),
        })
    }
}

/// Checks that the count `v` is in `lo..=hi`; the error names `field` (a full dotted path).
pub fn check_usize(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError {
            field: field.into(),
            message: format!("must be an integer in {lo}..={hi}, got {v}"),
        })
    }
}

fn check_range(field: &str, v: f64, lo: f64, hi: f64, lo_open: bool) -> Result<(), ConfigError> {
    check_f64(&format!("env.{field}"), v, lo, hi, lo_open)
}

fn check_count(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    check_usize(&format!("env.{field}"), v, lo, hi)
}

/// Bytes in short form: `7.7 GB`, `512.0 MB`, `900 B` (powers of 1000).
pub fn fmt_bytes(b: f64) -> String {
    for (unit, scale) in [("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)] {
        if b >= scale {
            return format!("{:.1} {unit}", b / scale);
        }
    }
    format!("{b:.0} B")
}

/// Estimated memory of a run, bytes: the simulator's world, the learners'
/// networks and rollout buffers, MADDPG's replay (docs/RUNS.md, "Resource check").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MemoryEstimate {
    /// [`EnvConfig::world_bytes`].
    pub world: f64,
    /// Networks, optimiser state, rollout buffers and one update's tape.
    pub buffers: f64,
    /// MADDPG's replay at its largest (capacity or every slot of the run).
    pub replay: f64,
}

/// A config whose [`MemoryEstimate`] exceeds the memory the machine has.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryError {
    /// The estimate.
    pub estimate: MemoryEstimate,
    /// Bytes available (`MemAvailable`).
    pub available: f64,
}

impl fmt::Display for MemoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = &self.estimate;
        write!(
            f,
            "this config needs an estimated {} of memory (world {}, networks and buffers {}, \
             replay {}) but the machine has {} available; make env.num_uavs, env.num_users, \
             env.obs.grid_size, the network widths or algo.maddpg.buffer_capacity smaller",
            fmt_bytes(e.total()),
            fmt_bytes(e.world),
            fmt_bytes(e.buffers),
            fmt_bytes(e.replay),
            fmt_bytes(self.available)
        )
    }
}

impl std::error::Error for MemoryError {}

impl MemoryEstimate {
    /// Sum of the parts.
    pub fn total(&self) -> f64 {
        self.world + self.buffers + self.replay
    }

    /// Refuses (before anything is allocated) when the total exceeds `available`
    /// bytes; `None` (unknown) passes.
    pub fn check(&self, available: Option<u64>) -> Result<(), MemoryError> {
        match available {
            Some(a) if self.total() > a as f64 => Err(MemoryError {
                estimate: *self,
                available: a as f64,
            }),
            _ => Ok(()),
        }
    }
}

/// Memory a new allocation can get, bytes: `MemAvailable` of `/proc/meminfo`
/// (Linux); `None` where it cannot be read.
pub fn available_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl EnvConfig {
    /// Checks every field against its physically meaningful range (docs/MODEL.md,
    /// "Bounds"); the error names the field and the range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_count("num_uavs", self.num_uavs, 1, 1000)?;
        check_count("num_users", self.num_users, 1, 100_000)?;
        check_count("num_slots", self.num_slots, 1, 100_000)?;
        check_range("dt_s", self.dt_s, 1e-3, 3600.0, false)?;
        check_range("area_m", self.area_m, 1.0, 1e5, false)?;
        // G0 is the gain at 1 m, so the model holds from 1 m above the users.
        check_range("altitude_m", self.altitude_m, 1.0, 1e4, false)?;
        check_range("d_min_m", self.d_min_m, 0.0, 1e5, false)?;
        check_range("r_cov_m", self.r_cov_m, 0.0, 1e5, true)?;
        check_range("r_com_m", self.r_com_m, 0.0, 1e5, false)?;
        check_range("bandwidth_hz", self.bandwidth_hz, 1e3, 1e12, false)?;
        check_range("g0_db", self.g0_db, -200.0, 30.0, false)?;
        check_range("noise_dbm", self.noise_dbm, -200.0, 30.0, false)?;
        check_range("p_user_w", self.p_user_w, 0.0, 100.0, true)?;
        check_range("p_rx_w", self.p_rx_w, 0.0, 1e3, false)?;
        check_range(
            "kappa_j_per_cycle",
            self.kappa_j_per_cycle,
            0.0,
            1e-6,
            false,
        )?;
        check_range("v_max_mps", self.v_max_mps, 0.0, 100.0, false)?;
        check_range("p_hover_w", self.p_hover_w, 0.0, 1e5, false)?;
        check_range("p_fly_w", self.p_fly_w, 0.0, 1e5, false)?;
        check_range("battery_j", self.battery_j, 0.0, 1e12, true)?;
        check_range("gamma", self.gamma, 0.0, 1.0, false)?;
        let t = &self.tasks;
        check_count("tasks.per_user_min", t.per_user_min as usize, 1, 1000)?;
        check_count(
            "tasks.per_user_max",
            t.per_user_max as usize,
            t.per_user_min as usize,
            1000,
        )?;
        check_range("tasks.bits_min", t.bits_min, 1.0, 1e12, false)?;
        check_range("tasks.bits_max", t.bits_max, t.bits_min, 1e12, false)?;
        check_range(
            "tasks.cycles_per_bit_min",
            t.cycles_per_bit_min,
            0.0,
            1e6,
            true,
        )?;
        check_range(
            "tasks.cycles_per_bit_max",
            t.cycles_per_bit_max,
            t.cycles_per_bit_min,
            1e6,
            false,
        )?;
        let mo = &self.mobility;
        check_range("mobility.turn_prob", mo.turn_prob, 0.0, 1.0, false)?;
        check_range(
            "mobility.speed_min_mps",
            mo.speed_min_mps,
            0.0,
            100.0,
            false,
        )?;
        check_range(
            "mobility.speed_max_mps",
            mo.speed_max_mps,
            mo.speed_min_mps,
            100.0,
            false,
        )?;
        let r = &self.reward;
        check_range("reward.w1", r.w1, 0.0, 1e3, false)?;
        check_range("reward.w2", r.w2, 0.0, 1e3, false)?;
        check_range("reward.lambda", r.lambda, 0.0, 1e9, false)?;
        check_range("reward.new_cell_bonus", r.new_cell_bonus, 0.0, 1e3, false)?;
        check_range("reward.abandon_penalty", r.abandon_penalty, 0.0, 1e3, false)?;
        if r.scale == RewardScale::Normalized && self.e_ref_j() <= 0.0 {
            return Err(err(
                "reward.scale",
                "`normalized` needs E_ref = M·(P_h + P_f·V_max)·Δt > 0; set p_hover_w, p_fly_w or v_max_mps > 0, or use `paper`",
            ));
        }
        let o = &self.obs;
        check_count("obs.num_neighbours", o.num_neighbours, 0, 256)?;
        check_count("obs.max_users", o.max_users, 1, 256)?;
        check_count("obs.grid_size", o.grid_size, 2, 256)?;
        check_range("obs.unvisited_gain", o.unvisited_gain, 0.0, 1e3, false)?;
        check_count(
            "obs.unvisited_gain_radius",
            o.unvisited_gain_radius,
            0,
            o.grid_size,
        )?;
        if let Some(n) = o.map_memory_slots {
            check_count("obs.map_memory_slots", n, 1, 100_000)?;
        }
        check_count("obs.sensed_users", o.sensed_users, 0, 256)?;
        if o.sensed_users > 0 {
            check_range(
                "obs.sensing_radius_m",
                o.sensing_radius_m,
                self.r_cov_m,
                1e6,
                false,
            )?;
        }
        if !o.grid_size.is_multiple_of(2) {
            return Err(err(
                "obs.grid_size",
                format!("must be even (ego window −G/2…G/2−1), got {}", o.grid_size),
            ));
        }
        let f = &self.faults;
        for (i, g) in f.grounded.iter().enumerate() {
            check_count(
                &format!("faults.grounded[{i}].uav"),
                g.uav,
                0,
                self.num_uavs - 1,
            )?;
            check_count(
                &format!("faults.grounded[{i}].slot"),
                g.slot,
                0,
                self.num_slots - 1,
            )?;
        }
        check_range("faults.ground_rate", f.ground_rate, 0.0, 1.0, false)?;
        check_range("faults.link_drop_prob", f.link_drop_prob, 0.0, 1.0, false)?;
        // Random sequential placement jams near 55 % disk coverage; stay well below.
        let disk = std::f64::consts::PI * (self.d_min_m / 2.0).powi(2);
        let limit = 0.3 * self.area_m * self.area_m;
        if self.num_uavs as f64 * disk > limit {
            let dmax = 2.0 * (limit / (self.num_uavs as f64 * std::f64::consts::PI)).sqrt();
            let l = short(self.area_m);
            return Err(err(
                "d_min_m",
                format!(
                    "cannot place {} UAVs at ≥ {} m apart in an area of {l} m × {l} m; \
                     must be in [0, {}] for this num_uavs and area_m",
                    self.num_uavs,
                    short(self.d_min_m),
                    short((dmax * 1e3).floor() / 1e3)
                ),
            ));
        }
        Ok(())
    }

    /// Estimated bytes [`super::Env::new`] allocates for this config: the
    /// observations (`[M, 2, G, G]` maps, `[M, F]` features), the bit maps and
    /// stamps, per-UAV and per-user state, tasks and the spatial grids.
    pub fn world_bytes(&self) -> f64 {
        let (m, n) = (self.num_uavs as f64, self.num_users as f64);
        let o = &self.obs;
        let g = o.grid_size as f64;
        let (k, u) = (o.num_neighbours as f64, o.max_users as f64);
        let maps = m * 2.0 * g * g * 4.0;
        let bits = 2.0 * m * g * (o.grid_size.div_ceil(64) as f64) * 8.0;
        let stamps = if o.map_memory_slots.is_some() {
            2.0 * m * g * g * 4.0
        } else {
            0.0
        };
        let per_uav = m * (self.feature_dim() as f64 * 4.0 + (u + 1.0) + 9.0 * k + 8.0 * u + 400.0);
        let per_user = n * 80.0 + n * self.tasks.per_user_max as f64 * 16.0;
        let state = self.global_state_dim() as f64 * 4.0;
        let grids = 2.0 * 65_536.0 * 16.0;
        maps + bits + stamps + per_uav + per_user + state + grids
    }

    /// The simulator's memory alone (`simulate`, a heuristic's `eval`).
    pub fn memory_estimate(&self) -> MemoryEstimate {
        MemoryEstimate {
            world: self.world_bytes(),
            ..MemoryEstimate::default()
        }
    }

    /// E_ref = M·(P_h + P_f·V_max)·Δt, J: the swarm's per-slot energy budget (SPEC §1).
    pub fn e_ref_j(&self) -> f64 {
        self.num_uavs as f64 * (self.p_hover_w + self.p_fly_w * self.v_max_mps) * self.dt_s
    }

    /// F, the length of one UAV's feature vector: 5 + (5 or 3)·K + 4·U_max (SPEC §2),
    /// plus 4 with `obs.unvisited_direction` ([`FeatureLayout::dim`]).
    pub fn feature_dim(&self) -> usize {
        self.obs.layout().dim()
    }

    /// Length of the global state: 4M + 3N (SPEC §2).
    pub fn global_state_dim(&self) -> usize {
        4 * self.num_uavs + 3 * self.num_users
    }

    /// Parses an env section (a JSON object) over the defaults, naming the bad field on error.
    pub fn from_json_value(v: &Value) -> Result<EnvConfig, ConfigError> {
        let mut merged = serde_json::to_value(EnvConfig::default()).expect("default serialises");
        overlay_json(&mut merged, v);
        let cfg: EnvConfig = from_value_named(merged, "env")?;
        cfg.validate()?;
        Ok(cfg)
    }
}

/// `user` laid over `base`: objects are merged key by key (a key `base` lacks is
/// added, for serde to refuse as an unknown field), anything else is replaced.
pub fn overlay_json(base: &mut Value, user: &Value) {
    match (base, user) {
        (Value::Object(b), Value::Object(u)) => {
            for (k, v) in u {
                match b.get_mut(k) {
                    Some(old) => overlay_json(old, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, u) => *b = u.clone(),
    }
}

/// Deserialises `v` as `T` once; an unknown field or a wrong type is named by its
/// full dotted path from serde's own path ([`serde_path_to_error`]), under `root`
/// (`env` gives `env.obs.max_users`; "" for a whole config, whose own type error
/// is `<config>`). Numbers in the message are short ([`shorten_numbers`]).
pub fn from_value_named<T: serde::de::DeserializeOwned>(
    v: Value,
    root: &str,
) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let field = match (root, path.as_str()) {
            ("", ".") => "<config>".to_string(),
            (r, ".") => r.to_string(),
            ("", p) => p.to_string(),
            (r, p) => format!("{r}.{p}"),
        };
        ConfigError {
            field,
            message: shorten_numbers(&e.into_inner().to_string()),
        }
    })
}
