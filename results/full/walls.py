#!/usr/bin/env python3
"""Σ, median and range of `wall_s` over the point files of a reproduce output
directory (default results/full), by learner for training points and by
player for evaluation points. docs/REPRODUCTION.md, "Wall time".

usage: python3 results/full/walls.py [OUT_DIR]
"""
import glob
import json
import os
import re
import statistics
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "results/full"
groups = {}
for stage in ("train", "eval"):
    for path in glob.glob(os.path.join(root, "points", stage, "*.json")):
        key = os.path.basename(path)[: -len(".json")]
        algo = key.split("__")[0]
        if stage == "eval":
            trained = re.search(r"__e\d+__", key) is not None
            algo = ("model: " if trained else "heuristic: ") + algo
        wall = json.load(open(path))["wall_s"]
        groups.setdefault((stage, algo), []).append(wall)

print("| stage | learner / player | points | median s | min–max s | Σ s |")
print("|---|---|---|---|---|---|")
total = {"train": 0.0, "eval": 0.0}
for (stage, algo), w in sorted(groups.items(), key=lambda kv: (kv[0][0] != "train", kv[0][1])):
    total[stage] += sum(w)
    print(f"| {stage} | {algo} | {len(w)} | {statistics.median(w):.0f} | "
          f"{min(w):.0f}–{max(w):.0f} | {sum(w):.0f} |")
s = total["train"] + total["eval"]
print(f"\nΣ training {total['train'] / 3600:.2f} h, Σ evaluation {total['eval'] / 3600:.2f} h, "
      f"Σ {s / 3600:.2f} one-core h: ≈ {s / 7200:.2f} h of wall time at --jobs 2")
