"""Trainer: exact resume after a kill, metrics files, export / load of policies with clear errors."""

from __future__ import annotations

import csv
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from lgr2_ros.envs import make as make_env
from lgr2_ros.envs.limits import ControllerLimits
from lgr2_ros.rl.algos.registry import load_policy
from lgr2_ros.rl.core.config import load_config, make_config
from lgr2_ros.rl.core.policy_io import PolicyLoadError
from lgr2_ros.rl.training.trainer import CHECKPOINT, LOG_BAR_INTERVAL_S, Trainer, bar_interval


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
            **kw,
        },
    )


def params(trainer: Trainer) -> list[torch.Tensor]:
    agent = trainer.algo.agent
    return [
        p.detach().clone() for m in (agent.actor, agent.critic, agent.critic_target) for p in m.parameters()
    ]


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> tuple[Trainer, Path]:
    out = tmp_path_factory.mktemp("straight")
    trainer = Trainer("reach", "sac", 3, tiny(300), out, progress=False, tensorboard=False)
    trainer.train()
    return trainer, out


def test_resume_continues_bit_for_bit(straight, tmp_path: Path) -> None:
    full, full_out = straight
    # killed mid-run (after the checkpoint at 200 steps, before the evaluation at 300) ...
    killed = Trainer("reach", "sac", 3, tiny(300), tmp_path, progress=False, tensorboard=False)
    cycle, counters = killed.cycle, killed.counters

    def dying_cycle() -> int:
        steps = cycle()
        if counters["steps"] >= 250:
            raise KeyboardInterrupt
        return steps

    killed.cycle = dying_cycle
    with pytest.raises(KeyboardInterrupt):
        killed.train()
    # ... and resumed by a fresh trainer from the last checkpoint
    resumed = Trainer("reach", "sac", 3, tiny(300), tmp_path, progress=False, tensorboard=False)
    assert resumed.counters["steps"] == 200
    resumed.train()
    for a, b in zip(params(full), params(resumed), strict=True):
        assert torch.equal(a, b)
    assert resumed.algo.replay.transitions == full.algo.replay.transitions
    a_rows = (full_out / "metrics.csv").read_text().splitlines()
    b_rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert len(a_rows) == len(b_rows)
    col = a_rows[0].split(",").index("eval/final_distance")
    assert [r.split(",")[col] for r in a_rows[1:]] == [r.split(",")[col] for r in b_rows[1:]]


def test_resume_refuses_a_different_run(straight, tmp_path: Path) -> None:
    _, out = straight
    shutil.copy(out / CHECKPOINT, tmp_path / CHECKPOINT)
    with pytest.raises(ValueError, match="seed"):
        Trainer("reach", "sac", 4, tiny(300), tmp_path, progress=False, tensorboard=False)
    with pytest.raises(ValueError, match="hidden"):
        Trainer("reach", "sac", 3, tiny(300, hidden=64), tmp_path, progress=False, tensorboard=False)


def test_run_folder_has_config_and_metrics(straight) -> None:
    _, out = straight
    cfg = load_config(out / "config.yaml")
    assert cfg.total_steps == 300 and cfg.hidden == 32
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    for col in ("step", "eval/success_rate", "train/critic_loss", "train/alpha", "steps_per_s"):
        assert col in header


def test_the_training_clocks_add_up_and_leave_the_evaluations_out(tmp_path: Path) -> None:
    trainer = Trainer("reach", "sac", 3, tiny(300), tmp_path, progress=False, tensorboard=False)
    evaluate = trainer.evaluate

    def slow_evaluate() -> dict:
        time.sleep(0.5)  # wall time only: the CPU clock cannot see it either way
        return evaluate()

    trainer.evaluate = slow_evaluate
    start = time.perf_counter()
    trainer.train()
    wall = time.perf_counter() - start
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    for key in ("time/train_s", "time/cpu_s"):
        clock = [float(r[key]) for r in rows]
        assert clock[0] > 0 and clock == sorted(clock), key
    assert float(rows[-1]["time/train_s"]) <= wall - 0.5 * len(rows)


def test_exported_policy_acts_like_the_agent(straight) -> None:
    trainer, out = straight
    env = make_env("reach")
    policy = load_policy(out / "policy", env=env, task="reach")
    meta = json.loads((out / "policy" / "metadata.json").read_text())
    assert meta["task"] == "reach" and meta["algorithm"] == "sac" and meta["training_steps"] == 300
    assert meta["k"] == 1 and len(meta["normalizer"]["obs_mean"]) == meta["obs_dim"]
    obs, _ = env.reset(seed=5)
    expected = trainer.algo.eval_policy().act(obs)
    np.testing.assert_allclose(policy.act(obs), expected, atol=1e-6)


def test_policy_loading_fails_clearly(straight, tmp_path: Path) -> None:
    _, out = straight
    folder = tmp_path / "policy"
    shutil.copytree(out / "policy", folder)
    with pytest.raises(PolicyLoadError, match="trained for task 'reach'"):
        load_policy(folder, task="pick_place")
    with pytest.raises(PolicyLoadError, match="obs_dim"):
        load_policy(folder, env=make_env("FetchReach-v4"))
    meta = json.loads((folder / "metadata.json").read_text())
    (folder / "metadata.json").write_text(json.dumps({**meta, "obs_encoding": "maze_layout"}))
    with pytest.raises(PolicyLoadError, match="needs the maze observation"):
        load_policy(folder)
    (folder / "metadata.json").write_text(json.dumps(meta))
    weights = folder / "actor.pt"
    weights.write_bytes(weights.read_bytes()[:-10])
    with pytest.raises(PolicyLoadError, match="checksum"):
        load_policy(folder)
    (folder / "metadata.json").write_text("{not json")
    with pytest.raises(PolicyLoadError, match="corrupt metadata"):
        load_policy(folder)
    with pytest.raises(PolicyLoadError, match=r"no metadata\.json"):
        load_policy(tmp_path / "nowhere")


class _Stream:
    def __init__(self, tty: bool) -> None:
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


def test_progress_bars_written_to_a_log_redraw_once_a_minute(monkeypatch) -> None:
    """A bar on a terminal redraws freely; one going to a file (nohup, Ray, CI) every LOG_BAR_INTERVAL_S."""
    monkeypatch.setattr("sys.stderr", _Stream(tty=True))
    assert bar_interval() < 1.0
    monkeypatch.setattr("sys.stderr", _Stream(tty=False))
    assert bar_interval() == LOG_BAR_INTERVAL_S >= 30.0


def test_controller_limits_put_every_episode_through_the_clamp(tmp_path: Path) -> None:
    """controller_limits: training and evaluation act through the controller node's limiter."""
    trainer = Trainer(
        "reach", "sac", 0, tiny(200, controller_limits=True), tmp_path, progress=False, tensorboard=False
    )
    assert isinstance(trainer.env, ControllerLimits) and isinstance(trainer.eval_env, ControllerLimits)
    limits = trainer.env.limiter.config
    sent: list[np.ndarray] = []
    for wrapper in (trainer.env, trainer.eval_env):
        inner_step = wrapper.env.step

        def spy(action, inner_step=inner_step):
            sent.append(np.asarray(action, dtype=float))
            return inner_step(action)

        wrapper.env.step = spy
    trainer.train()
    speeds = np.array([np.linalg.norm(a[:3]) * limits.action_scale / limits.dt for a in sent])
    assert len(sent) >= 200 and speeds.max() <= limits.max_speed + 1e-9
    assert speeds.max() > 0.9 * limits.max_speed  # random warm-up actions do reach the cap
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    assert meta["controller_limits"] is True
    trainer.close()
