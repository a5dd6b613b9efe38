"""The vectorised path: in-place arrays, the same worlds as the single env, auto-reset, threads."""

import numpy as np
import pytest

import uavmec

SMALL = {"env": {"num_uavs": 4, "num_users": 15, "num_slots": 6,
                 "faults": {"ground_rate": 0.05}}}


def single(i, seed):
    env = uavmec.parallel_env(SMALL)
    env.reset(seed=seed + i)
    return env


def stacked(env):
    maps, feats, mask = env.unwrapped._world.observations()
    return maps, feats, mask


def test_vec_worlds_play_the_single_envs_episodes_through_auto_reset():
    n, seed = 3, 11
    vec = uavmec.VecEnv(n, SMALL)
    vec.reset(seed=seed)
    envs = [single(i, seed) for i in range(n)]
    rng = np.random.default_rng(0)
    resets = 0
    for t in range(20):  # > 3 episodes of 6 slots
        for i, e in enumerate(envs):
            maps, feats, mask = stacked(e)
            np.testing.assert_array_equal(vec.maps[i], maps)
            np.testing.assert_array_equal(vec.features[i], feats)
            np.testing.assert_array_equal(vec.serve_mask[i], mask)
            np.testing.assert_array_equal(vec.state[i], e.state())
            np.testing.assert_array_equal(vec.active[i], e.unwrapped._world.active())
        vec.moves[:] = rng.uniform(-1, 1, vec.moves.shape)
        vec.serves[:] = rng.integers(0, vec.max_users + 1, vec.serves.shape)
        vec.step()
        for i, e in enumerate(envs):
            w = e.unwrapped._world
            term, trunc = w.step(vec.moves[i], vec.serves[i])
            np.testing.assert_array_equal(vec.rewards[i], w.rewards())
            assert (vec.terminated[i], vec.truncated[i]) == (term, trunc)
            if term or trunc:
                m = e.metrics()
                assert vec.done[i]
                assert vec.episode_stats[i, 0] == pytest.approx(m["processed_pct"])
                assert vec.episode_stats[i, 1] == pytest.approx(m["return_sum"])
                assert vec.episode_stats[i, 4] == m["slots"]
                e.reset()
                resets += 1
    assert resets >= 6


def test_arrays_are_allocated_once_and_written_in_place():
    vec = uavmec.VecEnv(2)
    arrays = [vec.maps, vec.features, vec.serve_mask, vec.state, vec.rewards, vec.active]
    ptrs = [a.__array_interface__["data"][0] for a in arrays]
    before = vec.features.copy()
    vec.step()
    assert all(a is b for a, b in zip(arrays, [vec.maps, vec.features, vec.serve_mask,
                                               vec.state, vec.rewards, vec.active]))
    assert ptrs == [a.__array_interface__["data"][0] for a in arrays]
    assert not np.array_equal(before, vec.features)  # batteries drained: rewritten in place
    assert vec.maps.shape == (2, 10, 2, 16, 16) and vec.maps.dtype == np.float32


def test_threads_give_the_same_worlds():
    out = []
    for threads in (1, 2):
        vec = uavmec.VecEnv(5, SMALL, threads=threads)
        vec.reset(seed=3)
        rng = np.random.default_rng(1)
        rows = []
        for _ in range(15):
            vec.step(rng.uniform(-1, 1, vec.moves.shape),
                     rng.integers(0, vec.max_users + 1, vec.serves.shape))
            rows.append((vec.rewards.copy(), vec.features.copy(), vec.done.copy()))
        out.append(rows)
    for (r1, f1, d1), (r2, f2, d2) in zip(*out):
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(f1, f2)
        np.testing.assert_array_equal(d1, d2)


def test_bad_vec_actions_raise_before_any_world_moves():
    vec = uavmec.VecEnv(3)
    before = vec.features.copy()
    vec.serves[2, 1] = -1
    with pytest.raises(ValueError, match=r"world 2: action of uav_1.*0\.\.=8, got -1"):
        vec.step()
    np.testing.assert_array_equal(before, vec.features)
    with pytest.raises(ValueError, match=r"moves must have shape \[3, 10, 2\]"):
        vec.step(np.zeros((3, 10, 3)), np.zeros((3, 10)))
    with pytest.raises(ValueError, match="number of worlds"):
        uavmec.VecEnv(0)
