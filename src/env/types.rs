//! Public data types of the environment API: actions, observations, graph, infos.

use ndarray::{Array1, Array2, Array4};
use serde::Serialize;

/// One UAV's action (paper §III-A "Possible actions").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Action {
    /// Move (Δx, Δy) in [−1, 1]² (clipped; NaN → 0), scaled by V_max·Δt, norm clipped.
    pub mv: [f32; 2],
    /// 0 = serve nobody; j ≥ 1 = the user in slot j of this UAV's observation.
    /// A slot without a user (mask false) is treated as 0.
    pub serve: usize,
}

/// Marker for an empty user slot in [`crate::env::Env::slot_users`].
pub const NO_USER: usize = usize::MAX;

/// All UAVs' observations at q(t) (SPEC §2), preallocated and overwritten each slot.
#[derive(Debug, Clone)]
pub struct Observations {
    /// `[M, F]`, F = 5 + (5|3)·K + 4·U_max (57 at defaults): own (x/L, y/L, b/b0,
    /// R_cov/L, R_com/L); K neighbour blocks (dx/R_com, dy/R_com, d/R_com, b_j/b0,
    /// present; dx, dy dropped if `obs.neighbour_offset = false`); U_max user blocks
    /// (dx/R_cov, dy/R_cov, remaining/U_n_max, present). Absent blocks are zeros.
    pub feats: Array2<f32>,
    /// `[M, 2, G, G]`, indexed `[m, channel, row = y cell, col = x cell]` (see `obs.map_frame`).
    pub maps: Array4<f32>,
    /// `[M, U_max + 1]`: slot 0 (serve nobody) always true; slot j true iff user slot j is filled.
    pub action_mask: Array2<bool>,
    /// `[4M + 3N]`: per UAV (x/L, y/L, b/b0, active), then per user (x/L, y/L,
    /// remaining/U_n_max) — for centralised critics only.
    pub global_state: Array1<f32>,
}

/// The communication graph of a slot: each active UAV's K nearest active
/// neighbours within R_com after link drops, at the observation positions.
#[derive(Debug, Clone)]
pub struct CommGraph {
    /// `[M, K]` neighbour indices, nearest first; padding = the UAV's own index.
    pub neighbours: Array2<usize>,
    /// `[M, K]` true where `neighbours` holds a real neighbour.
    pub mask: Array2<bool>,
}

/// What happened to one UAV in the last slot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct UavInfo {
    /// Whether the UAV was active (not grounded) during the slot.
    pub active: bool,
    /// Hover energy E_h, J (eq. 13).
    pub e_hover: f64,
    /// Flying energy E_f, J (eq. 14).
    pub e_fly: f64,
    /// Receive energy E_r, J (eq. 12).
    pub e_rx: f64,
    /// Processing energy E_p, J (eq. 15).
    pub e_proc: f64,
    /// Penalised this slot (border or distance rule).
    pub penalized: bool,
    /// Its move would have left the area: it stayed put.
    pub border: bool,
    /// It ended the slot closer than d_min to another UAV.
    pub collision: bool,
    /// User id it picked (None = nobody).
    pub serve: Option<usize>,
    /// User id whose task it processed (None if it picked nobody or lost the conflict).
    pub served: Option<usize>,
    /// S of the processed task, bits.
    pub task_bits: Option<f64>,
    /// C·S of the processed task, cycles.
    pub task_cycles: Option<f64>,
    /// Rate of the processed task's link, bit/s (eq. 10).
    pub rate_bps: Option<f64>,
    /// Its reward (eq. 19 under `reward.scale`, `reward.credit`, plus the shaping
    /// terms `reward.new_cell_bonus`·`new_cells` − `abandon_charge`).
    pub reward: f64,
    /// Map cells its own coverage newly marked at q(t+1) (what `reward.new_cell_bonus` pays per cell).
    pub new_cells: u32,
    /// `reward.abandon_penalty` charged this slot (None = no charge).
    pub abandon_charge: Option<f64>,
}

/// Swarm totals of the last slot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SlotInfo {
    /// Slot index t of the slot just played.
    pub t: usize,
    /// E_total(t), J (eq. 16).
    pub e_total: f64,
    /// L_pt(t), tasks processed (eq. 17).
    pub processed: usize,
    /// Unordered UAV pairs closer than d_min after the move.
    pub collisions: usize,
    /// UAVs whose move would have left the area.
    pub border_violations: usize,
}

/// Whether the episode ended with the last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepOutcome {
    /// All tasks processed.
    pub terminated: bool,
    /// T slots played (SPEC: treat as terminal too, no bootstrap).
    pub truncated: bool,
}

impl StepOutcome {
    /// Either flag.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// One UAV's energy over an episode, J.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EnergySplit {
    /// Hovering, J.
    pub hover: f64,
    /// Flying, J.
    pub fly: f64,
    /// Receiving, J.
    pub receive: f64,
    /// Processing, J.
    pub process: f64,
}

impl EnergySplit {
    /// Sum of the four parts, J.
    pub fn total(&self) -> f64 {
        self.hover + self.fly + self.receive + self.process
    }
}

/// Episode metrics of SPEC §1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    /// Slots played.
    pub slots: usize,
    /// Σ_t Σ_m r_m(t).
    pub return_sum: f64,
    /// Σ_t γ^t Σ_m r_m(t).
    pub return_discounted: f64,
    /// Σ_t γ^t Σ_m of eq. 19's reward alone (under `reward.scale` and
    /// `reward.credit`), without the shaping terms `reward.new_cell_bonus` and
    /// `reward.abandon_penalty`: the paper's Fig. 6 quantity.
    pub return_eq19_discounted: f64,
    /// return_sum / M.
    pub return_per_uav: f64,
    /// Tasks processed.
    pub processed: usize,
    /// L_total = Σ_n U_n.
    pub tasks_total: usize,
    /// 100·processed/tasks_total.
    pub processed_pct: f64,
    /// Unordered collision pairs summed over slots.
    pub collisions: usize,
    /// UAV-slots with a refused border move.
    pub border_violations: usize,
    /// Tasks left at the end held by users that never lay within R_cov of an
    /// active UAV at the start of a slot: tasks lost to search, not to service.
    pub unreached_tasks: usize,
    /// Σ E_total, J.
    pub energy_j: f64,
    /// energy_j / processed (None when nothing was processed).
    pub energy_per_task_j: Option<f64>,
    /// Swarm energy split, J.
    pub energy_split: EnergySplit,
    /// Per-UAV energy split, `[M]`.
    pub uav_energy: Vec<EnergySplit>,
}
