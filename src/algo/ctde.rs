//! Pieces shared by the centralised-training learners ([`super::mappo`],
//! [`super::maddpg`]): RNG streams, parameters as tape constants, soft update,
//! Glorot init, and the checkpoint helpers (parameters + Adam moments in one
//! safetensors file, `docs/PARAMS_SCHEMA.md`).

use super::learner::TrainError;
use crate::env::physics::derive_seed;
use crate::nn::tensor_file::{load_safetensors, save_safetensors};
use crate::nn::{Adam, Linear, ParamStore};
use crate::tensor::{Array, Scalar, Tape, Var};
use ndarray::IxDyn;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::path::Path;

/// RNG stream tags (mixed into seeds with [`derive_seed`]).
pub mod stream {
    /// Network initialisation.
    pub const INIT: u64 = 0x494E_4954;
    /// Acting (per episode, per UAV).
    pub const ACT: u64 = 0x4143_5421;
    /// Updates (per episode for MAPPO, per update for MADDPG).
    pub const UPDATE: u64 = 0x5550_4454;
}

/// A `SmallRng` seeded from `(seed, stream, index)`.
pub fn rng_for(seed: u64, stream: u64, index: u64) -> SmallRng {
    SmallRng::seed_from_u64(derive_seed(derive_seed(seed, stream), index))
}

/// Every tensor of `store` on `tape` as a constant (no gradient), in store
/// order: `vars[id]` is tensor `id` (e.g. the critic inside the actor loss).
pub fn params_as_constants<F: Scalar>(store: &ParamStore<F>, tape: &mut Tape<F>) -> Vec<Var> {
    store
        .arrays()
        .iter()
        .map(|a| tape.constant(a.clone()))
        .collect()
}

/// Soft (Polyak) update `θ' ← τ·θ + (1 − τ)·θ'` of every tensor (same layout).
pub fn soft_update<F: Scalar>(target: &mut ParamStore<F>, online: &ParamStore<F>, tau: f64) {
    let (t, o) = (F::from_f64(tau), F::from_f64(1.0 - tau));
    assert!(
        target.same_layout(online),
        "soft update of different layouts"
    );
    for (a, b) in target.arrays_mut().iter_mut().zip(online.arrays()) {
        a.zip_mut_with(b, |x, &y| *x = t * y + o * *x);
    }
}

/// A [`Linear`] `<name>.W [d_in, d_out]`, `<name>.b [d_out]` with Glorot-uniform
/// weights `U(±√(6/(d_in+d_out)))` and zero biases (TensorFlow's
/// `fully_connected` default, used by openai/maddpg).
pub fn glorot_linear<F: Scalar>(
    store: &mut ParamStore<F>,
    name: &str,
    d_in: usize,
    d_out: usize,
    rng: &mut SmallRng,
) -> Linear {
    let lim = (6.0 / (d_in + d_out) as f64).sqrt();
    let data: Vec<F> = (0..d_in * d_out)
        .map(|_| F::from_f64(rng.random_range(-lim..lim)))
        .collect();
    let w = store.add(
        &format!("{name}.W"),
        Array::from_shape_vec(IxDyn(&[d_in, d_out]), data).expect("shape"),
    );
    let b = store.add(&format!("{name}.b"), Array::zeros(IxDyn(&[d_out])));
    Linear { w, b, d_in, d_out }
}

/// One store holding `parts` with their names prefixed (`"<prefix>.<name>"`),
/// plus, for each `(prefix, store, adam)`, the Adam moments as
/// `"<prefix>.adam_m.<name>"` / `"<prefix>.adam_v.<name>"`.
pub fn bundle<F: Scalar>(
    parts: &[(&str, &ParamStore<F>)],
    adams: &[(&str, &ParamStore<F>, &Adam<F>)],
) -> ParamStore<F> {
    let mut out = ParamStore::new();
    for (prefix, s) in parts {
        for (name, a) in s.iter() {
            out.add(&format!("{prefix}.{name}"), a.clone());
        }
    }
    for (prefix, s, adam) in adams {
        let (m, v, _) = adam.state();
        for (i, name) in s.names().iter().enumerate() {
            out.add(&format!("{prefix}.adam_m.{name}"), m[i].clone());
            out.add(&format!("{prefix}.adam_v.{name}"), v[i].clone());
        }
    }
    out
}

/// Inverse of [`bundle`]: copies the tensors of `file` back (Adam step counts from `steps`).
pub fn unbundle<F: Scalar>(
    file: &ParamStore<F>,
    parts: &mut [(&str, &mut ParamStore<F>)],
    adams: &mut [(&str, &ParamStore<F>, &mut Adam<F>, u64)],
) -> Result<(), String> {
    let get = |n: &str| {
        file.by_name(n)
            .cloned()
            .ok_or_else(|| format!("tensor `{n}` missing"))
    };
    for (prefix, s) in parts.iter_mut() {
        for i in 0..s.len() {
            let a = get(&format!("{prefix}.{}", s.name(i)))?;
            s.get_mut(i).assign(&a);
        }
    }
    for (prefix, s, adam, t) in adams.iter_mut() {
        let mut m = Vec::with_capacity(s.len());
        let mut v = Vec::with_capacity(s.len());
        for name in s.names() {
            m.push(get(&format!("{prefix}.adam_m.{name}"))?);
            v.push(get(&format!("{prefix}.adam_v.{name}"))?);
        }
        adam.set_state(m, v, *t)?;
    }
    Ok(())
}

/// Writes `store` to `dir/<stem>.safetensors` (creating `dir`).
pub fn save_store<F: Scalar>(
    store: &ParamStore<F>,
    dir: &Path,
    stem: &str,
) -> Result<(), TrainError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", dir.display())))?;
    let p = dir.join(format!("{stem}.safetensors"));
    save_safetensors(&p, &[("", store)])
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", p.display())))
}

/// Loads `dir/<stem>.safetensors` into `store` (names and shapes must match),
/// or `dir/<stem>.json` of a checkpoint written before safetensors.
pub fn load_store<F: Scalar>(
    store: &mut ParamStore<F>,
    dir: &Path,
    stem: &str,
) -> Result<(), TrainError> {
    let p = dir.join(format!("{stem}.safetensors"));
    let legacy = dir.join(format!("{stem}.json"));
    let r = if p.exists() || !legacy.exists() {
        load_safetensors(&p, &mut [("", store)]).map_err(|e| (p, e))
    } else {
        store.load(&legacy).map_err(|e| (legacy, e))
    };
    r.map_err(|(p, e)| TrainError::Checkpoint(format!("{}: {e}", p.display())))
}

/// `Err(NonFinite)` naming `what` unless `x` is finite.
pub fn check_finite(x: f64, what: impl FnOnce() -> String) -> Result<f64, TrainError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(TrainError::NonFinite(format!("{} = {x}", what())))
    }
}
