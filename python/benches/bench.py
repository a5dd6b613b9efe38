"""UAV-slots per second through the binding, random actions, Table II defaults (M = 10,
N = 50), the workload of `uavmec bench --sections env` (its first line): moves uniform in
[-1, 1]², serve uniform in {0, 1, 2}. Prints JSON lines; docs/PYTHON.md has the figures.

    python python/benches/bench.py [--slots 200000] [--envs 64]
"""

import argparse
import json
import time

import numpy as np

import uavmec


def single(slots: int, seed: int) -> dict:
    """The PettingZoo path: action dicts in, observation/reward/info dicts out."""
    env = uavmec.parallel_env()
    rng = np.random.default_rng(seed)
    m = len(env.possible_agents)
    done = 0
    start = time.perf_counter()
    env.reset(seed=seed)
    while done < slots:
        if not env.agents:
            env.reset()
        mv = rng.uniform(-1, 1, (m, 2)).astype(np.float32)
        sv = rng.integers(0, 3, m)
        env.step({a: {"move": mv[i], "serve": int(sv[i])} for i, a in enumerate(env.agents)})
        done += 1
    s = time.perf_counter() - start
    return {"path": "parallel_env", "slots": done, "seconds": s, "uav_slots_per_s": done * m / s}


def vectorised(slots: int, n: int, threads: int, seed: int) -> dict:
    """The VecEnv path: actions written into its buffers, observations read in place."""
    vec = uavmec.VecEnv(n, threads=threads)
    rng = np.random.default_rng(seed)
    vec.reset(seed=seed)
    steps = max(1, slots // n)
    in_step = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        rng.random(out=vec.moves, dtype=np.float32)
        vec.moves *= 2
        vec.moves -= 1
        vec.serves[:] = rng.integers(0, 3, vec.serves.shape)
        t0 = time.perf_counter()
        vec.step()
        in_step += time.perf_counter() - t0
    s = time.perf_counter() - start
    m = vec.num_agents
    return {"path": "VecEnv", "envs": n, "threads": threads, "slots": steps * n,
            "seconds": s, "uav_slots_per_s": steps * n * m / s,
            "step_seconds": in_step, "step_uav_slots_per_s": steps * n * m / in_step}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--slots", type=int, default=200_000 // 10)
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    print(json.dumps(single(a.slots, a.seed)))
    for threads in (1, 2):
        print(json.dumps(vectorised(a.slots, a.envs, threads, a.seed)))


if __name__ == "__main__":
    main()
