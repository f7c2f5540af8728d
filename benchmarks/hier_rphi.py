"""Measure LGR2's ``rphi_on`` option: r_phi scoring the reached state vs the subgoal.

Two budgets that fit an evening on 2 shared CPU cores: the easy maze (fixed walls, goal
within two cells, 30 ticks = k 5 x n 6, 64-wide nets, 6000 steps) and pick_place (one
demonstration + BC at the lower level, k 7, 128-wide nets, ``--pick-steps`` steps). One CSV
per run under ``<out>/<task>/<rphi_on>/seed<N>/metrics.csv`` (``lgr2 plot`` groups them),
and a summary ``<out>/summary.csv``: final and best success, steps to first >= 0.8.

    .venv/bin/python benchmarks/hier_rphi.py --out results/hier_rphi --seeds 0 1
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch

from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.training.metrics import write_rows
from lgr2_ros.rl.training.trainer import METRICS_CSV, Trainer

EASY = {"hidden": 64, "batch_size": 128, "warmup_steps": 300}
PICK = {"hidden": 128, "batch_size": 256, "warmup_steps": 1000, "demo_episodes": 1}


def run(task: str, rphi_on: str, seed: int, steps: int, out: Path) -> dict:
    torch.set_num_threads(1)
    if task == "easy_maze":
        base, extra, eval_every = EASY, {"k": 5}, 600
    else:
        base, extra, eval_every = PICK, {}, max(steps // 8, 500)
    schedule = {"total_steps": steps, "eval_every_steps": eval_every, "episodes_per_cycle": 1}
    extra |= {"rphi_on": rphi_on, "high_updates_ratio": 0.5}
    cfg = make_config("cpu", {**base, **schedule, "extra": extra})
    folder = out / task / rphi_on / f"seed{seed}"
    t0 = time.perf_counter()
    Trainer(task, "lgr2", seed, cfg, folder, progress=False, tensorboard=False).train()
    seconds = round(time.perf_counter() - t0, 1)
    with (folder / METRICS_CSV).open(newline="") as f:
        rows = [
            {k: float(v) if v not in ("", None) else float("nan") for k, v in r.items()}
            for r in csv.DictReader(f)
        ]
    success = np.array([r["eval/success_rate"] for r in rows])
    hit = np.flatnonzero(success >= 0.8)
    return {
        "task": task,
        "rphi_on": rphi_on,
        "seed": seed,
        "steps": int(rows[-1]["step"]),
        "seconds": seconds,
        "final_success": success[-1],
        "best_success": success.max(),
        "steps_to_0.8": int(rows[hit[0]]["step"]) if hit.size else "",
        "final_subgoal_distance": round(rows[-1].get("train/subgoal_distance", float("nan")), 4),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/hier_rphi")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--tasks", nargs="+", default=["easy_maze", "pick_place"])
    p.add_argument("--easy-steps", type=int, default=6000)
    p.add_argument("--pick-steps", type=int, default=12000)
    args = p.parse_args()
    out = Path(args.out)
    summary = out / "summary.csv"
    rows = []
    for task in args.tasks:
        for seed in args.seeds:
            for rphi_on in ("reached", "subgoal"):
                steps = args.easy_steps if task == "easy_maze" else args.pick_steps
                rows.append(run(task, rphi_on, seed, steps, out))
                print(rows[-1], flush=True)
                write_rows(summary, rows)


if __name__ == "__main__":
    main()
