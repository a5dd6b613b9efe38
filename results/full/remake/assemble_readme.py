#!/usr/bin/env python3
"""README with the results rows replaced by draft_readme_rows.md beside this script (tokens).
usage: assemble_readme.py REPO OUT"""
import os, sys
repo, out = sys.argv[1:3]
doc = open(f"{repo}/README.md").read()
rows = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "draft_readme_rows.md")).read().rstrip("\n").split("\n")
lines = doc.split("\n")
drop_prefixes = (
    "| heuristics, Table II world",
    "| GAT-EPS-PPO, 900 episodes",
    "| Fig. 6–12 and robustness at full size",
    "| reward scale at full size",
    "| Fig. 13–15, paper-literal setting",
)
outl, inserted = [], False
for l in lines:
    if l.startswith(drop_prefixes):
        if not inserted:
            outl.extend(rows)
            inserted = True
        continue
    outl.append(l)
assert inserted
doc = "\n".join(outl)
old = "(docs/REPRODUCTION.md; every figure measured at full size with today's defaults; `--all` took 2 h 27 min on 2 cores, one invocation from nothing, and reproduced every committed figure byte for byte)"
assert old in doc
doc = doc.replace(old, "(docs/REPRODUCTION.md; every figure measured at full size with today's defaults on 10 / 5 evaluation seeds no default was chosen on, WALL_TODO)")
open(out, "w").write(doc)
print("ok")
