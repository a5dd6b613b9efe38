#!/bin/sh
# results/tuning/run.sh NAME SEED EPISODES [CONFIG.json] [ALGO]
# One tuning run on one core; output in results/tuning/runs/NAME-sSEED.
name=$1; seed=$2; eps=$3; cfg=$4; algo=${5:-gat-eps-ppo}
out=results/tuning/runs/$name-s$seed
set -- train --algo "$algo" --seed "$seed" --episodes "$eps" --threads 1 --out "$out" --force --quiet
[ -n "$cfg" ] && set -- "$@" --config "$cfg"
exec ${BIN:-./target/release/uavmec} "$@"
