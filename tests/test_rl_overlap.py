"""Collection overlapped with updates (``overlap: true``): exact resume, the one-cycle policy lag,
refusals; the split update's equality with the fused one lives in test_rl_sac.py."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.training.trainer import Trainer


def tiny(total: int, **kw):
    return make_config(
        "cpu",
        {
            "hidden": 32,
            "layers": 2,
            "batch_size": 32,
            "total_steps": total,
            "warmup_steps": 100,
            "eval_every_steps": 100,
            "eval_episodes": 2,
            "checkpoint_every_steps": 100,
            "episodes_per_cycle": 1,
            "overlap": True,
            "update_threads": 2,
            **kw,
        },
    )


def trainer(out: Path, total: int = 300, **kw) -> Trainer:
    return Trainer("reach", "sac", 3, tiny(total, **kw), out, progress=False, tensorboard=False)


def params(t: Trainer) -> list[torch.Tensor]:
    a = t.algo.agent
    return [p.detach().clone() for m in (a.actor, a.critic, a.critic_target) for p in m.parameters()]


def test_overlap_resumes_bit_for_bit(tmp_path: Path) -> None:
    straight = trainer(tmp_path / "straight")
    straight.train()
    killed = trainer(tmp_path / "killed")
    cycle, counters = killed.cycle, killed.counters

    def dying_cycle() -> int:
        steps = cycle()
        if counters["steps"] >= 250:
            raise KeyboardInterrupt
        return steps

    killed.cycle = dying_cycle
    with pytest.raises(KeyboardInterrupt):
        killed.train()
    killed.close()
    resumed = trainer(tmp_path / "killed")
    assert resumed.counters["steps"] == 200 and resumed.pending  # the next cycle's episode came back
    resumed.train()
    for a, b in zip(params(straight), params(resumed), strict=True):
        assert torch.equal(a, b)
    assert resumed.algo.replay.transitions == straight.algo.replay.transitions
    rows = [(tmp_path / d / "metrics.csv").read_text().splitlines() for d in ("straight", "killed")]
    col = rows[0][0].split(",").index("eval/final_distance")
    assert [r.split(",")[col] for r in rows[0][1:]] == [r.split(",")[col] for r in rows[1][1:]]
    # the serial loop acts with the current actor and the learner's own generator: another run
    serial = Trainer("reach", "sac", 3, tiny(300, overlap=False), tmp_path / "serial", False, False)
    serial.train()
    assert serial.counters["steps"] == straight.counters["steps"]
    assert not all(torch.equal(a, b) for a, b in zip(params(serial), params(straight), strict=True))
    for t in (straight, resumed, serial):
        t.close()


def test_overlap_acts_one_cycle_behind(tmp_path: Path) -> None:
    t = trainer(tmp_path, total=1000, update_threads=1)
    acting = t.collector.acting
    while t.counters["steps"] < 200:  # past warm-up: every cycle updates
        t.cycle()
    for _ in range(2):
        before = [p.detach().clone() for p in t.algo.agent.actor.parameters()]
        stored = t.counters["episodes"]
        t.cycle()
        # the episode collected during that cycle was acted by the actor from before its updates ...
        assert all(torch.equal(a, p) for a, p in zip(before, acting.actor.parameters(), strict=True))
        now = t.algo.agent.actor.parameters()
        assert not all(torch.equal(a, p) for a, p in zip(before, now, strict=True))
        # ... and waits, with its own reset seed, for the next cycle to store it
        assert t.counters["episodes"] == stored + 1 and len(t.pending) == 1
    # the normalisers it acted with had that cycle's episode in them, as the serial loop's do
    assert acting.obs_norm.count == t.algo.agent.obs_norm.count
    t.close()


def test_overlap_is_refused_where_it_cannot_run(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="overlap is not available for 'hier'"):
        Trainer("easy_maze", "hier", 0, tiny(300), tmp_path / "hier", progress=False, tensorboard=False)
    assert not (tmp_path / "hier").exists()
    with pytest.raises(ValueError, match="env_factory"):
        Trainer(
            "reach",
            "sac",
            0,
            tiny(300),
            tmp_path / "ros",
            progress=False,
            tensorboard=False,
            env_factory=lambda: make_env("reach"),
        )
    with pytest.raises(ValueError, match="update_threads must be 1 or 2"):
        tiny(300, update_threads=3)
    with pytest.raises(ValueError, match="needs update_mode fused"):
        tiny(300, update_mode="sequential")


def test_split_update_serves_the_hierarchies(tmp_path: Path) -> None:
    """update_threads 2 is the SAC agent's: both levels of LGR2 split their updates, and the drift
    probe's deep copy of the lower level (a helper thread of its own) keeps working."""
    cfg = tiny(300, overlap=False, extra={"drift_every": 2})
    t = Trainer("easy_maze", "lgr2", 0, cfg, tmp_path, progress=False, tensorboard=False)
    t.train()
    assert t.counters["steps"] >= 300 and t.algo.low.updates > 0 and t.algo.high.updates > 0
    assert len(t.algo.low.optimizers) == len(t.algo.high.optimizers) == 2
    assert t.algo.drift_reference is not None and t.algo.drift_reference._split is not None
    t.close()
