"""Goal exploration for the flat learner: k ticks per drawn goal, drawn inside the subgoal box, what
the actor is conditioned on is what the replay stores, off by default, bad options named."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.goal_exploration import GoalExploration
from lgr2_ros.rl.algos.l2r import L2R
from lgr2_ros.rl.algos.options import FlatOptions, parse_options
from lgr2_ros.rl.core.config import make_config

LOW = np.array([1.0, 0.4, 0.42], np.float32)
HIGH = np.array([1.6, 1.1, 0.42], np.float32)


def _drive(explore: GoalExploration, ticks: int, seed: int, warmup: bool = False):
    """Run the wrapped policy for ``ticks`` ticks; return the goals it stored and the goals it saw."""
    seen: list[np.ndarray] = []

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        seen.append(obs["desired_goal"])
        return np.zeros(4, np.float32)

    wrapped, used = explore.wrap(act, np.random.default_rng(seed), warmup)
    desired = np.array([9.0, 9.0, 9.0], np.float32)  # outside the box: a drawn goal is told apart
    for _ in range(ticks):
        wrapped({"observation": np.zeros(3, np.float32), "desired_goal": desired})
    return np.asarray(used), np.asarray(seen), desired


def test_a_drawn_goal_lasts_k_ticks_and_lies_in_the_box() -> None:
    used, seen, _ = _drive(GoalExploration(1.0, 5, LOW, HIGH), 23, seed=0)
    np.testing.assert_array_equal(used, seen)  # the replay stores what the actor was conditioned on
    assert used.shape == (23, 3)
    assert np.all(used >= LOW) and np.all(used <= HIGH)
    blocks = [used[i : i + 5] for i in range(0, 23, 5)]
    for block in blocks:
        assert np.all(block == block[0])
    assert len({tuple(b[0]) for b in blocks}) == len(blocks)  # a new draw every k ticks


def test_without_a_draw_the_actor_sees_the_task_goal() -> None:
    used, seen, desired = _drive(GoalExploration(0.3, 4, LOW, HIGH), 400, seed=1)
    drawn = ~np.all(used == desired, axis=1)
    per_block = drawn.reshape(100, 4)
    assert np.all(per_block == per_block[:, :1])  # drawn or not for a whole block
    assert 0.2 < per_block[:, 0].mean() < 0.4  # eps of the blocks, 100 blocks
    np.testing.assert_array_equal(seen[~drawn], np.broadcast_to(desired, seen[~drawn].shape))


def test_warmup_always_draws() -> None:
    used, _, desired = _drive(GoalExploration(0.01, 3, LOW, HIGH), 30, seed=2, warmup=True)
    assert not np.any(np.all(used == desired, axis=1))


def test_options_off_by_default_and_checked() -> None:
    env = make_env("maze")

    def explore(extra: dict) -> GoalExploration | None:
        return GoalExploration.from_options(parse_options(FlatOptions, extra, "sac"), env, 225)

    assert explore({}) is None
    on = explore({"goal_explore_eps": 0.2})
    assert on is not None and on.k == 15  # the hierarchies' k for the maze
    np.testing.assert_array_equal(on.low, env.unwrapped.subgoal_low)
    for extra, name in (
        ({"goal_explore_eps": 1.5}, "goal_explore_eps"),
        ({"goal_explore_eps": True}, "goal_explore_eps"),
        ({"goal_explore_eps": 0.2, "goal_explore_k": 0}, "goal_explore_k"),
        ({"goal_explore_eps": 0.2, "goal_explore_k": 2.5}, "goal_explore_k"),
    ):
        with pytest.raises(ValueError, match=name):
            explore(extra)


def test_l2r_stores_the_explored_goals() -> None:
    env = make_env("maze")
    cfg = make_config("cpu", {"hidden": 16, "extra": {"goal_explore_eps": 1.0, "goal_explore_k": 15}})
    algo = L2R(env, "maze", cfg, 0)
    algo.collect_episode(env, seed=3, random_actions=False)
    stored = algo.replay.goal[0, : algo.horizon]
    u = env.unwrapped
    assert np.all(stored >= u.subgoal_low - 1e-6) and np.all(stored <= u.subgoal_high + 1e-6)
    blocks = stored.reshape(-1, 15, stored.shape[-1])
    assert np.all(blocks == blocks[:, :1])
    env.reset(seed=3)
    assert not np.any(np.all(np.isclose(stored, u.goal), axis=1))  # not the task goal g*
