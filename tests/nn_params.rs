//! Parameter store: the SPEC §3 parameter count, JSON round trip, load errors
//! that name the tensor, casting and the flat gossip helpers.

#![allow(clippy::needless_range_loop)] // index loops read like the equations

use ndarray::IxDyn;
use uavmec::nn::{ActorCritic, ActorCriticConfig, ParamStore, ParamsError};
use uavmec::tensor::Array;

fn net32() -> ParamStore<f32> {
    ActorCritic::new::<f32>(ActorCriticConfig::default(), 1).1
}

#[test]
fn one_agent_has_109110_parameters_as_the_pytorch_peer() {
    let s = net32();
    assert_eq!(s.num_scalars(), 109_110);
    // per-module counts of torch_policy.py's `params` section
    let count = |prefix: &str| -> usize {
        s.iter()
            .filter(|(n, _)| n.starts_with(prefix))
            .map(|(_, a)| a.len())
            .sum()
    };
    assert_eq!(count("enc.conv1."), 152);
    assert_eq!(count("enc.conv2."), 1168);
    assert_eq!(count("enc.fc."), 16448);
    assert_eq!(count("feat."), 3712 + 4160);
    assert_eq!(count("gat1."), 33024);
    assert_eq!(count("gat2."), 16640);
    assert_eq!(count("actor."), 12352 + 4160 + 130 + 585 + 2);
    assert_eq!(count("critic."), 12352 + 4160 + 65);
    assert_eq!(s.by_name("gat1.W").unwrap().shape(), &[128, 256]);
    assert_eq!(s.by_name("gat1.a").unwrap().shape(), &[4, 64]);
    assert_eq!(s.by_name("enc.conv1.W").unwrap().shape(), &[8, 2, 3, 3]);
    assert_eq!(s.by_name("actor.log_std").unwrap().shape(), &[2]);
}

/// `ActorCriticConfig::num_params` counts from the shapes what `ActorCritic::new`
/// allocates: at SPEC's widths and at odd widths where every term differs.
#[test]
fn num_params_counts_what_new_allocates() {
    let odd = ActorCriticConfig {
        grid: 10,
        map_channels: 3,
        conv1: 5,
        conv2: 7,
        cnn_out: 11,
        n_feat: 13,
        mlp: 17,
        gat_heads: 3,
        gat_width: 19,
        k_nb: 2,
        hidden: 23,
        n_move: 2,
        n_cat: 4,
    };
    // conv 3x3, stride 2, pad 1: side (g + 2 - 3) / 2 + 1
    let side = |g: usize| (g - 1) / 2 + 1;
    for cfg in [ActorCriticConfig::default(), odd] {
        let store = ActorCritic::new::<f64>(cfg.clone(), 3).1;
        assert_eq!(cfg.num_params(), store.num_scalars(), "{cfg:?}");
        let (s1, s2) = (side(cfg.grid), side(side(cfg.grid)));
        assert_eq!(cfg.conv_sides(), (s1, s2));
        assert_eq!(cfg.cnn_flat(), cfg.conv2 * s2 * s2);
        let fc = store.by_name("enc.fc.W").unwrap();
        assert_eq!(fc.shape(), &[cfg.cnn_flat(), cfg.cnn_out]);
    }
    assert_eq!(ActorCriticConfig::default().conv_sides(), (8, 4));
    assert_eq!(ActorCriticConfig::default().cnn_flat(), 256);
    assert_eq!(ActorCriticConfig::default().num_params(), 109_110);
}

#[test]
fn init_gains_follow_spec() {
    let s = ActorCritic::new::<f64>(ActorCriticConfig::default(), 4).1;
    // Linear W [in, out] with in > out: torch's W [out, in] has orthonormal rows
    // scaled by gain, i.e. our columns have norm = gain.
    let col_norm = |name: &str| {
        let w = s.by_name(name).unwrap();
        (0..w.shape()[0])
            .map(|i| w[[i, 0]] * w[[i, 0]])
            .sum::<f64>()
            .sqrt()
    };
    assert!((col_norm("actor.fc1.W") - 2f64.sqrt()).abs() < 1e-9);
    assert!((col_norm("actor.mu.W") - 0.01).abs() < 1e-12);
    assert!((col_norm("critic.v.W") - 1.0).abs() < 1e-12);
    // GAT W [128, 256]: orthonormal rows times sqrt 2
    let w = s.by_name("gat1.W").unwrap();
    let r0: f64 = (0..256).map(|j| w[[0, j]] * w[[0, j]]).sum::<f64>().sqrt();
    let r01: f64 = (0..256).map(|j| w[[0, j]] * w[[1, j]]).sum();
    assert!((r0 - 2f64.sqrt()).abs() < 1e-9 && r01.abs() < 1e-9);
    // a ~ N(0, 0.1^2): sample std of 256 draws within 20 %
    let a = s.by_name("gat1.a").unwrap();
    let sd = (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
    assert!((sd - 0.1).abs() < 0.02, "a std {sd}");
    assert!(s.by_name("enc.fc.b").unwrap().iter().all(|&x| x == 0.0));
    assert!(s
        .by_name("actor.log_std")
        .unwrap()
        .iter()
        .all(|&x| x == 0.0));
}

#[test]
fn same_seed_same_weights_other_seed_differs() {
    let a = net32();
    let b = net32();
    assert_eq!(a.max_abs_diff(&b), 0.0);
    let c = ActorCritic::new::<f32>(ActorCriticConfig::default(), 2).1;
    assert!(a.max_abs_diff(&c) > 0.01);
}

#[test]
fn json_round_trip_exact_f32_within_one_ulp_f64() {
    let s = net32();
    let mut t = ActorCritic::new::<f32>(ActorCriticConfig::default(), 99).1;
    t.load_json(&s.to_json()).unwrap();
    assert_eq!(s.max_abs_diff(&t), 0.0);
    let s64 = ActorCritic::new::<f64>(ActorCriticConfig::default(), 3).1;
    let back = ParamStore::<f64>::from_json(&s64.to_json()).unwrap();
    // f64: serde_json's default float parser (no `float_roundtrip` feature) may be
    // 1 ulp off; f32 files (the training dtype) round-trip exactly (above).
    for (a, b) in s64.iter_scalars().zip(back.iter_scalars()) {
        assert!((a - b).abs() <= 2.3e-16 * a.abs(), "{a} vs {b}");
    }
    assert_eq!(back.names(), s64.names());
}

#[test]
fn save_and_load_a_file() {
    let s = net32();
    let path = std::env::temp_dir().join(format!("uavmec_params_{}.json", std::process::id()));
    s.save(&path).unwrap();
    let mut t = ActorCritic::new::<f32>(ActorCriticConfig::default(), 5).1;
    t.load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(s.max_abs_diff(&t), 0.0);
    let err = t
        .load(std::path::Path::new("/nonexistent/uavmec.json"))
        .unwrap_err();
    assert!(matches!(err, ParamsError::Io(_)));
}

fn small() -> ParamStore<f64> {
    let mut s = ParamStore::new();
    s.add(
        "lin.W",
        Array::from_shape_vec(IxDyn(&[2, 3]), vec![1., 2., 3., 4., 5., 6.]).unwrap(),
    );
    s.add(
        "lin.b",
        Array::from_shape_vec(IxDyn(&[3]), vec![0.5, -0.5, 0.0]).unwrap(),
    );
    s
}

#[test]
fn load_errors_name_the_tensor_and_leave_the_store_unchanged() {
    let good = small().to_json();
    let mut s = small();
    s.scale(2.0);
    let before = s.clone();

    let wrong_shape = good.replace("\"shape\":[2,3]", "\"shape\":[3,2]");
    let e = s.load_json(&wrong_shape).unwrap_err();
    assert_eq!(
        e,
        ParamsError::Shape {
            name: "lin.W".into(),
            expected: vec![2, 3],
            found: vec![3, 2]
        }
    );
    assert!(e.to_string().contains("lin.W"));

    let renamed = good.replace("lin.b", "lin.bias");
    assert_eq!(
        s.load_json(&renamed).unwrap_err(),
        ParamsError::Missing {
            name: "lin.b".into()
        }
    );

    let mut bigger = small();
    bigger.add("extra.W", Array::zeros(IxDyn(&[1])));
    let e = s.load_json(&bigger.to_json()).unwrap_err();
    assert_eq!(
        e,
        ParamsError::Extra {
            name: "extra.W".into()
        }
    );
    assert!(e.to_string().contains("extra.W"));

    assert!(matches!(
        s.load_json(&good[..good.len() / 2]),
        Err(ParamsError::Json(_))
    ));
    assert!(matches!(s.load_json("not json"), Err(ParamsError::Json(_))));

    let short = good.replace("[1.0,2.0,3.0,4.0,5.0,6.0]", "[1.0,2.0]");
    assert_ne!(short, good);
    let e = s.load_json(&short).unwrap_err();
    assert_eq!(
        e,
        ParamsError::DataLen {
            name: "lin.W".into(),
            expected: 6,
            found: 2
        }
    );

    let dup = good.replace("lin.b", "lin.W");
    assert_eq!(
        s.load_json(&dup).unwrap_err(),
        ParamsError::Duplicate {
            name: "lin.W".into()
        }
    );

    let other = good.replace("uavmec-params", "something-else");
    assert!(matches!(s.load_json(&other), Err(ParamsError::Format(_))));

    assert_eq!(
        s.max_abs_diff(&before),
        0.0,
        "a failed load must not change the store"
    );
    s.load_json(&good).unwrap();
    assert_eq!(s.max_abs_diff(&small()), 0.0);
}

#[test]
fn cast_and_flat_helpers() {
    let empty = ParamStore::<f64>::new();
    assert!(empty.is_empty() && empty.num_scalars() == 0);
    assert_eq!(empty.len(), 0);
    let s = small();
    assert!(!s.is_empty() && s.len() == 2 && s.num_scalars() == 9);
    // same_layout: names and shapes, in order, whatever the float type.
    assert!(s.same_layout(&s.cast::<f32>()));
    let mut renamed = ParamStore::<f64>::new();
    renamed.add("lin.W", s.get(0).clone());
    renamed.add("lin.c", s.get(1).clone());
    assert!(!s.same_layout(&renamed), "a name differs");
    let mut reshaped = ParamStore::<f64>::new();
    reshaped.add(
        "lin.W",
        s.get(0)
            .clone()
            .into_shape_with_order(IxDyn(&[3, 2]))
            .unwrap(),
    );
    reshaped.add("lin.b", s.get(1).clone());
    assert!(!s.same_layout(&reshaped), "a shape differs");
    let s32: ParamStore<f32> = s.cast();
    assert_eq!(s32.get(0)[[1, 2]], 6.0f32);
    let back: ParamStore<f64> = s32.cast();
    assert_eq!(back.max_abs_diff(&s), 0.0);

    // gossip: mean of two stores via scale + axpy
    let mut a = small();
    let mut b = small();
    // (x + 5x) / 2 = 3x; a no-op scale would give x + x = 2x.
    b.scale(5.0);
    a.axpy(1.0, &b);
    a.scale(0.5);
    let want: Vec<f64> = small().iter_scalars().map(|x| 3.0 * x).collect();
    assert_eq!(a.iter_scalars().collect::<Vec<_>>(), want);
    assert_eq!(
        a.zeros_like().iter_scalars().filter(|&x| x != 0.0).count(),
        0
    );
    let mut c = a.zeros_like();
    c.assign(&a);
    assert_eq!(c.max_abs_diff(&a), 0.0);
}
