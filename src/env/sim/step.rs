//! One slot of [`Env`] (SPEC §1 "Slot order"), one function per phase: the UAVs'
//! choices are associated and their tasks offloaded and processed at q(t), the UAVs
//! move to q(t+1) where the border and distance rules are judged, energy and the
//! reward are charged, users move, and the maps and observations are rebuilt at
//! q(t+1). Scratch buffers are fields of [`Env`]: no phase allocates.

// The state is struct-of-arrays indexed by UAV/user id; index loops read best.
#![allow(clippy::needless_range_loop)]

use super::{draw_velocity, Env, NONE};
use crate::env::config::{MobilityModel, MoveClip, RewardCredit, RewardScale};
use crate::env::physics as ph;
use crate::env::types::*;
use rand::Rng;

impl Env {
    /// Plays slot t (SPEC §1 "Slot order"): offload and process at q(t) (conflicts
    /// to the best rate), move UAVs (border rule), check d_min, charge energy,
    /// reward (eq. 19), move users, then build the graph, maps and observations at
    /// q(t+1). `actions` is `[M]`; grounded UAVs' actions are ignored.
    ///
    /// Panics if the episode is over (call [`Env::reset`]) or `actions.len() != M`.
    pub fn step(&mut self, actions: &[Action]) -> StepOutcome {
        assert!(!self.done, "step after the episode ended; call reset");
        assert_eq!(actions.len(), self.m, "one action per UAV");
        self.associate(actions);
        let processed = self.offload_and_process();
        let border = self.move_uavs(actions);
        let collisions = self.judge_distances();
        let (e_total, psi_sum) = self.charge_energy();
        let r_sum = self.assign_rewards(psi_sum);
        self.move_users();
        let slot = SlotInfo {
            t: self.t,
            e_total,
            processed,
            collisions,
            border_violations: border,
        };
        let outcome = self.close_slot(slot, r_sum);
        self.observe_next_slot();
        self.shape_rewards();
        outcome
    }

    /// Association (SPEC §1; constraints b–d, g): each active UAV's choice
    /// `serve = j` picks the user in its observation slot j − 1; a user chosen by
    /// several UAVs goes to the best rate (eq. 10) at q(t). Clears `infos`.
    pub(super) fn associate(&mut self, actions: &[Action]) {
        let cfg = &self.cfg;
        let h = cfg.altitude_m;
        for m in 0..self.m {
            self.infos[m] = UavInfo {
                active: self.active[m],
                ..UavInfo::default()
            };
            if !self.active[m] {
                continue;
            }
            let j = actions[m].serve;
            if j == 0 || j > self.slot_count[m] {
                continue;
            }
            let u = self.slot_users[[m, j - 1]];
            self.infos[m].serve = Some(u);
            let d2 = ph::distance3_sq(
                self.user_x[u] - self.uav_x[m],
                self.user_y[u] - self.uav_y[m],
                h,
            );
            let r = ph::rate_bps(cfg.bandwidth_hz, cfg.p_user_w, self.g0, self.noise_w, d2);
            if self.claim[u] == NONE {
                self.claim[u] = m as u32;
                self.claim_rate[u] = r;
                self.touched.push(u as u32);
            } else if r > self.claim_rate[u] {
                self.claim[u] = m as u32;
                self.claim_rate[u] = r;
            }
        }
    }

    /// Offloading and processing at q(t) (SPEC §1 "Rate"): each winning UAV takes
    /// its user's next task, E_r (eq. 12) and E_p (eq. 15); returns L_pt(t) (eq. 17).
    pub(super) fn offload_and_process(&mut self) -> usize {
        let cfg = &self.cfg;
        let mut processed = 0;
        for &u in &self.touched {
            let u = u as usize;
            let m = self.claim[u] as usize;
            let idx = self.task_offset[u] + (self.tasks_of[u] - self.remaining[u]) as usize;
            let (bits, rate) = (self.task_bits[idx], self.claim_rate[u]);
            let cycles = bits * self.task_cpb[idx];
            let info = &mut self.infos[m];
            info.served = Some(u);
            info.task_bits = Some(bits);
            info.task_cycles = Some(cycles);
            info.rate_bps = Some(rate);
            info.e_rx = ph::receive_energy_j(cfg.p_rx_w, bits, rate);
            info.e_proc = ph::process_energy_j(cfg.kappa_j_per_cycle, cycles);
            self.remaining[u] -= 1;
            self.claim[u] = NONE;
            processed += 1;
        }
        self.touched.clear();
        self.tasks_left -= processed;
        processed
    }

    /// UAV moves to q(t+1) (eq. 2; SPEC §1 "UAV move"; constraints a, f): a move leaving
    /// [0, L]² is not made; E_f (eq. 14) of the move made, E_h (eq. 13) always.
    /// Returns the UAVs whose move was refused.
    pub(super) fn move_uavs(&mut self, actions: &[Action]) -> usize {
        let cfg = &self.cfg;
        let l = cfg.area_m;
        let box_clip = cfg.move_clip == MoveClip::Box;
        let mut border = 0;
        for m in 0..self.m {
            if !self.active[m] {
                continue;
            }
            let [dx, dy] = ph::uav_displacement(actions[m].mv, cfg.v_max_mps, cfg.dt_s, box_clip);
            let (nx, ny) = (self.uav_x[m] + dx, self.uav_y[m] + dy);
            let info = &mut self.infos[m];
            if !(0.0..=l).contains(&nx) || !(0.0..=l).contains(&ny) {
                info.border = true;
                border += 1;
            } else {
                self.uav_x[m] = nx;
                self.uav_y[m] = ny;
                info.e_fly = ph::fly_energy_j(cfg.p_fly_w, (dx * dx + dy * dy).sqrt());
            }
            info.e_hover = ph::hover_energy_j(cfg.p_hover_w, cfg.dt_s);
        }
        border
    }

    /// Distance rule at q(t+1) (eq. 8; SPEC §1 "Collision"; constraint e): marks every
    /// active UAV closer than d_min to another; returns the unordered pairs.
    pub(super) fn judge_distances(&mut self) -> usize {
        let cfg = &self.cfg;
        self.uav_grid.rebuild(&self.uav_x, &self.uav_y, |_| true);
        let dmin2 = cfg.d_min_m * cfg.d_min_m;
        let mut collisions = 0;
        for i in 0..self.m {
            if !self.active[i] {
                continue;
            }
            let (xi, yi) = (self.uav_x[i], self.uav_y[i]);
            let (ux, uy, act) = (&self.uav_x, &self.uav_y, &self.active);
            let infos = &mut self.infos;
            self.uav_grid.for_each_near(xi, yi, cfg.d_min_m, |j| {
                if j > i && act[j] {
                    let (dx, dy) = (ux[j] - xi, uy[j] - yi);
                    if dx * dx + dy * dy < dmin2 {
                        collisions += 1;
                        infos[i].collision = true;
                        infos[j].collision = true;
                    }
                }
            });
        }
        collisions
    }

    /// `reward.scale`'s factors (SPEC §1 "Reward"): (energy, tasks, penalty) =
    /// (1/E_ref, T/L_total, λ/E_ref) when normalised, (1, 1, λ) in the paper's units.
    fn reward_scales(&self) -> (f64, f64, f64) {
        let cfg = &self.cfg;
        match cfg.reward.scale {
            RewardScale::Normalized => (
                1.0 / self.e_ref,
                cfg.num_slots as f64 / self.tasks_total.max(1) as f64,
                cfg.reward.lambda / self.e_ref,
            ),
            RewardScale::Paper => (1.0, 1.0, cfg.reward.lambda),
        }
    }

    /// Energy of slot t (eq. 16) per UAV, the episode's energy split, the battery
    /// (SPEC §1 "Battery": a UAV at 0 is grounded) and each UAV's Ψ_m (eq. 18).
    /// Returns (E_total(t), Σ_m Ψ_m).
    pub(super) fn charge_energy(&mut self) -> (f64, f64) {
        let (w1, w2) = (self.cfg.reward.w1, self.cfg.reward.w2);
        let (e_scale, l_scale, _) = self.reward_scales();
        let mut e_total = 0.0;
        let mut psi_sum = 0.0;
        for m in 0..self.m {
            let info = &mut self.infos[m];
            info.penalized = info.border || info.collision;
            let e = info.e_hover + info.e_fly + info.e_rx + info.e_proc;
            e_total += e;
            let acc = &mut self.acc_energy[m];
            acc.hover += info.e_hover;
            acc.fly += info.e_fly;
            acc.receive += info.e_rx;
            acc.process += info.e_proc;
            if info.active {
                self.battery[m] -= e;
                if self.battery[m] <= 0.0 {
                    self.battery[m] = 0.0;
                    self.active[m] = false;
                }
            }
            let lm = if info.served.is_some() { 1.0 } else { 0.0 };
            self.psi[m] = w1 * e * e_scale - w2 * lm * l_scale;
            psi_sum += self.psi[m];
        }
        (e_total, psi_sum)
    }

    /// The reward (eq. 19): −Ψ (the swarm's, or M·Ψ_m with `reward.credit = own`)
    /// minus the penalty if the UAV broke a border or distance rule. Returns Σ_m r_m.
    pub(super) fn assign_rewards(&mut self, psi_sum: f64) -> f64 {
        let (_, _, penalty) = self.reward_scales();
        let mut r_sum = 0.0;
        for m in 0..self.m {
            let pen = if self.infos[m].penalized {
                penalty
            } else {
                0.0
            };
            let r = match self.cfg.reward.credit {
                RewardCredit::Team => -psi_sum - pen,
                RewardCredit::Own => -(self.m as f64) * self.psi[m] - pen,
            };
            self.rewards[m] = r;
            self.infos[m].reward = r;
            r_sum += r;
        }
        r_sum
    }

    /// Users move (eq. 1; SPEC §1 "User mobility"): a random turn with probability
    /// `mobility.turn_prob`, then a step of Δt with a simple bounce at the borders.
    pub(super) fn move_users(&mut self) {
        let cfg = &self.cfg;
        let (dt, l) = (cfg.dt_s, cfg.area_m);
        for u in 0..self.n {
            if cfg.mobility.model == MobilityModel::RandomTurn
                && self.mobility_rng.random::<f64>() < cfg.mobility.turn_prob
            {
                let (vx, vy) = draw_velocity(&mut self.mobility_rng, cfg);
                self.user_vx[u] = vx;
                self.user_vy[u] = vy;
            }
            self.user_x[u] += self.user_vx[u] * dt;
            self.user_y[u] += self.user_vy[u] * dt;
            ph::bounce(&mut self.user_x[u], &mut self.user_vx[u], l);
            ph::bounce(&mut self.user_y[u], &mut self.user_vy[u], l);
        }
    }

    /// Book-keeping: the episode's accumulators and `slot`, then t + 1 and the
    /// episode end (SPEC §1 "Episode end": all tasks processed, or T slots).
    pub(super) fn close_slot(&mut self, slot: SlotInfo, r_sum: f64) -> StepOutcome {
        let cfg = &self.cfg;
        self.acc_return += r_sum;
        self.acc_disc += cfg.gamma.powi(self.t as i32) * r_sum;
        self.acc_disc_eq19 += cfg.gamma.powi(self.t as i32) * r_sum;
        self.acc_processed += slot.processed;
        self.acc_collisions += slot.collisions;
        self.acc_border += slot.border_violations;
        self.slot_info = slot;
        self.t += 1;
        let terminated = self.tasks_left == 0;
        let truncated = !terminated && self.t >= cfg.num_slots;
        self.done = terminated || truncated;
        self.terminations.iter_mut().for_each(|x| *x = terminated);
        self.truncations.iter_mut().for_each(|x| *x = truncated);
        StepOutcome {
            terminated,
            truncated,
        }
    }

    /// The faults of slot t+1 (SPEC §1 "Faults"), then graph, map marking and
    /// sharing and observations at q(t+1) (SPEC §2); each UAV's newly marked cells
    /// into its `infos`.
    pub(super) fn observe_next_slot(&mut self) {
        if self.t < self.cfg.num_slots {
            self.apply_faults();
        }
        self.refresh_view();
        for m in 0..self.m {
            self.infos[m].new_cells = self.new_cells[m];
        }
    }

    /// The shaping terms beyond eq. 19 (docs/TUNING.md), added to the rewards and
    /// to the shaped returns (not to the eq. 19 return): `reward.new_cell_bonus` per
    /// cell the UAV's own coverage marked at q(t+1), and `reward.abandon_penalty`
    /// per task left with the user it served last once that user lies outside R_cov.
    pub(super) fn shape_rewards(&mut self) {
        let r_before = self.rewards.iter().sum::<f64>();
        let (bonus, abandon) = (
            self.cfg.reward.new_cell_bonus,
            self.cfg.reward.abandon_penalty,
        );
        if bonus > 0.0 {
            // Exploration shaping (docs/TUNING.md): cells marked at q(t+1) by own coverage.
            for m in 0..self.m {
                let b = bonus * self.new_cells[m] as f64;
                self.rewards[m] += b;
                self.infos[m].reward += b;
            }
        }
        if abandon > 0.0 {
            // Service shaping (docs/TUNING.md): the last served user, left unfinished at q(t+1).
            let rcov = self.cfg.r_cov_m;
            for m in 0..self.m {
                if let Some(u) = self.infos[m].served {
                    self.ward[m] = u;
                }
                let u = self.ward[m];
                if u == NO_USER {
                    continue;
                }
                let left = self.remaining[u];
                if left == 0 || !self.active[m] {
                    self.ward[m] = NO_USER;
                } else if !ph::covered(
                    self.user_x[u] - self.uav_x[m],
                    self.user_y[u] - self.uav_y[m],
                    rcov,
                ) {
                    let p = abandon * left as f64;
                    self.rewards[m] -= p;
                    self.infos[m].reward -= p;
                    self.infos[m].abandon_charge = Some(p);
                    self.ward[m] = NO_USER;
                }
            }
        }
        if bonus > 0.0 || abandon > 0.0 {
            let extra = self.rewards.iter().sum::<f64>() - r_before;
            self.acc_return += extra;
            self.acc_disc += self.cfg.gamma.powi(self.t as i32 - 1) * extra;
        }
    }
}
