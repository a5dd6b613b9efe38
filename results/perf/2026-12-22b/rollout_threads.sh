#!/bin/bash
# Session 23's A/B (docs/PERFORMANCE.md, "the rollout on both cores"): the README's default
# training, 900 episodes on 2 threads, with the binary before the change (BEFORE) and after it
# (AFTER), interleaved twice on one idle machine (≈ 8 min), then the after binary with
# --threads 1. Each run under /usr/bin/time -v with --compute-bound; `uptime` before and after.
#   BEFORE=/path/to/old/uavmec AFTER=target/release/uavmec bash results/perf/2026-12-22b/rollout_threads.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../../.." && pwd)
out="$root/results/perf/2026-12-22b"
before=${BEFORE:?the binary before the change}
after=${AFTER:-$root/target/release/uavmec}
one() { # name binary threads
  local run; run=$(mktemp -d)
  uptime > "$out/$1.load"
  /usr/bin/time -v "$2" train --algo gat-eps-ppo --threads "$3" --out "$run" --force --compute-bound --quiet \
    > "$out/$1.out" 2> "$out/$1.time"
  uptime >> "$out/$1.load"
  sed -i "s|$run|(a temporary directory)|" "$out/$1.out"
  rm -rf "$run"
}
for r in 1 2; do
  one "before_$r" "$before" 2
  one "after_$r" "$after" 2
done
one after_threads1 "$after" 1
