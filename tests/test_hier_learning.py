"""A learning test that can fail: LGR2 solves the easy maze (fixed walls, goal two cells away) to >= 80 %.

Budget: 3000 environment steps (deterministic: a step budget, not a wall-clock one; 30-tick
episodes, k=5, 64-wide nets, one lower update per step, one higher update per two, r_phi on
the subgoal: the default). Training stops at the first seeded 20-episode evaluation of the
deterministic policy at >= 0.8 (about a minute on a free core).
"""

from __future__ import annotations

import time

import pytest
import torch

from lgr2_ros.rl.config import make_config
from lgr2_ros.rl.hier_bench import easy_maze, train_loop
from lgr2_ros.rl.lgr2 import LGR2

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_lgr2_solves_the_easy_maze() -> None:
    torch.manual_seed(0)
    env, eval_env = easy_maze(), easy_maze()
    cfg = make_config(
        "cpu",
        {"hidden": 64, "batch_size": 128, "warmup_steps": 300, "extra": {"k": 5, "high_updates_ratio": 0.5}},
    )
    algo = LGR2(env, "maze", cfg, 0)
    t0 = time.perf_counter()
    rows = train_loop(algo, env, eval_env, 0, 3000, 600, target=0.8)
    best = max(r["eval/success_rate"] for r in rows)
    curve = " ".join(f"{r['step']}:{r['eval/success_rate']:.2f}" for r in rows)
    print(f"easy maze: success by step {curve} in {time.perf_counter() - t0:.0f} s")
    assert best >= 0.8
