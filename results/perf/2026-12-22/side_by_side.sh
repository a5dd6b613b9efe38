#!/bin/bash
# uavmec and the PyTorch peer side by side on one idle machine (docs/PERFORMANCE.md,
# "22 Dec, idle"): uavmec, then torch at 1 and 2 threads, then uavmec again; then
# the README's default training with its compute bound (≈ 9 min). Run from anywhere:
#   cargo build --release && pip install torch==2.15.0 numpy threadpoolctl
#   bash results/perf/2026-12-22/side_by_side.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../../.." && pwd)
out="$root/results/perf/2026-12-22"
bin="$root/target/release/uavmec"
cd "$root"
for r in 1 2; do
  uptime > "$out/load_u$r.txt"
  "$bin" bench --sections peak,rollout,ppo,products --threads 2 --repeats 7 > "$out/uavmec_$r.jsonl"
  uptime >> "$out/load_u$r.txt"
  if [ "$r" = 1 ]; then
    uptime > "$out/load_t.txt"
    python3 bench/torch_policy.py --threads 1,2 --sections rollout,ppo --ppo-repeats 7 \
      > "$out/torch.jsonl" 2> "$out/torch.err"
    uptime >> "$out/load_t.txt"
  fi
done
run=$(mktemp -d)
uptime > "$out/train900.load"
/usr/bin/time -v "$bin" train --algo gat-eps-ppo --out "$run" --force --compute-bound --quiet \
  > "$out/train900.out" 2> "$out/train900.time"
uptime >> "$out/train900.load"
sed -i "s|$run|(a temporary directory)|" "$out/train900.out"
rm -rf "$run"
