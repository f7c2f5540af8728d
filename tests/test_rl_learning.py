"""A learning test that can fail: SAC + HER (cpu preset) learns lgr2/Reach-v0 to >= 90% success,
in the serial loop and on both cores (collection overlapped with updates, one cycle of policy
lag, the update's halves on two threads).

Budget: 1500 environment steps at one update per step (~40 s on one free core; ~2 min when the
core is shared with two other busy processes), per case.
The final evaluation runs 50 fixed-seed episodes with the deterministic policy.
"""

from __future__ import annotations

import time

import pytest

from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.evaluation import evaluate
from lgr2_ros.rl.core.seeds import EVAL_SEED
from lgr2_ros.rl.training.trainer import Trainer


@pytest.mark.parametrize("mode", [{}, {"overlap": True, "update_threads": 2}], ids=["serial", "both_cores"])
def test_sac_her_learns_reach(tmp_path, mode: dict) -> None:
    cfg = make_config(
        "cpu",
        {
            "total_steps": 1500,
            "warmup_steps": 300,
            "eval_every_steps": 750,
            "eval_episodes": 10,
            "checkpoint_every_steps": 10_000,
            **mode,
        },
    )
    t0 = time.perf_counter()
    trainer = Trainer("reach", "sac", 0, cfg, tmp_path, progress=False, tensorboard=False)
    trainer.train()
    result = evaluate(trainer.eval_env, trainer.algo.eval_policy(), 50, EVAL_SEED)
    elapsed = time.perf_counter() - t0
    trainer.close()
    print(f"reach: success {result['success_rate']:.2f} after {cfg.total_steps} steps in {elapsed:.0f} s")
    assert result["success_rate"] >= 0.9
