#!/usr/bin/env bash
# Issue 20's remake of every figure (`--all`'s and the ablation) on the evaluation seeds
# (docs/REPRODUCTION.md, "Remake status"), resumable across sessions and machines: finished
# points are skipped, and with COMMIT_EVERY=S (seconds) the finished points are committed every S seconds and once more at
# the end (point files and each finished run's metrics.csv and manifest.json; no checkpoint).
#   BIN=target/release/uavmec COMMIT_EVERY=900 bash results/full/remake.sh
set -u
cd "$(dirname "$0")/../.."
BIN=${BIN:-target/release/uavmec}
FIGS=6,7,8,gat2x2,sensing,9,10,11,12,13,14,15,robust-ground,robust-links,reward-scale,literal,tradeoff,ablation
commit_points() {
  local paths=(results/full/points) f k
  for f in results/full/points/train/*.json; do
    [ -e "$f" ] || continue
    k=$(basename "$f" .json)
    for g in metrics.csv manifest.json; do
      [ -f "results/full/runs/$k/$g" ] && paths+=("results/full/runs/$k/$g")
    done
  done
  git add -- "${paths[@]}" 2>/dev/null || return 0
  git diff --cached --quiet -- results/full && return 0
  git commit -q -m "remake (issue 20): $(ls results/full/points/train | wc -l) training and $(ls results/full/points/eval | wc -l) evaluation points on the evaluation seeds so far" -- results/full/points results/full/runs
}
if [ -n "${COMMIT_EVERY:-}" ]; then
  (while sleep "$COMMIT_EVERY"; do commit_points; done) &
  loop=$!
  trap 'kill $loop 2>/dev/null' EXIT
fi
"$BIN" reproduce --fig "$FIGS" --seed-set evaluation --headline-seeds 10 --seeds 5 \
  --out results/full --no-merge --jobs 2 "$@"
rc=$?
[ -n "${COMMIT_EVERY:-}" ] && commit_points
exit $rc
