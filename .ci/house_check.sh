#!/usr/bin/env bash
# Behaviour check for refactors (issue 24): records short runs of every learner (metrics and
# checkpoint tensors; MADDPG also with updates), the CartPole trainer, an evaluation and every heuristic, then compares two recordings.
#   .ci/house_check.sh record DIR [BIN]     # BIN defaults to target/release/uavmec
#   .ci/house_check.sh compare BEFORE AFTER # exit 0 iff every file matches
# Wall-time fields are excluded from the comparison: the `wall_s` column of metrics.csv,
# `wall_seconds` in CartPole's summary.json, the `wall s` column of its stdout table.
set -euo pipefail
mode=${1:?usage: record DIR [BIN] | compare BEFORE AFTER}
case "$mode" in
record)
  dir=${2:?DIR}; bin=${3:-target/release/uavmec}
  mkdir -p "$dir"
  for algo in gat-eps-ppo eps-ppo ps-ppo ippo mappo maddpg; do
    "$bin" train --algo "$algo" --seed 7 --episodes 3 --threads 1 --out "$dir/$algo" --force --quiet >/dev/null
  done
  "$bin" train --algo gat-eps-ppo --seed 7 --episodes 3 --threads 2 --out "$dir/gat-eps-ppo-t2" --force --quiet >/dev/null
  # MADDPG with updates inside 3 episodes (the default waits for 1 024 slots), per-UAV and shared minibatches.
  for shared in false true; do
    echo "{\"algo\": {\"name\": \"maddpg\", \"maddpg\": {\"learning_starts\": 100, \"shared_minibatch\": $shared}}}" >"$dir/maddpg-$shared.json"
    "$bin" train --config "$dir/maddpg-$shared.json" --seed 7 --episodes 3 --threads 2 --out "$dir/maddpg-updates-$shared" --force --quiet >/dev/null
  done
  "$bin" cartpole --seeds 1,2 --steps 5000 --out "$dir/cartpole" --force >/dev/null
  "$bin" eval --checkpoint "$dir/gat-eps-ppo" --episodes 2 --out "$dir/eval" --force >/dev/null
  for p in random hover greedy voronoi-greedy oracle; do
    "$bin" simulate --policy "$p" --seed 3 --episodes 2 --json >"$dir/simulate-$p.jsonl"
  done
  # The reproduction plans (point counts and estimates) and two quick figures end to end.
  for q in "" --quick; do
    "$bin" reproduce --all --dry-run $q --out "$dir/none" | sed "s|$dir|DIR|g" >"$dir/plan$q.txt"
    "$bin" reproduce --fig ablation --sweep-train --dry-run $q --out "$dir/none" | sed "s|$dir|DIR|g" >>"$dir/plan$q.txt"
  done
  "$bin" reproduce --fig 6,9 --quick --jobs 1 --out "$dir/repro" >/dev/null 2>&1
  ;;
compare)
  a=${2:?BEFORE}; b=${3:?AFTER}; bad=0
  # Drops the column named wall_s (by header) from a CSV.
  nowall() { awk -F, -v OFS=, 'NR==1{for(i=1;i<=NF;i++) if($i=="wall_s") w=i} {if(w){$w=""}; print}' "$1"; }
  for f in $(cd "$a" && find . -name '*.csv' -o -name '*.jsonl' -o -name "plan*.txt" -o -name summary.json -o -name '*.safetensors' -o -name '*.bin' | sort); do
    case "$f" in
      */summary.json) cmp -s <(grep -v wall_seconds "$a/$f") <(grep -v wall_seconds "$b/$f") ;;
      *.csv) cmp -s <(nowall "$a/$f") <(nowall "$b/$f") ;;
      *) cmp -s "$a/$f" "$b/$f" ;;
    esac && echo "same    $f" || { echo "DIFFERS $f"; bad=1; }
  done
  exit $bad
  ;;
*) echo "unknown mode $mode" >&2; exit 2 ;;
esac
