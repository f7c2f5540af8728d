#!/usr/bin/env bash
# `lgr2 train --through-ros` against in-process training: the same SAC+HER run on reach (the CI
# learning check's budget), once stepping the MuJoCo env in-process and once through a lockstep
# sim_bridge over DDS; then both policies evaluated through the graph and in-process.
# Writes results/through_ros/{in_process,through_ros}.csv and summary.jsonl (one JSON line a run).
# Usage: benchmarks/through_ros.sh [STEPS] [SEED]   (default 1500 steps, seed 0; ~2 min here)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-1500}
seed=${2:-0}
mkdir -p results/through_ros
: > results/through_ros/summary.jsonl
common=(--task reach --algo sac --seed "$seed" --steps "$steps" --no-tensorboard --no-progress
  --set warmup_steps=300 --set eval_every_steps=750 --set eval_episodes=10)
for mode in in_process through_ros; do
  run=runs/through_ros/$mode
  rm -rf "$run"
  flag=()
  [[ $mode == through_ros ]] && flag=(--through-ros)
  start=$(date +%s.%N)
  line=$(.venv/bin/lgr2 train "${common[@]}" "${flag[@]}" --out "$run" | tail -n 1)
  wall=$(echo "$(date +%s.%N) - $start" | bc)
  cp "$run/metrics.csv" "results/through_ros/$mode.csv"
  for where in in_process through_ros; do
    eflag=()
    [[ $where == through_ros ]] && eflag=(--through-ros)
    ev=$(.venv/bin/lgr2 evaluate --policy "$run/policy" --episodes 50 "${eflag[@]}" | tail -n 1)
    echo "{\"trained\": \"$mode\", \"evaluated\": \"$where\", \"train_wall_s\": $wall, \"train\": $line, \"eval\": $ev}" \
      >> results/through_ros/summary.jsonl
  done
done
cat results/through_ros/summary.jsonl
