//! The named parameter store: an ordered list of `(name, array)` pairs that one
//! network owns, saved and loaded as JSON (schema: `docs/PARAMS_SCHEMA.md`).
//!
//! Layers keep a [`ParamId`] (index into the store); the tape path turns every
//! stored array into a leaf ([`ParamStore::to_tape`]), the inference path reads
//! the arrays directly. Flat elementwise helpers ([`ParamStore::axpy`],
//! [`ParamStore::scale`]) serve gossip averaging (SPEC §4).

use crate::tensor::{Array, Scalar, Tape, Var};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;

/// Index of one tensor in a [`ParamStore`] (insertion order).
pub type ParamId = usize;

/// Format tag written into every parameter file.
pub const PARAMS_FORMAT: &str = "uavmec-params";
/// Schema version written into every parameter file.
pub const PARAMS_VERSION: u32 = 1;

/// An ordered store of named parameter tensors.
#[derive(Clone, Debug, Default)]
pub struct ParamStore<F: Scalar> {
    names: Vec<String>,
    arrays: Vec<Array<F>>,
    index: HashMap<String, ParamId>,
}

/// Why a parameter file could not be loaded. Every variant that concerns one
/// tensor names it.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamsError {
    /// Not valid JSON, or not the schema (message from the parser).
    Json(String),
    /// The `format` tag or `version` is not ours.
    Format(String),
    /// The file lacks a tensor the network has.
    Missing { name: String },
    /// The file has a tensor the network lacks.
    Extra { name: String },
    /// The same name twice in one file.
    Duplicate { name: String },
    /// The stored shape differs from the network's.
    Shape {
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    /// `data` does not hold `product(shape)` numbers.
    DataLen {
        name: String,
        expected: usize,
        found: usize,
    },
    /// A NaN or infinite value.
    NonFinite { name: String, index: usize },
    /// Reading or writing the file failed.
    Io(String),
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamsError::Json(m) => {
                write!(f, "parameter file is not valid JSON of the schema: {m}")
            }
            ParamsError::Format(m) => write!(f, "not a uavmec parameter file: {m}"),
            ParamsError::Missing { name } => write!(f, "tensor `{name}` is missing from the file"),
            ParamsError::Extra { name } => {
                write!(f, "tensor `{name}` in the file is not in the network")
            }
            ParamsError::Duplicate { name } => write!(f, "tensor `{name}` appears twice"),
            ParamsError::Shape {
                name,
                expected,
                found,
            } => {
                write!(
                    f,
                    "tensor `{name}` has shape {found:?}, expected {expected:?}"
                )
            }
            ParamsError::DataLen {
                name,
                expected,
                found,
            } => {
                write!(
                    f,
                    "tensor `{name}` has {found} values, its shape needs {expected}"
                )
            }
            ParamsError::NonFinite { name, index } => {
                write!(
                    f,
                    "tensor `{name}` has a non-finite value at flat index {index}"
                )
            }
            ParamsError::Io(m) => write!(f, "parameter file I/O: {m}"),
        }
    }
}

impl std::error::Error for ParamsError {}

#[derive(Serialize)]
struct FileOut<'a, T: Serialize> {
    format: &'a str,
    version: u32,
    dtype: &'a str,
    tensors: Vec<TensorOut<'a, T>>,
}

#[derive(Serialize)]
struct TensorOut<'a, T: Serialize> {
    name: &'a str,
    shape: &'a [usize],
    data: Vec<T>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileIn {
    format: String,
    version: u32,
    #[allow(dead_code)]
    dtype: String,
    tensors: Vec<TensorIn>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TensorIn {
    name: String,
    shape: Vec<usize>,
    data: Vec<f64>,
}

impl<F: Scalar> ParamStore<F> {
    /// An empty store.
    pub fn new() -> Self {
        ParamStore {
            names: Vec::new(),
            arrays: Vec::new(),
            index: HashMap::new(),
        }
    }

    /// Appends a tensor. Panics if `name` is already taken (a programming error).
    pub fn add(&mut self, name: &str, value: Array<F>) -> ParamId {
        assert!(
            !self.index.contains_key(name),
            "parameter `{name}` added twice"
        );
        let id = self.arrays.len();
        self.names.push(name.to_string());
        self.arrays.push(value);
        self.index.insert(name.to_string(), id);
        id
    }

    /// Number of tensors.
    pub fn len(&self) -> usize {
        self.arrays.len()
    }

    /// True when the store holds no tensor.
    pub fn is_empty(&self) -> bool {
        self.arrays.is_empty()
    }

    /// Total number of scalars over all tensors.
    pub fn num_scalars(&self) -> usize {
        self.arrays.iter().map(|a| a.len()).sum()
    }

    /// The tensor with id `id`.
    pub fn get(&self, id: ParamId) -> &Array<F> {
        &self.arrays[id]
    }

    /// The tensor with id `id`, mutable.
    pub fn get_mut(&mut self, id: ParamId) -> &mut Array<F> {
        &mut self.arrays[id]
    }

    /// Contiguous data of tensor `id` (row-major). Stored arrays are always standard layout.
    pub fn slice(&self, id: ParamId) -> &[F] {
        self.arrays[id]
            .as_slice()
            .expect("parameter arrays are contiguous")
    }

    /// Name of tensor `id`.
    pub fn name(&self, id: ParamId) -> &str {
        &self.names[id]
    }

    /// Id of the tensor called `name`.
    pub fn id(&self, name: &str) -> Option<ParamId> {
        self.index.get(name).copied()
    }

    /// The tensor called `name`.
    pub fn by_name(&self, name: &str) -> Option<&Array<F>> {
        self.id(name).map(|i| &self.arrays[i])
    }

    /// Names in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Arrays in order.
    pub fn arrays(&self) -> &[Array<F>] {
        &self.arrays
    }

    /// Arrays in order, mutable (shapes must not be changed).
    pub fn arrays_mut(&mut self) -> &mut [Array<F>] {
        &mut self.arrays
    }

    /// `(name, array)` pairs in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Array<F>)> {
        self.names
            .iter()
            .map(|s| s.as_str())
            .zip(self.arrays.iter())
    }

    /// True when `other` has the same names and shapes in the same order.
    pub fn same_layout<G: Scalar>(&self, other: &ParamStore<G>) -> bool {
        self.names == other.names
            && self
                .arrays
                .iter()
                .zip(&other.arrays)
                .all(|(a, b)| a.shape() == b.shape())
    }

    /// The same tensors converted to another float type (f32 <-> f64).
    pub fn cast<G: Scalar>(&self) -> ParamStore<G> {
        ParamStore {
            names: self.names.clone(),
            arrays: self
                .arrays
                .iter()
                .map(|a| a.mapv(|x| G::from_f64(x.to_f64())))
                .collect(),
            index: self.index.clone(),
        }
    }

    /// Same names and shapes, all zeros.
    pub fn zeros_like(&self) -> Self {
        ParamStore {
            names: self.names.clone(),
            arrays: self
                .arrays
                .iter()
                .map(|a| Array::zeros(a.raw_dim()))
                .collect(),
            index: self.index.clone(),
        }
    }

    /// `self += alpha * other`, elementwise over every tensor (gossip averaging).
    /// Panics if the layouts differ.
    pub fn axpy(&mut self, alpha: F, other: &Self) {
        assert!(
            self.same_layout(other),
            "axpy on parameter stores of different layout"
        );
        for (a, b) in self.arrays.iter_mut().zip(&other.arrays) {
            a.zip_mut_with(b, |x, &y| *x += alpha * y);
        }
    }

    /// `self *= s`, elementwise.
    pub fn scale(&mut self, s: F) {
        for a in &mut self.arrays {
            a.mapv_inplace(|x| x * s);
        }
    }

    /// Copies every value of `other` (same layout) into `self`.
    pub fn assign(&mut self, other: &Self) {
        assert!(
            self.same_layout(other),
            "assign on parameter stores of different layout"
        );
        for (a, b) in self.arrays.iter_mut().zip(&other.arrays) {
            a.assign(b);
        }
    }

    /// Iterates every scalar in store order (tensor by tensor, row-major).
    pub fn iter_scalars(&self) -> impl Iterator<Item = F> + '_ {
        self.arrays.iter().flat_map(|a| a.iter().copied())
    }

    /// Largest absolute elementwise difference to `other` (same layout).
    pub fn max_abs_diff(&self, other: &Self) -> f64 {
        assert!(self.same_layout(other));
        self.iter_scalars()
            .zip(other.iter_scalars())
            .map(|(a, b)| (a - b).abs().to_f64())
            .fold(0.0, f64::max)
    }

    /// Puts every tensor on `tape` as a leaf, in store order: `vars[id]` is tensor `id`.
    pub fn to_tape(&self, tape: &mut Tape<F>) -> Vec<Var> {
        self.arrays.iter().map(|a| tape.leaf(a.clone())).collect()
    }

    /// The JSON text of `docs/PARAMS_SCHEMA.md`.
    pub fn to_json(&self) -> String {
        if std::mem::size_of::<F>() == 4 {
            self.to_json_as::<f32>("f32", |x| x.to_f64() as f32)
        } else {
            self.to_json_as::<f64>("f64", |x| x.to_f64())
        }
    }

    fn to_json_as<T: Serialize>(&self, dtype: &str, conv: impl Fn(F) -> T) -> String {
        let file = FileOut {
            format: PARAMS_FORMAT,
            version: PARAMS_VERSION,
            dtype,
            tensors: self
                .iter()
                .map(|(name, a)| TensorOut {
                    name,
                    shape: a.shape(),
                    data: a.iter().map(|&x| conv(x)).collect(),
                })
                .collect(),
        };
        serde_json::to_string(&file).expect("serialising numbers cannot fail")
    }

    /// A new store from JSON text, with whatever tensors the file holds
    /// (checks format, data length, finiteness, duplicate names).
    pub fn from_json(text: &str) -> Result<Self, ParamsError> {
        let file: FileIn =
            serde_json::from_str(text).map_err(|e| ParamsError::Json(e.to_string()))?;
        if file.format != PARAMS_FORMAT {
            return Err(ParamsError::Format(format!(
                "format is `{}`, expected `{PARAMS_FORMAT}`",
                file.format
            )));
        }
        if file.version != PARAMS_VERSION {
            return Err(ParamsError::Format(format!(
                "version {}, expected {PARAMS_VERSION}",
                file.version
            )));
        }
        let mut store = ParamStore::new();
        for t in file.tensors {
            if store.index.contains_key(&t.name) {
                return Err(ParamsError::Duplicate { name: t.name });
            }
            let expected: usize = t.shape.iter().product();
            if t.data.len() != expected {
                return Err(ParamsError::DataLen {
                    name: t.name,
                    expected,
                    found: t.data.len(),
                });
            }
            if let Some(index) = t.data.iter().position(|x| !x.is_finite()) {
                return Err(ParamsError::NonFinite {
                    name: t.name,
                    index,
                });
            }
            let data: Vec<F> = t.data.iter().map(|&x| F::from_f64(x)).collect();
            let arr = Array::from_shape_vec(ndarray::IxDyn(&t.shape), data)
                .map_err(|e| ParamsError::Json(format!("tensor `{}`: {e}", t.name)))?;
            store.add(&t.name, arr);
        }
        Ok(store)
    }

    /// Loads JSON text into this store: the file must hold exactly this store's
    /// names with the same shapes (order may differ). On error `self` is unchanged.
    pub fn load_json(&mut self, text: &str) -> Result<(), ParamsError> {
        let file = ParamStore::<F>::from_json(text)?;
        for (name, a) in self.iter() {
            match file.by_name(name) {
                None => {
                    return Err(ParamsError::Missing {
                        name: name.to_string(),
                    })
                }
                Some(b) if b.shape() != a.shape() => {
                    return Err(ParamsError::Shape {
                        name: name.to_string(),
                        expected: a.shape().to_vec(),
                        found: b.shape().to_vec(),
                    })
                }
                Some(_) => {}
            }
        }
        if let Some(extra) = file
            .names
            .iter()
            .find(|n| !self.index.contains_key(n.as_str()))
        {
            return Err(ParamsError::Extra {
                name: extra.clone(),
            });
        }
        for (i, name) in self.names.iter().enumerate() {
            self.arrays[i].assign(file.by_name(name).expect("checked above"));
        }
        Ok(())
    }

    /// Writes [`Self::to_json`] to `path`.
    pub fn save(&self, path: &std::path::Path) -> Result<(), ParamsError> {
        std::fs::write(path, self.to_json())
            .map_err(|e| ParamsError::Io(format!("{}: {e}", path.display())))
    }

    /// Reads `path` into this store (see [`Self::load_json`]).
    pub fn load(&mut self, path: &std::path::Path) -> Result<(), ParamsError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ParamsError::Io(format!("{}: {e}", path.display())))?;
        self.load_json(&text)
    }
}
