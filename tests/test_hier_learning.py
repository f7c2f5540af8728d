"""A learning test that can fail: LGR2 solves the easy maze (fixed walls, goal two cells away) to >= 80 %.

Budget: at most 6000 environment steps or 170 s of wall time, whichever comes first (30-tick
episodes, k=5, 64-wide nets, one lower update per step, one higher update per two, r_phi on
the subgoal: the default). Training stops at the first seeded 20-episode evaluation of the
deterministic policy at >= 0.8 (seen: 1.0 at 1200 steps, ~30-60 s on the shared 2-core box).
"""

from __future__ import annotations

import time

import pytest
import torch

from lgr2_ros.rl.config import make_config
from lgr2_ros.rl.hier_bench import easy_maze, train_loop
from lgr2_ros.rl.lgr2 import LGR2


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One torch thread, as the trainer uses: two collapse when the other core is busy (config.py)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_lgr2_solves_the_easy_maze() -> None:
    torch.manual_seed(0)
    env, eval_env = easy_maze(), easy_maze()
    cfg = make_config(
        "cpu",
        {"hidden": 64, "batch_size": 128, "warmup_steps": 300, "extra": {"k": 5, "high_updates_ratio": 0.5}},
    )
    algo = LGR2(env, "maze", cfg, 0)
    t0 = time.perf_counter()
    rows = train_loop(algo, env, eval_env, 0, 6000, 600, max_seconds=170, target=0.8)
    best = max(r["eval/success_rate"] for r in rows)
    print(
        f"easy maze: best success {best:.2f} at step {rows[-1]['step']} in {time.perf_counter() - t0:.0f} s"
    )
    assert best >= 0.8
