//! `uavmec._uavmec`, the compiled core of the Python package (docs/PYTHON.md): one world
//! ([`World`]) under the PettingZoo wrapper of `uavmec/__init__.py`, many worlds stepped at
//! once into preallocated numpy arrays ([`VecWorld`]), and the heuristics ([`Heuristic`]).
//! Everything is the library's: config parsing and validation, `Env`, the policies, the
//! trace writer. This crate only converts between numpy and the library's types.

use numpy::ndarray::{Array1, Array2};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArray4, PyArray5, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use uavmec::algo::config::RunConfig;
use uavmec::env::heuristics::{self, Policy};
use uavmec::env::runner::{episode_seed, policy_seed, write_header, write_summary, TraceRecorder};
use uavmec::env::{Action, Env, EnvConfig};

mod render;

/// Identifies an episode across all worlds, so a [`Heuristic`] knows when to reset.
static EPISODES: AtomicU64 = AtomicU64::new(1);

/// The env section of a config given as JSON text (a whole config file's object,
/// `{"env": {...}, ...}`) or a path; both go through the CLI's parser and validation.
fn load_config(config_json: Option<&str>, config_path: Option<&str>) -> PyResult<EnvConfig> {
    let cfg = match (config_json, config_path) {
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "config: give a dict or a path, not both",
            ))
        }
        (Some(text), None) => RunConfig::from_json_str(text),
        (None, Some(p)) => RunConfig::load(std::path::Path::new(p)),
        (None, None) => Ok(RunConfig::default()),
    };
    let cfg = cfg.map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(cfg.env)
}

fn new_env(cfg: EnvConfig) -> PyResult<Env> {
    Env::new(cfg).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Where one world is in its episode stream: episode k of base seed s plays
/// `reset(episode_seed(s, k))`, as `uavmec simulate --seed s` does.
struct Stream {
    base: u64,
    k: u64,
    seed: u64,
    uid: u64,
    started: bool,
}

impl Stream {
    fn new(base: u64) -> Self {
        Stream {
            base,
            k: 0,
            seed: episode_seed(base, 0),
            uid: 0,
            started: false,
        }
    }

    /// The next episode's seed: episode 0 of `seed` if given, else the next of the stream.
    fn next(&mut self, seed: Option<u64>) -> u64 {
        match seed {
            Some(s) => {
                self.base = s;
                self.k = 0;
            }
            None if self.started => self.k += 1,
            None => {}
        }
        self.started = true;
        self.seed = episode_seed(self.base, self.k);
        self.uid = EPISODES.fetch_add(1, Ordering::Relaxed);
        self.seed
    }
}

/// Fills `actions` (`[M]`) from moves `[M, 2]` and serves `[M]`, all checked first;
/// a serve outside `0..=U_max` names the agent (`place` prefixes the world, if any).
fn fill_actions(
    actions: &mut [Action],
    moves: &[f32],
    serves: &[i64],
    umax: usize,
    place: &str,
) -> PyResult<()> {
    if let Some((m, v)) = serves
        .iter()
        .enumerate()
        .find(|(_, &v)| v < 0 || v as usize > umax)
    {
        return Err(PyValueError::new_err(format!(
            "{place}action of uav_{m}: `serve` must be an integer in 0..={umax}, got {v}"
        )));
    }
    for (m, a) in actions.iter_mut().enumerate() {
        *a = Action {
            mv: [moves[2 * m], moves[2 * m + 1]],
            serve: serves[m] as usize,
        };
    }
    Ok(())
}

fn check_shape(name: &str, got: &[usize], want: &[usize]) -> PyResult<()> {
    if got != want {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {want:?}, got {got:?}"
        )));
    }
    Ok(())
}

/// An open trace: the library's header, slot and summary lines, as `uavmec simulate --trace`.
struct Trace {
    w: BufWriter<File>,
    rec: TraceRecorder,
    /// Episodes started since the trace was opened; the current one is `episodes - 1`.
    episodes: usize,
}

fn io_err(e: std::io::Error) -> PyErr {
    PyOSError::new_err(format!("trace: {e}"))
}

/// One UAV-MEC world (the library's `Env`) with its episode seed stream and an optional trace.
#[pyclass(module = "uavmec._uavmec")]
pub struct World {
    env: Env,
    /// The agent names `uav_i`, made once.
    names: Vec<Py<PyString>>,
    stream: Stream,
    actions: Vec<Action>,
    trace: Option<Trace>,
}

#[pymethods]
impl World {
    /// `World(config_json=None, config_path=None, trace_path=None)`; a bad config field raises
    /// `ValueError` naming the field and its range; `trace_path` is created (truncated) now.
    #[new]
    #[pyo3(signature = (config_json=None, config_path=None, trace_path=None))]
    fn new(
        py: Python<'_>,
        config_json: Option<&str>,
        config_path: Option<&str>,
        trace_path: Option<&str>,
    ) -> PyResult<Self> {
        let env = new_env(load_config(config_json, config_path)?)?;
        let trace = match trace_path {
            Some(p) => {
                let f = File::create(p).map_err(|e| PyOSError::new_err(format!("{p}: {e}")))?;
                Some(Trace {
                    w: BufWriter::new(f),
                    rec: TraceRecorder::default(),
                    episodes: 0,
                })
            }
            None => None,
        };
        Ok(World {
            actions: vec![Action::default(); env.num_uavs()],
            names: (0..env.num_uavs())
                .map(|m| PyString::new(py, &format!("uav_{m}")).unbind())
                .collect(),
            env,
            stream: Stream::new(0),
            trace,
        })
    }

    /// Starts an episode: `seed` given → episode 0 of that seed, else the stream's next
    /// episode (episode k of base seed s is `uavmec simulate --seed s`'s episode k).
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<()> {
        let s = self.stream.next(seed);
        self.env.reset(s);
        if let Some(t) = self.trace.as_mut() {
            if t.episodes == 0 {
                write_header(&mut t.w, &self.env).map_err(io_err)?;
            }
            t.episodes += 1;
        }
        Ok(())
    }

    /// Plays one slot: `moves` float32 `[M, 2]`, `serves` int64 `[M]` in `0..=U_max`
    /// (grounded UAVs' entries are ignored). Returns `(terminated, truncated)` of the episode.
    fn step(
        &mut self,
        moves: PyReadonlyArray2<'_, f32>,
        serves: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<(bool, bool)> {
        if self.env.is_done() {
            return Err(PyRuntimeError::new_err(
                "step after the episode ended; call reset",
            ));
        }
        let m = self.env.num_uavs();
        check_shape("moves", moves.shape(), &[m, 2])?;
        check_shape("serves", serves.shape(), &[m])?;
        let (mv, sv) = (moves.as_array(), serves.as_array());
        let mv: Vec<f32> = mv.iter().copied().collect();
        let sv: Vec<i64> = sv.iter().copied().collect();
        fill_actions(
            &mut self.actions,
            &mv,
            &sv,
            self.env.config().obs.max_users,
            "",
        )?;
        let out = match self.trace.as_mut() {
            Some(t) => {
                let episode = t.episodes.saturating_sub(1);
                let out = t
                    .rec
                    .step(&mut self.env, &self.actions, &mut t.w, episode)
                    .map_err(io_err)?;
                if out.done() {
                    let metrics = self.env.metrics();
                    write_summary(&mut t.w, episode, self.stream.seed, &metrics).map_err(io_err)?;
                }
                out
            }
            None => self.env.step(&self.actions),
        };
        Ok((out.terminated, out.truncated))
    }

    /// Fresh copies of the observations at q(t): maps float32 `[M, 2, G, G]`, features
    /// float32 `[M, F]`, serve masks int8 `[M, U_max + 1]`.
    #[allow(clippy::type_complexity)]
    fn observations<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray4<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<i8>>,
    )> {
        let o = self.env.observations();
        let contiguous = "observation buffers are contiguous";
        let mask: Vec<i8> = o.action_mask.iter().map(|&b| b as i8).collect();
        Ok((
            PyArray1::from_slice(py, o.maps.as_slice().expect(contiguous)).reshape(o.maps.dim())?,
            PyArray1::from_slice(py, o.feats.as_slice().expect(contiguous))
                .reshape(o.feats.dim())?,
            PyArray1::from_vec(py, mask).reshape(o.action_mask.dim())?,
        ))
    }

    /// The global state at q(t), float32 `[4M + 3N]` (SPEC §2; for centralised critics).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let s = &self.env.observations().global_state;
        PyArray1::from_slice(py, s.as_slice().expect("contiguous"))
    }

    /// Rewards of the last slot, float64 `[M]` (eq. 19 under `reward.scale`, `reward.credit`).
    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.env.rewards())
    }

    /// Which UAVs are active (not grounded), bool `[M]`.
    fn active<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.env.active())
    }

    /// One dict per UAV about the last slot (docs/PYTHON.md lists the keys).
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let env = &self.env;
        let si = env.slot_info();
        let processed = env.tasks_total() - env.tasks_left();
        let pct = 100.0 * processed as f64 / env.tasks_total().max(1) as f64;
        let g = env.graph();
        let out = PyList::empty(py);
        for (m, i) in env.infos().iter().enumerate() {
            let d = PyDict::new(py);
            let nbs = PyList::empty(py);
            for s in (0..g.mask.ncols()).filter(|&s| g.mask[[m, s]]) {
                nbs.append(self.names[g.neighbours[[m, s]]].bind(py))?;
            }
            d.set_item(intern!(py, "active"), env.active()[m])?;
            d.set_item(
                intern!(py, "energy_j"),
                i.e_hover + i.e_fly + i.e_rx + i.e_proc,
            )?;
            d.set_item(intern!(py, "e_hover_j"), i.e_hover)?;
            d.set_item(intern!(py, "e_fly_j"), i.e_fly)?;
            d.set_item(intern!(py, "e_rx_j"), i.e_rx)?;
            d.set_item(intern!(py, "e_proc_j"), i.e_proc)?;
            d.set_item(intern!(py, "battery_j"), env.battery()[m])?;
            d.set_item(intern!(py, "serve"), i.serve)?;
            d.set_item(intern!(py, "served"), i.served)?;
            d.set_item(intern!(py, "collision"), i.collision)?;
            d.set_item(intern!(py, "border"), i.border)?;
            d.set_item(intern!(py, "penalized"), i.penalized)?;
            d.set_item(intern!(py, "neighbours"), nbs)?;
            d.set_item(intern!(py, "t"), env.t())?;
            d.set_item(intern!(py, "slot_processed"), si.processed)?;
            d.set_item(intern!(py, "slot_collisions"), si.collisions)?;
            d.set_item(intern!(py, "slot_energy_j"), si.e_total)?;
            d.set_item(intern!(py, "processed"), processed)?;
            d.set_item(intern!(py, "processed_pct"), pct)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// SPEC §1 metrics of the episode so far, as JSON text (the CLI's `--json` fields).
    fn metrics_json(&self) -> String {
        serde_json::to_string(&self.env.metrics()).expect("plain numbers")
    }

    /// The resolved env config as JSON text (every field, defaults filled in).
    fn config_json(&self) -> String {
        serde_json::to_string(self.env.config()).expect("plain numbers and strings")
    }

    /// A top-down frame of the world, uint8 `[size, size, 3]` (docs/PYTHON.md, "Rendering").
    #[pyo3(signature = (size=512))]
    fn render<'py>(&self, py: Python<'py>, size: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(16..=4096).contains(&size) {
            return Err(PyValueError::new_err(format!(
                "render size must be in 16..=4096, got {size}"
            )));
        }
        let c = render::frame(&self.env, size).map_err(PyRuntimeError::new_err)?;
        let a = numpy::ndarray::Array3::from_shape_vec((c.height, c.width, 3), c.rgb)
            .expect("canvas is [h, w, 3]");
        Ok(PyArray3::from_owned_array(py, a))
    }

    /// Flushes the trace file (also done when the world is dropped).
    fn close(&mut self) -> PyResult<()> {
        if let Some(t) = self.trace.as_mut() {
            t.w.flush().map_err(io_err)?;
        }
        Ok(())
    }

    /// M.
    #[getter]
    fn num_uavs(&self) -> usize {
        self.env.num_uavs()
    }
    /// N.
    #[getter]
    fn num_users(&self) -> usize {
        self.env.num_users()
    }
    /// T, slots per episode.
    #[getter]
    fn num_slots(&self) -> usize {
        self.env.config().num_slots
    }
    /// G, the map side.
    #[getter]
    fn grid_size(&self) -> usize {
        self.env.config().obs.grid_size
    }
    /// F, the feature length.
    #[getter]
    fn feature_dim(&self) -> usize {
        self.env.feature_dim()
    }
    /// U_max, user slots per observation (serve choices are 0..=U_max).
    #[getter]
    fn max_users(&self) -> usize {
        self.env.config().obs.max_users
    }
    /// Length of the global state, 4M + 3N.
    #[getter]
    fn state_dim(&self) -> usize {
        self.env.config().global_state_dim()
    }
    /// Slot index t of the next slot.
    #[getter]
    fn t(&self) -> usize {
        self.env.t()
    }
    /// The episode seed passed to the library's `reset`.
    #[getter]
    fn episode_seed(&self) -> u64 {
        self.stream.seed
    }
    /// Whether the episode is over (all tasks processed or T slots played).
    #[getter]
    fn done(&self) -> bool {
        self.env.is_done()
    }
}

/// A heuristic policy of SPEC §4 (`random`, `hover`, `greedy`, `voronoi-greedy`, `oracle`),
/// the library's own; reseeded per episode as `uavmec simulate` does.
#[pyclass(module = "uavmec._uavmec", unsendable)]
pub struct Heuristic {
    kind: heuristics::Heuristic,
    policy: Box<dyn Policy>,
    actions: Vec<Action>,
    episode: u64,
}

#[pymethods]
impl Heuristic {
    /// `Heuristic(name)`; an unknown name raises `ValueError` listing the allowed ones.
    #[new]
    fn new(name: &str) -> PyResult<Self> {
        let kind = heuristics::Heuristic::parse(name).ok_or_else(|| {
            PyValueError::new_err(format!(
                "policy must be one of random, hover, greedy, voronoi-greedy, oracle; got `{name}`"
            ))
        })?;
        Ok(Heuristic {
            kind,
            policy: kind.build(),
            actions: Vec::new(),
            episode: 0,
        })
    }

    /// The actions for the world's current slot: moves float32 `[M, 2]`, serves int64 `[M]`.
    #[allow(clippy::type_complexity)]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        world: PyRef<'_, World>,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<i64>>) {
        if self.episode != world.stream.uid {
            self.policy.reset(policy_seed(world.stream.seed));
            self.episode = world.stream.uid;
        }
        self.actions.resize(world.env.num_uavs(), Action::default());
        self.policy.act(&world.env, &mut self.actions);
        let mv = Array2::from_shape_fn((self.actions.len(), 2), |(m, j)| self.actions[m].mv[j]);
        let sv = Array1::from_iter(self.actions.iter().map(|a| a.serve as i64));
        (
            PyArray2::from_owned_array(py, mv),
            PyArray1::from_owned_array(py, sv),
        )
    }

    /// The policy's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.kind.name()
    }
}

/// One world of a [`VecWorld`] and where its outputs go.
struct Slot {
    /// The world's index i (its base seed is the batch's plus i).
    index: u64,
    env: Env,
    stream: Stream,
    actions: Vec<Action>,
}

/// One world's rows of the shared output arrays.
struct Rows<'a> {
    maps: &'a mut [f32],
    feats: &'a mut [f32],
    mask: &'a mut [i8],
    state: &'a mut [f32],
    active: &'a mut [bool],
}

impl Rows<'_> {
    /// Copies the world's observation buffers into its rows (one memcpy per array).
    fn write(&mut self, env: &Env) {
        let o = env.observations();
        self.maps
            .copy_from_slice(o.maps.as_slice().expect("contiguous"));
        self.feats
            .copy_from_slice(o.feats.as_slice().expect("contiguous"));
        for (d, &b) in self.mask.iter_mut().zip(o.action_mask.iter()) {
            *d = b as i8;
        }
        self.state
            .copy_from_slice(o.global_state.as_slice().expect("contiguous"));
        self.active.copy_from_slice(env.active());
    }
}

/// One world's part of a batched step: its actions in, its step results out.
struct StepRows<'a> {
    rows: Rows<'a>,
    rewards: &'a mut [f64],
    ended: &'a mut [bool],
    episode: &'a mut [f64],
}

/// Episode statistics a finished world leaves in `VecWorld.episode_stats` (one row per world).
const EPISODE_STATS: [&str; 5] = [
    "processed_pct",
    "return_sum",
    "energy_j",
    "collisions",
    "slots",
];

impl Slot {
    /// Plays a slot; on the episode's end records its statistics and resets to the next episode.
    fn step(&mut self, out: &mut StepRows<'_>) {
        let o = self.env.step(&self.actions);
        out.rewards.copy_from_slice(self.env.rewards());
        out.ended[0] = o.terminated;
        out.ended[1] = o.truncated;
        out.ended[2] = o.done();
        if o.done() {
            let m = self.env.metrics();
            let stats = [
                m.processed_pct,
                m.return_sum,
                m.energy_j,
                m.collisions as f64,
                m.slots as f64,
            ];
            out.episode.copy_from_slice(&stats);
            let s = self.stream.next(None);
            self.env.reset(s);
        }
        out.rows.write(&self.env);
    }
}

/// `n` worlds stepped together; observations and step results are written in place into
/// numpy arrays allocated once (read them as attributes). A finished world is reset at once
/// to its next episode (its final rewards and flags stay in `rewards`, `terminated`, ...).
#[pyclass(module = "uavmec._uavmec")]
pub struct VecWorld {
    slots: Vec<Slot>,
    threads: usize,
    maps: Py<PyArray5<f32>>,
    feats: Py<PyArray3<f32>>,
    mask: Py<PyArray3<i8>>,
    state: Py<PyArray2<f32>>,
    active: Py<PyArray2<bool>>,
    rewards: Py<PyArray2<f64>>,
    /// `[n, 3]`: terminated, truncated, done (either) of each world's last slot.
    ended: Py<PyArray2<bool>>,
    episode: Py<PyArray2<f64>>,
}

/// Splits `v` into `n` equal rows.
fn rows<T>(v: &mut [T], n: usize) -> std::slice::ChunksExactMut<'_, T> {
    let len = v.len() / n.max(1);
    v.chunks_exact_mut(len.max(1))
}

impl VecWorld {
    /// Runs `f` on every world with its rows of the output arrays, on `threads` threads.
    fn each<F>(&mut self, py: Python<'_>, f: F) -> PyResult<()>
    where
        F: Fn(&mut Slot, &mut StepRows<'_>) + Sync,
    {
        let n = self.slots.len();
        let mut maps = self.maps.bind(py).readwrite();
        let mut feats = self.feats.bind(py).readwrite();
        let mut mask = self.mask.bind(py).readwrite();
        let mut state = self.state.bind(py).readwrite();
        let mut active = self.active.bind(py).readwrite();
        let mut rewards = self.rewards.bind(py).readwrite();
        let mut ended = self.ended.bind(py).readwrite();
        let mut episode = self.episode.bind(py).readwrite();
        let slice = |e: numpy::AsSliceError| PyRuntimeError::new_err(e.to_string());
        let mut jobs: Vec<(&mut Slot, StepRows<'_>)> = self
            .slots
            .iter_mut()
            .zip(rows(maps.as_slice_mut().map_err(slice)?, n))
            .zip(rows(feats.as_slice_mut().map_err(slice)?, n))
            .zip(rows(mask.as_slice_mut().map_err(slice)?, n))
            .zip(rows(state.as_slice_mut().map_err(slice)?, n))
            .zip(rows(active.as_slice_mut().map_err(slice)?, n))
            .zip(rows(rewards.as_slice_mut().map_err(slice)?, n))
            .zip(rows(ended.as_slice_mut().map_err(slice)?, n))
            .zip(rows(episode.as_slice_mut().map_err(slice)?, n))
            .map(
                |((((((((s, maps), feats), mask), state), active), rewards), ended), episode)| {
                    let rows = Rows {
                        maps,
                        feats,
                        mask,
                        state,
                        active,
                    };
                    (
                        s,
                        StepRows {
                            rows,
                            rewards,
                            ended,
                            episode,
                        },
                    )
                },
            )
            .collect();
        let threads = self.threads.clamp(1, n.max(1));
        py.detach(|| {
            if threads == 1 {
                jobs.iter_mut().for_each(|(s, r)| f(s, r));
                return;
            }
            let per = jobs.len().div_ceil(threads);
            std::thread::scope(|sc| {
                for chunk in jobs.chunks_mut(per) {
                    let f = &f;
                    sc.spawn(move || chunk.iter_mut().for_each(|(s, r)| f(s, r)));
                }
            });
        });
        Ok(())
    }
}

#[pymethods]
impl VecWorld {
    /// `VecWorld(n, config_json=None, config_path=None, threads=1)`: `n` worlds of one config.
    #[new]
    #[pyo3(signature = (n, config_json=None, config_path=None, threads=1))]
    fn new(
        py: Python<'_>,
        n: usize,
        config_json: Option<&str>,
        config_path: Option<&str>,
        threads: usize,
    ) -> PyResult<Self> {
        if !(1..=1_000_000).contains(&n) {
            return Err(PyValueError::new_err(format!(
                "n (number of worlds) must be in 1..=1000000, got {n}"
            )));
        }
        if !(1..=1024).contains(&threads) {
            return Err(PyValueError::new_err(format!(
                "threads must be in 1..=1024, got {threads}"
            )));
        }
        let cfg = load_config(config_json, config_path)?;
        let (m, g, f, u1, s) = (
            cfg.num_uavs,
            cfg.obs.grid_size,
            cfg.feature_dim(),
            cfg.obs.max_users + 1,
            cfg.global_state_dim(),
        );
        let mut slots = Vec::with_capacity(n);
        for i in 0..n {
            slots.push(Slot {
                index: i as u64,
                env: new_env(cfg.clone())?,
                stream: Stream::new(i as u64),
                actions: vec![Action::default(); m],
            });
        }
        let mut v = VecWorld {
            slots,
            threads,
            maps: PyArray5::zeros(py, [n, m, 2, g, g], false).unbind(),
            feats: PyArray3::zeros(py, [n, m, f], false).unbind(),
            mask: PyArray3::zeros(py, [n, m, u1], false).unbind(),
            state: PyArray2::zeros(py, [n, s], false).unbind(),
            active: PyArray2::from_owned_array(py, Array2::from_elem((n, m), false)).unbind(),
            rewards: PyArray2::zeros(py, [n, m], false).unbind(),
            ended: PyArray2::from_owned_array(py, Array2::from_elem((n, 3), false)).unbind(),
            episode: PyArray2::from_owned_array(
                py,
                Array2::from_elem((n, EPISODE_STATS.len()), f64::NAN),
            )
            .unbind(),
        };
        v.reset(py, None)?;
        Ok(v)
    }

    /// Resets every world: world i starts episode 0 of base seed `seed + i` (as
    /// `uavmec simulate --seed seed+i`), or its stream's next episode if `seed` is None.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        self.each(py, |s, r| {
            let i = seed.map(|b| b.wrapping_add(s.index));
            let e = s.stream.next(i);
            s.env.reset(e);
            r.rewards.fill(0.0);
            r.ended.fill(false);
            r.rows.write(&s.env);
        })
    }

    /// Steps every world: `moves` float32 `[n, M, 2]`, `serves` int64 `[n, M]` in `0..=U_max`
    /// (checked before any world moves). Worlds that finish are reset to their next episode.
    fn step(
        &mut self,
        py: Python<'_>,
        moves: PyReadonlyArray3<'_, f32>,
        serves: PyReadonlyArray2<'_, i64>,
    ) -> PyResult<()> {
        let n = self.slots.len();
        let m = self.slots[0].env.num_uavs();
        let umax = self.slots[0].env.config().obs.max_users;
        check_shape("moves", moves.shape(), &[n, m, 2])?;
        check_shape("serves", serves.shape(), &[n, m])?;
        let mv = moves.as_array();
        let sv = serves.as_array();
        let (mv, sv) = (mv.as_standard_layout(), sv.as_standard_layout());
        let (mv, sv) = (
            mv.as_slice().expect("standard"),
            sv.as_slice().expect("standard"),
        );
        for (i, s) in self.slots.iter_mut().enumerate() {
            fill_actions(
                &mut s.actions,
                &mv[i * 2 * m..(i + 1) * 2 * m],
                &sv[i * m..(i + 1) * m],
                umax,
                &format!("world {i}: "),
            )?;
        }
        self.each(py, |s, r| s.step(r))
    }

    /// Number of worlds.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }
    /// float32 `[n, M, 2, G, G]`, every UAV's map at q(t), overwritten in place.
    #[getter]
    fn maps(&self, py: Python<'_>) -> Py<PyArray5<f32>> {
        self.maps.clone_ref(py)
    }
    /// float32 `[n, M, F]`, every UAV's features.
    #[getter]
    fn features(&self, py: Python<'_>) -> Py<PyArray3<f32>> {
        self.feats.clone_ref(py)
    }
    /// int8 `[n, M, U_max + 1]`, the serve masks.
    #[getter]
    fn serve_mask(&self, py: Python<'_>) -> Py<PyArray3<i8>> {
        self.mask.clone_ref(py)
    }
    /// float32 `[n, 4M + 3N]`, the global states.
    #[getter]
    fn state(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.state.clone_ref(py)
    }
    /// bool `[n, M]`, active (not grounded) UAVs.
    #[getter]
    fn active(&self, py: Python<'_>) -> Py<PyArray2<bool>> {
        self.active.clone_ref(py)
    }
    /// float64 `[n, M]`, rewards of the last slot.
    #[getter]
    fn rewards(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.rewards.clone_ref(py)
    }
    /// bool `[n, 3]`: terminated, truncated, done of each world's last slot.
    #[getter]
    fn ended(&self, py: Python<'_>) -> Py<PyArray2<bool>> {
        self.ended.clone_ref(py)
    }
    /// float64 `[n, 5]`: the last finished episode of each world (NaN before the first);
    /// columns named by `EPISODE_STATS`.
    #[getter]
    fn episode_stats(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.episode.clone_ref(py)
    }
}

/// The compiled core of the `uavmec` package.
#[pymodule]
fn _uavmec(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<World>()?;
    m.add_class::<VecWorld>()?;
    m.add_class::<Heuristic>()?;
    m.add("EPISODE_STATS", EPISODE_STATS.to_vec())?;
    Ok(())
}
