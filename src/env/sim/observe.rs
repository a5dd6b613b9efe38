//! The observation writer of [`Env`] (SPEC §2): map marking and sharing, the
//! feature rows (by [`FeatureLayout`](crate::env::FeatureLayout)), action masks and the
//! 2×G×G maps in the configured frame. Called once per slot by `Env::refresh_view`.

// The state is struct-of-arrays indexed by UAV/user id; index loops read best.
#![allow(clippy::needless_range_loop)]

use super::{insert_top, Env};
use crate::env::config::{MapFrame, UnvisitedTarget};
use crate::env::physics as ph;
use crate::env::types::NO_USER;

impl Env {
    /// Each active UAV marks the cells whose centre lies within R_cov, then ORs in
    /// its graph neighbours' maps (one hop per slot; SPEC §2 map sharing).
    pub(super) fn update_maps(&mut self) {
        let (g, w, rw, c) = (self.g, self.words, self.row_words, self.cell_m);
        let r = self.cfg.r_cov_m;
        self.new_cells.fill(0);
        self.map_update += 1;
        let stamp = self.map_update;
        let memory = self
            .cfg
            .obs
            .map_memory_slots
            .map(|n| n.min(u32::MAX as usize) as u32);
        if let Some(n) = memory {
            self.expire_marks(stamp, n);
        }
        let gg = g * g;
        for m in 0..self.m {
            if !self.active[m] {
                continue;
            }
            let (x, y) = (self.uav_x[m], self.uav_y[m]);
            let lo = |v: f64| (((v - r) / c - 0.5).ceil().max(0.0)) as usize;
            let hi = |v: f64| ((((v + r) / c - 0.5).floor()).min(g as f64 - 1.0)).max(-1.0);
            let (x0, x1, y0, y1) = (lo(x), hi(x), lo(y), hi(y));
            if x1 < 0.0 || y1 < 0.0 {
                continue;
            }
            let bits = &mut self.visited[m * w..(m + 1) * w];
            let mut fresh = 0;
            for iy in y0..=y1 as usize {
                let cy = (iy as f64 + 0.5) * c;
                for ix in x0..=x1 as usize {
                    let cx = (ix as f64 + 0.5) * c;
                    if ph::covered(cx - x, cy - y, r) {
                        let (word, bit) = (&mut bits[iy * rw + ix / 64], 1u64 << (ix % 64));
                        fresh += u32::from(*word & bit == 0);
                        *word |= bit;
                        if memory.is_some() {
                            self.seen_at[m * gg + iy * g + ix] = stamp;
                        }
                    }
                }
            }
            self.new_cells[m] = fresh;
        }
        self.visited_prev.copy_from_slice(&self.visited);
        if memory.is_some() {
            self.seen_prev.copy_from_slice(&self.seen_at);
        }
        for i in 0..self.m {
            if !self.active[i] {
                continue;
            }
            for s in 0..self.k {
                if !self.graph.mask[[i, s]] {
                    break;
                }
                let j = self.graph.neighbours[[i, s]];
                for q in 0..w {
                    self.visited[i * w + q] |= self.visited_prev[j * w + q];
                }
                if memory.is_some() {
                    // A shared mark keeps its stamp: the newer of the two.
                    for c in 0..gg {
                        let v = self.seen_prev[j * gg + c];
                        let mine = &mut self.seen_at[i * gg + c];
                        *mine = (*mine).max(v);
                    }
                }
            }
        }
    }

    /// `obs.map_memory_slots` = n: clears the mark of every cell an active UAV's map
    /// last marked at update ≤ stamp − n, before this update marks and shares.
    pub(super) fn expire_marks(&mut self, stamp: u32, n: u32) {
        let (g, w, rw) = (self.g, self.words, self.row_words);
        let gg = g * g;
        for m in 0..self.m {
            if !self.active[m] {
                continue;
            }
            let bits = &mut self.visited[m * w..(m + 1) * w];
            for iy in 0..g {
                for ix in 0..g {
                    let s = self.seen_at[m * gg + iy * g + ix];
                    if s > 0 && stamp - s >= n {
                        bits[iy * rw + ix / 64] &= !(1u64 << (ix % 64));
                    }
                }
            }
        }
    }

    /// Writes feats, maps, action masks, the user-slot table and the global state.
    pub(super) fn build_observations(&mut self) {
        let cfg = &self.cfg;
        let l = cfg.area_m;
        let (rcov, rcom, b0) = (cfg.r_cov_m, cfg.r_com_m, cfg.battery_j);
        let un_max = cfg.tasks.per_user_max as f64;
        let offset = cfg.obs.neighbour_offset;
        let layout = cfg.obs.layout();
        let per_nb = layout.per_neighbour;
        let (ux, uy, rem) = (&self.user_x, &self.user_y, &self.remaining);
        self.user_grid.rebuild(ux, uy, |u| rem[u] > 0);
        for m in 0..self.m {
            let (x, y) = (self.uav_x[m], self.uav_y[m]);
            let mut row = self.obs.feats.row_mut(m);
            let row = row.as_slice_mut().expect("contiguous rows");
            row.iter_mut().for_each(|v| *v = 0.0);
            row[0] = (x / l) as f32;
            row[1] = (y / l) as f32;
            row[2] = (self.battery[m] / b0) as f32;
            row[3] = (rcov / l) as f32;
            row[4] = (rcom / l) as f32;
            for s in 0..self.k {
                if !self.graph.mask[[m, s]] {
                    break;
                }
                let j = self.graph.neighbours[[m, s]];
                let (dx, dy) = (self.uav_x[j] - x, self.uav_y[j] - y);
                let d = (dx * dx + dy * dy).sqrt();
                let o = layout.neighbour(s);
                let blk = &mut row[o..o + per_nb];
                if offset {
                    blk[0] = (dx / rcom) as f32;
                    blk[1] = (dy / rcom) as f32;
                }
                let b = per_nb - 3;
                blk[b] = (d / rcom) as f32;
                blk[b + 1] = (self.battery[j] / b0) as f32;
                blk[b + 2] = 1.0;
            }
            // The U_max nearest covered users that still have tasks (horizontal distance).
            self.best.clear();
            if self.active[m] {
                let (best, reached) = (&mut self.best, &mut self.reached);
                let umax = self.umax;
                self.user_grid.for_each_near(x, y, rcov, |u| {
                    let (dx, dy) = (ux[u] - x, uy[u] - y);
                    if ph::covered(dx, dy, rcov) {
                        reached[u] = true;
                        insert_top(best, umax, (dx * dx + dy * dy, u));
                    }
                });
            }
            self.slot_count[m] = self.best.len();
            self.obs.action_mask[[m, 0]] = true;
            for s in 0..self.umax {
                if let Some(&(_, u)) = self.best.get(s) {
                    let o = layout.user(s);
                    row[o] = ((ux[u] - x) / rcov) as f32;
                    row[o + 1] = ((uy[u] - y) / rcov) as f32;
                    row[o + 2] = (rem[u] as f64 / un_max) as f32;
                    row[o + 3] = 1.0;
                    self.slot_users[[m, s]] = u;
                    self.obs.action_mask[[m, s + 1]] = true;
                } else {
                    self.slot_users[[m, s]] = NO_USER;
                    self.obs.action_mask[[m, s + 1]] = false;
                }
            }
            if cfg.obs.unvisited_direction {
                // Nearest unvisited cell centre of m's own map (docs/TUNING.md); with the
                // Voronoi target, the nearest one no graph neighbour is nearer to.
                let nbs = &mut self.nb_offsets;
                nbs.clear();
                if cfg.obs.unvisited_target == UnvisitedTarget::Voronoi {
                    for s in 0..self.k {
                        if !self.graph.mask[[m, s]] {
                            break;
                        }
                        let j = self.graph.neighbours[[m, s]];
                        nbs.push((self.uav_x[j] - x, self.uav_y[j] - y));
                    }
                }
                let (g, rw, c) = (self.g, self.row_words, self.cell_m);
                let bits = &self.visited[m * self.words..(m + 1) * self.words];
                // With `unvisited_gain` μ > 0 a cell's key is d − μ·c·n (n = unvisited cells
                // within `unvisited_gain_radius` of it), else d² (the nearest).
                let (mu, gr) = (cfg.obs.unvisited_gain, cfg.obs.unvisited_gain_radius);
                let pull = mu * c;
                let max_pull = pull * ((2 * gr + 1) * (2 * gr + 1)) as f64;
                // Best (key, iy, ix) over unvisited cells, and over those no neighbour is
                // nearer to; ties go to the first cell in row-major order. Rows are walked
                // outward from the UAV's and a side stops once no cell of its rows can beat
                // both bests; within a row only the unvisited bits are visited.
                let mut any = (f64::INFINITY, 0, 0);
                let mut own = any;
                let lt = |a: (f64, usize, usize), b: (f64, usize, usize)| {
                    a.0 < b.0 || (a.0 == b.0 && (a.1, a.2) < (b.1, b.2))
                };
                let iy0 = ((y / c) as usize).min(g - 1) as isize;
                for (start, step) in [(iy0, -1isize), (iy0 + 1, 1)] {
                    let mut iy = start;
                    while (0..g as isize).contains(&iy) {
                        let iyu = iy as usize;
                        iy += step;
                        let cy = (iyu as f64 + 0.5) * c - y;
                        let bound = if mu == 0.0 {
                            cy * cy
                        } else {
                            cy.abs() - max_pull
                        };
                        if bound > any.0 && bound > own.0 {
                            break;
                        }
                        let row = &bits[iyu * rw..(iyu + 1) * rw];
                        for (wi, &word) in row.iter().enumerate() {
                            let valid = if (wi + 1) * 64 <= g {
                                u64::MAX
                            } else {
                                (1u64 << (g - wi * 64)) - 1
                            };
                            let mut free = !word & valid;
                            while free != 0 {
                                let ix = wi * 64 + free.trailing_zeros() as usize;
                                free &= free - 1;
                                let cx = (ix as f64 + 0.5) * c - x;
                                let d2 = cx * cx + cy * cy;
                                let key = if mu == 0.0 {
                                    d2
                                } else {
                                    // Skip the count when even a full block cannot beat
                                    // both bests (exact: such a cell never wins).
                                    let d = d2.sqrt();
                                    if d - max_pull > any.0 && d - max_pull > own.0 {
                                        continue;
                                    }
                                    ph::unvisited_key(
                                        d,
                                        pull,
                                        unvisited_near(bits, rw, g, ix, iyu, gr),
                                    )
                                };
                                let cand = (key, iyu, ix);
                                if lt(cand, any) {
                                    any = cand;
                                }
                                if lt(cand, own) && !ph::nearer_to_a_neighbour(cx, cy, nbs) {
                                    own = cand;
                                }
                            }
                        }
                    }
                }
                let best = if own.0.is_finite() { own } else { any };
                let o = layout.nav();
                if best.0.is_finite() {
                    let (bx, by) = ((best.2 as f64 + 0.5) * c - x, (best.1 as f64 + 0.5) * c - y);
                    let d = (bx * bx + by * by).sqrt().max(1e-9);
                    row[o] = (bx / d) as f32;
                    row[o + 1] = (by / d) as f32;
                    row[o + 2] = (d / l) as f32;
                    row[o + 3] = 1.0;
                }
            }
            let sensed = cfg.obs.sensed_users;
            if sensed > 0 && self.active[m] {
                // The S nearest users with tasks left outside R_cov, within R_sense.
                let rs = cfg.obs.sensing_radius_m;
                let best = &mut self.best;
                best.clear();
                self.user_grid.for_each_near(x, y, rs, |u| {
                    let (dx, dy) = (ux[u] - x, uy[u] - y);
                    if !ph::covered(dx, dy, rcov) && ph::covered(dx, dy, rs) {
                        insert_top(best, sensed, (dx * dx + dy * dy, u));
                    }
                });
                for (s, &(_, u)) in best.iter().enumerate() {
                    let o = layout.sensed(s);
                    row[o] = ((ux[u] - x) / rs) as f32;
                    row[o + 1] = ((uy[u] - y) / rs) as f32;
                    row[o + 2] = (rem[u] as f64 / un_max) as f32;
                    row[o + 3] = 1.0;
                }
            }
        }
        // Global state (SPEC §2).
        let gs = self.obs.global_state.as_slice_mut().expect("contiguous");
        for m in 0..self.m {
            gs[4 * m] = (self.uav_x[m] / l) as f32;
            gs[4 * m + 1] = (self.uav_y[m] / l) as f32;
            gs[4 * m + 2] = (self.battery[m] / b0) as f32;
            gs[4 * m + 3] = if self.active[m] { 1.0 } else { 0.0 };
        }
        let o = 4 * self.m;
        for u in 0..self.n {
            gs[o + 3 * u] = (ux[u] / l) as f32;
            gs[o + 3 * u + 1] = (uy[u] / l) as f32;
            gs[o + 3 * u + 2] = (rem[u] as f64 / un_max) as f32;
        }
        self.write_maps();
    }

    /// The 2×G×G map of each UAV in the configured frame (SPEC §2), row by row
    /// from the row-padded bitset.
    pub(super) fn write_maps(&mut self) {
        let (g, w, rw) = (self.g, self.words, self.row_words);
        let frame = self.cfg.obs.map_frame;
        let maps = self.obs.maps.as_slice_mut().expect("contiguous");
        let bit = |row: &[u64], ix: usize| ((row[ix / 64] >> (ix % 64)) & 1) as f32;
        for m in 0..self.m {
            let bits = &self.visited[m * w..(m + 1) * w];
            let cell = |v: f64| ((v / self.cell_m) as isize).clamp(0, g as isize - 1) as usize;
            let (cx, cy) = (cell(self.uav_x[m]), cell(self.uav_y[m]));
            let base = m * 2 * g * g;
            let (ch0, ch1) = maps[base..base + 2 * g * g].split_at_mut(g * g);
            match frame {
                MapFrame::Absolute => {
                    for iy in 0..g {
                        let row = &bits[iy * rw..(iy + 1) * rw];
                        let out = &mut ch0[iy * g..(iy + 1) * g];
                        for (ix, v) in out.iter_mut().enumerate() {
                            *v = bit(row, ix);
                        }
                    }
                    ch1.fill(0.0);
                    ch1[cy * g + cx] = 1.0;
                }
                MapFrame::Ego if rw == 1 => {
                    // G ≤ 64: build each window row as a u64 and expand it with a LUT.
                    let half = g / 2;
                    let lo = half.saturating_sub(cx);
                    let hi = (g + half - cx).min(g);
                    let inside = low_mask(hi) & !low_mask(lo);
                    let outside = low_mask(g) & !inside;
                    let shift = (lo + cx) as isize - half as isize; // ax of window column lo
                    for wy in 0..g {
                        let (r0, r1) = (
                            &mut ch0[wy * g..(wy + 1) * g],
                            &mut ch1[wy * g..(wy + 1) * g],
                        );
                        if cy + wy < half || cy + wy - half >= g {
                            r0.fill(1.0);
                            r1.fill(1.0);
                            continue;
                        }
                        let word = bits[cy + wy - half];
                        let moved = if shift >= 0 {
                            word >> shift
                        } else {
                            word << -shift
                        };
                        let win = ((moved << lo) & inside) | outside;
                        expand_bits(r0, win);
                        expand_bits(r1, outside);
                    }
                }
                MapFrame::Ego => {
                    let half = g / 2;
                    for wy in 0..g {
                        let ay = cy as isize + wy as isize - half as isize;
                        for wx in 0..g {
                            let ax = cx as isize + wx as isize - half as isize;
                            let outside = ax < 0 || ay < 0 || ax >= g as isize || ay >= g as isize;
                            let v = outside || {
                                let row = &bits[ay as usize * rw..];
                                bit(row, ax as usize) == 1.0
                            };
                            ch0[wy * g + wx] = if v { 1.0 } else { 0.0 };
                            ch1[wy * g + wx] = if outside { 1.0 } else { 0.0 };
                        }
                    }
                }
            }
        }
    }
}

/// Bits 0..n set (n ≤ 64).
pub(super) fn low_mask(n: usize) -> u64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

/// Byte → 8 floats (bit i → 0.0/1.0).
static BYTE_LUT: [[f32; 8]; 256] = {
    let mut t = [[0.0f32; 8]; 256];
    let mut b = 0;
    while b < 256 {
        let mut i = 0;
        while i < 8 {
            if (b >> i) & 1 == 1 {
                t[b][i] = 1.0;
            }
            i += 1;
        }
        b += 1;
    }
    t
};

/// Writes bit i of `bits` as 0.0/1.0 into `out[i]` (`out.len()` ≤ 64).
#[inline]
pub(super) fn expand_bits(out: &mut [f32], bits: u64) {
    let mut chunks = out.chunks_exact_mut(8);
    let mut i = 0;
    for chunk in &mut chunks {
        let b = ((bits >> (8 * i)) & 0xff) as usize;
        let chunk: &mut [f32; 8] = chunk.try_into().expect("8 floats");
        *chunk = BYTE_LUT[b];
        i += 1;
    }
    for (j, v) in chunks.into_remainder().iter_mut().enumerate() {
        *v = ((bits >> (8 * i + j)) & 1) as f32;
    }
}

/// Unvisited cells of a row-padded bitset map (`rw` words per row, `g` cells a side,
/// bit set = visited) within Chebyshev distance `r` of cell `(ix, iy)`, itself included.
pub(super) fn unvisited_near(
    bits: &[u64],
    rw: usize,
    g: usize,
    ix: usize,
    iy: usize,
    r: usize,
) -> u32 {
    let (x0, x1) = (ix.saturating_sub(r), (ix + r).min(g - 1));
    let (y0, y1) = (iy.saturating_sub(r), (iy + r).min(g - 1));
    let mut n = 0;
    for row in bits[y0 * rw..(y1 + 1) * rw].chunks_exact(rw) {
        for (wi, &word) in row.iter().enumerate().take(x1 / 64 + 1).skip(x0 / 64) {
            let lo = x0.max(wi * 64) - wi * 64;
            let hi = x1.min(wi * 64 + 63) - wi * 64;
            let mask = (u64::MAX >> (63 - hi)) & (u64::MAX << lo);
            n += (!word & mask).count_ones();
        }
    }
    n
}
