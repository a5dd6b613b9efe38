#!/usr/bin/env bash
# Steps 1 and 3–5 of README.md's finalization, in order, stopping at the first failure.
# Step 2 (the verdicts) and the placeholders are written by hand first; this script refuses
# to run while any is left. It commits nothing.
#   BIN=target/release/uavmec bash results/full/remake/finalize.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
BIN=${BIN:-target/release/uavmec}
R=results/full/remake
FLAGS=(--seed-set evaluation --headline-seeds 10 --seeds 5 --out results/full)

# 0. nothing left to train or evaluate
left=$("$BIN" reproduce --fig 6,7,8,gat2x2,sensing,9,10,11,12,13,14,15,robust-ground,robust-links,reward-scale,literal,tradeoff,ablation \
  "${FLAGS[@]}" --dry-run | grep "not yet in" || true)
case "$left" in
  *": 0 train points"*", 0 eval points"*) ;;
  "") ;;
  *) echo "the remake is not finished: $left" >&2; exit 1 ;;
esac
# 0b. no placeholder left in the drafts
if grep -n "TODO\|WWW\|XXX\|YYY\|ZZZ\|VVV\|UUU\|WALLS_TABLE" $R/draft_*.md $R/assemble_readme.py; then
  echo "placeholders are left (above)" >&2; exit 1
fi
ls $R/*.pending.md 2>/dev/null && { echo "rename the *.pending.md drafts once their verdicts are written" >&2; exit 1; }

# 1. merges (the ablation is not in --all)
"$BIN" merge --all "${FLAGS[@]}"
"$BIN" merge --fig ablation "${FLAGS[@]}"

# 4. assemble and render both docs
python3 $R/assemble.py . /tmp/R.md
python3 $R/render_claims.py /tmp/R.md docs/REPRODUCTION.md REPRODUCTION.md docs/claims.json . "$BIN"
python3 $R/assemble_readme.py . /tmp/README.md
python3 $R/render_claims.py /tmp/README.md README.md README.md docs/claims.json . "$BIN"

# 5. check
"$BIN" claims
cargo test --release --test docs_claims
git apply $R/default_seedset.patch
cargo test --release --test experiments_reproduce_quick
echo "finalize: done; review git diff, delete $R, commit the merge and the docs together, run CI"
