#!/usr/bin/env python3
"""The tuning budget per learner (docs/REPRODUCTION.md, "Tuning budget"):
python3 results/tuning/budget.py

Counts the committed tuning runs per learner: runs, named configurations (a run's name without
its -sSEED suffix), and the range of training lengths. A run is on record by its run directory
(results/tuning/runs/NAME-sSEED/manifest.json) or, where that was not committed (session 13's),
by the deterministic test of it (results/tuning/evals/NAME-sSEED/manifest.json, which holds the
model's config); heuristic tests (h_*) are not runs."""
import collections, json, os

HERE = os.path.dirname(os.path.abspath(__file__))
found = {}
for sub in ("runs", "evals"):
    d = os.path.join(HERE, sub)
    for name in sorted(os.listdir(d)):
        p = os.path.join(d, name, "manifest.json")
        if name.startswith("h_") or name in found or not os.path.exists(p):
            continue
        found[name] = json.load(open(p))["config"]
runs, names, eps = collections.Counter(), collections.defaultdict(set), collections.defaultdict(list)
for name, c in found.items():
    a = c["algo"]["name"]
    runs[a] += 1
    names[a].add(name.rsplit("-s", 1)[0])
    eps[a].append(c["train"]["episodes"])
print("learner | runs | configurations | episodes")
for a, n in runs.most_common():
    print(f"{a} | {n} | {len(names[a])} | {min(eps[a])}–{max(eps[a])}")
