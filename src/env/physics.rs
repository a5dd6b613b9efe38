//! The equations of paper §II as plain functions (f64, SI units).

/// dB → linear ratio: 10^(dB/10). G0 = −50 dB → 1e−5.
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// dBm → W: 10^((dBm − 30)/10). σ² = −90 dBm → 1e−12 W.
pub fn dbm_to_watts(dbm: f64) -> f64 {
    10f64.powf((dbm - 30.0) / 10.0)
}

/// Squared 3-D UAV–user distance d², m² (eq. 4 with H; used by the channel).
pub fn distance3_sq(dx: f64, dy: f64, altitude_m: f64) -> f64 {
    dx * dx + dy * dy + altitude_m * altitude_m
}

/// Coverage indicator δ (eq. 3), judged on the horizontal distance (SPEC §1).
pub fn covered(dx: f64, dy: f64, r_cov_m: f64) -> bool {
    dx * dx + dy * dy <= r_cov_m * r_cov_m
}

/// True if the point at offset (cx, cy) from a UAV is nearer to one of its
/// neighbours (offsets `nbs`, same frame) than to it: |c − n|² < |c|², i.e.
/// c·n > |n|²/2. The Voronoi test of `obs.unvisited_target = "voronoi"`.
pub fn nearer_to_a_neighbour(cx: f64, cy: f64, nbs: &[(f64, f64)]) -> bool {
    nbs.iter()
        .any(|&(nx, ny)| cx * nx + cy * ny > 0.5 * (nx * nx + ny * ny))
}

/// Key of an unvisited cell as a navigation target under `obs.unvisited_gain` μ > 0 (the
/// least wins): `d − pull·n` for a cell at distance `d` (m) with `n` unvisited cells
/// around it, `pull = μ·(L/G)` metres per cell. With μ = 0 callers rank by d² instead.
pub fn unvisited_key(d: f64, pull: f64, n: u32) -> f64 {
    d - pull * f64::from(n)
}

/// Channel power gain h = G0/d² (eq. 9); `g0` linear, `d_sq` the squared 3-D distance.
pub fn channel_gain(g0: f64, d_sq: f64) -> f64 {
    g0 / d_sq
}

/// Link rate r = B·log2(1 + P_n·h/σ²), bit/s (eq. 10); linear units.
pub fn rate_bps(bandwidth_hz: f64, p_user_w: f64, g0: f64, noise_w: f64, d_sq: f64) -> f64 {
    bandwidth_hz * (1.0 + p_user_w * channel_gain(g0, d_sq) / noise_w).log2()
}

/// Transmission time τ = S/r, s (eq. 11).
pub fn transmit_time_s(bits: f64, rate_bps: f64) -> f64 {
    bits / rate_bps
}

/// Receive energy E_r = P_r·τ, J (eq. 12).
pub fn receive_energy_j(p_rx_w: f64, bits: f64, rate_bps: f64) -> f64 {
    p_rx_w * transmit_time_s(bits, rate_bps)
}

/// Hover energy E_h = P_h·Δt, J (eq. 13).
pub fn hover_energy_j(p_hover_w: f64, dt_s: f64) -> f64 {
    p_hover_w * dt_s
}

/// Flying energy E_f = P_f·‖q(t+1) − q(t)‖, J (eq. 14 literally, SPEC §1).
pub fn fly_energy_j(p_fly_w: f64, distance_m: f64) -> f64 {
    p_fly_w * distance_m
}

/// Processing energy E_p = κ·C·S, J (eq. 15); `cycles` = C·S. ≈1e−20 J at Table II values.
pub fn process_energy_j(kappa: f64, cycles: f64) -> f64 {
    kappa * cycles
}

/// UAV displacement for action `mv` (constraint a, SPEC §1): with `box_clip` each
/// component clipped to [−1, 1] (NaN → 0), times V_max·Δt, norm clipped to V_max·Δt;
/// without it (`move_clip = "norm"`) only the norm is clipped (NaN or ±∞ → 0).
pub fn uav_displacement(mv: [f32; 2], v_max_mps: f64, dt_s: f64, box_clip: bool) -> [f64; 2] {
    let c = |a: f32| match (a.is_finite(), box_clip) {
        (false, _) => 0.0,
        (true, true) => (a as f64).clamp(-1.0, 1.0),
        (true, false) => a as f64,
    };
    let step = v_max_mps * dt_s;
    let (mut dx, mut dy) = (c(mv[0]) * step, c(mv[1]) * step);
    let n = (dx * dx + dy * dy).sqrt();
    if n > step && n > 0.0 {
        dx *= step / n;
        dy *= step / n;
    }
    [dx, dy]
}

/// Simple bounce (SPEC §1): mirror a coordinate into [0, L] and flip its velocity.
pub fn bounce(pos: &mut f64, vel: &mut f64, area_m: f64) {
    // Loop for speeds above L per slot; at Table II values at most one pass runs.
    for _ in 0..64 {
        if *pos < 0.0 {
            *pos = -*pos;
            *vel = -*vel;
        } else if *pos > area_m {
            *pos = 2.0 * area_m - *pos;
            *vel = -*vel;
        } else {
            return;
        }
    }
    *pos = pos.clamp(0.0, area_m);
}

/// Derives an independent 64-bit seed (SplitMix64 finaliser of `seed` ⊕ `stream`).
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform in [0, 1) from a hash of (seed, a, b, c): order-independent draws
/// (used for link drops, so they do not depend on iteration order).
pub fn hash_uniform(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let h = derive_seed(derive_seed(derive_seed(seed, a), b), c);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voronoi_test_is_the_perpendicular_bisector() {
        // Neighbour 20 m east: the bisector is x = 10.
        let nb = [(20.0, 0.0)];
        assert!(nearer_to_a_neighbour(10.5, 7.0, &nb));
        assert!(!nearer_to_a_neighbour(9.5, -7.0, &nb));
        assert!(!nearer_to_a_neighbour(-30.0, 0.0, &nb));
        assert!(!nearer_to_a_neighbour(10.5, 0.0, &[]));
        // Any of several neighbours counts.
        assert!(nearer_to_a_neighbour(
            0.0,
            -9.0,
            &[(20.0, 0.0), (0.0, -15.0)]
        ));
    }

    #[test]
    fn units() {
        assert!((db_to_linear(-50.0) - 1e-5).abs() < 1e-18);
        assert!((dbm_to_watts(-90.0) - 1e-12).abs() < 1e-25);
    }

    #[test]
    fn displacement_is_clipped() {
        for box_clip in [true, false] {
            let d = uav_displacement([1.0, 1.0], 2.0, 1.0, box_clip);
            assert!(((d[0] * d[0] + d[1] * d[1]).sqrt() - 2.0).abs() < 1e-12);
            let d = uav_displacement([5.0, f32::NAN], 2.0, 1.0, box_clip);
            assert_eq!(d, [2.0, 0.0]);
            let d = uav_displacement([0.5, 0.0], 2.0, 1.0, box_clip);
            assert_eq!(d, [1.0, 0.0]);
            let d = uav_displacement([0.3, -0.4], 2.0, 1.0, box_clip);
            assert!((d[0] - 0.6).abs() < 1e-7 && (d[1] + 0.8).abs() < 1e-7);
        }
        // Beyond the box: the box flies the diagonal, the norm clip keeps the direction.
        let d = uav_displacement([3.0, 1.0], 2.0, 1.0, true);
        assert!((d[0] - 2f64.sqrt()).abs() < 1e-12 && (d[1] - 2f64.sqrt()).abs() < 1e-12);
        let d = uav_displacement([3.0, 1.0], 2.0, 1.0, false);
        let s = 2.0 / 10f64.sqrt();
        assert!((d[0] - 3.0 * s).abs() < 1e-12 && (d[1] - s).abs() < 1e-12);
        assert_eq!(
            uav_displacement([f32::INFINITY, 1.0], 2.0, 1.0, false),
            [0.0, 2.0]
        );
    }

    #[test]
    fn bounce_mirrors() {
        let (mut p, mut v) = (-1.5, -2.0);
        bounce(&mut p, &mut v, 10.0);
        assert_eq!((p, v), (1.5, 2.0));
        let (mut p, mut v) = (10.5, 1.0);
        bounce(&mut p, &mut v, 10.0);
        assert_eq!((p, v), (9.5, -1.0));
    }
}
