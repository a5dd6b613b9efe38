//! MADDPG's replay buffer (openai/maddpg `ReplayBuffer`, capacity 1e6 transitions),
//! memory-lean: one slot stores the joint step of the whole swarm once — global
//! state, every UAV's observation (features as `f32`, the two binary map channels
//! bit-packed), action masks, actions, rewards, done — and the next observation
//! of a transition is the next stored slot (`(i + 1) % capacity`), never a copy.
//!
//! A slot `i` is sampleable when it is `done` (the target does not bootstrap, so
//! its successor is irrelevant) or its successor of the same episode has been
//! written (`has_next`). The newest slot of an unfinished episode, and a slot
//! whose episode was abandoned mid-way, are never drawn. Storage grows with the
//! number of slots written (up to `capacity`), not with `capacity`.

use ndarray::{Array2, ArrayD, IxDyn};
use rand::rngs::SmallRng;
use rand::Rng;
use std::io::{Read, Write};

/// Sizes of one stored slot.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ReplayLayout {
    /// M, UAVs.
    pub num_agents: usize,
    /// Length of one UAV's feature vector (57 at defaults).
    pub n_feat: usize,
    /// Length of one UAV's map `[2, G, G]` flattened (values must be 0 or 1).
    pub map_len: usize,
    /// Categorical choices `U_max + 1`.
    pub n_cat: usize,
    /// Continuous move dims (2).
    pub n_move: usize,
    /// Global state length `4M + 3N`.
    pub state_dim: usize,
}

impl ReplayLayout {
    /// u64 words of one bit-packed map.
    pub fn map_words(&self) -> usize {
        self.map_len.div_ceil(64)
    }
    /// Actor input width: features then map (`n_feat + map_len`).
    pub fn obs_dim(&self) -> usize {
        self.n_feat + self.map_len
    }
    /// Width of one UAV's action in the critic input: move then one-hot choice.
    pub fn action_dim(&self) -> usize {
        self.n_move + self.n_cat
    }
    /// Bytes stored per slot (for the memory estimate in the docs).
    pub fn bytes_per_slot(&self) -> usize {
        let m = self.num_agents;
        4 * self.state_dim
            + m * (4 * self.n_feat + 8 * self.map_words() + self.n_cat + 4 * self.n_move + 2 + 4)
            + 2
    }
}

/// One joint step of the swarm, as slices (what [`ReplayBuffer::push`] copies).
#[derive(Clone, Copy, Debug)]
pub struct SlotRef<'a> {
    /// Global state at q(t) `[state_dim]`.
    pub state: &'a [f32],
    /// Every UAV's features `[M * n_feat]`.
    pub feats: &'a [f32],
    /// Every UAV's map `[M * map_len]` (0/1 values).
    pub maps: &'a [f32],
    /// Every UAV's action mask `[M * n_cat]`.
    pub masks: &'a [bool],
    /// Every UAV's move as sent to the env `[M * n_move]`.
    pub moves: &'a [f32],
    /// Every UAV's user choice `[M]` (< n_cat).
    pub choices: &'a [usize],
    /// Every UAV's reward of the slot `[M]`.
    pub rewards: &'a [f32],
    /// The episode ended with this slot (terminated or truncated: no bootstrap).
    pub done: bool,
}

/// A sampled minibatch. `B` = batch size, `D` = state_dim, `O` = obs_dim,
/// `A` = action_dim.
#[derive(Clone, Debug)]
pub struct ReplayBatch {
    /// Slot indices drawn.
    pub index: Vec<usize>,
    /// `[B, D]`.
    pub state: Array2<f32>,
    /// `[B, D]` (a done slot's own state: unused by the target).
    pub next_state: Array2<f32>,
    /// Per UAV `[B, O]` (features then unpacked map).
    pub obs: Vec<Array2<f32>>,
    /// Per UAV `[B, O]` (`[0, O]` for a UAV not asked for).
    pub next_obs: Vec<Array2<f32>>,
    /// Per UAV `[B, n_cat]`.
    pub mask: Vec<ArrayD<bool>>,
    /// Per UAV `[B, n_cat]`.
    pub next_mask: Vec<ArrayD<bool>>,
    /// Joint stored action `[B, M * A]`: per UAV move then one-hot choice.
    pub actions: Array2<f32>,
    /// `[B, M]`.
    pub rewards: Array2<f32>,
    /// `[B]`.
    pub done: Vec<bool>,
}

/// Ring buffer of joint slots (see the module doc).
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    layout: ReplayLayout,
    capacity: usize,
    len: usize,
    head: usize,
    /// The previous push's slot, if its episode may still continue.
    open: Option<usize>,
    state: Vec<f32>,
    feats: Vec<f32>,
    maps: Vec<u64>,
    masks: Vec<bool>,
    moves: Vec<f32>,
    choices: Vec<u16>,
    rewards: Vec<f32>,
    done: Vec<bool>,
    has_next: Vec<bool>,
}

const MAGIC: &[u8; 8] = b"UAVRPL01";

impl ReplayBuffer {
    /// An empty buffer of `capacity` slots (memory is taken as slots are written).
    pub fn new(layout: ReplayLayout, capacity: usize) -> Self {
        assert!(capacity >= 2, "replay capacity must be at least 2");
        assert!(layout.n_cat <= u16::MAX as usize, "too many choices");
        ReplayBuffer {
            layout,
            capacity,
            len: 0,
            head: 0,
            open: None,
            state: Vec::new(),
            feats: Vec::new(),
            maps: Vec::new(),
            masks: Vec::new(),
            moves: Vec::new(),
            choices: Vec::new(),
            rewards: Vec::new(),
            done: Vec::new(),
            has_next: Vec::new(),
        }
    }

    /// The slot layout.
    pub fn layout(&self) -> &ReplayLayout {
        &self.layout
    }

    /// Slots stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum slots.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Heap bytes held by the stored slots.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.state.len() + self.feats.len() + self.moves.len() + self.rewards.len())
            + 8 * self.maps.len()
            + 2 * self.choices.len()
            + self.masks.len()
            + self.done.len()
            + self.has_next.len()
    }

    /// Marks the running episode as abandoned: its last slot (if not done) will
    /// never be drawn, and the next push starts a new episode.
    pub fn end_episode(&mut self) {
        self.open = None;
    }

    /// Whether slot `i` may be drawn (done, or its successor is stored).
    pub fn sampleable(&self, i: usize) -> bool {
        i < self.len && (self.done[i] || self.has_next[i])
    }

    /// Appends one joint slot (overwriting the oldest when full) and returns its
    /// index. Links it as the successor of the previous push unless that one was
    /// done or [`ReplayBuffer::end_episode`] was called. Panics on wrong lengths.
    pub fn push(&mut self, s: &SlotRef<'_>) -> usize {
        let l = &self.layout;
        let m = l.num_agents;
        assert_eq!(s.state.len(), l.state_dim, "state length");
        assert_eq!(s.feats.len(), m * l.n_feat, "feats length");
        assert_eq!(s.maps.len(), m * l.map_len, "maps length");
        assert_eq!(s.masks.len(), m * l.n_cat, "masks length");
        assert_eq!(s.moves.len(), m * l.n_move, "moves length");
        assert_eq!(s.choices.len(), m, "choices length");
        assert_eq!(s.rewards.len(), m, "rewards length");
        for (a, &c) in s.choices.iter().enumerate() {
            assert!(
                c < l.n_cat && s.masks[a * l.n_cat + c],
                "choice must be allowed"
            );
        }
        let i = self.head;
        let words = l.map_words();
        if i == self.len {
            // growing
            self.state.extend_from_slice(s.state);
            self.feats.extend_from_slice(s.feats);
            self.maps.resize(self.maps.len() + m * words, 0);
            self.masks.extend_from_slice(s.masks);
            self.moves.extend_from_slice(s.moves);
            self.choices.extend(s.choices.iter().map(|&c| c as u16));
            self.rewards.extend_from_slice(s.rewards);
            self.done.push(s.done);
            self.has_next.push(false);
            self.len += 1;
        } else {
            let d = l.state_dim;
            self.state[i * d..(i + 1) * d].copy_from_slice(s.state);
            let f = m * l.n_feat;
            self.feats[i * f..(i + 1) * f].copy_from_slice(s.feats);
            let c = m * l.n_cat;
            self.masks[i * c..(i + 1) * c].copy_from_slice(s.masks);
            let mv = m * l.n_move;
            self.moves[i * mv..(i + 1) * mv].copy_from_slice(s.moves);
            for (dst, &c) in self.choices[i * m..(i + 1) * m].iter_mut().zip(s.choices) {
                *dst = c as u16;
            }
            self.rewards[i * m..(i + 1) * m].copy_from_slice(s.rewards);
            self.done[i] = s.done;
            self.has_next[i] = false;
        }
        let dst = &mut self.maps[i * m * words..(i + 1) * m * words];
        dst.fill(0);
        for a in 0..m {
            let src = &s.maps[a * l.map_len..(a + 1) * l.map_len];
            let w = &mut dst[a * words..(a + 1) * words];
            for (j, &v) in src.iter().enumerate() {
                debug_assert!(v == 0.0 || v == 1.0, "map values must be 0 or 1");
                if v > 0.5 {
                    w[j / 64] |= 1u64 << (j % 64);
                }
            }
        }
        // the previous push (slot i − 1, always unlinked until now) gains its successor
        if let Some(p) = self.open {
            self.has_next[p] = true;
        }
        self.open = if s.done { None } else { Some(i) };
        self.head = (i + 1) % self.capacity;
        i
    }

    /// Draws `batch` sampleable slot indices uniformly with replacement
    /// (openai/maddpg's `make_index`; unsampleable draws are redrawn).
    /// Returns `None` if no slot is sampleable.
    pub fn sample_index(&self, batch: usize, rng: &mut SmallRng) -> Option<Vec<usize>> {
        if !(0..self.len).any(|i| self.sampleable(i)) {
            return None;
        }
        let mut out = Vec::with_capacity(batch);
        while out.len() < batch {
            let i = rng.random_range(0..self.len);
            if self.sampleable(i) {
                out.push(i);
            }
        }
        Some(out)
    }

    /// Successor slot of a sampleable slot (`i` itself when `i` is done).
    pub fn next_of(&self, i: usize) -> usize {
        if self.done[i] {
            i
        } else {
            (i + 1) % self.capacity
        }
    }

    /// Writes UAV `a`'s observation of slot `i` (features, then the unpacked map) into `out [O]`.
    pub fn obs_into(&self, i: usize, a: usize, out: &mut [f32]) {
        let l = &self.layout;
        let m = l.num_agents;
        let f0 = (i * m + a) * l.n_feat;
        out[..l.n_feat].copy_from_slice(&self.feats[f0..f0 + l.n_feat]);
        let words = l.map_words();
        let w = &self.maps[(i * m + a) * words..(i * m + a + 1) * words];
        // One word at a time: bit `b` of word `k` is map cell `64 k + b`.
        let map = &mut out[l.n_feat..l.n_feat + l.map_len];
        for (cells, &word) in map.chunks_mut(64).zip(w) {
            for (b, o) in cells.iter_mut().enumerate() {
                *o = ((word >> b) & 1) as f32;
            }
        }
    }

    /// Appends UAV `a`'s observation of slot `i` to `terms` as `(p, x_p)` in
    /// increasing `p`: every feature, then `(n_feat + cell, 1.0)` for each set map
    /// bit (the zeros left out), read from the packed words. One row of
    /// [`crate::tensor::sgemm::SparseRows`]; the same row as [`Self::obs_into`].
    pub fn push_obs_terms(&self, i: usize, a: usize, terms: &mut Vec<(u32, f32)>) {
        let l = &self.layout;
        let (m, nf) = (l.num_agents, l.n_feat);
        let f0 = (i * m + a) * nf;
        let words = l.map_words();
        let w = &self.maps[(i * m + a) * words..(i * m + a + 1) * words];
        terms.reserve(nf + l.map_len);
        terms.extend(
            self.feats[f0..f0 + nf]
                .iter()
                .enumerate()
                .map(|(p, &x)| (p as u32, x)),
        );
        for (k, &word) in w.iter().enumerate() {
            let base = (nf + 64 * k) as u32;
            let mut bits = word;
            while bits != 0 {
                terms.push((base + bits.trailing_zeros(), 1.0));
                bits &= bits - 1;
            }
        }
    }

    /// Global state of slot `i` `[D]`.
    pub fn state(&self, i: usize) -> &[f32] {
        let d = self.layout.state_dim;
        &self.state[i * d..(i + 1) * d]
    }

    /// Action masks of slot `i` `[M * n_cat]`.
    pub fn masks(&self, i: usize) -> &[bool] {
        let c = self.layout.num_agents * self.layout.n_cat;
        &self.masks[i * c..(i + 1) * c]
    }

    /// Moves of slot `i` `[M * n_move]`.
    pub fn moves(&self, i: usize) -> &[f32] {
        let c = self.layout.num_agents * self.layout.n_move;
        &self.moves[i * c..(i + 1) * c]
    }

    /// User choice of UAV `a` in slot `i`.
    pub fn choice(&self, i: usize, a: usize) -> usize {
        self.choices[i * self.layout.num_agents + a] as usize
    }

    /// Rewards of slot `i` `[M]`.
    pub fn rewards(&self, i: usize) -> &[f32] {
        let m = self.layout.num_agents;
        &self.rewards[i * m..(i + 1) * m]
    }

    /// Whether slot `i` ended its episode.
    pub fn done(&self, i: usize) -> bool {
        self.done[i]
    }

    /// Gathers the slots `index` (each sampleable) into a [`ReplayBatch`].
    /// `obs_agents` selects whose current observations are unpacked (the
    /// others' stay empty `[0, O]`); every UAV's next observation is unpacked.
    pub fn gather(&self, index: &[usize], obs_agents: &[usize]) -> ReplayBatch {
        let all: Vec<usize> = (0..self.layout.num_agents).collect();
        self.gather_with(index, obs_agents, &all)
    }

    /// [`Self::gather`] with `next_obs_agents` selecting whose next observations
    /// are unpacked too (the others' stay empty `[0, O]`).
    pub fn gather_with(
        &self,
        index: &[usize],
        obs_agents: &[usize],
        next_obs_agents: &[usize],
    ) -> ReplayBatch {
        let l = &self.layout;
        let (b, m, d, o, c) = (index.len(), l.num_agents, l.state_dim, l.obs_dim(), l.n_cat);
        let a_dim = l.action_dim();
        let wanted: Vec<bool> = (0..m).map(|a| obs_agents.contains(&a)).collect();
        let next_wanted: Vec<bool> = (0..m).map(|a| next_obs_agents.contains(&a)).collect();
        // Rows are appended in batch order (no zero-fill of the large arrays).
        let mut state = Vec::with_capacity(b * d);
        let mut next_state = Vec::with_capacity(b * d);
        let rows = |on: bool| Vec::with_capacity(if on { b * o } else { 0 });
        let mut obs: Vec<Vec<f32>> = wanted.iter().map(|&on| rows(on)).collect();
        let mut next_obs: Vec<Vec<f32>> = next_wanted.iter().map(|&on| rows(on)).collect();
        let mask_rows =
            || -> Vec<Vec<bool>> { (0..m).map(|_| Vec::with_capacity(b * c)).collect() };
        // (A clone of empty `Vec`s would drop their capacity.)
        let (mut mask, mut next_mask) = (mask_rows(), mask_rows());
        let mut actions = Array2::<f32>::zeros((b, m * a_dim));
        let mut rewards = Vec::with_capacity(b * m);
        let mut done = Vec::with_capacity(b);
        // Appends slot `i`'s observation by UAV `a` to `v`.
        let push_obs = |v: &mut Vec<f32>, i: usize, a: usize| {
            let n = v.len();
            v.resize(n + o, 0.0);
            self.obs_into(i, a, &mut v[n..]);
        };
        for (r, &i) in index.iter().enumerate() {
            debug_assert!(self.sampleable(i), "slot {i} is not sampleable");
            let j = self.next_of(i);
            state.extend_from_slice(self.state(i));
            next_state.extend_from_slice(self.state(j));
            let (mi, mj) = (self.masks(i), self.masks(j));
            let mv = self.moves(i);
            let act = actions.row_mut(r).into_slice().expect("row");
            for a in 0..m {
                if wanted[a] {
                    push_obs(&mut obs[a], i, a);
                }
                if next_wanted[a] {
                    push_obs(&mut next_obs[a], j, a);
                }
                mask[a].extend_from_slice(&mi[a * c..(a + 1) * c]);
                next_mask[a].extend_from_slice(&mj[a * c..(a + 1) * c]);
                let base = a * a_dim;
                act[base..base + l.n_move].copy_from_slice(&mv[a * l.n_move..(a + 1) * l.n_move]);
                act[base + l.n_move + self.choice(i, a)] = 1.0;
            }
            rewards.extend_from_slice(self.rewards(i));
            done.push(self.done[i]);
        }
        let matrix = |v: Vec<f32>, rows: usize, cols: usize| {
            Array2::from_shape_vec((rows, cols), v).expect("[rows, cols]")
        };
        let masks = |v: Vec<Vec<bool>>| -> Vec<ArrayD<bool>> {
            v.into_iter()
                .map(|x| ArrayD::from_shape_vec(IxDyn(&[b, c]), x).expect("[B, n_cat]"))
                .collect()
        };
        ReplayBatch {
            index: index.to_vec(),
            state: matrix(state, b, d),
            next_state: matrix(next_state, b, d),
            obs: (obs.into_iter().zip(&wanted))
                .map(|(v, &on)| matrix(v, if on { b } else { 0 }, o))
                .collect(),
            next_obs: (next_obs.into_iter().zip(&next_wanted))
                .map(|(v, &on)| matrix(v, if on { b } else { 0 }, o))
                .collect(),
            mask: masks(mask),
            next_mask: masks(next_mask),
            actions,
            rewards: matrix(rewards, b, m),
            done,
        }
    }

    // ------------------------------------------------------------ checkpoint

    /// Writes the whole buffer (layout, ring position, every stored slot in its
    /// packed form) as little-endian binary.
    pub fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        w.write_all(MAGIC)?;
        let layout = serde_json::to_vec(&self.layout).expect("layout serialises");
        write_u64(w, layout.len() as u64)?;
        w.write_all(&layout)?;
        for v in [
            self.capacity,
            self.len,
            self.head,
            self.open.map_or(usize::MAX, |p| p),
        ] {
            write_u64(w, v as u64)?;
        }
        write_f32s(w, &self.state)?;
        write_f32s(w, &self.feats)?;
        write_u64(w, self.maps.len() as u64)?;
        for &x in &self.maps {
            w.write_all(&x.to_le_bytes())?;
        }
        write_bools(w, &self.masks)?;
        write_f32s(w, &self.moves)?;
        write_u64(w, self.choices.len() as u64)?;
        for &x in &self.choices {
            w.write_all(&x.to_le_bytes())?;
        }
        write_f32s(w, &self.rewards)?;
        write_bools(w, &self.done)?;
        write_bools(w, &self.has_next)?;
        Ok(())
    }

    /// Reads what [`ReplayBuffer::write_to`] wrote; the layout must equal `layout`.
    pub fn read_from(r: &mut impl Read, layout: &ReplayLayout) -> Result<Self, String> {
        let io = |e: std::io::Error| e.to_string();
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic).map_err(io)?;
        if &magic != MAGIC {
            return Err("not a uavmec replay file".into());
        }
        let n = read_u64(r).map_err(io)? as usize;
        if n > 1 << 20 {
            return Err("corrupt replay header".into());
        }
        let mut lbuf = vec![0u8; n];
        r.read_exact(&mut lbuf).map_err(io)?;
        let stored: ReplayLayout = serde_json::from_slice(&lbuf).map_err(|e| e.to_string())?;
        if &stored != layout {
            return Err(format!(
                "replay layout {stored:?} does not match the learner's {layout:?}"
            ));
        }
        let capacity = read_u64(r).map_err(io)? as usize;
        let len = read_u64(r).map_err(io)? as usize;
        let head = read_u64(r).map_err(io)? as usize;
        let open = read_u64(r).map_err(io)?;
        let mut buf = ReplayBuffer::new(layout.clone(), capacity.max(2));
        buf.len = len;
        buf.head = head;
        buf.open = (open != u64::MAX).then_some(open as usize);
        buf.state = read_f32s(r).map_err(io)?;
        buf.feats = read_f32s(r).map_err(io)?;
        let nm = read_u64(r).map_err(io)? as usize;
        buf.maps = (0..nm)
            .map(|_| {
                let mut b = [0u8; 8];
                r.read_exact(&mut b).map(|_| u64::from_le_bytes(b))
            })
            .collect::<Result<_, _>>()
            .map_err(io)?;
        buf.masks = read_bools(r).map_err(io)?;
        buf.moves = read_f32s(r).map_err(io)?;
        let nc = read_u64(r).map_err(io)? as usize;
        buf.choices = (0..nc)
            .map(|_| {
                let mut b = [0u8; 2];
                r.read_exact(&mut b).map(|_| u16::from_le_bytes(b))
            })
            .collect::<Result<_, _>>()
            .map_err(io)?;
        buf.rewards = read_f32s(r).map_err(io)?;
        buf.done = read_bools(r).map_err(io)?;
        buf.has_next = read_bools(r).map_err(io)?;
        let l = &buf.layout;
        let m = l.num_agents;
        let ok = len <= buf.capacity
            && head < buf.capacity
            && buf.state.len() == len * l.state_dim
            && buf.feats.len() == len * m * l.n_feat
            && buf.maps.len() == len * m * l.map_words()
            && buf.masks.len() == len * m * l.n_cat
            && buf.moves.len() == len * m * l.n_move
            && buf.choices.len() == len * m
            && buf.rewards.len() == len * m
            && buf.done.len() == len
            && buf.has_next.len() == len;
        if !ok {
            return Err("replay file sizes are inconsistent".into());
        }
        Ok(buf)
    }
}

fn write_u64(w: &mut impl Write, v: u64) -> std::io::Result<()> {
    w.write_all(&v.to_le_bytes())
}

fn read_u64(r: &mut impl Read) -> std::io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

fn write_f32s(w: &mut impl Write, v: &[f32]) -> std::io::Result<()> {
    write_u64(w, v.len() as u64)?;
    for &x in v {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

fn read_f32s(r: &mut impl Read) -> std::io::Result<Vec<f32>> {
    let n = read_u64(r)? as usize;
    let mut bytes = vec![0u8; n * 4];
    r.read_exact(&mut bytes)?;
    Ok(bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

fn write_bools(w: &mut impl Write, v: &[bool]) -> std::io::Result<()> {
    write_u64(w, v.len() as u64)?;
    let bytes: Vec<u8> = v.iter().map(|&b| b as u8).collect();
    w.write_all(&bytes)
}

fn read_bools(r: &mut impl Read) -> std::io::Result<Vec<bool>> {
    let n = read_u64(r)? as usize;
    let mut bytes = vec![0u8; n];
    r.read_exact(&mut bytes)?;
    Ok(bytes.into_iter().map(|b| b != 0).collect())
}
