"""docs/PYTHON.md's two examples run as written, and its training loop learns."""

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def blocks():
    text = (ROOT / "docs" / "PYTHON.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_docs_examples_run_and_the_training_loop_learns(tmp_path, monkeypatch):
    rollout, train = blocks()
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(rollout, ns)
    lines = (tmp_path / "greedy.jsonl").read_text().splitlines()
    assert len(lines) >= 3 and '"kind":"summary"' in lines[-1]
    assert ns["env"].metrics()["processed_pct"] > 60
    ns = {}
    exec(train, ns)
    h = ns["history"]
    assert len(h) == 60
    first, last = np.mean(h[:10]), np.mean(h[-10:])
    # Random moves serve ≈ 42 %; the learnt moves must beat them by a clear margin.
    assert last > first + 10, (first, last)
