"""Every policy shipped in policies/ still loads against its task and acts inside the action box."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.registry import load_policy
from lgr2_ros.rl.core.evaluation import evaluate

POLICIES = Path(__file__).resolve().parents[1] / "policies"
FOLDERS = sorted(p.parent for p in POLICIES.glob("*/*/metadata.json"))


def test_policies_are_shipped() -> None:
    assert {f"{f.parent.name}/{f.name}" for f in FOLDERS} >= {
        "reach/sac",
        "maze/lgr2",
        "bin/lgr2",
        "pick_place/l2r",
        "pick_place/lgr2",
    }


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda f: f"{f.parent.name}/{f.name}")
def test_shipped_policy_loads_and_acts(folder: Path) -> None:
    task = json.loads((folder / "metadata.json").read_text())["task"]
    env = make_env(task)
    policy = load_policy(folder, env=env, task=task)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(3):
        action = np.asarray(policy.act(obs))
        assert action.shape == env.action_space.shape
        low, high = env.action_space.low, env.action_space.high
        assert np.all(action >= low - 1e-6) and np.all(action <= high + 1e-6)
        obs, *_ = env.step(action)


@pytest.mark.parametrize("algo", ["l2r", "lgr2"])
def test_shipped_pick_place_policies_deliver_the_block(algo: str) -> None:
    """Behaviour, not just loading: 0.98 (l2r) and 0.97 (lgr2) on 100 fresh episodes when shipped;
    20 of them here."""
    env = make_env("pick_place")
    policy = load_policy(POLICIES / "pick_place" / algo, env=env, task="pick_place")
    result = evaluate(env, policy, episodes=20, seed=2_000_000)
    assert result["success_rate"] >= 0.8


def test_shipped_maze_policy_crosses_the_rooms() -> None:
    """LGR2 with the maze_layout encoding: 0.99 on 100 fresh episodes when shipped; 20 of them here."""
    env = make_env("maze")
    policy = load_policy(POLICIES / "maze" / "lgr2", env=env, task="maze")
    result = evaluate(env, policy, episodes=20, seed=2_000_000)
    assert result["success_rate"] >= 0.8


def test_shipped_bin_policy_drops_the_block_in_the_bin() -> None:
    """LGR2 on bin: 0.80 on 100 fresh episodes when shipped (0.90 on the first 20, run here)."""
    env = make_env("bin")
    policy = load_policy(POLICIES / "bin" / "lgr2", env=env, task="bin")
    result = evaluate(env, policy, episodes=20, seed=2_000_000)
    assert result["success_rate"] >= 0.8
