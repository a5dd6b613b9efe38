#!/usr/bin/env python3
"""Print a token table: rows = xs, columns = templates ('{fig}','{x}' filled).
usage: gen_sweep.py FIG "x1,x2,..." "header1;;template1" "header2;;template2" ..."""
import sys
fig, xs = sys.argv[1], sys.argv[2].split(",")
cols = [a.split(";;") for a in sys.argv[3:]]
print("| " + " | ".join(h for h, _ in cols) + " |")
print("|" + "---|" * len(cols))
for x in xs:
    print("| " + " | ".join(t.replace("{x}", x).replace("{fig}", fig) for _, t in cols) + " |")
