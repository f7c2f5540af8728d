"""A learning test that can fail: LGR2 solves the easy maze (fixed walls, goal two cells away) to >= 80 %.

Budget: 3000 environment steps (deterministic: a step budget, not a wall-clock one; 30-tick
episodes, k=5, 64-wide nets, one lower update per step, one higher update per two, r_phi on
the subgoal: the default), through the one training loop (``Trainer``, one episode per cycle).
Training stops at the first seeded 20-episode evaluation of the deterministic policy at >= 0.8
(about a minute on a free core).
"""

from __future__ import annotations

import csv
import time

import pytest

from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.training.trainer import METRICS_CSV, Trainer

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_lgr2_solves_the_easy_maze(tmp_path) -> None:
    cfg = make_config(
        "cpu",
        {
            "hidden": 64,
            "batch_size": 128,
            "warmup_steps": 300,
            "total_steps": 3000,
            "eval_every_steps": 600,
            "episodes_per_cycle": 1,
            "extra": {"k": 5, "high_updates_ratio": 0.5},
        },
    )
    trainer = Trainer("easy_maze", "lgr2", 0, cfg, tmp_path, progress=False, tensorboard=False)
    t0 = time.perf_counter()
    trainer.train(target=0.8)
    trainer.close()
    with (tmp_path / METRICS_CSV).open(newline="") as f:
        rows = list(csv.DictReader(f))
    best = max(float(r["eval/success_rate"]) for r in rows)
    curve = " ".join(f"{r['step']}:{float(r['eval/success_rate']):.2f}" for r in rows)
    print(f"easy maze: success by step {curve} in {time.perf_counter() - t0:.0f} s")
    assert best >= 0.8
