"""HAC's three kinds of higher-level rows, produced exactly as specified (hac.py docstring)."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.algos.hac import HAC
from lgr2_ros.rl.algos.hierarchy import HierEpisode
from lgr2_ros.rl.core.config import make_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


K = 5


@pytest.fixture(scope="module")
def hac() -> HAC:
    env = make_env("easy_maze", max_episode_steps=3 * K)
    return HAC(env, "maze", make_config("cpu", {"hidden": 16, "layers": 2, "extra": {"k": K}}), 0)


def episode(hac: HAC) -> HierEpisode:
    """Three segments: tested + missed, tested + reached, untested + missed (and the goal reached last)."""
    low, high = hac.space.low, hac.space.high
    mid = (low + high) / 2
    dx, dy = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])
    goal = mid + dx + dy
    sub = np.stack([mid + dx, mid + dy, mid - dx])
    reached = np.stack([mid, sub[1] + 0.1 * dx, goal + 0.2 * dy])  # missed, hit, missed
    n = 3 * K
    ag = np.repeat(np.concatenate([mid[None], reached]), [1, K, K, K], axis=0)
    obs = np.concatenate([ag, np.zeros((n + 1, 121))], axis=1)
    return HierEpisode(
        obs=obs.astype(np.float32),
        ag=ag.astype(np.float32),
        goal=np.tile(goal, (n, 1)).astype(np.float32),
        subgoal=np.repeat(sub, K, axis=0).astype(np.float32),
        action=np.zeros((n, 4), np.float32),
        env_reward=-np.ones(n, np.float32),
        high_action=sub[:, :2].astype(np.float32),
        tested=np.array([True, True, False]),
        success=1.0,
        k=K,
    )


def test_hindsight_action_and_subgoal_testing_rows(hac: HAC) -> None:
    ep = episode(hac)
    rows = hac.high_rows(ep)
    reached = ep.ag[[K, 2 * K, 3 * K]]
    # 1. hindsight actions: one per segment, the achieved goal as the action, sparse reward of it
    np.testing.assert_array_equal(rows.segment[:3], [0, 1, 2])
    np.testing.assert_allclose(rows.action[:3], reached[:, :2])
    np.testing.assert_allclose(rows.subgoal[:3], reached)
    np.testing.assert_array_equal(rows.reward[:3], [-1, -1, 0])  # only the last segment ends within eps of g*
    np.testing.assert_array_equal(rows.obs[:3], ep.obs[[0, K, 2 * K]])
    np.testing.assert_array_equal(rows.next_obs[:3], ep.obs[[K, 2 * K, 3 * K]])
    assert np.all(rows.discount[:3] == 1) and not rows.fixed[:3].any()
    # 3. subgoal testing: only segment 0 was tested and missed -> original action, -H, no bootstrap
    assert rows.segment.shape == (4,)
    assert rows.segment[3] == 0
    np.testing.assert_array_equal(rows.action[3], ep.high_action[0])
    np.testing.assert_array_equal(rows.subgoal[3], ep.subgoal[0])
    assert hac.high_horizon == 3  # three segments of K ticks per episode
    assert rows.reward[3] == -3 and rows.discount[3] == 0 and rows.fixed[3]


def test_a_missed_subgoal_test_is_the_worst_value_the_higher_level_can_give(hac: HAC) -> None:
    """HAC bounds the level's Q-values to [-H, 0]: targets clip there, so no ordinary row can
    fall below the penalty and make a missed test look better than trying."""
    assert hac.high.target_low == -hac.high_horizon
    penalty = hac.high_rows(episode(hac)).reward[3]
    assert penalty == hac.high.target_low


def test_hindsight_goal_rows_relabel_only_hindsight_action_rows(hac: HAC) -> None:
    ep = episode(hac)
    hac.high_replay.add_episode(ep.ag, hac.high_rows(ep))
    b = hac.high_replay.sample(4096, np.random.default_rng(0))
    penalty = b.discount == 0
    her = b.goal_t >= 0
    assert penalty.any() and her.any()
    # 2. hindsight goals: achieved goals of this episode from the segment's end on, reward recomputed
    assert not (her & penalty).any()
    end = np.minimum(b.t + K, 3 * K)
    assert np.all(b.goal_t[her] >= end[her])
    np.testing.assert_array_equal(b.goal[her], ep.ag[b.goal_t[her]])
    expected = hac.low_reward(ep.ag[end], b.goal)
    np.testing.assert_array_equal(b.reward[~penalty], expected[~penalty])
    assert np.all(b.reward[penalty] == -hac.high_horizon)


def test_segment_metrics_measure_against_the_right_points(hac: HAC) -> None:
    """Per segment: subgoal vs the state reached at its end, vs g*, and vs where it started."""
    ep = episode(hac)
    starts, ends = ep.ag[[0, K, 2 * K]], ep.ag[[K, 2 * K, 3 * K]]
    sub = ep.subgoal[[0, K, 2 * K]]
    np.testing.assert_allclose(ep.subgoal_distance(), np.linalg.norm(ends - sub, axis=1), rtol=1e-6)
    to_goal = np.linalg.norm(sub - ep.goal[0], axis=1)
    np.testing.assert_allclose(ep.subgoal_goal_distance(), to_goal, rtol=1e-6)
    np.testing.assert_allclose(ep.subgoal_step(), np.linalg.norm(sub - starts, axis=1), rtol=1e-6)
    assert ep.subgoal_goal_distance()[0] == pytest.approx(0.1, abs=1e-6)  # mid + dx vs mid + dx + dy
    assert ep.subgoal_step()[0] == pytest.approx(0.1, abs=1e-6)  # from mid to mid + dx
