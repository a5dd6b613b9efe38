"""Same seed, same actions: the binding writes `uavmec simulate --trace`'s bytes, slot by slot."""

import json
import subprocess

import pytest

import uavmec


def python_trace(path, policy, seed, episodes, config):
    env = uavmec.parallel_env(config, trace=path)
    h = uavmec.Heuristic(policy)
    for k in range(episodes):
        env.reset(seed=seed if k == 0 else None)
        while env.agents:
            env.step(h.act(env))
    env.close()
    return path.read_bytes()


@pytest.mark.parametrize(
    "policy,config",
    [
        ("greedy", None),
        ("random", {"env": {"faults": {"link_drop_prob": 0.2}}}),
        ("voronoi-greedy", {"env": {"num_uavs": 6, "num_users": 30}}),
    ],
)
def test_trace_matches_the_cli_byte_for_byte(tmp_path, uavmec_bin, policy, config):
    seed, episodes = 5, 2
    cmd = [uavmec_bin, "simulate", "--policy", policy, "--seed", str(seed),
           "--episodes", str(episodes), "--trace", str(tmp_path / "cli.jsonl")]
    if config is not None:
        (tmp_path / "c.json").write_text(json.dumps(config))
        cmd += ["--config", str(tmp_path / "c.json")]
    subprocess.run(cmd, check=True, capture_output=True)
    cli = (tmp_path / "cli.jsonl").read_bytes().splitlines()
    py = python_trace(tmp_path / "py.jsonl", policy, seed, episodes, config).splitlines()
    kinds = [json.loads(line)["kind"] for line in cli]
    assert kinds.count("summary") == episodes and kinds.count("slot") > 50
    for i, (a, b) in enumerate(zip(cli, py)):
        assert a == b, f"line {i} ({kinds[i]}) differs"
    assert len(cli) == len(py)


def test_other_seed_gives_another_trace(tmp_path):
    a = python_trace(tmp_path / "a.jsonl", "greedy", 1, 1, None)
    b = python_trace(tmp_path / "b.jsonl", "greedy", 2, 1, None)
    assert a.splitlines()[1] != b.splitlines()[1]
