//! Checkpoint tensors as safetensors files (`docs/PARAMS_SCHEMA.md`): several
//! [`ParamStore`]s in one file, each under a name prefix (`""` for the
//! parameters, `"adam_m."` / `"adam_v."` for Adam's moments). The `safetensors` crate reads and writes the container; this
//! module maps it to stores and checks every tensor against the network.

use super::params::{ParamStore, ParamsError};
use crate::tensor::{Array, Scalar};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::Path;

/// `__metadata__.format` of every checkpoint tensor file (format and version in
/// one key: the crate writes `__metadata__` from a hash map, so a single entry
/// keeps the file's bytes deterministic).
pub const TENSOR_FILE_FORMAT: &str = "uavmec-tensors-v1";

/// The bytes of a safetensors file holding every tensor of each `(prefix,
/// store)` as `prefix + name` (row-major, little-endian, in the store's float
/// type: `F32` or `F64`), with the format tag in `__metadata__`. Tensors are
/// stored sorted by name (the crate's order), so equal stores give equal bytes.
pub fn to_safetensors<F: Scalar>(
    groups: &[(&str, &ParamStore<F>)],
) -> Result<Vec<u8>, ParamsError> {
    let dtype = if std::mem::size_of::<F>() == 4 {
        Dtype::F32
    } else {
        Dtype::F64
    };
    let mut names: Vec<String> = Vec::new();
    let mut shapes: Vec<Vec<usize>> = Vec::new();
    let mut bytes: Vec<Vec<u8>> = Vec::new();
    for (prefix, store) in groups {
        for (name, a) in store.iter() {
            let full = format!("{prefix}{name}");
            if names.contains(&full) {
                return Err(ParamsError::Duplicate { name: full });
            }
            let mut b = Vec::with_capacity(a.len() * dtype.bitsize() / 8);
            for &x in a.iter() {
                match dtype {
                    Dtype::F32 => b.extend_from_slice(&(x.to_f64() as f32).to_le_bytes()),
                    _ => b.extend_from_slice(&x.to_f64().to_le_bytes()),
                }
            }
            names.push(full);
            shapes.push(a.shape().to_vec());
            bytes.push(b);
        }
    }
    let views = names
        .iter()
        .zip(&shapes)
        .zip(&bytes)
        .map(|((n, s), b)| {
            TensorView::new(dtype, s.clone(), b)
                .map(|v| (n.as_str(), v))
                .map_err(|e| ParamsError::Format(format!("tensor `{n}`: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let info = HashMap::from([("format".to_string(), TENSOR_FILE_FORMAT.to_string())]);
    safetensors::serialize(views, Some(info)).map_err(|e| ParamsError::Format(e.to_string()))
}

/// Loads safetensors `bytes` into `groups`: the file must hold exactly the
/// groups' tensors (`prefix + name`, same shapes, `F32` or `F64`, finite). On
/// error no store is changed.
pub fn from_safetensors<F: Scalar>(
    bytes: &[u8],
    groups: &mut [(&str, &mut ParamStore<F>)],
) -> Result<(), ParamsError> {
    if bytes.first() == Some(&b'{') && bytes.windows(13).any(|w| w == b"uavmec-params") {
        return Err(ParamsError::Format(
            "this is a JSON parameter file (`uavmec-params` v1), not safetensors; \
             load it with ParamStore::load, or retrain to write safetensors"
                .into(),
        ));
    }
    let file = SafeTensors::deserialize(bytes)
        .map_err(|e| ParamsError::Format(format!("not a readable safetensors file: {e}")))?;
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| ParamsError::Format(format!("not a readable safetensors file: {e}")))?;
    let meta = header.metadata().clone().unwrap_or_default();
    if meta.get("format").map(String::as_str) != Some(TENSOR_FILE_FORMAT) {
        return Err(ParamsError::Format(format!(
            "safetensors metadata `format` is {:?}, expected `{TENSOR_FILE_FORMAT}`",
            meta.get("format")
        )));
    }
    let mut wanted = 0usize;
    let mut decoded: Vec<Vec<Array<F>>> = Vec::with_capacity(groups.len());
    for (prefix, store) in groups.iter() {
        let mut arrays = Vec::with_capacity(store.len());
        for (name, a) in store.iter() {
            let full = format!("{prefix}{name}");
            let t = file
                .tensor(&full)
                .map_err(|_| ParamsError::Missing { name: full.clone() })?;
            if t.shape() != a.shape() {
                return Err(ParamsError::Shape {
                    name: full,
                    expected: a.shape().to_vec(),
                    found: t.shape().to_vec(),
                });
            }
            let values = decode::<F>(&full, &t)?;
            arrays.push(
                Array::from_shape_vec(ndarray::IxDyn(a.shape()), values)
                    .expect("length checked by the safetensors header"),
            );
            wanted += 1;
        }
        decoded.push(arrays);
    }
    if file.len() != wanted {
        let known = |n: &str| {
            groups
                .iter()
                .any(|(p, s)| n.strip_prefix(p).is_some_and(|rest| s.id(rest).is_some()))
        };
        let mut extra: Vec<&str> = file.names().into_iter().filter(|n| !known(n)).collect();
        extra.sort_unstable();
        return Err(ParamsError::Extra {
            name: extra.first().map_or("?", |n| n).to_string(),
        });
    }
    for ((_, store), arrays) in groups.iter_mut().zip(decoded) {
        for (dst, src) in store.arrays_mut().iter_mut().zip(arrays) {
            *dst = src;
        }
    }
    Ok(())
}

/// Every tensor of a safetensors file of ours, as one store sorted by name
/// (prefixes kept: `adam_m.enc.fc.W`); for inspecting or converting a file.
pub fn read_safetensors<F: Scalar>(path: &Path) -> Result<ParamStore<F>, ParamsError> {
    let bytes =
        std::fs::read(path).map_err(|e| ParamsError::Io(format!("{}: {e}", path.display())))?;
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| ParamsError::Format(format!("not a readable safetensors file: {e}")))?;
    let mut tensors: Vec<(&str, TensorView<'_>)> = file.iter().collect();
    tensors.sort_by(|a, b| a.0.cmp(b.0));
    let mut store = ParamStore::new();
    for (name, t) in tensors {
        let values = decode::<F>(name, &t)?;
        let arr = Array::from_shape_vec(ndarray::IxDyn(t.shape()), values)
            .expect("length checked by the safetensors header");
        store.add(name, arr);
    }
    Ok(store)
}

/// The values of one tensor, converted to `F`; `NonFinite` names the first bad one.
fn decode<F: Scalar>(name: &str, t: &TensorView<'_>) -> Result<Vec<F>, ParamsError> {
    let data = t.data();
    let values: Vec<f64> = match t.dtype() {
        Dtype::F32 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
            .collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
        other => {
            return Err(ParamsError::Format(format!(
                "tensor `{name}` has dtype {other:?}; only F32 and F64 load"
            )))
        }
    };
    if let Some(index) = values.iter().position(|x| !x.is_finite()) {
        return Err(ParamsError::NonFinite {
            name: name.to_string(),
            index,
        });
    }
    Ok(values.into_iter().map(F::from_f64).collect())
}

/// Writes [`to_safetensors`] to `path`.
pub fn save_safetensors<F: Scalar>(
    path: &Path,
    groups: &[(&str, &ParamStore<F>)],
) -> Result<(), ParamsError> {
    let bytes = to_safetensors(groups)?;
    std::fs::write(path, bytes).map_err(|e| ParamsError::Io(format!("{}: {e}", path.display())))
}

/// Reads `path` into `groups` (see [`from_safetensors`]).
pub fn load_safetensors<F: Scalar>(
    path: &Path,
    groups: &mut [(&str, &mut ParamStore<F>)],
) -> Result<(), ParamsError> {
    let bytes =
        std::fs::read(path).map_err(|e| ParamsError::Io(format!("{}: {e}", path.display())))?;
    from_safetensors(&bytes, groups)
}

/// A store with `layout`'s names and the given arrays (e.g. Adam's moments).
pub fn store_like<F: Scalar>(layout: &ParamStore<F>, arrays: &[Array<F>]) -> ParamStore<F> {
    let mut s = ParamStore::new();
    for (name, a) in layout.names().iter().zip(arrays) {
        s.add(name, a.clone());
    }
    s
}
