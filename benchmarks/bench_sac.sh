#!/usr/bin/env bash
# Training speed of our SAC+HER vs stable-baselines3 SAC+HerReplayBuffer on pick_place, side by side,
# plus the per-optimisation ablation and achieved GFLOP/s; writes results/bench_sac.json (~3-5 min).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/lgr2 bench sac --task pick_place --rounds 5 --block-episodes 3 --out results/bench_sac.json "$@"
