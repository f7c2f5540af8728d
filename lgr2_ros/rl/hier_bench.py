"""The hierarchy algorithms' registry entries, the easy maze, and a budgeted train loop.

``register()`` adds lgr2, lgr2_no_her, hier, hac and dac to the core's algorithm registry
(the plug-in route of ``algorithm.register_algorithm``). ``EasyMaze`` is the maze with
fixed walls, a fixed goal cell and a start two cells from it: the CI-sized learning
problem and the quick rphi_on measurement. ``train_loop`` is the trainer's schedule
(collect, then ``utd`` updates per step, seeded episodes, seeded evaluation) for envs the
trainer cannot build by name, stopped by steps, wall time or a success target, with one
CSV row per evaluation.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from lgr2_ros.envs.maze_layout import MazeLayout
from lgr2_ros.rl.algorithm import Algorithm, register_algorithm
from lgr2_ros.rl.evaluation import evaluate
from lgr2_ros.rl.seeds import EVAL_SEED
from lgr2_ros.rl.tasks import make_env
from lgr2_ros.rl.trainer import episode_seed

HIER_ALGORITHMS = {
    "lgr2": "lgr2_ros.rl.lgr2:LGR2",
    "lgr2_no_her": "lgr2_ros.rl.lgr2:LGR2NoHER",
    "hier": "lgr2_ros.rl.hier:HIER",
    "hac": "lgr2_ros.rl.hac:HAC",
    "dac": "lgr2_ros.rl.dac:DAC",
}


def register() -> None:
    for name, target in HIER_ALGORITHMS.items():
        register_algorithm(name, target)


EASY_LAYOUT = MazeLayout(11, 11, 5, 5, ((5, 2), (5, 8), (2, 5), (8, 5)))
EASY_GOAL_CELL = (2, 2)


class EasyMaze(gym.Wrapper):
    """Fixed four-room layout, goal at the centre of cell (2, 2), start on the ring two cells around
    it (so never already within eps of the goal)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        g = EASY_GOAL_CELL
        self.starts = [
            c
            for c in EASY_LAYOUT.room_cells(EASY_LAYOUT.room_of(*g))
            if max(abs(c[0] - g[0]), abs(c[1] - g[1])) == 2
        ]
        x, y = EASY_LAYOUT.cell_center(*g)
        self.goal = [x, y, float(env.unwrapped.subgoal_low[2])]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        start = self.starts[np.random.default_rng(seed).integers(len(self.starts))]
        return self.env.reset(seed=seed, options={"layout": EASY_LAYOUT, "start": start, "goal": self.goal})


def easy_maze(steps: int = 30) -> EasyMaze:
    """The easy maze with ``steps`` ticks per episode (30 = k 5 x n 6)."""
    return EasyMaze(make_env("maze", max_episode_steps=steps))


def train_loop(
    algo: Algorithm,
    env: gym.Env,
    eval_env: gym.Env,
    seed: int,
    total_steps: int,
    eval_every: int,
    eval_episodes: int = 20,
    max_seconds: float = float("inf"),
    target: float | None = None,
    csv_path: Path | None = None,
) -> list[dict]:
    """Train ``algo``; returns the evaluation rows (step, seconds, eval/*, mean train/* since the last)."""
    cfg = algo.cfg
    rows: list[dict] = []
    window: dict[str, list[float]] = {}
    steps, episode, credit, next_eval = 0, 0, 0.0, eval_every
    t0 = time.perf_counter()
    while steps < total_steps and time.perf_counter() - t0 < max_seconds:
        stats = algo.collect_episode(env, episode_seed(seed, episode), steps < cfg.warmup_steps)
        steps += int(stats["steps"])
        episode += 1
        for k, v in stats.items():
            window.setdefault(f"train/{k}", []).append(float(v))
        if steps >= cfg.warmup_steps:
            credit += cfg.utd * stats["steps"]
            n = int(credit)
            credit -= n
            for k, v in algo.update(n).items():
                window.setdefault(k, []).append(float(v))
        if steps >= next_eval or steps >= total_steps:
            next_eval += eval_every
            result = evaluate(eval_env, algo.eval_policy(), eval_episodes, EVAL_SEED)
            row = {"step": steps, "seconds": round(time.perf_counter() - t0, 1)}
            row |= {f"eval/{k}": v for k, v in result.items() if k not in ("episodes", "seed")}
            row |= {k: float(np.mean(v)) for k, v in window.items()}
            window = {}
            rows.append(row)
            if csv_path is not None:
                write_rows(csv_path, rows)
            if target is not None and result["success_rate"] >= target:
                break
    return rows


def write_rows(path: Path, rows: list[dict]) -> None:
    """All rows under the union of their keys (drift and update metrics appear only on some rows)."""
    fields = list(dict.fromkeys(k for r in rows for k in r))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fields, restval="")
        writer.writeheader()
        writer.writerows(rows)
