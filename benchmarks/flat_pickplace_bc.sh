#!/usr/bin/env bash
# Flat SAC + HER with one scripted demonstration + BC (Q-filter) on pick_place: success vs steps.
# Writes runs/pick_place/sac_bc/seed<N>/ and copies the metrics CSV and the figure to results/.
# Usage: benchmarks/flat_pickplace_bc.sh [STEPS] [SEED...]   (default 100000 steps, seed 0; ~55 min per
# seed on one core of the 2-core dev box). Re-running resumes a killed run from its checkpoint.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-100000}
shift || true
seeds=("${@:-0}")
runs=()
for seed in "${seeds[@]}"; do
  run=runs/pick_place/sac_bc/seed${seed}
  .venv/bin/lgr2 train --task pick_place --algo sac --seed "$seed" --steps "$steps" \
    --set demo_episodes=1 --set eval_every_steps=5000 --set eval_episodes=20 \
    --set checkpoint_every_steps=10000 --out "$run"
  mkdir -p results/flat_pickplace_bc
  cp "$run/metrics.csv" "results/flat_pickplace_bc/seed${seed}.csv"
  runs+=("$run")
done
.venv/bin/lgr2 plot "${runs[@]}" --out results/flat_pickplace_bc/success.png \
  --title "pick_place: flat SAC+HER + 1 demo + BC (cpu preset)"
