#!/usr/bin/env python3
"""Assemble the new docs/REPRODUCTION.md (with ⟦tokens⟧) from the current one and the drafts.
usage: assemble.py REPO OUT_DRAFT"""
import sys, os
repo, out = sys.argv[1:3]
N = os.path.dirname(os.path.abspath(__file__)) + "/"
doc = open(os.path.join(repo, "docs/REPRODUCTION.md")).read()
def read(name):
    p = N + name
    return open(p).read().rstrip("\n") + "\n" if os.path.exists(p) else ""
def cut(s, start, end, new, keep_end=True):
    i = s.index(start)
    j = s.index(end, i)
    if not keep_end:
        j += len(end)
    return s[:i] + new + s[j:]
# 1. status
doc = cut(doc, "**Status (this page's numbers):**", "## Commands", read("draft_top.md") + "\n")
# 2. seeds: replace from the tuning-seed paragraph to the tuning budget
doc = cut(doc, "The figures committed under `results/full` were made on the **tuning** seeds",
          "**Tuning budget**", read("draft_seeds_status.md") + "\n")
# seeds table and the statistics paragraph
doc = doc.replace("| tuning (`--seed-set tuning`, today's default) | 0, 10 000, 20 000, 30 000, 40 000 (seed index i → 10 000·i), and 1, 2 | every experiment that chose a default (docs/TUNING.md, `results/tuning`), and every figure committed so far |",
                  "| tuning (`--seed-set tuning`; the default with `--quick`) | 0, 10 000, 20 000, 30 000, 40 000 (seed index i → 10 000·i), and 1, 2 | every experiment that chose a default (docs/TUNING.md, `results/tuning`), and the quick figures (`results/quick`) |")
doc = doc.replace("| evaluation (`--seed-set evaluation`) | 5 000 000 000 + 10 000·i, i = 0…9 | reporting only: no default was ever chosen on them |",
                  "| evaluation (`--seed-set evaluation`; the default at full size) | 5 000 000 000 + 10 000·i, i = 0…9 | reporting only: no default was ever chosen on them; every figure in `results/full` |")
old = """CI; `paired_differences`; `normalized_score` (local greedy = 0, oracle = 1). Every merge now
writes its tables with them ("Statistics" below); the tables committed under `results/full` were
merged before, with a 2 000-resample percentile bootstrap called 95 % at every n (a redraw reads
them as `bootstrap (2 000, older table)`)."""
assert old in doc
doc = doc.replace(old, """CI; `paired_differences`; `normalized_score` (local greedy = 0, oracle = 1). Every merge writes
its tables with them ("Statistics" below).""")
doc = doc.replace("Statistics for that remake (`report::stats`", "Statistics (`report::stats`")
# 3. sizes
doc = doc.replace("| seeds (all figures but 6–8) | 3 | 2 |", "| seed set (`--seed-set`) | evaluation | tuning |\n| seeds (all figures but the headline ones) | 5 | 2 |")
doc = doc.replace("| seeds of the headline curves (Fig. 6–8) | 5 | 2 |", "| seeds of the headline figures (Fig. 6–8, the 2×2, sensing, and the sweeps of the headline models) | 10 | 2 |")
# 5. claims checker
doc = doc.replace("committed file (no committed figure has `scores.csv` yet, so the list is empty until the remake)",
                  "committed file (every number of \"Claims, ours, holds?\" and of the README's results table)")
# per-figure plan table: today's seeds and the dry run's one-core seconds
def plan_row(doc, start, repl):
    i = doc.index("\n| " + start + " |") + 1
    j = doc.index("\n", i)
    row = doc[i:j]
    for a, b in repl:
        assert a in row, (start, a)
        row = row.replace(a, b)
    return doc[:i] + row + doc[j:]
doc = plan_row(doc, "6, 7, 8", [("× headline seeds (5)", "× headline seeds (10)"), ("| 8 014 at 10 headline seeds |", "| 8 014 |")])
doc = plan_row(doc, "9, 10", [("GAT-EPS-PPO seed 0 (shared with 6–8)", "GAT-EPS-PPO, the first seed (shared with 6–8)"), ("| 541 |", "| 235 each |")])
doc = plan_row(doc, "11", [("| 3 590 at 10 headline seeds |", "| 3 590 |")])
doc = plan_row(doc, "12", [("| 2 930 |", "| 3 715 |")])
doc = plan_row(doc, "13", [("× 3 seeds", "× `--seeds` (5)"), ("| 10 104 |", "| 7 024 |")])
doc = plan_row(doc, "14, 15", [("| 9 572 |", "| 6 790 each |")])
doc = plan_row(doc, "robust-ground", [("| 4 783 |", "| 6 750 |")])
doc = plan_row(doc, "robust-links", [("| 4 783 |", "| 6 750 |")])
doc = plan_row(doc, "reward-scale", [("× 3 seeds", "× `--seeds` (5)"), ("| 8 110 |", "| 6 109 |")])
doc = plan_row(doc, "literal", [("× 3 seeds", "× `--seeds` (5)"), ("| 8 110 |", "| 5 866 |")])
doc = plan_row(doc, "tradeoff", [("× 3 seeds", "× `--seeds` (5)"), ("| 12 988 |", "| 10 984 |")])
doc = plan_row(doc, "gat2x2", [("| 8 244 at 10 headline seeds |", "| 8 244 |")])
doc = plan_row(doc, "sensing", [("| 8 244 at 10 headline seeds |", "| 8 244 |")])
doc = plan_row(doc, "ablation (not in `--all`)", [("GAT-EPS-PPO × 3 seeds: defaults, and each of 9 ingredients removed alone (gain, Voronoi target, navigation features, new-cell bonus, reward scale, LR annealing, own credit, task weights, ego map); EPS-PPO (the GAT removed) × 3 seeds", "GAT-EPS-PPO × `--seeds` (5): defaults, and each of 10 ingredients removed alone (gain, Voronoi target, navigation features, new-cell bonus, reward scale, LR annealing, norm move clip, own credit, task weights, ego map); EPS-PPO (the GAT removed) × `--seeds`"), ("| 17 290 |", "| 13 696 |")])
doc = doc.replace('"one-core s" is the cost model\'s estimate at full size (`--dry-run`), for the figure\'s own points;',
                  '"one-core s" is the cost model\'s estimate at today\'s full size (`--dry-run`; 10 headline, 5 other seeds), for the figure\'s own points;')
# wall time section
doc = cut(doc, "## Wall time", "## Claims, ours, holds?", read("draft_wall.md") + "\n")
# 7. claims section
parts = ["draft_summary.md", "draft_headline.md", "draft_gat2x2.md", "draft_sensing.md",
         "draft_fig910.md", "draft_fig11_robust.md", "draft_fig13.md", "draft_reward_scale.md",
         "draft_literal.md", "draft_tradeoff.md", "draft_ablation.md"]
body = "\n".join(read(p) for p in parts if read(p))
doc = cut(doc, "## Claims, ours, holds?", "### Quick figures", body + "\n")
open(out, "w").write(doc)
missing = [p for p in parts if not read(p)]
print("assembled", out, "missing drafts:", missing)
