#!/usr/bin/env python3
"""Last-window means of tuning runs: summary.py [WINDOW] RUN_DIR..."""
import csv, sys
args = sys.argv[1:]
w = 20
end = None
if args and args[0].isdigit():
    w = int(args[0]); args = args[1:]
if args and args[0].startswith('@'):
    end = int(args[0][1:]); args = args[1:]
print(f"{'run':32s} {'eps':>4s} {'proc%':>6s} {'coll':>5s} {'border':>6s} {'wall':>6s}")
for d in args:
    try:
        rows = list(csv.DictReader(open(d + '/metrics.csv')))
    except OSError:
        continue
    if not rows:
        continue
    last = rows[:end][-w:] if end else rows[-w:]
    f = lambda k: sum(float(r[k]) for r in last) / len(last)
    print(f"{d.split('/')[-1]:32s} {len(rows):4d} {f('processed_pct'):6.1f} {f('collisions'):5.1f} {f('border_violations'):6.1f} {float(rows[-1]['wall_s']):6.0f}")
