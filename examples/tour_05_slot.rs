//! Tour 5: one simulator slot by hand (`src/env/sim.rs` `Env::step`, `src/env/physics.rs`).
//!
//! Three UAVs and four static users placed by hand. In slot 0, UAV 0 serves the user
//! 5 m away and flies 0.6·V_max·Δt east; UAV 1 hovers; UAV 2 serves nobody. Every
//! quantity of eqs. (1)–(19) for UAV 0 is recomputed here from the config values and
//! printed next to what the simulator reports (`Env::infos`, `Env::rewards`). The
//! shaping terms beyond eq. (19) (`reward.new_cell_bonus`, `reward.abandon_penalty`)
//! are switched off so the reward is the paper's eq. (19) in normalized units.
//!
//! Run: `cargo run --release --example tour_05_slot`

use uavmec::env::physics as ph;
use uavmec::env::{Action, Env, EnvConfig, MobilityModel, StateOverride};

fn main() {
    let mut c = EnvConfig {
        num_uavs: 3,
        num_users: 4,
        ..EnvConfig::default()
    };
    c.mobility.model = MobilityModel::Static; // eq. (1) with v = 0: users stay put
    c.reward.new_cell_bonus = 0.0;
    c.reward.abandon_penalty = 0.0;
    let mut env = Env::new(c.clone()).expect("a valid config");
    env.reset(7);
    env.set_state(&StateOverride {
        uavs: Some((&[100.0, 50.0, 200.0], &[100.0, 50.0, 200.0])),
        users: Some((&[105.0, 140.0, 10.0, 20.0], &[100.0, 10.0, 240.0, 240.0])),
        ..Default::default()
    });
    println!(
        "config (Table II): H = {} m, R_cov = {} m, B = {} Hz, G0 = {} dB, σ² = {} dBm,",
        c.altitude_m, c.r_cov_m, c.bandwidth_hz, c.g0_db, c.noise_dbm
    );
    println!("  P_n = {} W, P_r = {} W, κ = {:e} J/cycle, P_h = {} W, P_f = {} W·s/m, V_max = {} m/s, Δt = {} s", c.p_user_w, c.p_rx_w, c.kappa_j_per_cycle, c.p_hover_w, c.p_fly_w, c.v_max_mps, c.dt_s);
    println!(
        "  reward: w1 = {}, w2 = {}, λ = {}, credit {:?}, scale {:?}",
        c.reward.w1, c.reward.w2, c.reward.lambda, c.reward.credit, c.reward.scale
    );

    // Which observation slot holds user 0 (slot j ≥ 1 of the categorical head)?
    let users = env.slot_users();
    let j = (0..users.ncols())
        .find(|&s| users[[0, s]] == 0)
        .expect("user 0 is covered")
        + 1;
    let (q0, u0) = (
        (env.uav_x()[0], env.uav_y()[0]),
        (env.user_x()[0], env.user_y()[0]),
    );
    let (bits, cpb) = env.next_task(0).expect("user 0 has tasks");
    let mv = [0.6f32, 0.0];
    // UAV 0 serves and flies; UAVs 1 and 2 hover and serve nobody (the default action).
    let actions = [
        Action { mv, serve: j },
        Action::default(),
        Action::default(),
    ];
    let (m, l_total, e_ref) = (3.0, env.tasks_total() as f64, env.e_ref_j());
    env.step(&actions);
    let info = env.infos()[0];

    // By hand, UAV 0.
    let (dx, dy) = (u0.0 - q0.0, u0.1 - q0.1);
    let delta = ph::covered(dx, dy, c.r_cov_m); // eq. (3), horizontal distance
    let d2 = dx * dx + dy * dy + c.altitude_m * c.altitude_m; // eq. (4), 3-D distance²
    let gain = ph::db_to_linear(c.g0_db) / d2; // eq. (9)
    let rate = c.bandwidth_hz * (1.0 + c.p_user_w * gain / ph::dbm_to_watts(c.noise_dbm)).log2(); // (10)
    let tau = bits / rate; // eq. (11)
    let e_r = c.p_rx_w * tau; // eq. (12)
    let e_h = c.p_hover_w * c.dt_s; // eq. (13)
    let flown = f64::from(mv[0]) * c.v_max_mps * c.dt_s; // eq. (2): ‖Δq‖ ≤ V_max·Δt
    let e_f = c.p_fly_w * flown; // eq. (14)
    let e_p = c.kappa_j_per_cycle * cpb * bits; // eq. (15)
    let e_m = e_h + e_f + e_r + e_p; // UAV 0's share of eq. (16)
    let psi = c.reward.w1 * e_m / e_ref - c.reward.w2 * 1.0 * c.num_slots as f64 / l_total; // eq. (18)
    let reward = -m * psi; // eq. (19), own credit: −M·ψ_m, no penalty (no collision, no border)

    println!("UAV 0 at q = {q0:?} serves user 0 at {u0:?} (observation slot {j}): task S = {bits:.0} bit, C = {cpb:.0} cycles/bit");
    println!("quantity                          by hand           simulator");
    let rows = [
        (
            "δ covered (3)",
            f64::from(u8::from(delta)),
            f64::from(u8::from(info.served == Some(0))),
        ),
        (
            "rate r, bit/s (9)-(10)",
            rate,
            info.rate_bps.unwrap_or(f64::NAN),
        ),
        ("E_r = P_r·S/r, J (11)-(12)", e_r, info.e_rx),
        ("E_h = P_h·Δt, J (13)", e_h, info.e_hover),
        ("E_f = P_f·‖Δq‖, J (14)", e_f, info.e_fly),
        ("E_p = κ·C·S, J (15)", e_p, info.e_proc),
        ("new x, m (2)", q0.0 + flown, env.uav_x()[0]),
        ("reward r_0 (18)-(19)", reward, env.rewards()[0]),
    ];
    let mut worst: f64 = 0.0;
    for (name, hand, sim) in rows {
        worst = worst.max((hand - sim).abs() / hand.abs().max(1e-30));
        println!("{name:30} {hand:>16.9e} {sim:>16.9e}");
    }
    println!("swarm: E_total = {:.6} J (16), L_pt = {} task(s) (17), E_ref = M(P_h + P_f·V_max)Δt = {e_ref} J", env.slot_info().e_total, env.slot_info().processed);
    println!("ψ_0 = w1·E_0/E_ref − w2·l_0·T/L_total = {psi:.6}");
    println!("max relative |by hand - simulator| = {worst:.3e}");
}
