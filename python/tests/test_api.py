"""The PettingZoo API: the standard test suite, spaces, configs, errors, grounded agents."""

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import uavmec

FAULTS = {"env": {"faults": {"grounded": [{"uav": 1, "slot": 5}], "ground_rate": 0.01}}}


def test_parallel_api_test_passes():
    parallel_api_test(uavmec.parallel_env(), num_cycles=200)


def test_parallel_api_test_passes_with_grounded_uavs():
    parallel_api_test(uavmec.parallel_env(FAULTS), num_cycles=200)


def test_parallel_seed_test_passes():
    parallel_seed_test(lambda: uavmec.parallel_env())
    parallel_seed_test(lambda: uavmec.parallel_env(FAULTS))


def test_observations_lie_in_their_spaces_and_state_has_its_shape():
    env = uavmec.parallel_env({"env": {"num_uavs": 4, "num_users": 12, "num_slots": 30}})
    obs, _ = env.reset(seed=3)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a]), a
        assert env.state().shape == env.state_space.shape == (4 * 4 + 3 * 12,)
        acts = {}
        for a in env.agents:
            mask = obs[a]["serve_mask"]
            acts[a] = {"move": rng.uniform(-1, 1, 2).astype(np.float32),
                       "serve": int(rng.choice(np.flatnonzero(mask)))}
        obs, *_ = env.step(acts)
        steps += 1
    assert steps == 30


def test_serve_mask_marks_the_filled_user_slots():
    env = uavmec.parallel_env()
    obs, _ = env.reset(seed=0)
    f_user = 5 + 5 * 4  # own block, K = 4 neighbour blocks of 5
    seen_user = False
    for a, o in obs.items():
        mask, feats = o["serve_mask"], o["features"]
        assert mask[0] == 1
        present = feats[f_user + 3:f_user + 4 * 8:4]  # each user block's `present`
        np.testing.assert_array_equal(mask[1:], present.astype(np.int8))
        seen_user |= bool(mask[1:].any())
    assert seen_user


def test_infos_carry_processed_energy_collisions_and_neighbours():
    env = uavmec.parallel_env()
    obs, _ = env.reset(seed=1)
    h = uavmec.Heuristic("greedy")
    r_com, area = env.config["r_com_m"], env.config["area_m"]
    energy = 0.0
    while env.agents:
        obs, rew, term, trunc, infos = env.step(h.act(env))
        for a, i in infos.items():
            assert i["energy_j"] == pytest.approx(
                i["e_hover_j"] + i["e_fly_j"] + i["e_rx_j"] + i["e_proc_j"])
            x, y = obs[a]["features"][:2] * area
            for nb in i["neighbours"]:
                nx, ny = obs[nb]["features"][:2] * area
                assert math.hypot(nx - x, ny - y) <= r_com + 1e-3
        energy += next(iter(infos.values()))["slot_energy_j"]
        last = next(iter(infos.values()))
    m = env.metrics()
    assert last["processed_pct"] == pytest.approx(m["processed_pct"])
    assert last["processed"] == m["processed"]
    assert energy == pytest.approx(m["energy_j"])
    assert m["processed_pct"] > 50


def test_grounded_uav_is_terminated_and_leaves_agents():
    env = uavmec.parallel_env({"env": {"faults": {"grounded": [{"uav": 1, "slot": 5}]}}})
    env.reset(seed=0)
    h = uavmec.Heuristic("hover")
    for t in range(5):
        assert "uav_1" in env.agents
        _, _, term, _, infos = env.step(h.act(env))
    assert term["uav_1"] and not infos["uav_1"]["active"]
    assert not any(v for a, v in term.items() if a != "uav_1")
    assert "uav_1" not in env.agents and len(env.agents) == 9
    obs, *_ = env.step(h.act(env))
    assert "uav_1" not in obs


def test_bad_config_field_raises_value_error_naming_field_and_range():
    with pytest.raises(ValueError, match=r"env\.num_uavs.*1\.\.=1000, got 0"):
        uavmec.parallel_env({"env": {"num_uavs": 0}})
    with pytest.raises(ValueError, match=r"env\.reward\.w1"):
        uavmec.parallel_env({"env": {"reward": {"w1": -1.0}}})
    with pytest.raises(ValueError, match=r"env\.no_such_field"):
        uavmec.parallel_env({"env": {"no_such_field": 1}})
    with pytest.raises(ValueError, match=r"num_uavs.*unknown field.*expected one of `env`, `algo`"):
        uavmec.parallel_env({"num_uavs": 3})
    with pytest.raises(ValueError, match=r"env\.num_uavs"):
        uavmec.VecEnv(2, {"env": {"num_uavs": 0}})
    with pytest.raises(ValueError, match="render_mode"):
        uavmec.parallel_env(render_mode="human")


def test_config_file_path_is_read_like_the_cli(tmp_path):
    p = tmp_path / "c.json"
    p.write_text('{"env": {"num_uavs": 3, "obs": {"grid_size": 8}}}')
    env = uavmec.parallel_env(p)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.observation_space("uav_0")["map"].shape == (2, 8, 8)
    p.write_text('{"env": {"obs": {"grid_size": 7}}}')
    with pytest.raises(ValueError, match=r"env\.obs\.grid_size.*even"):
        uavmec.parallel_env(str(p))


def test_bad_actions_raise_value_error():
    env = uavmec.parallel_env()
    env.reset(seed=0)
    ok = {a: {"move": [0.0, 0.0], "serve": 0} for a in env.agents}
    with pytest.raises(ValueError, match=r"uav_3.*serve.*0\.\.=8, got 9"):
        env.step({**ok, "uav_3": {"move": [0, 0], "serve": 9}})
    with pytest.raises(ValueError, match="unknown agent 'uav_99'"):
        env.step({**ok, "uav_99": {"move": [0, 0], "serve": 0}})
    bad = dict(ok)
    del bad["uav_2"]
    with pytest.raises(ValueError, match="uav_2"):
        env.step(bad)
    assert env.unwrapped._world.t == 0  # nothing was stepped
    env.step({a: ((0.5, -0.5), 0) for a in env.agents})  # tuples work too
    assert env.unwrapped._world.t == 1


def test_rgb_array_frame_shows_the_world():
    env = uavmec.parallel_env(render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8
    blue = (frame[..., 2] > 150) & (frame[..., 0] < 80)
    orange = (frame[..., 0] > 200) & (frame[..., 2] < 60)
    assert blue.sum() > 20 and orange.sum() > 20
    assert uavmec.parallel_env().render() is None


def test_heuristics_are_callable_and_rank_as_in_rust():
    pct = {}
    for name in uavmec.HEURISTICS:
        env = uavmec.parallel_env()
        h = uavmec.Heuristic(name)
        assert h.name == name
        total = 0.0
        for k in range(3):
            env.reset(seed=7 if k == 0 else None)
            while env.agents:
                env.step(h.act(env))
            total += env.metrics()["processed_pct"]
        pct[name] = total / 3
    assert pct["hover"] < pct["greedy"] < pct["oracle"], pct
    with pytest.raises(ValueError, match="policy must be one of"):
        uavmec.Heuristic("smart")
