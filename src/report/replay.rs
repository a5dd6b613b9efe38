//! `uavmec replay`: reads JSON-lines traces (schema 2, `env::trace`), checks them line
//! by line, and writes one self-contained HTML page (inline JS/CSS, canvas, no network)
//! that plays their episodes side by side. The page is `replay_page.html`, a committed
//! asset; the traces go into it as compact per-episode arrays ([`ReplayTrace`]).

use serde::Serialize;
use serde_json::Value;
use std::fmt;

/// The trace schema this reader understands (`env::trace::TRACE_SCHEMA`; `report`
/// depends on nothing above it, so the number is repeated and a test keeps them equal).
pub const READ_SCHEMA: u64 = 2;

/// A bad trace: the 1-based line (0 = the file as a whole) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceError {
    /// 1-based line number; 0 when the error is about the whole file.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for TraceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}", self.message)
        } else {
            write!(f, "line {}: {}", self.line, self.message)
        }
    }
}

impl std::error::Error for TraceError {}

fn err(line: usize, message: impl Into<String>) -> TraceError {
    TraceError {
        line,
        message: message.into(),
    }
}

/// One episode in the page's compact form. State arrays hold T + 1 rows (the start of
/// every slot, then the final state), row-major `[T + 1, M]` or `[T + 1, N]`; event
/// arrays hold T rows `[T, M]`. Positions in m rounded to 0.1 m; −1 = nobody.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReplayEpisode {
    /// Index in the trace.
    pub episode: usize,
    /// Env seed (decimal string, as in the trace).
    pub seed: String,
    /// L_total of this episode.
    pub tasks_total: u64,
    /// Slots played T.
    pub slots: usize,
    /// UAV x, y `[T + 1, M]`, m.
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    /// Battery `[T + 1, M]`, J (rounded to 1 J).
    pub bat: Vec<f64>,
    /// Active (not grounded) `[T + 1, M]`, 0/1.
    pub act: Vec<u8>,
    /// User x, y `[T + 1, N]`, m.
    pub px: Vec<f64>,
    pub py: Vec<f64>,
    /// Tasks left per user `[T + 1, N]`.
    pub rem: Vec<u32>,
    /// User each UAV picked / processed `[T, M]`, −1 = nobody.
    pub pick: Vec<i64>,
    pub srv: Vec<i64>,
    /// Collision / border flags `[T, M]`, 0/1.
    pub col: Vec<u8>,
    pub bor: Vec<u8>,
    /// Graph neighbours at q(t) `[T, M]` lists.
    pub nb: Vec<Vec<usize>>,
    /// Map cells gained / lost by the start of slot t `[T, M]` lists (cell = row·G + col).
    pub madd: Vec<Vec<usize>>,
    pub mdel: Vec<Vec<usize>>,
    /// Per slot: tasks processed, E_total (J), Σ_m reward, collision pairs, border violations.
    pub proc: Vec<u64>,
    pub energy: Vec<f64>,
    pub reward: Vec<f64>,
    pub coll: Vec<u64>,
    pub bv: Vec<u64>,
}

/// One trace in the page's form.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReplayTrace {
    /// Shown above its view (the file name unless given).
    pub label: String,
    /// The header's `source` object.
    pub source: Value,
    pub num_uavs: usize,
    pub num_users: usize,
    pub grid_size: usize,
    pub area_m: f64,
    pub r_cov_m: f64,
    pub r_com_m: f64,
    pub battery_j: f64,
    /// Largest tasks-per-user value of any episode (colour scale of users).
    pub max_tasks: u32,
    pub episodes: Vec<ReplayEpisode>,
}

fn round1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

/// Field access that names the line and the field path on failure.
struct Line<'a> {
    no: usize,
    v: &'a Value,
}

impl<'a> Line<'a> {
    fn get(&self, v: &'a Value, path: &str, key: &str) -> Result<&'a Value, TraceError> {
        v.get(key)
            .ok_or_else(|| err(self.no, format!("missing field `{path}{key}`")))
    }
    fn f64(&self, v: &'a Value, path: &str, key: &str) -> Result<f64, TraceError> {
        self.get(v, path, key)?
            .as_f64()
            .ok_or_else(|| err(self.no, format!("field `{path}{key}` is not a number")))
    }
    fn u64(&self, v: &'a Value, path: &str, key: &str) -> Result<u64, TraceError> {
        self.get(v, path, key)?.as_u64().ok_or_else(|| {
            err(
                self.no,
                format!("field `{path}{key}` is not a non-negative integer"),
            )
        })
    }
    fn bool(&self, v: &'a Value, path: &str, key: &str) -> Result<bool, TraceError> {
        self.get(v, path, key)?
            .as_bool()
            .ok_or_else(|| err(self.no, format!("field `{path}{key}` is not true/false")))
    }
    /// An id or null (→ −1).
    fn opt_id(&self, v: &'a Value, path: &str, key: &str) -> Result<i64, TraceError> {
        let x = self.get(v, path, key)?;
        if x.is_null() {
            return Ok(-1);
        }
        x.as_u64().map(|u| u as i64).ok_or_else(|| {
            err(
                self.no,
                format!("field `{path}{key}` is neither an id nor null"),
            )
        })
    }
    fn ids(&self, v: &'a Value, path: &str, key: &str) -> Result<Vec<usize>, TraceError> {
        let a = self
            .get(v, path, key)?
            .as_array()
            .ok_or_else(|| err(self.no, format!("field `{path}{key}` is not a list")))?;
        a.iter()
            .map(|x| {
                x.as_u64()
                    .map(|u| u as usize)
                    .ok_or_else(|| err(self.no, format!("field `{path}{key}` holds a non-integer")))
            })
            .collect()
    }
    fn list(&self, key: &str, len: usize) -> Result<&'a Vec<Value>, TraceError> {
        let a = self
            .get(self.v, "", key)?
            .as_array()
            .ok_or_else(|| err(self.no, format!("field `{key}` is not a list")))?;
        if a.len() != len {
            return Err(err(
                self.no,
                format!("`{key}` has {} entries; the header says {len}", a.len()),
            ));
        }
        Ok(a)
    }
}

/// Where the reader is within the line sequence of one episode.
enum State {
    /// Expecting `episode` (or the end of the file).
    Between,
    /// In an episode: expecting `slot` t or `final`.
    Slots(ReplayEpisode),
    /// After `final`: expecting `summary`.
    Final(ReplayEpisode),
}

fn push_users(ep: &mut ReplayEpisode, l: &Line<'_>, users: &[Value]) -> Result<(), TraceError> {
    for (u, v) in users.iter().enumerate() {
        let p = format!("users[{u}].");
        ep.px.push(round1(l.f64(v, &p, "x")?));
        ep.py.push(round1(l.f64(v, &p, "y")?));
        ep.rem.push(l.u64(v, &p, "remaining")? as u32);
    }
    Ok(())
}

/// Appends one UAV's state (position, battery, active) from a `slot` or `final` line.
fn push_uav(ep: &mut ReplayEpisode, l: &Line<'_>, u: &Value, p: &str) -> Result<(), TraceError> {
    ep.ux.push(round1(l.f64(u, p, "x")?));
    ep.uy.push(round1(l.f64(u, p, "y")?));
    ep.bat.push(l.f64(u, p, "battery")?.round());
    ep.act.push(l.bool(u, p, "active")? as u8);
    Ok(())
}

/// Parses and checks a schema-2 trace (`text` = the whole file); `label` names its view.
pub fn parse_trace(text: &str, label: &str) -> Result<ReplayTrace, TraceError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (i0, first) = lines
        .next()
        .ok_or_else(|| err(0, "empty file: no header line"))?;
    let no = i0 + 1;
    let h: Value = serde_json::from_str(first).map_err(|e| err(no, format!("not JSON ({e})")))?;
    if h.get("kind").and_then(Value::as_str) != Some("header") {
        return Err(err(
            no,
            "the first line is not the trace header ({\"kind\":\"header\", ...})",
        ));
    }
    match h.get("schema") {
        None => {
            return Err(err(
                no,
                format!(
                    "the header has no `schema`: a schema-1 trace from an older uavmec; \
                     this one reads schema {READ_SCHEMA} (trace the episodes again)"
                ),
            ))
        }
        Some(s) if s.as_u64() != Some(READ_SCHEMA) => {
            return Err(err(
                no,
                format!("trace schema {s}; this uavmec reads schema {READ_SCHEMA}"),
            ))
        }
        _ => {}
    }
    let hl = Line { no, v: &h };
    let c = hl.get(&h, "", "constants")?;
    let m = hl.u64(c, "constants.", "num_uavs")? as usize;
    let n = hl.u64(c, "constants.", "num_users")? as usize;
    let declared = hl.u64(&h, "", "episodes")? as usize;
    let mut trace = ReplayTrace {
        label: label.to_string(),
        source: hl.get(&h, "", "source")?.clone(),
        num_uavs: m,
        num_users: n,
        grid_size: hl.u64(c, "constants.", "grid_size")? as usize,
        area_m: hl.f64(c, "constants.", "area_m")?,
        r_cov_m: hl.f64(c, "constants.", "r_cov_m")?,
        r_com_m: hl.f64(c, "constants.", "r_com_m")?,
        battery_j: hl.f64(c, "constants.", "battery_j")?,
        max_tasks: 1,
        episodes: Vec::new(),
    };
    let mut state = State::Between;
    let mut last = no;
    for (i, text) in lines {
        let no = i + 1;
        last = no;
        let v: Value = serde_json::from_str(text)
            .map_err(|e| err(no, format!("not JSON ({e}); a truncated trace?")))?;
        let l = Line { no, v: &v };
        let kind = l.get(&v, "", "kind")?.as_str().unwrap_or("");
        state = match (state, kind) {
            (State::Between, "episode") => {
                let k = l.u64(&v, "", "episode")? as usize;
                if k != trace.episodes.len() {
                    return Err(err(
                        no,
                        format!("episode {k} where episode {} was due", trace.episodes.len()),
                    ));
                }
                let seed = l.get(&v, "", "seed")?;
                let seed = seed.as_str().map(str::to_string).ok_or_else(|| {
                    err(
                        no,
                        "field `seed` is not a string (schema 2 writes seeds as strings)",
                    )
                })?;
                State::Slots(ReplayEpisode {
                    episode: k,
                    seed,
                    tasks_total: l.u64(&v, "", "tasks_total")?,
                    slots: 0,
                    ux: vec![],
                    uy: vec![],
                    bat: vec![],
                    act: vec![],
                    px: vec![],
                    py: vec![],
                    rem: vec![],
                    pick: vec![],
                    srv: vec![],
                    col: vec![],
                    bor: vec![],
                    nb: vec![],
                    madd: vec![],
                    mdel: vec![],
                    proc: vec![],
                    energy: vec![],
                    reward: vec![],
                    coll: vec![],
                    bv: vec![],
                })
            }
            (State::Slots(mut ep), "slot") => {
                let t = l.u64(&v, "", "t")? as usize;
                if t != ep.slots || l.u64(&v, "", "episode")? as usize != ep.episode {
                    return Err(err(
                        no,
                        format!(
                            "slot {t} of episode {} where slot {} of episode {} was due",
                            l.u64(&v, "", "episode")?,
                            ep.slots,
                            ep.episode
                        ),
                    ));
                }
                let mut r = 0.0;
                for (k, u) in l.list("uavs", m)?.iter().enumerate() {
                    let p = format!("uavs[{k}].");
                    push_uav(&mut ep, &l, u, &p)?;
                    ep.pick.push(l.opt_id(u, &p, "serve")?);
                    ep.srv.push(l.opt_id(u, &p, "served")?);
                    ep.col.push(l.bool(u, &p, "collision")? as u8);
                    ep.bor.push(l.bool(u, &p, "border")? as u8);
                    ep.nb.push(l.ids(u, &p, "neighbours")?);
                    ep.madd.push(l.ids(u, &p, "map_add")?);
                    ep.mdel.push(l.ids(u, &p, "map_del")?);
                    r += l.f64(u, &p, "reward")?;
                }
                push_users(&mut ep, &l, l.list("users", n)?)?;
                ep.proc.push(l.u64(&v, "", "processed")?);
                ep.energy
                    .push((l.f64(&v, "", "e_total")? * 1000.0).round() / 1000.0);
                ep.reward.push((r * 1e4).round() / 1e4);
                ep.coll.push(l.u64(&v, "", "collisions")?);
                ep.bv.push(l.u64(&v, "", "border_violations")?);
                ep.slots += 1;
                State::Slots(ep)
            }
            (State::Slots(mut ep), "final") => {
                if ep.slots == 0 {
                    return Err(err(no, format!("episode {} has no slot lines", ep.episode)));
                }
                for (k, u) in l.list("uavs", m)?.iter().enumerate() {
                    push_uav(&mut ep, &l, u, &format!("uavs[{k}]."))?;
                }
                push_users(&mut ep, &l, l.list("users", n)?)?;
                State::Final(ep)
            }
            (State::Final(ep), "summary") => {
                let max = (0..n).map(|u| ep.rem[u]).max().unwrap_or(1);
                trace.max_tasks = trace.max_tasks.max(max);
                trace.episodes.push(ep);
                State::Between
            }
            (State::Between, k) => {
                return Err(err(
                    no,
                    format!("`{k}` line where an `episode` line was due"),
                ))
            }
            (State::Slots(ep), k) => {
                return Err(err(
                    no,
                    format!(
                        "`{k}` line inside episode {} (a `slot` or `final` line was due)",
                        ep.episode
                    ),
                ))
            }
            (State::Final(ep), k) => {
                return Err(err(
                    no,
                    format!(
                        "`{k}` line after episode {}'s `final` (its `summary` was due)",
                        ep.episode
                    ),
                ))
            }
        };
    }
    match state {
        State::Between => {}
        State::Slots(ep) | State::Final(ep) => {
            return Err(err(
                last,
                format!(
                    "the trace ends inside episode {} (no `summary` line): truncated?",
                    ep.episode
                ),
            ))
        }
    }
    if trace.episodes.len() != declared {
        return Err(err(
            last,
            format!(
                "the trace ends after {} of the header's {declared} episodes: truncated?",
                trace.episodes.len()
            ),
        ));
    }
    Ok(trace)
}

/// The page template (inline JS/CSS; `/*REPLAY_DATA*/` stands for the traces).
const PAGE: &str = include_str!("replay_page.html");

/// The self-contained HTML page playing `traces` side by side (same episode index and slot).
pub fn render_page(traces: &[ReplayTrace]) -> String {
    let json = serde_json::to_string(traces).expect("serialisable");
    // Inside <script>, `<` could close the element: escape it as JSON allows.
    let json = json.replace('<', "\\u003c");
    PAGE.replacen("/*REPLAY_DATA*/null", &json, 1)
}
