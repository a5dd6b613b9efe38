#!/bin/sh
# results/tuning/small_check.sh NAME CONFIG SEED [EPISODES] [ALGO]: the learn_short world, via the CLI.
# Trains EPISODES (150) episodes, then evaluates the learner and hover on the same 50 test episodes.
name=$1; cfg=$2; seed=$3; eps=${4:-150}; algo=${5:-gat-eps-ppo}
bin=${BIN:-./target/release/uavmec}
out=results/tuning/runs/small-$name-s$seed
$bin train --algo "$algo" --config "$cfg" --episodes "$eps" --threads 1 --seed "$seed" --out "$out" --force --quiet >/dev/null 2>&1
l=$($bin eval --checkpoint "$out" --episodes 50 2>&1 | tail -1 | sed 's/.*processed \([0-9.]*\)%.*/\1/')
h=$($bin eval --policy hover --config "$cfg" --seed "$seed" --episodes 50 2>&1 | tail -1 | sed 's/.*processed \([0-9.]*\)%.*/\1/')
echo "$name seed $seed: learned $l % hover $h %"
