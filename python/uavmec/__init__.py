"""uavmec for Python: the UAV-MEC task-offloading simulator as a PettingZoo ``ParallelEnv``.

The world, its config parsing and validation, the heuristics and the trace writer are the
Rust library's (``uavmec._uavmec`` is a thin binding); docs/PYTHON.md in the repository
describes the spaces, the seeds and the vectorised path.

>>> import uavmec
>>> env = uavmec.parallel_env()
>>> obs, infos = env.reset(seed=0)
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _uavmec
from ._uavmec import EPISODE_STATS

__all__ = [
    "HEURISTICS",
    "EPISODE_STATS",
    "Heuristic",
    "UavMecEnv",
    "VecEnv",
    "parallel_env",
]

#: The heuristic policies of SPEC §4 (and voronoi-greedy, beyond SPEC).
HEURISTICS = ("random", "hover", "greedy", "voronoi-greedy", "oracle")


def _config_args(config) -> tuple[str | None, str | None]:
    """(JSON text, path) for the core: None → defaults, a dict → a config file's object
    (``{"env": {...}}``), a str or path → a config file."""
    if config is None:
        return None, None
    if isinstance(config, dict):
        return json.dumps(config), None
    if isinstance(config, (str, os.PathLike)):
        return None, os.fspath(config)
    raise TypeError(
        f"config must be None, a dict like {{'env': {{...}}}} or a path, got {type(config).__name__}"
    )


def _observation_space(g: int, f: int, u1: int) -> spaces.Dict:
    return spaces.Dict(
        {
            "map": spaces.Box(0.0, 1.0, (2, g, g), np.float32),
            "features": spaces.Box(-np.inf, np.inf, (f,), np.float32),
            "serve_mask": spaces.MultiBinary(u1),
        }
    )


def _action_space(u1: int) -> spaces.Dict:
    return spaces.Dict(
        {
            "move": spaces.Box(-1.0, 1.0, (2,), np.float32),
            "serve": spaces.Discrete(u1),
        }
    )


class UavMecEnv(ParallelEnv):
    """The swarm of paper §II as a PettingZoo ``ParallelEnv``; agents ``uav_0 … uav_{M-1}``.

    Observation of an agent: ``{"map": float32 [2, G, G], "features": float32 [F],
    "serve_mask": int8 [U_max + 1]}`` (SPEC §2). Action: ``{"move": float32 [2] in [-1, 1],
    "serve": int in 0..U_max}`` (0 = serve nobody, j = the user in slot j; a slot whose mask
    is 0 counts as 0). A grounded UAV is terminated and leaves ``agents``; the episode ends for
    all when every task is processed (terminated) or after T slots (truncated).
    """

    metadata = {"name": "uavmec_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, config=None, render_mode: str | None = None, trace=None, render_size: int = 512):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        cj, cp = _config_args(config)
        self._world = _uavmec.World(cj, cp, None if trace is None else os.fspath(trace))
        w = self._world
        self.render_mode = render_mode
        self.render_size = render_size
        #: The resolved env config (every field, defaults filled in).
        self.config = json.loads(w.config_json())
        self.possible_agents = [f"uav_{i}" for i in range(w.num_uavs)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        g, f, u1 = w.grid_size, w.feature_dim, w.max_users + 1
        self.observation_spaces = {a: _observation_space(g, f, u1) for a in self.possible_agents}
        self.action_spaces = {a: _action_space(u1) for a in self.possible_agents}
        #: The global state's space, float32 [4M + 3N] (SPEC §2).
        self.state_space = spaces.Box(-np.inf, np.inf, (w.state_dim,), np.float32)
        self.max_cycles = w.num_slots
        self._moves = np.zeros((w.num_uavs, 2), np.float32)
        self._serves = np.zeros(w.num_uavs, np.int64)

    def observation_space(self, agent: str) -> spaces.Dict:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Dict:
        return self.action_spaces[agent]

    @property
    def num_slots(self) -> int:
        """T, slots per episode."""
        return self._world.num_slots

    @property
    def episode_seed(self) -> int:
        """The seed the current episode was reset with (the trace's summary seed)."""
        return self._world.episode_seed

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Episode 0 of ``seed`` (as ``uavmec simulate --seed seed``), or, with ``seed=None``,
        the next episode of the last seed (0 if never seeded). ``options`` is ignored."""
        self._world.reset(seed)
        active = self._world.active()
        self.agents = [a for a, on in zip(self.possible_agents, active) if on]
        return self._observe(self.agents), self._infos(self.agents)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step with no live agents; call reset")
        self._moves.fill(0.0)
        self._serves.fill(0)
        for agent, a in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise ValueError(
                    f"unknown agent {agent!r}; agents are uav_0 … uav_{len(self.possible_agents) - 1}"
                )
            if isinstance(a, dict):
                mv, sv = a["move"], a["serve"]
            else:
                mv, sv = a
            self._moves[i] = mv
            self._serves[i] = int(sv)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agents {missing}")
        terminated, truncated = self._world.step(self._moves, self._serves)
        agents = self.agents
        active = self._world.active()
        rewards = self._world.rewards()
        obs = self._observe(agents)
        rew = {a: float(rewards[self._index[a]]) for a in agents}
        term = {a: bool(terminated or not active[self._index[a]]) for a in agents}
        trunc = {a: bool(truncated) for a in agents}
        infos = self._infos(agents)
        self.agents = [a for a in agents if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def _observe(self, agents):
        maps, feats, mask = self._world.observations()
        ix = self._index
        return {
            a: {"map": maps[ix[a]], "features": feats[ix[a]], "serve_mask": mask[ix[a]]}
            for a in agents
        }

    def _infos(self, agents):
        infos = self._world.infos()
        return {a: infos[self._index[a]] for a in agents}

    def state(self) -> np.ndarray:
        """The global state at q(t), float32 [4M + 3N]: per UAV (x/L, y/L, b/b0, active),
        then per user (x/L, y/L, remaining/U_n_max)."""
        return self._world.state()

    def metrics(self) -> dict:
        """SPEC §1 metrics of the episode so far (the fields of ``uavmec simulate --json``)."""
        return json.loads(self._world.metrics_json())

    def render(self):
        """With ``render_mode="rgb_array"``, a uint8 [S, S, 3] top-down frame; else None."""
        if self.render_mode is None:
            return None
        return self._world.render(self.render_size)

    def close(self):
        """Flushes the trace, if any."""
        self._world.close()


def parallel_env(config=None, render_mode: str | None = None, **kwargs) -> UavMecEnv:
    """A ``UavMecEnv``: ``config`` None (Table II and the repository's defaults), a dict shaped
    like a config file (``{"env": {"num_uavs": 5}}``) or a config file's path; a bad field
    raises ``ValueError`` naming it and its range. ``trace=path`` writes the JSON-lines trace
    of ``uavmec simulate --trace``; ``render_size`` sets the rgb_array frame's side."""
    return UavMecEnv(config, render_mode=render_mode, **kwargs)


class Heuristic:
    """A heuristic policy of the library (one of ``HEURISTICS``), reseeded per episode as
    ``uavmec simulate`` reseeds it, so the same seed gives the CLI's actions."""

    def __init__(self, name: str):
        self._h = _uavmec.Heuristic(name)

    @property
    def name(self) -> str:
        return self._h.name

    def arrays(self, env: UavMecEnv) -> tuple[np.ndarray, np.ndarray]:
        """Actions of every UAV: moves float32 [M, 2], serves int64 [M]."""
        return self._h.act(env.unwrapped._world)

    def act(self, env: UavMecEnv) -> dict[str, dict]:
        """An action dict for ``env.step`` (live agents only)."""
        mv, sv = self.arrays(env)
        ix = env.unwrapped._index
        return {a: {"move": mv[ix[a]], "serve": int(sv[ix[a]])} for a in env.agents}


class VecEnv:
    """``n`` worlds of one config stepped together by the Rust core.

    Observations and results live in numpy arrays allocated once and overwritten in place by
    each ``reset``/``step`` (copy what you keep): ``maps`` float32 [n, M, 2, G, G],
    ``features`` float32 [n, M, F], ``serve_mask`` int8 [n, M, U_max + 1], ``state`` float32
    [n, 4M + 3N], ``active`` bool [n, M], ``rewards`` float64 [n, M], ``terminated``,
    ``truncated``, ``done`` bool [n]. A world whose episode ends is reset at once to its next
    episode: its observation rows show the new episode, its rewards and flags the last slot,
    and ``episode_stats`` [n, 5] the finished episode (columns ``EPISODE_STATS``).
    Actions go in ``moves`` float32 [n, M, 2] and ``serves`` int64 [n, M] (or pass arrays).
    World i plays ``uavmec simulate --seed (seed + i)``'s episodes in order.
    """

    def __init__(self, n: int, config=None, threads: int = 1):
        cj, cp = _config_args(config)
        self._v = _uavmec.VecWorld(n, cj, cp, threads)
        v = self._v
        self.num_envs = v.num_envs
        self.maps = v.maps
        self.features = v.features
        self.serve_mask = v.serve_mask
        self.state = v.state
        self.active = v.active
        self.rewards = v.rewards
        self.episode_stats = v.episode_stats
        ended = v.ended
        self.terminated = ended[:, 0]
        self.truncated = ended[:, 1]
        self.done = ended[:, 2]
        self.num_agents = self.features.shape[1]
        self.max_users = self.serve_mask.shape[2] - 1
        self.moves = np.zeros((n, self.num_agents, 2), np.float32)
        self.serves = np.zeros((n, self.num_agents), np.int64)

    def reset(self, seed: int | None = None) -> None:
        """World i starts episode 0 of ``seed + i``; with None, each world's next episode."""
        self._v.reset(seed)

    def step(self, moves: np.ndarray | None = None, serves: np.ndarray | None = None) -> None:
        """Steps every world with ``moves``/``serves`` (default: the ``moves``/``serves``
        buffers); a serve outside 0..U_max raises ValueError before any world moves."""
        mv = self.moves if moves is None else np.ascontiguousarray(moves, dtype=np.float32)
        sv = self.serves if serves is None else np.ascontiguousarray(serves, dtype=np.int64)
        self._v.step(mv, sv)
