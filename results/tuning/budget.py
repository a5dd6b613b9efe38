#!/usr/bin/env python3
"""The tuning budget per learner (docs/REPRODUCTION.md, "Tuning budget"):
python3 results/tuning/budget.py

Counts the committed tuning runs (results/tuning/runs/*/manifest.json) per learner: runs,
named configurations (a run directory's name without its -sSEED suffix), and the range of
training lengths."""
import collections, json, os

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs")
runs, names, eps = collections.Counter(), collections.defaultdict(set), collections.defaultdict(list)
for d in sorted(os.listdir(D)):
    p = os.path.join(D, d, "manifest.json")
    if not os.path.exists(p):
        continue
    c = json.load(open(p))["config"]
    a = c["algo"]["name"]
    runs[a] += 1
    names[a].add(d.rsplit("-s", 1)[0])
    eps[a].append(c["train"]["episodes"])
print("learner | runs | configurations | episodes")
for a, n in runs.most_common():
    print(f"{a} | {n} | {len(names[a])} | {min(eps[a])}–{max(eps[a])}")
