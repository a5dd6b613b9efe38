//! Config loading and validation: every error names its field; the CLI exits 2.

mod common;
use common::{s, uavmec};
use uavmec::algo::config::RunConfig;
use uavmec::env::EnvConfig;

fn field_of(text: &str) -> String {
    RunConfig::from_json_str(text).unwrap_err().field
}

#[test]
fn defaults_roundtrip_and_ship_in_the_repo() {
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.json"))
            .unwrap();
    let cfg = RunConfig::from_json_str(&shipped).unwrap();
    assert_eq!(cfg.env, EnvConfig::default());
    let printed = serde_json::to_string_pretty(&RunConfig::default()).unwrap();
    assert_eq!(
        printed.trim(),
        shipped.trim(),
        "configs/default.json holds every field"
    );
    // 57 (SPEC §2) + 4 navigation features (`obs.unvisited_direction`, default since docs/TUNING.md).
    assert_eq!(EnvConfig::default().feature_dim(), 61);
    assert!((EnvConfig::default().e_ref_j() - 210.0).abs() < 1e-12);
}

#[test]
fn partial_files_override_only_their_fields() {
    let c = RunConfig::from_json_str(r#"{"env": {"num_uavs": 7, "reward": {"w1": 0.5}}}"#).unwrap();
    assert_eq!(c.env.num_uavs, 7);
    assert_eq!(c.env.reward.w1, 0.5);
    assert_eq!(c.env.reward.w2, 0.8);
    assert_eq!(
        RunConfig::from_json_str("{}").unwrap(),
        RunConfig::default()
    );
}

#[test]
fn bad_values_name_the_field_and_range() {
    // (config text, the field its error must name)
    let cases = [
        (r#"{"env": {"r_cov_m": -1}}"#, "env.r_cov_m"),
        (r#"{"env": {"num_uavs": 0}}"#, "env.num_uavs"),
        (r#"{"env": {"obs": {"max_users": 0}}}"#, "env.obs.max_users"),
        (
            r#"{"env": {"obs": {"grid_size": 15}}}"#,
            "env.obs.grid_size",
        ),
        (
            r#"{"env": {"tasks": {"per_user_min": 4}}}"#,
            "env.tasks.per_user_max",
        ),
        (
            r#"{"env": {"faults": {"link_drop_prob": 1.5}}}"#,
            "env.faults.link_drop_prob",
        ),
        (
            r#"{"env": {"faults": {"grounded": [{"uav": 10, "slot": 0}]}}}"#,
            "env.faults.grounded[0].uav",
        ),
        (r#"{"env": {"d_min_m": 100}}"#, "env.d_min_m"),
        (
            r#"{"env": {"obs": {"unvisited_gain": -0.1}}}"#,
            "env.obs.unvisited_gain",
        ),
        (
            r#"{"env": {"obs": {"unvisited_gain_radius": 17}}}"#,
            "env.obs.unvisited_gain_radius",
        ),
        (
            r#"{"algo": {"eps": {"log_std_decay_start": 2000000000}}}"#,
            "algo.eps.log_std_decay_start",
        ),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(text), field, "{text}");
    }
    let e = RunConfig::from_json_str(r#"{"env": {"obs": {"max_users": 0}}}"#).unwrap_err();
    assert!(e.to_string().contains("1..=256"), "{e}");
}

/// Issue 23: values that were accepted and ended badly are refused, each
/// against a physically meaningful range (docs/MODEL.md, "Bounds").
#[test]
fn physically_meaningless_values_are_refused() {
    for (text, field, range) in [
        (
            r#"{"env": {"num_uavs": 100000, "d_min_m": 0}}"#,
            "env.num_uavs",
            "1..=1000",
        ),
        (r#"{"env": {"dt_s": 1e-300}}"#, "env.dt_s", "[0.001, 3600]"),
        (
            r#"{"env": {"altitude_m": 0}}"#,
            "env.altitude_m",
            "[1, 10000]",
        ),
        (
            r#"{"env": {"v_max_mps": 1e9}}"#,
            "env.v_max_mps",
            "[0, 100]",
        ),
        (
            r#"{"env": {"battery_j": 1e300}}"#,
            "env.battery_j",
            "(0, 1e12]",
        ),
        (
            r#"{"env": {"reward": {"w1": 1e300}}}"#,
            "env.reward.w1",
            "[0, 1000]",
        ),
        (
            r#"{"algo": {"ppo": {"lr": 1e308}}}"#,
            "algo.ppo.lr",
            "(0, 1]",
        ),
        (
            r#"{"algo": {"ppo": {"max_grad_norm": 1e300}}}"#,
            "algo.ppo.max_grad_norm",
            "(0, 1e6]",
        ),
        (
            r#"{"algo": {"eps": {"init_log_std": 1e308}}}"#,
            "algo.eps.init_log_std",
            "[-10, 2]",
        ),
        (
            r#"{"algo": {"mappo": {"lr": 5}}}"#,
            "algo.mappo.lr",
            "(0, 1]",
        ),
        (
            r#"{"algo": {"maddpg": {"lr": 5}}}"#,
            "algo.maddpg.lr",
            "(0, 1]",
        ),
    ] {
        let e = RunConfig::from_json_str(text).unwrap_err();
        assert_eq!(e.field, field, "{text}");
        assert!(e.message.contains(range), "{text}: {e}");
    }
}

#[test]
fn numbers_in_messages_are_short() {
    use uavmec::env::config::{short, shorten_numbers};
    assert_eq!(short(1e308), "1e308");
    assert_eq!(short(1e-300), "1e-300");
    assert_eq!(short(250.0), "250");
    assert_eq!(short(0.1), "0.1");
    assert_eq!(short(1.0 / 3.0), "0.333333333");
    assert_eq!(short(-7.7e9), "-7.7e9");
    assert_eq!(
        shorten_numbers("invalid value `100000000000000000000.0`, expected u32 in 1..=1000"),
        "invalid value `1e20`, expected u32 in 1..=1000"
    );
    let e = RunConfig::from_json_str(r#"{"env": {"area_m": 1e308}}"#).unwrap_err();
    assert_eq!(
        e.to_string(),
        "config field `env.area_m`: must be in [1, 100000], got 1e308"
    );
}

#[test]
fn unknown_fields_and_bad_types_name_the_field() {
    assert_eq!(field_of(r#"{"env": {"foo": 1}}"#), "env.foo");
    assert_eq!(field_of(r#"{"env": {"obs": {"k": 4}}}"#), "env.obs.k");
    assert_eq!(field_of(r#"{"nope": {}}"#), "nope");
    assert_eq!(field_of(r#"{"env": {"r_com_m": "far"}}"#), "env.r_com_m");
    assert_eq!(
        field_of(r#"{"env": {"reward": {"scale": "big"}}}"#),
        "env.reward.scale"
    );
    assert_eq!(field_of(r#"{"env": {"reward": 3}}"#), "env.reward");
}

#[test]
fn cli_exits_2_on_a_bad_config() {
    let dir = std::env::temp_dir().join(format!("uavmec-env-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"env": {"r_cov_m": -5}}"#).unwrap();
    for sub in ["config", "simulate"] {
        let (code, _, err) = uavmec(&[sub, "--config", s(&bad)]);
        assert_eq!(code, 2, "{sub}");
        assert!(err.contains("env.r_cov_m"), "{err}");
    }
    let (code, out, _) = uavmec(&["config", "--print"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["env"]["num_uavs"], 10);
    std::fs::remove_dir_all(&dir).ok();
}

/// Every `NEUTRAL_FIELDS` entry names a real field; a record without it is
/// complete after `fill_neutral`, while a record without any other field is not.
#[test]
fn neutral_fields_exist_and_only_they_are_filled_in() {
    use uavmec::algo::config::{fields_newer_than, fill_neutral, NEUTRAL_FIELDS};
    let cfg = RunConfig::default();
    for path in NEUTRAL_FIELDS {
        let (parent, last) = path.rsplit_once('.').unwrap();
        let ptr = format!("/{}", parent.replace('.', "/"));
        let mut rec = cfg.to_value();
        let o = rec.pointer_mut(&ptr).unwrap().as_object_mut().unwrap();
        let want = o
            .remove(last)
            .unwrap_or_else(|| panic!("{path} is not a config field"));
        assert!(fields_newer_than(&rec, &cfg).is_empty(), "{path}");
        fill_neutral(&mut rec);
        assert_eq!(rec.pointer(&format!("{ptr}/{last}")), Some(&want));
    }
    let mut rec = cfg.to_value();
    rec["env"]["obs"]
        .as_object_mut()
        .unwrap()
        .remove("unvisited_target");
    assert_eq!(
        fields_newer_than(&rec, &cfg),
        vec!["env.obs.unvisited_target = \"voronoi\"".to_string()]
    );
}

/// The one feature layout sizes the config, the simulator's rows and the
/// heuristics' reads: its blocks tile `[0, F)` in order under every switch.
#[test]
fn feature_layout_tiles_the_feature_vector() {
    use uavmec::env::{Env, FeatureLayout};
    let switches = [(true, true), (true, false), (false, true), (false, false)];
    for ((offset, nav), sensed) in switches.into_iter().zip([0, 3, 0, 5]) {
        let mut cfg = EnvConfig::default();
        cfg.obs.neighbour_offset = offset;
        cfg.obs.unvisited_direction = nav;
        cfg.obs.sensed_users = sensed;
        let l = cfg.obs.layout();
        assert_eq!(l.per_neighbour, if offset { 5 } else { 3 });
        assert_eq!(l.neighbour(0), FeatureLayout::OWN);
        assert_eq!(l.user(0), l.neighbour(cfg.obs.num_neighbours));
        assert_eq!(l.nav(), l.user(cfg.obs.max_users));
        assert_eq!(l.sensed(0), l.nav() + if nav { 4 } else { 0 });
        let f = 5 + l.per_neighbour * 4 + 4 * 8 + if nav { 4 } else { 0 } + 4 * sensed;
        assert_eq!(l.dim(), f);
        assert_eq!(cfg.feature_dim(), f);
        let env = Env::new(cfg).unwrap();
        assert_eq!(env.observations().feats.ncols(), f);
    }
}

/// `obs.sensed_users` = S lists the S nearest users with tasks left outside
/// R_cov and within `obs.sensing_radius_m`, as (dx, dy)/R_sense, tasks/U_n,max,
/// present, after the navigation block; the servable slots stay the covered ones.
#[test]
fn sensed_users_are_the_nearest_beyond_coverage() {
    use uavmec::env::{Env, StateOverride};
    let mut cfg = EnvConfig::default();
    cfg.obs.sensing_radius_m = 40.0;
    let (rcov, rs) = (cfg.r_cov_m, 40.0);
    assert_eq!(rcov, 25.0, "the offsets below assume R_cov = 25 m");
    let (m, n) = (cfg.num_uavs, cfg.num_users);
    let un_max = cfg.tasks.per_user_max as f64;
    // UAV 0 at (100, 100); the others in a far corner.
    let mut ax = vec![450.0; m];
    let mut ay: Vec<f64> = (0..m).map(|i| 20.0 + 8.0 * i as f64).collect();
    (ax[0], ay[0]) = (100.0, 100.0);
    // Users: covered (20 m), at 39 m, 30 m, 36 m, 41 m (outside R_sense); the rest far.
    let mut ux = vec![300.0; n];
    let mut uy = vec![400.0; n];
    let offsets = [
        (20.0, 0.0),
        (0.0, -39.0),
        (-18.0, 24.0),
        (36.0, 0.0),
        (41.0, 0.0),
    ];
    for (u, (dx, dy)) in offsets.iter().enumerate() {
        (ux[u], uy[u]) = (100.0 + dx, 100.0 + dy);
    }
    // UAV 0's feature row, tasks left per user and allowed serve slots with S slots.
    let observe = |sensed: usize| {
        let mut c = cfg.clone();
        c.obs.sensed_users = sensed;
        let mut env = Env::new(c).unwrap();
        env.reset(3);
        env.set_state(&StateOverride {
            uavs: Some((&ax, &ay)),
            users: Some((&ux, &uy)),
            ..Default::default()
        });
        let o = env.observations();
        let allowed = o.action_mask.row(0).iter().filter(|&&b| b).count();
        (o.feats.row(0).to_vec(), env.remaining().to_vec(), allowed)
    };
    let (row, rem, allowed) = observe(2);
    let mut c2 = cfg.clone();
    c2.obs.sensed_users = 2;
    let l = c2.obs.layout();
    // Nearest first: user 2 (30 m), then user 3 (36 m); user 1 (39 m) is the third.
    for (s, (u, dx, dy)) in [(2usize, -18.0, 24.0), (3, 36.0, 0.0)].iter().enumerate() {
        let o = l.sensed(s);
        let want = [dx / rs, dy / rs, rem[*u] as f64 / un_max, 1.0];
        for k in 0..4 {
            assert!(
                (row[o + k] as f64 - want[k]).abs() < 1e-6,
                "sensed slot {s} feature {k}: {} vs {}",
                row[o + k],
                want[k]
            );
        }
    }
    assert_eq!(row.len(), l.sensed(2));
    // The covered user is slot 0 of the servable block and the only one.
    assert!((row[l.user(0)] as f64 - 20.0 / rcov).abs() < 1e-6);
    assert_eq!(allowed, 2, "serve nobody, or the one covered user");
    // With S = 3, the 39 m user joins; the 41 m one never does.
    let (row3, _, _) = observe(3);
    let o = l.sensed(2);
    assert_eq!(row3.len(), o + 4);
    assert!((row3[o + 1] as f64 + 39.0 / rs).abs() < 1e-6);
    assert_eq!(row3[o + 3], 1.0);
    // The rest of the vector is what S = 0 writes.
    let (row0, _, _) = observe(0);
    assert_eq!(&row[..row0.len()], &row0[..]);
    // A sensing radius under R_cov is refused, naming the field.
    let mut bad = c2.clone();
    bad.obs.sensing_radius_m = 10.0;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("env.obs.sensing_radius_m"), "{e}");
}
