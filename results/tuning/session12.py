#!/usr/bin/env python3
"""Session 12-13 scores (docs/TUNING.md):
python3 results/tuning/session12.py [--base NAME] NAME-sSEED ...

Reads results/tuning/evals/NAME-sSEED/eval.csv (`uavmec eval --checkpoint ... --out`) and the
heuristics' evals on the same test episodes, h_greedy-sSEED, h_voronoi-greedy-sSEED,
h_oracle-sSEED (`uavmec eval --policy P --seed SEED --out ...`; the test episodes derive from
the seed alone, so every pair is per episode). Prints processed %, collisions, the greedy->oracle
normalised score (report::stats::normalized_score) and the paired difference against
voronoi-greedy with its 95 % t interval over the test episodes, and the same against the
session's baseline run NAME-sSEED (--base, default s12_base; session 13's is s13_base900) when
it is there."""
import csv, math, os, sys

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), "evals")

def col(run, name):
    with open(os.path.join(D, run, "eval.csv")) as f:
        return [float(r[name]) for r in csv.DictReader(f)]

def mean(x):
    return sum(x) / len(x)

def paired(p, q):
    """Mean of p - q and its 95 % t interval half-width (n > 100: 1.966)."""
    d = [a - b for a, b in zip(p, q)]
    n = len(d)
    sd = math.sqrt(sum((x - mean(d)) ** 2 for x in d) / (n - 1))
    return mean(d), 1.966 * sd / math.sqrt(n)

args = sys.argv[1:]
base_name = "s12_base"
if args[:1] == ["--base"]:
    base_name, args = args[1], args[2:]
print(f"run | proc % | coll. | normalised | vs voronoi-greedy (95% CI) | vs {base_name} (95% CI) | n")
for run in args:
    seed = run.rsplit("-s", 1)[1]
    p = col(run, "processed_pct")
    g = col(f"h_greedy-s{seed}", "processed_pct")[: len(p)]
    v = col(f"h_voronoi-greedy-s{seed}", "processed_pct")[: len(p)]
    o = col(f"h_oracle-s{seed}", "processed_pct")[: len(p)]
    dv, hv = paired(p, v)
    base = f"{base_name}-s{seed}"
    vb = "-"
    if run != base and os.path.exists(os.path.join(D, base, "eval.csv")):
        db, hb = paired(p, col(base, "processed_pct"))
        vb = f"{db:+.2f} [{db-hb:+.2f}, {db+hb:+.2f}]"
    norm = (mean(p) - mean(g)) / (mean(o) - mean(g))
    print(f"{run} | {mean(p):.2f} | {mean(col(run, 'collisions')):.2f} | {norm:.3f} | "
          f"{dv:+.2f} [{dv-hv:+.2f}, {dv+hv:+.2f}] | {vb} | {len(p)} "
          f"(greedy {mean(g):.2f}, voronoi {mean(v):.2f}, oracle {mean(o):.2f})")
