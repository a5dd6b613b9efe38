#!/usr/bin/env python3
"""Token table of a sweep figure: rows x, columns series: ⟦fig|series|metric|mean|dec|x⟧.
usage: sweep_table.py ROOT FIG METRIC DEC [series,...]"""
import csv, sys
root, fig, metric, dec = sys.argv[1:5]
want = sys.argv[5].split(",") if len(sys.argv) > 5 else None
rows = list(csv.DictReader(open(f"{root}/fig{fig}/table.csv")))
rows = [r for r in rows if r["metric"] == metric and r["x"] != "NaN"]
series = want or list(dict.fromkeys(r["series"] for r in rows))
xs = sorted({float(r["x"]) for r in rows})
fx = lambda x: f"{x:g}"
print("| x | " + " | ".join(series) + " |")
print("|---" * (len(series) + 1) + "|")
for x in xs:
    cells = []
    for s in series:
        if any(r["series"] == s and float(r["x"]) == x and r["n_seeds"] != "0" for r in rows):
            cells.append(f"⟦{fig}|{s}|{metric}|mean|{dec}|{fx(x)}⟧")
        else:
            cells.append("–")
    print(f"| {fx(x)} | " + " | ".join(cells) + " |")
