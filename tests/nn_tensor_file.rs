//! Checkpoints as safetensors: exact round trips, bytes a third-party reader
//! parses (header recomputed by hand), errors that name what is wrong, and
//! checkpoints of the JSON era still loading for every learner.

use ndarray::{ArrayD, IxDyn};
use std::fs;
use std::path::{Path, PathBuf};
use uavmec::algo::config::{AlgoName, RunConfig};
use uavmec::algo::train::{train, Start};
use uavmec::nn::tensor_file::{
    from_safetensors, load_safetensors, read_safetensors, to_safetensors, TENSOR_FILE_FORMAT,
};
use uavmec::nn::{ParamStore, ParamsError};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("uavmec-st-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&p);
    fs::create_dir_all(&p).unwrap();
    p
}

/// A store with awkward values: subnormals, ±0, large and tiny magnitudes.
fn store<F: uavmec::tensor::Scalar>(salt: f64) -> ParamStore<F> {
    let mut s = ParamStore::new();
    let vals = [
        0.1 + salt,
        -0.0,
        1.0e-40,
        -3.25e7,
        std::f64::consts::PI,
        1.0 / 3.0,
    ];
    let data: Vec<F> = vals.iter().map(|&x| F::from_f64(x)).collect();
    s.add("b.W", ArrayD::from_shape_vec(IxDyn(&[2, 3]), data).unwrap());
    s.add(
        "a.b",
        ArrayD::from_shape_vec(IxDyn(&[1]), vec![F::from_f64(-salt)]).unwrap(),
    );
    s
}

fn bits<F: uavmec::tensor::Scalar>(s: &ParamStore<F>) -> Vec<u64> {
    s.iter_scalars().map(|x| x.to_f64().to_bits()).collect()
}

#[test]
fn round_trips_are_exact_in_f32_and_f64_and_bytes_are_deterministic() {
    let (p, m) = (store::<f32>(0.5), store::<f32>(2.0));
    let bytes = to_safetensors(&[("", &p), ("adam_m.", &m)]).unwrap();
    assert_eq!(bytes, to_safetensors(&[("", &p), ("adam_m.", &m)]).unwrap());
    let (mut p2, mut m2) = (p.zeros_like(), m.zeros_like());
    from_safetensors(&bytes, &mut [("", &mut p2), ("adam_m.", &mut m2)]).unwrap();
    assert_eq!(bits(&p), bits(&p2));
    assert_eq!(bits(&m), bits(&m2));
    let d = store::<f64>(0.25);
    let mut d2 = d.zeros_like();
    from_safetensors(&to_safetensors(&[("", &d)]).unwrap(), &mut [("", &mut d2)]).unwrap();
    assert_eq!(bits(&d), bits(&d2), "f64 is exact (no decimal round trip)");
    // An f64 file loads into an f32 store (rounded once), as the JSON files did.
    let mut f = store::<f32>(0.0).zeros_like();
    from_safetensors(&to_safetensors(&[("", &d)]).unwrap(), &mut [("", &mut f)]).unwrap();
    let want: Vec<f32> = d.iter_scalars().map(|x| x as f32).collect();
    assert_eq!(f.iter_scalars().collect::<Vec<_>>(), want);
}

/// The file layout, recomputed from the safetensors spec without the crate:
/// u64 LE header length N, N bytes of JSON (padded with spaces to 8), then the
/// data; every tensor's `data_offsets` index the data in row-major LE order.
#[test]
fn the_bytes_are_the_safetensors_layout_a_python_reader_expects() {
    let p = store::<f32>(0.5);
    let bytes = to_safetensors(&[("", &p)]).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert_eq!(n % 8, 0, "header padded to 8 bytes");
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    assert_eq!(header["__metadata__"]["format"], TENSOR_FILE_FORMAT);
    let data = &bytes[8 + n..];
    assert_eq!(data.len(), 7 * 4);
    for (name, a) in p.iter() {
        let t = &header[name];
        assert_eq!(t["dtype"], "F32", "{name}");
        let shape: Vec<usize> = serde_json::from_value(t["shape"].clone()).unwrap();
        assert_eq!(shape, a.shape());
        let off: Vec<usize> = serde_json::from_value(t["data_offsets"].clone()).unwrap();
        let got: Vec<f32> = data[off[0]..off[1]]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(got, a.iter().copied().collect::<Vec<f32>>(), "{name}");
    }
}

#[test]
fn bad_files_are_refused_with_the_reason_and_leave_the_store_unchanged() {
    let p = store::<f32>(0.5);
    let good = to_safetensors(&[("", &p)]).unwrap();
    let mut dst = store::<f32>(9.0);
    let before = bits(&dst);
    let mut load = |bytes: &[u8]| {
        let e = from_safetensors(bytes, &mut [("", &mut dst)]).unwrap_err();
        e.to_string()
    };
    let truncated = load(&good[..good.len() - 3]);
    assert!(
        truncated.contains("not a readable safetensors file"),
        "{truncated}"
    );
    assert!(load(&good[..5]).contains("not a readable safetensors file"));
    assert!(load(b"").contains("not a readable safetensors file"));
    let json = p.to_json();
    let legacy = load(json.as_bytes());
    assert!(legacy.contains("JSON parameter file"), "{legacy}");
    // Another JSON document is not taken for one of ours.
    let other = load(br#"{"format": "something-else", "tensors": []}"#);
    assert!(other.contains("not a readable safetensors file"), "{other}");
    // extra, missing and reshaped tensors name the tensor
    let mut more = store::<f32>(0.5);
    more.add("z.extra", ArrayD::zeros(IxDyn(&[2])));
    let extra = load(&to_safetensors(&[("", &more)]).unwrap());
    assert!(extra.contains("`z.extra`"), "{extra}");
    let missing = load(&to_safetensors(&[("adam_m.", &p)]).unwrap());
    assert!(missing.contains("is missing"), "{missing}");
    let mut reshaped = ParamStore::<f32>::new();
    reshaped.add("b.W", ArrayD::zeros(IxDyn(&[3, 2])));
    reshaped.add("a.b", ArrayD::zeros(IxDyn(&[1])));
    let shape = load(&to_safetensors(&[("", &reshaped)]).unwrap());
    assert!(
        shape.contains("`b.W` has shape [3, 2], expected [2, 3]"),
        "{shape}"
    );
    let mut nan = store::<f32>(0.5);
    nan.get_mut(1)[[0]] = f32::NAN;
    let nonfinite = load(&to_safetensors(&[("", &nan)]).unwrap());
    assert!(
        nonfinite.contains("`a.b` has a non-finite value"),
        "{nonfinite}"
    );
    assert_eq!(bits(&dst), before, "a refused file changes nothing");
    // a missing file names its path
    let d = tmp("missing");
    let e = load_safetensors(&d.join("nope.safetensors"), &mut [("", &mut dst)]).unwrap_err();
    assert!(
        matches!(&e, ParamsError::Io(m) if m.contains("nope.safetensors")),
        "{e}"
    );
}

fn tiny(algo: AlgoName) -> RunConfig {
    let text = format!(
        r#"{{"env": {{"num_uavs": 3, "num_users": 8, "num_slots": 10, "area_m": 120}},
        "algo": {{"name": "{}", "eps": {{"net": {{"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
            "gat_heads": 2, "gat_width": 6, "hidden": 6}}}},
            "maddpg": {{"batch_size": 8, "learning_starts": 10, "update_every": 10, "num_units": 8}}}},
        "train": {{"episodes": 2, "threads": 1, "checkpoint_every": 2, "seed": 5}}}}"#,
        algo.as_str()
    );
    RunConfig::from_json_str(&text).unwrap()
}

/// Rewrites every `.safetensors` file of `ckpt` into the JSON files of the
/// checkpoints written before safetensors (what older runs on disk hold).
fn to_legacy_json(ckpt: &Path) {
    for entry in fs::read_dir(ckpt).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let Some(stem) = name.strip_suffix(".safetensors") else {
            continue;
        };
        let all: ParamStore<f32> = read_safetensors(&path).unwrap();
        if stem.starts_with("agent_") {
            // EPS family: three files per agent, parameters unprefixed.
            for (tag, prefix) in [("params", ""), ("adam_m", "adam_m."), ("adam_v", "adam_v.")] {
                let mut s = ParamStore::<f32>::new();
                for (n, a) in all.iter() {
                    let rest = n.strip_prefix(prefix).filter(|r| {
                        !prefix.is_empty()
                            || !(r.starts_with("adam_m.") || r.starts_with("adam_v."))
                    });
                    if let Some(rest) = rest {
                        s.add(rest, a.clone());
                    }
                }
                s.save(&ckpt.join(format!("{stem}.{tag}.json"))).unwrap();
            }
        } else {
            all.save(&ckpt.join(format!("{stem}.json"))).unwrap();
        }
        fs::remove_file(&path).unwrap();
    }
}

#[test]
fn checkpoints_of_the_json_era_still_load_for_every_learner() {
    for algo in [AlgoName::GatEpsPpo, AlgoName::Mappo, AlgoName::Maddpg] {
        let d = tmp(algo.as_str());
        let run = d.join("run");
        train(
            &tiny(algo),
            &run,
            Start::Fresh { force: false },
            &mut |_| {},
        )
        .unwrap();
        let ckpt = run.join("checkpoint");
        let original: Vec<(String, Vec<u8>)> = {
            let mut v: Vec<_> = fs::read_dir(&ckpt)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
                .map(|p| {
                    (
                        p.file_name().unwrap().to_string_lossy().into(),
                        fs::read(&p).unwrap(),
                    )
                })
                .collect();
            v.sort();
            v
        };
        assert!(!original.is_empty(), "{algo:?} writes safetensors");
        to_legacy_json(&ckpt);
        // Load the JSON-era checkpoint into a fresh learner and write it again:
        // the same tensors, bit for bit.
        let cfg = tiny(algo);
        let mut l = uavmec::algo::train::build_learner(&cfg, 1).unwrap();
        l.load(&ckpt).unwrap();
        let again = d.join("again");
        l.save(&again).unwrap();
        for (name, bytes) in &original {
            assert_eq!(
                &fs::read(again.join(name)).unwrap(),
                bytes,
                "{algo:?} {name}"
            );
        }
        // A truncated safetensors file is refused, naming the file.
        let (name, bytes) = &original[0];
        fs::write(again.join(name), &bytes[..bytes.len() / 2]).unwrap();
        let e = l.load(&again).unwrap_err().to_string();
        assert!(
            e.contains(name.as_str()) && e.contains("safetensors"),
            "{algo:?}: {e}"
        );
        let _ = fs::remove_dir_all(&d);
    }
}
